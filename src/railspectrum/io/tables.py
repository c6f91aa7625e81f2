"""Writers of tables and documents: CSV text, deterministic JSON, streamed Parquet.

The same inputs give the same bytes. Imports nothing of railspectrum's.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import Collection, Iterable, Mapping, Sequence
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


class write_parquet_stream:
    """Write Arrow tables, one row group each, into one Parquet file (zstd).

    ``with write_parquet_stream(path, schema) as write: write(table)``.

    Encodings, per column: dictionary for ``dictionary_columns`` and for dictionary-typed
    fields (values that repeat: the pose of each position at every slew angle, the name
    of the governing limit); BYTE_STREAM_SPLIT for the other floating-point columns (the
    results: bytes of like significance together, which zstd packs well); plain for the
    rest. The values read back are the same whatever the encoding.
    """

    def __init__(self, path: Path, schema: pa.Schema,
                 dictionary_columns: Collection[str] = ()) -> None:
        self.path = path
        self.schema = schema
        unknown = set(dictionary_columns) - set(schema.names)
        if unknown:
            raise ValueError(f"dictionary_columns not in the schema: {sorted(unknown)}")
        self.dictionary = [f.name for f in schema
                           if f.name in dictionary_columns or pa.types.is_dictionary(f.type)]
        self.byte_stream_split = {f.name: "BYTE_STREAM_SPLIT" for f in schema
                                  if pa.types.is_floating(f.type)
                                  and f.name not in self.dictionary}
        self._writer: pq.ParquetWriter | None = None

    def __enter__(self) -> Any:
        self._writer = pq.ParquetWriter(self.path, self.schema, compression="zstd",
                                        use_dictionary=self.dictionary,
                                        column_encoding=self.byte_stream_split or None)
        return self.write

    def write(self, table: pa.Table) -> None:
        assert self._writer is not None
        self._writer.write_table(table)

    def __exit__(self, *exc: object) -> None:
        if self._writer is not None:
            self._writer.close()
