"""What a worker process of a study's local cluster does first (a Dask preload).

The workers are the study's own processes: the study stops them when it is interrupted
and says so in one line. So a worker leaves SIGINT and SIGHUP (which a terminal sends to
the whole process group) to the study, and writes what it prints into its folder of the
study's scratch space (removed with it) rather than onto the user's terminal.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import Any

from railspectrum.process import leave_signals_to_parent

__all__ = ["dask_setup"]


def dask_setup(worker: Any) -> None:
    """Ignore SIGINT and SIGHUP; send standard output and error to ``worker.log`` in the
    worker's local directory."""
    leave_signals_to_parent("SIGINT", "SIGHUP")
    folder = getattr(worker, "local_directory", None)
    if not folder:
        return
    with contextlib.suppress(OSError):
        fd = os.open(Path(folder) / "worker.log", os.O_WRONLY | os.O_CREAT | os.O_APPEND,
                     0o644)
        for target in (1, 2):
            os.dup2(fd, target)
        os.close(fd)
