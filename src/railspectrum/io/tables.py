"""Writers of tables and documents: CSV text, deterministic JSON, streamed Parquet.

The same inputs give the same bytes. Imports nothing of railspectrum's.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
from collections import deque
from collections.abc import Collection, Iterable, Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor, wait
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from railspectrum.io.files import FileDigest
from railspectrum.process import leave_signals_to_main_thread, signals_held

__all__ = ["WRITE_AHEAD_TABLES", "ZSTD_LEVEL", "format_number", "json_text", "rows_csv_text",
           "spectrum_csv_text", "write_parquet_stream"]


def format_number(x: Any) -> str:
    """A number as CSV text: integers as such, floats to 9 significant digits, NaN empty."""
    if isinstance(x, bool):
        return str(int(x))
    if isinstance(x, int):
        return str(x)
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return ""
    return f"{x:.9g}"


def spectrum_csv_text(table: pa.Table) -> str:
    """``spectrum.csv``: a header line, then one row per slew angle."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(table.column_names)
    for row in table.to_pylist():
        writer.writerow([format_number(row[c]) for c in table.column_names])
    return buf.getvalue()


def rows_csv_text(columns: Sequence[str], rows: Iterable[Mapping[str, Any]]) -> str:
    """CSV text of ``rows`` (mappings column → value): a header line, then one line per row.

    Text is written as it is (quoted where CSV needs it), numbers by :func:`format_number`,
    ``None`` and NaN empty.
    """
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([row[c] if isinstance(row[c], str) else format_number(row[c])
                         for c in columns])
    return buf.getvalue()


def _clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    return obj


def json_text(obj: Any) -> str:
    """Deterministic JSON (non-finite numbers as null), ending in a newline."""
    return json.dumps(_clean(obj), indent=2, ensure_ascii=False, allow_nan=False) + "\n"


#: The zstd level of the Parquet files: -1, zstd's fastest ordinary level (a
#: tenth less of the writer's time than the default 3, for files 0.4 % larger).
ZSTD_LEVEL = -1
#: Values the Parquet writer encodes at a time (pyarrow's ``write_batch_size``; its default
#: is 1,024): 65,536 takes 7 % less of the writer's time on a sweep's row groups, for the
#: same size and the same values.
WRITE_BATCH_ROWS = 65_536
#: Tables handed to the writer thread of :class:`write_parquet_stream` and not yet written
#: in full, at most (the caller meanwhile forms the next one): the memory of a streamed
#: sweep counts them (``railspectrum.sweep.BLOCK_CONFIGURATION_BYTES``).
WRITE_AHEAD_TABLES = 1


