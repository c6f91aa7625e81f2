"""Writers of tables and documents: CSV text, deterministic JSON, streamed Parquet.

The same inputs give the same bytes. Imports nothing of railspectrum's.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

__all__ = ["format_number", "json_text", "rows_csv_text", "spectrum_csv_text",
           "write_parquet_stream"]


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
    """A CSV table: the header ``columns``, then one line per row; texts as they are,
    numbers as :func:`format_number` (NaN empty)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([v if isinstance(v, str) else format_number(v)
                         for v in (row[c] for c in columns)])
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


class write_parquet_stream:
    """Write Arrow tables, one row group each, into one Parquet file.

    ``with write_parquet_stream(path, schema) as write: write(table)``.
    """

    def __init__(self, path: Path, schema: pa.Schema) -> None:
        self.path = path
        self.schema = schema
        self._writer: pq.ParquetWriter | None = None

    def __enter__(self) -> Any:
        self._writer = pq.ParquetWriter(self.path, self.schema, compression="zstd")
        return self.write

    def write(self, table: pa.Table) -> None:
        assert self._writer is not None
        self._writer.write_table(table)

    def __exit__(self, *exc: object) -> None:
        if self._writer is not None:
            self._writer.close()
