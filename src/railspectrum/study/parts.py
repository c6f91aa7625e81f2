"""The finished parts of a study: one small Parquet file per batch, beside the output folder.

A study writes each batch's rows as they arrive into ``DIR.parts/part-NNNNNN.parquet``
(each file written atomically), with ``manifest.json`` saying which study they belong to
(a fingerprint of the machine, the sweep, the design and the code). An interrupted study
keeps them; ``--resume`` reads which variants they hold and computes only the others,
writing new parts (finished parts are never rewritten). When every variant is done the
parts are assembled (sorted by variant) into the output files and the folder is removed.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from railspectrum.errors import InputError
from railspectrum.io import atomic_path

__all__ = ["PartStore", "parts_folder"]

_PART = re.compile(r"part-(\d{6,})\.parquet")


def parts_folder(out_dir: Path) -> Path:
    """Where the finished parts of a study into ``out_dir`` live: ``DIR.parts`` beside it."""
    out = Path(out_dir).absolute()
    return out.parent / f"{out.name}.parts"


class PartStore:
    """The parts folder of one study.

    Parameters
    ----------
    folder
        The parts folder (:func:`parts_folder`).
    fingerprint
        What the study is: parts of another study are refused.
    schema
        The Arrow schema of a part (and of ``study.parquet``).
    resume
        Continue from the parts found; without it, a folder with parts is an error (it
        holds an interrupted study's results).

    Raises
    ------
    InputError
        If the folder holds parts and ``resume`` is not set, or holds another study's parts.
    """

    def __init__(self, folder: Path, fingerprint: str, schema: pa.Schema, *,
                 resume: bool) -> None:
        self.folder = folder
        self.schema = schema
        self.fingerprint = fingerprint
        manifest = folder / "manifest.json"
        if folder.exists() and self._has_parts():
            if not resume:
                raise InputError(f"{folder}: holds the finished parts of an interrupted study; "
                                 f"add --resume to continue it, or remove the folder to start "
                                 f"afresh")
            try:
                found = json.loads(manifest.read_text(encoding="utf-8")).get("fingerprint")
            except (OSError, ValueError):
                found = None
            if found != fingerprint:
                raise InputError(f"{folder}: holds parts of another study (the study file, "
                                 f"its machine or table, or railspectrum changed since); "
                                 f"remove the folder to start afresh")
        elif folder.exists():  # a study that stopped before its first part: start afresh
            manifest.unlink(missing_ok=True)
        folder.mkdir(parents=True, exist_ok=True)
        if not manifest.exists():
            with atomic_path(manifest) as tmp:
                tmp.write_text(json.dumps({"fingerprint": fingerprint}, indent=2) + "\n",
                               encoding="utf-8")
        self._next = 1 + max((int(m.group(1)) for m in map(_PART.fullmatch, self._names())
                              if m), default=-1)

    def _has_parts(self) -> bool:
        return self.folder.is_dir() and bool(self._names())

    def _names(self) -> list[str]:
        return sorted(p.name for p in self.folder.iterdir() if _PART.fullmatch(p.name))

    def parts(self) -> list[Path]:
        """The part files, in the order they were written."""
        return [self.folder / n for n in self._names()]

    def done(self) -> NDArray[np.int64]:
        """The variants the parts hold (sorted)."""
        ids = [pq.read_table(p, columns=["variant"]).column("variant").to_numpy()
               for p in self.parts()]
        return np.unique(np.concatenate(ids)) if ids else np.zeros(0, dtype=np.int64)

    def write(self, columns: dict[str, list[Any]]) -> Path:
        """Write one batch's rows as a new part (atomically); return its path."""
        table = pa.Table.from_pydict(columns, schema=self.schema)
        path = self.folder / f"part-{self._next:06d}.parquet"
        self._next += 1
        with atomic_path(path) as tmp:
            pq.write_table(table, tmp, compression="zstd")
        return path

    def assemble(self, total: int) -> pa.Table:
        """Every variant's row, sorted by variant, as one table (one chunk per column).

        Raises
        ------
        RuntimeError
            If a variant is missing (a defect: every batch writes its part).
        """
        tables = [pq.read_table(p, schema=self.schema) for p in self.parts()]
        table = pa.concat_tables(tables) if tables else self.schema.empty_table()
        table = table.sort_by("variant")
        ids = table.column("variant").to_numpy()
        keep = np.ones(ids.size, dtype=bool)
        keep[1:] = ids[1:] != ids[:-1]  # a batch written twice: the same rows
        table = table.filter(pa.array(keep))
        if table.num_rows != total or not np.array_equal(
                table.column("variant").to_numpy(), np.arange(total)):
            raise RuntimeError(f"{self.folder}: the parts hold {table.num_rows} of {total} "
                               f"variants")
        return table.combine_chunks()

    def remove(self) -> None:
        """Remove the parts folder."""
        shutil.rmtree(self.folder, ignore_errors=True)