class write_parquet_stream:
    """Write Arrow tables, one row group each, into one Parquet file (zstd,
    :data:`ZSTD_LEVEL`).

    ``with write_parquet_stream(path, schema) as write: write(table)``.

    Encodings, per column: dictionary for ``dictionary_columns`` and for dictionary-typed
    fields (values that repeat: the tip of each position at every slew angle, the name
    of the governing limit); plain for ``plain_columns`` (values that zstd alone packs as
    well and faster: the few strokes and angles of the grid, in runs or short cycles);
    BYTE_STREAM_SPLIT for the other floating-point columns (the results: bytes of like
    significance together, which zstd packs well); plain for the rest. The values read
    back are the same whatever the encoding.

    With ``background`` (default) the row groups are encoded and written by a thread of
    their own (pyarrow releases the GIL meanwhile) while the caller forms the next table:
    ``write`` hands a table over and returns, waiting only while
    :data:`WRITE_AHEAD_TABLES` are still being written. An error of the writer is raised
    by the next ``write``, or as the block ends: the same exception. An exception in the
    block (an interrupt) stops the writer after the row group it is writing, and leaves the
    file incomplete (the caller discards it: :class:`railspectrum.io.StagedOutput`).
    Either way the threads have ended when the block has. The file's bytes do not depend
    on ``background``.

    The file's sha256 is taken as it is written, row group by row group, by one more
    thread (:class:`railspectrum.io.files.FileDigest`): :attr:`sha256`, once the block has
    ended without an error.
    """

    def __init__(self, path: Path, schema: pa.Schema,
                 dictionary_columns: Collection[str] = (), *,
                 plain_columns: Collection[str] = (), background: bool = True) -> None:
        self.path = path
        self.schema = schema
        for what, names in (("dictionary_columns", dictionary_columns),
                            ("plain_columns", plain_columns)):
            unknown = set(names) - set(schema.names)
            if unknown:
                raise ValueError(f"{what} not in the schema: {sorted(unknown)}")
        self.dictionary = [f.name for f in schema
                           if f.name in dictionary_columns or pa.types.is_dictionary(f.type)]
        both = set(self.dictionary) & set(plain_columns)
        if both:
            raise ValueError(f"columns both dictionary and plain: {sorted(both)}")
        #: The encodings of the columns that are not dictionary-encoded, where not plain.
        self.column_encoding = {f.name: ("PLAIN" if f.name in plain_columns
                                           else "BYTE_STREAM_SPLIT") for f in schema
                                  if pa.types.is_floating(f.type)
                                  and f.name not in self.dictionary}
        self.background = background
        #: The sha256 of the file's bytes, hex: set when the block ends without an error.
        self.sha256: str | None = None
        self._sink: pa.NativeFile | None = None
        self._digest: FileDigest | None = None
        self._writer: pq.ParquetWriter | None = None
        self._pools: list[ThreadPoolExecutor] = []
        self._pending: deque[Future[None]] = deque()  # row groups being written
        self._hashing: deque[Future[None]] = deque()  # pieces being hashed

    def __enter__(self) -> Any:
        self._sink = pa.OSFile(str(self.path), mode="wb")
        try:
            self._digest = FileDigest(self.path)
            self._writer = pq.ParquetWriter(self._sink, self.schema, compression="zstd",
                                            compression_level=ZSTD_LEVEL,
                                            use_dictionary=self.dictionary,
                                            column_encoding=self.column_encoding or None,
                                            write_batch_size=WRITE_BATCH_ROWS)
        except BaseException:
            self._close(failed=True)
            raise
        if self.background:
            self._pools = [ThreadPoolExecutor(1, thread_name_prefix=f"railspectrum-{name}",
                                              initializer=leave_signals_to_main_thread)
                           for name in ("parquet", "sha256")]
        return self.write

    def write(self, table: pa.Table) -> None:
        """Write ``table`` as the next row group (in the background: hand it over)."""
        if not self._pools:
            self._write_table(table)
            return
        pending = self._pending
        while pending and (pending[0].done() or len(pending) >= WRITE_AHEAD_TABLES):
            pending.popleft().result()  # the writer's error, if any, raised here
        pending.append(self._submit(0, self._write_table, table))

    def _submit(self, pool: int, fun: Any, *args: Any) -> Future[None]:
        """``fun(*args)`` on thread pool ``pool``, with the signals held meanwhile.

        The pool starts its thread inside ``submit``: an interrupt raised there (the main
        thread's signal handlers raise one wherever it waits, and ``Thread.start`` waits
        for the thread) could leave a thread the pool does not know, and so does not join
        on shutdown, writing on while the file is closed under it. Held, the signal is
        delivered once ``submit`` has registered the thread; :meth:`_close` also waits for
        every future that can no longer be cancelled.
        """
        with signals_held():
            return self._pools[pool].submit(fun, *args)

    def _write_table(self, table: pa.Table) -> None:
        """Write a row group, then have its bytes hashed (by the hashing thread)."""
        assert self._writer is not None and self._sink is not None
        self._writer.write_table(table)
        self._hash_to(self._sink.tell())

    def _hash_to(self, size: int) -> None:
        assert self._digest is not None
        if self._pools:
            self._hashing.append(self._submit(1, self._digest.update_to, size))
        else:
            self._digest.update_to(size)

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: object) -> None:
        if exc is not None:
            self._close(failed=True)
            return
        try:
            while self._pending:
                self._pending.popleft().result()
            assert self._writer is not None and self._sink is not None
            writer, self._writer = self._writer, None
            writer.close()  # the footer
            self._hash_to(self._sink.tell())
            while self._hashing:
                self._hashing.popleft().result()
        except BaseException:
            self._close(failed=True)
            raise
        assert self._digest is not None
        self.sha256 = self._digest.hexdigest()
        self._close(failed=False)

    def _close(self, failed: bool) -> None:
        """End the threads (the writer's after the row group it is writing), then close the
        writer (after a failure, quietly) and the file."""
        running = [f for f in (*self._pending, *self._hashing) if not f.cancel()]
        wait(running)  # the writer and the hashing are done with the file before it closes
        self._pending.clear()
        pools, self._pools = self._pools, []
        for pool in pools:
            pool.shutdown(wait=True)
        self._hashing.clear()
        try:
            if self._writer is not None:
                writer, self._writer = self._writer, None
                with contextlib.suppress(Exception) if failed else contextlib.nullcontext():
                    writer.close()
        finally:
            if self._digest is not None:
                self._digest.close()
            if self._sink is not None:
                self._sink.close()
