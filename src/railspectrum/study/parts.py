"""The finished parts of a study: one small Parquet file per batch, beside the output folder.

A study writes each batch's rows as they arrive into ``DIR.parts/part-NNNNNN.parquet``
(each file written atomically), with ``manifest.json`` saying which study they belong to
(a fingerprint of the machine, the sweep, the design and the code, and the study file's
name, sha256 and design). An interrupted study keeps them; ``--resume`` reads which
variants they hold and computes only the others, writing new parts (finished parts are
never rewritten). When every variant is done the parts are assembled (sorted by variant)
into the output files and the folder is removed.

The folder belongs to the study: it may hold nothing but what a study writes there (its
manifest, its parts, and the temporary files of a part being written), and only those are
ever removed; a folder holding anything else is refused. A part that cannot be read (cut
short, not Parquet, rows of no variant of the study) is removed and its variants are
computed again, and the study says so.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import re
import stat
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from railspectrum._arrow import (
    bool_array,
    float64_array,
    int64_array,
    int64_values,
    string_array,
)
from railspectrum.errors import InputError
from railspectrum.io import atomic_path, format_bytes

__all__ = ["PartStore", "PartsDiskFull", "parts_folder"]

_PART = re.compile(r"part-(\d{6,})\.parquet")
#: The temporary file of a part (or of the manifest) being written (``atomic_path``).
_TEMP = re.compile(r"\.(?:part-\d{6,}\.parquet|manifest\.json)\.[A-Za-z0-9_]{8}\.part")
_MANIFEST = "manifest.json"
#: The largest manifest read, bytes.
_MAX_MANIFEST_BYTES = 1 << 20


def _table(columns: dict[str, list[Any]], schema: pa.Schema) -> pa.Table:
    """``pa.Table.from_pydict(columns, schema=schema)`` built from numpy buffers
    (:mod:`railspectrum._arrow`: without pyarrow's pandas check, which imports pandas): the
    same arrays, nulls where a value is ``None``."""
    arrays = []
    for field in schema:
        values = columns[field.name]
        valid = [v is not None for v in values]
        if field.type == pa.string():
            arrays.append(string_array(values))
        elif field.type == pa.float64():
            arrays.append(float64_array([math.nan if v is None else v for v in values], valid))
        elif field.type == pa.int64():
            arrays.append(int64_array([0 if v is None else v for v in values], valid))
        else:  # pragma: no cover - a study's columns are the three kinds above
            arrays.append(pa.array(values, type=field.type))
    return pa.Table.from_arrays(arrays, schema=schema)


class PartsDiskFull(Exception):
    """The disk is full while a part is written: :attr:`error` is the :class:`OSError` to
    report (naming the parts folder, not the output folder)."""

    def __init__(self, error: OSError) -> None:
        super().__init__(error)
        self.error = error


def parts_folder(out_dir: Path) -> Path:
    """Where the finished parts of a study into ``out_dir`` live: ``DIR.parts`` beside it."""
    out = Path(out_dir).absolute()
    return out.parent / f"{out.name}.parts"


def _read_manifest(path: Path) -> dict[str, Any] | None:
    try:
        st = path.lstat()
        if not stat.S_ISREG(st.st_mode) or st.st_size > _MAX_MANIFEST_BYTES:
            return None
        doc = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    return doc if isinstance(doc, dict) else None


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
    study
        What the manifest records of the study: its file's name and sha256, its design.
    total
        The study's number of variants (a part holding another variant is damaged).
    note
        Called with a line for the user: a damaged part removed, to be computed again.

    Raises
    ------
    InputError
        If the folder holds anything a study does not write, holds parts and ``resume`` is
        not set, or holds another study's parts.
    """

    def __init__(self, folder: Path, fingerprint: str, schema: pa.Schema, *,
                 resume: bool, study: dict[str, Any] | None = None, total: int | None = None,
                 note: Callable[[str], None] | None = None) -> None:
        self.folder = folder
        self.schema = schema
        self.fingerprint = fingerprint
        self.total = total
        self._note = note
        self._done: NDArray[np.int64] | None = None
        manifest = folder / _MANIFEST
        self._check_contents()
        if self._names():
            if not resume:
                raise InputError(f"{folder}: holds the finished parts of an interrupted study; "
                                 f"add --resume to continue it, or remove the folder to start "
                                 f"afresh")
            doc = _read_manifest(manifest) or {}
            if doc.get("fingerprint") != fingerprint:
                study_doc = doc.get("study")
                theirs: dict[str, Any] = study_doc if isinstance(study_doc, dict) else {}
                whose = f" ({theirs.get('file')}, sha256 {str(theirs.get('sha256'))[:12]}…)" \
                    if theirs.get("file") and theirs.get("sha256") else ""
                raise InputError(f"{folder}: holds parts of another study{whose}: the study "
                                 f"file, its machine or table, or railspectrum changed since; "
                                 f"give another --out, or remove the folder to start afresh")
        else:  # a study that stopped before its first part: start afresh
            self._remove_ours(parts=False)
        folder.mkdir(parents=True, exist_ok=True)
        if not manifest.exists():
            with atomic_path(manifest) as tmp:
                tmp.write_text(json.dumps({"fingerprint": fingerprint, "study": study or {}},
                                          indent=2, sort_keys=True) + "\n", encoding="utf-8")
        self._next = 1 + max((int(m.group(1)) for m in map(_PART.fullmatch, self._names())
                              if m), default=-1)

    def _check_contents(self) -> None:
        """Refuse a folder that holds anything but what a study writes there."""
        try:
            st = self.folder.lstat()
        except FileNotFoundError:
            return
        if not stat.S_ISDIR(st.st_mode):
            raise InputError(f"{self.folder}: exists and is not a folder (a study keeps its "
                             f"finished parts there): move it elsewhere or give another --out")
        with os.scandir(self.folder) as it:
            for entry in sorted(it, key=lambda e: e.name):
                ours = entry.name == _MANIFEST or _PART.fullmatch(entry.name) or \
                    _TEMP.fullmatch(entry.name)
                if ours and entry.is_file(follow_symlinks=False):
                    continue
                what = "a folder" if entry.is_dir(follow_symlinks=False) else \
                    "a symbolic link" if entry.is_symlink() else \
                    "not a regular file" if ours else "not a file a study writes"
                raise InputError(f"{self.folder}: holds {entry.name} ({what}); a study "
                                 f"keeps only its parts there and removes nothing else: "
                                 f"move it elsewhere or give another --out")

    def _names(self) -> list[str]:
        if not self.folder.is_dir():
            return []
        return sorted(p.name for p in self.folder.iterdir() if _PART.fullmatch(p.name))

    def parts(self) -> list[Path]:
        """The part files, in the order they were written."""
        return [self.folder / n for n in self._names()]

    def _read(self, path: Path, columns: list[str] | None = None) -> pa.Table | str:
        """A part's table, or the reason it is damaged."""
        try:
            with pq.ParquetFile(path) as file:
                ours = file.schema_arrow.equals(self.schema)
                table = file.read(columns=columns) if ours else None
            if table is None:  # another schema: as pyarrow reads it into ours
                table = pq.read_table(path, columns=columns, schema=self.schema)
        except (OSError, ValueError, pa.ArrowException) as exc:
            return " ".join(str(exc).split())[:120] or type(exc).__name__
        ids = table.column("variant")
        if ids.null_count:
            return "a row without its variant"
        values = int64_values(ids)
        if self.total is not None and values.size and \
                (values.min() < 0 or values.max() >= self.total):
            return f"variants outside 0…{self.total - 1}"
        return table

    def done(self) -> NDArray[np.int64]:
        """The variants the parts hold (sorted). A damaged part is removed (and said)."""
        ids = []
        for p in self.parts():
            table = self._read(p, ["variant"])
            if isinstance(table, str):
                with contextlib.suppress(FileNotFoundError):
                    p.unlink()
                if self._note is not None:
                    self._note(f"{p}: damaged ({table}); removed, its variants will be "
                               f"computed again")
                continue
            ids.append(int64_values(table.column("variant")))
        self._done = np.unique(np.concatenate(ids)) if ids else np.zeros(0, dtype=np.int64)
        return self._done

    def count(self) -> int:
        """How many variants the parts hold now (a part that cannot be read counts none)."""
        ids = [int64_values(t.column("variant")) for t in
               (self._read(p, ["variant"]) for p in self.parts()) if not isinstance(t, str)]
        return int(np.unique(np.concatenate(ids)).size) if ids else 0

    def write(self, columns: dict[str, list[Any]]) -> Path:
        """Write one batch's rows as a new part (atomically); return its path.

        Raises
        ------
        PartsDiskFull
            On a full disk: its error names the parts folder, the part's size and what the
            folder holds.
        """
        table = _table(columns, self.schema)
        path = self.folder / f"part-{self._next:06d}.parquet"
        self._next += 1
        try:
            with atomic_path(path) as tmp:
                pq.write_table(table, tmp, compression="zstd")
        except OSError as exc:
            if exc.errno != errno.ENOSPC and "[errno 28]" not in str(exc).lower():
                raise
            held = sum(p.stat().st_size for p in self.parts() if p.exists())
            raise PartsDiskFull(OSError(
                errno.ENOSPC, f"No space left on device for the study's parts (a part of "
                              f"{table.num_rows} variant{'' if table.num_rows == 1 else 's'}, "
                              f"about {format_bytes(table.nbytes)}; "
                              f"the parts so far take {format_bytes(held)}): free some space, "
                              f"then rerun with --resume", str(self.folder))) from None
        return path

    def assemble(self, total: int) -> pa.Table:
        """Every variant's row, sorted by variant, as one table (one chunk per column).

        Raises
        ------
        RuntimeError
            If a variant is missing (a defect: every batch writes its part).
        """
        tables = []
        for p in self.parts():
            table = self._read(p)
            if isinstance(table, str):
                raise InputError(f"{p}: damaged while the study ran ({table}); rerun with "
                                 f"--resume to compute its variants again")
            tables.append(table)
        table = pa.concat_tables(tables) if tables else self.schema.empty_table()
        table = table.sort_by("variant")
        ids = int64_values(table.column("variant"))
        keep = np.ones(ids.size, dtype=bool)
        keep[1:] = ids[1:] != ids[:-1]  # a batch written twice: the same rows
        table = table.filter(bool_array(keep))
        if table.num_rows != total or not np.array_equal(
                int64_values(table.column("variant")), np.arange(total)):
            raise RuntimeError(f"{self.folder}: the parts hold {table.num_rows} of {total} "
                               f"variants")
        return table.combine_chunks()

    def _remove_ours(self, parts: bool = True) -> None:
        """Remove what a study writes here (the manifest, the parts, their temporary
        files), then the folder if nothing else is left in it."""
        if not self.folder.is_dir():
            return
        for entry in os.scandir(self.folder):
            ours = entry.name == _MANIFEST or _TEMP.fullmatch(entry.name) or \
                (parts and _PART.fullmatch(entry.name))
            if ours and entry.is_file(follow_symlinks=False):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
        with contextlib.suppress(OSError):
            self.folder.rmdir()  # only if nothing else is in it

    def remove(self) -> None:
        """Remove the parts folder: the files a study wrote into it, and the folder if it
        is then empty."""
        self._remove_ours()
