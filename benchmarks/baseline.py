"""The package as it was at a git revision, for the benchmarks' ``--baseline REV``.

Shared by ``benchmarks/run.py``, ``sweep.py``, ``chart.py`` and ``drawing.py``: each
times the working tree's ``src`` alternating with the one :func:`baseline_src` exports.
"""

from __future__ import annotations

import subprocess
import tarfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def baseline_src(rev: str, into: Path) -> Path:
    """The package's ``src`` at revision ``rev``, exported (``git archive``) into the
    folder ``into`` (which the caller removes): the path to put first on ``PYTHONPATH``."""
    archive = into / "src.tar"
    with archive.open("wb") as f:
        subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev, "src"],
                       stdout=f, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")
    return into / "src"
