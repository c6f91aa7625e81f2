"""Studies: many machines and conditions, each swept over its whole working space.

A study file (:mod:`railspectrum.study.spec`) names a machine, a sweep, a design (a full
factorial grid, a Latin hypercube or a table of variants) and the variables: machine-file
keys by their dotted path, and conditions such as the payload
(:mod:`railspectrum.study.variables`). :func:`run_study` computes every variant's sweep
on Dask — a local cluster of worker processes, a cluster of the user's, or this process
for a small study (:mod:`railspectrum.study.execute`) — in batches
(:mod:`railspectrum.study.compute`), keeps each finished batch so that an interrupted study
resumes (:mod:`railspectrum.study.parts`), and writes ``study.parquet``, ``study.nc`` and
``study.html`` (:mod:`railspectrum.study.output`, :mod:`railspectrum.study.report`).

```python
from railspectrum.study import load_study, run_study

study = load_study("fleet.toml")
run = run_study(study, "fleet-out", where=["largest_wheel_load_kN <= 150"])
run.table            # pyarrow.Table: one row per variant (study.parquet)
```

This package sits beside :mod:`railspectrum.run`: it uses the computing modules, ``io``
and ``render``, and nothing imports it but the command line. Dask, distributed and xarray
are imported only inside the functions that need them.
"""

from railspectrum.study.compute import RESULT_COLUMNS, compute_batch, headline, sweep_summary
from railspectrum.study.execute import StudyFailed, StudyInterrupted, StudyRun, run_study
from railspectrum.study.spec import DESIGN_KINDS, Study, load_study
from railspectrum.study.variables import CONDITIONS, Variable, resolve_variable, variant_inputs
from railspectrum.study.where import Where, parse_where

__all__ = [
    "CONDITIONS",
    "DESIGN_KINDS",
    "RESULT_COLUMNS",
    "Study",
    "StudyFailed",
    "StudyInterrupted",
    "StudyRun",
    "Variable",
    "Where",
    "compute_batch",
    "headline",
    "load_study",
    "parse_where",
    "resolve_variable",
    "run_study",
    "sweep_summary",
    "variant_inputs",
]
