"""railspectrum: allowable loads and rail-wheel load spectra of railroad excavators.

The package follows the data: :mod:`~railspectrum.machine` (the machine file) →
:mod:`~railspectrum.kinematics` (strokes → joint angles → points) →
:mod:`~railspectrum.stability` and :mod:`~railspectrum.hydraulics` (allowable load) →
:mod:`~railspectrum.support` (reduced force and moment, wheel loads) →
:mod:`~railspectrum.sweep` (the whole working space) → :mod:`~railspectrum.spectra`
(per-slew spectra) → :mod:`~railspectrum.outputs` (files).
"""

from railspectrum._version import __version__
from railspectrum.errors import CheckFailed, InputError, MachineFileError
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
