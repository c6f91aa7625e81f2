"""Writing results: ``spectrum.csv``, ``positions.parquet``, ``summary.json`` (docs/interfaces.md).

Nothing is ever half-written: every file is written under a temporary name in its own
folder and renamed into place when complete (:func:`atomic_path`), and a run's files are
staged together (:class:`StagedOutput`) and moved into the output folder only when all of
them are complete. The same inputs give the same bytes.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from railspectrum.machine import Machine
from railspectrum.sweep import POSITIONS_SCHEMA, SweepResult, SweepSettings, run_sweep

__all__ = [
    "StagedOutput",
    "atomic_path",
    "format_number",
    "json_text",
    "spectrum_csv_text",
    "write_parquet_stream",
    "write_run",
]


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


def write_run(
    machine: Machine,
    settings: SweepSettings,
    out_dir: str | Path,
    progress: Callable[[int, int], None] | None = None,
    *,
    figures: bool = True,
    field_slew_deg: float | None = None,
) -> tuple[SweepResult, list[Path]]:
    """Run a sweep and write its files into ``out_dir``; what ``railspectrum run`` does.

    ``positions.parquet`` is streamed block by block (one row group per block of slew
    angles), so a fine sweep never holds its whole table. With ``figures`` (default) the
    folder also gets ``figures/`` (the paper's Figs. 3–7, :mod:`railspectrum.figures`), the
    lift-capacity chart (``chart.csv``, :mod:`railspectrum.chart`; its picture is made by
    ``railspectrum chart``), ``report.html`` and ``explorer.html``; on canted track or a
    gradient the report compares the headline results with a second sweep on level track.
    Files appear in ``out_dir`` only when all of them are complete.

    Returns
    -------
    (SweepResult, list of Path)
        The result (without the per-configuration table) and the files written.
    """
    with StagedOutput(out_dir) as stage:
        with write_parquet_stream(stage.path("positions.parquet"), POSITIONS_SCHEMA) as write:
            result = run_sweep(machine, settings, keep_positions=False, on_table=write,
                               progress=progress)
        stage.path("spectrum.csv").write_text(spectrum_csv_text(result.spectrum),
                                              encoding="utf-8")
        stage.path("summary.json").write_text(json_text(result.summary), encoding="utf-8")
        if figures:
            _write_pictures(result, stage.stage, field_slew_deg)
        written = stage.commit()
    return result, written


def _write_pictures(result: SweepResult, folder: Path, field_slew_deg: float | None) -> None:
    """Figures, chart table, report and explorer of a sweep, into ``folder``."""
    from railspectrum.chart import chart_csv_text, chart_html, lift_chart
    from railspectrum.explorer import write_explorer
    from railspectrum.figures import figures_in_background
    from railspectrum.machine import with_overrides
    from railspectrum.report import drawing_html, write_report

    machine = result.machine
    with figures_in_background(result, folder, field_slew_deg) as figures:
        # While the figures render: the chart, the level-track comparison, the explorer
        # and the drawing of the machine.
        chart = lift_chart(machine)
        (folder / "chart.csv").write_text(chart_csv_text(chart), encoding="utf-8")
        level = None
        if machine.track.cant_mm or machine.track.gradient_permille:
            flat = with_overrides(machine, {"track.cant_mm": 0.0,
                                            "track.gradient_permille": 0.0})
            level = run_sweep(flat, result.settings, keep_positions=False).summary
        write_explorer(result, folder)
        drawing = drawing_html(result)
    write_report(result, folder, figures.files, chart_fragment=chart_html(chart),
                 level_summary=level, drawing=drawing)
