"""File primitives: a file written atomically, and a run's files staged together.

Nothing is ever half-written: every file is written under a temporary name in its own
folder and renamed into place when complete (:func:`atomic_path`), and a run's files are
staged together (:class:`StagedOutput`) and moved into the output folder only when all of
them are complete.

This module is the bottom layer of the house: it imports nothing of railspectrum's.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

__all__ = ["StagedOutput", "atomic_path"]


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it to ``path`` if the block succeeds."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=target.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    # mkstemp makes the file private (0600); give it the mode a new file gets.
    umask = os.umask(0)
    os.umask(umask)
    tmp_path.chmod(0o666 & ~umask)
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


class StagedOutput:
    """A staging folder inside the output folder whose files are moved in on :meth:`commit`.

    Use as a context manager: on an exception (or Ctrl-C) the staging folder is removed and
    the output folder keeps only what it had before (a folder it had to create is removed).
    """

    def __init__(self, out_dir: str | Path) -> None:
        self.out_dir = Path(out_dir)
        if self.out_dir.exists() and not self.out_dir.is_dir():
            raise NotADirectoryError(f"{self.out_dir}: exists and is not a folder")
        self._created = not self.out_dir.exists()
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.stage = Path(tempfile.mkdtemp(prefix=".railspectrum-", dir=self.out_dir))
        self.written: list[Path] = []

    def path(self, name: str) -> Path:
        """Where to write output ``name`` (a relative path) while staging."""
        p = self.stage / name
        p.parent.mkdir(parents=True, exist_ok=True)
        return p

    def commit(self) -> list[Path]:
        """Move every staged file into the output folder; return their final paths."""
        for src in sorted(p for p in self.stage.rglob("*") if p.is_file()):
            rel = src.relative_to(self.stage)
            dst = self.out_dir / rel
            dst.parent.mkdir(parents=True, exist_ok=True)
            os.replace(src, dst)
            self.written.append(dst)
        shutil.rmtree(self.stage, ignore_errors=True)
        return self.written

    def __enter__(self) -> StagedOutput:
        return self

    def __exit__(self, *exc: object) -> None:
        shutil.rmtree(self.stage, ignore_errors=True)
        if self._created and not self.written:
            with contextlib.suppress(OSError):  # only if still empty
                self.out_dir.rmdir()
