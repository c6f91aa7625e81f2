"""railspectrum: allowable loads and rail-wheel load spectra of railroad excavators.

The model (frames, signs, equations, errata of the paper) is described in ``docs/model.md``.
The package is built in layers, and imports go one way (``tests/test_layers.py``): the
computing modules import none of ``io``, ``render``, ``run``, ``cli``; ``io`` imports nothing
else of railspectrum's but :mod:`~railspectrum.process`; ``render`` uses the computing modules
and ``io``; ``run`` uses those; ``cli`` sits on top.

Computing modules (no files, no pictures), in the order the data flows:
:mod:`~railspectrum.machine` (the machine file → a validated model) →
:mod:`~railspectrum.kinematics` (strokes → joint angles → points, eqs. 4–11) →
:mod:`~railspectrum.stability` (m_ts, eqs. 12, 16, 20, 21) and
:mod:`~railspectrum.hydraulics` (m_t3…m_t5, eqs. 17–19, 22–24) →
:mod:`~railspectrum.support` (F_o, M_o and the wheel loads, eqs. 14, 15, 26–29) →
:mod:`~railspectrum.gravity` (cant and gradient → the gravity vector; standard gravity) →
:mod:`~railspectrum.engine` (all of it vectorised over slew angles × positions, eq. 25) →
:mod:`~railspectrum.field` (stroke grid, working-field limits, envelope, cells over X6, Y6) →
:mod:`~railspectrum.sweep` (the working space: spectra and headline results) →
:mod:`~railspectrum.chart` (the lift-capacity chart) and :mod:`~railspectrum.check` (the
machine check).

Around them:

* :mod:`railspectrum.process` — the process's state: its signals, what is held when, what
  a forked worker inherits (the lowest layer: it imports nothing of railspectrum's);
* :mod:`railspectrum.io` — files: atomic writes, staged output, the table writers;
* :mod:`railspectrum.render` — the figures, the machine drawing, the report, the explorer
  and the chart's table and picture (matplotlib and plotly live here only);
* :mod:`railspectrum.run` — writes a run (what ``railspectrum run`` does);
* :mod:`railspectrum.cli` — the command line, on top;
* :mod:`railspectrum.errors` — the error model (bad input, a bad machine file, a failed
  check) and the exit statuses; it imports nothing of railspectrum's.

The names below are the Python API: load a machine, evaluate one configuration, sweep.
They are loaded when first used (PEP 562): ``import railspectrum`` (and the command line's
start) imports neither numpy nor pyarrow.
"""

# First, before anything else is imported: when this process is the railspectrum program
# (python -m railspectrum, the console script), an interrupt from now until the command
# line installs its own handling ends it with one line, not a traceback (process.guard).
from railspectrum import process

process.guard()

from typing import TYPE_CHECKING, Any  # noqa: E402

from railspectrum._version import __version__  # noqa: E402
from railspectrum.errors import CheckFailed, InputError, MachineFileError  # noqa: E402

if TYPE_CHECKING:
    from railspectrum.machine import Machine, builtin_machines, load_machine
    from railspectrum.sweep import (
        PointResult,
        SweepResult,
        SweepSettings,
        evaluate_point,
        run_sweep,
    )

__all__ = [
    "CheckFailed",
    "InputError",
    "Machine",
    "MachineFileError",
    "PointResult",
    "SweepResult",
    "SweepSettings",
    "__version__",
    "builtin_machines",
    "evaluate_point",
    "load_machine",
    "run_sweep",
]

#: Where each lazily loaded name of the API lives.
_LAZY = {
    "Machine": "railspectrum.machine",
    "builtin_machines": "railspectrum.machine",
    "load_machine": "railspectrum.machine",
    "PointResult": "railspectrum.sweep",
    "SweepResult": "railspectrum.sweep",
    "SweepSettings": "railspectrum.sweep",
    "evaluate_point": "railspectrum.sweep",
    "run_sweep": "railspectrum.sweep",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
