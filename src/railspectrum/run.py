"""Writing a run: what ``railspectrum run`` does, as one function.

:func:`write_run` sweeps the working space (:func:`railspectrum.sweep.run_sweep`), streams
``positions.parquet`` and writes ``spectrum.csv`` and ``summary.json``
(:mod:`railspectrum.io`), and with the pictures the figures, the chart table, the report
and the explorer (:mod:`railspectrum.render`). The output folder is replaced as a whole,
only when every file is complete (:class:`railspectrum.io.StagedOutput`); ``summary.json``,
written last, lists every other file with its sha256 (``"manifest"``).

This module sits above the computing modules, ``io`` and ``render``; only the command line
sits above it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import Any

from railspectrum.io import (
    RUN_FOLDER,
    StagedOutput,
    json_text,
    spectrum_csv_text,
    write_parquet_stream,
)
from railspectrum.machine import Machine
from railspectrum.sweep import (
    POSITIONS_SCHEMA,
    SweepResult,
    SweepSettings,
    run_output_bytes,
    run_sweep,
)

__all__ = ["write_run"]


def write_run(
    machine: Machine,
    settings: SweepSettings,
    out_dir: str | Path,
    progress: Callable[[int, int], None] | None = None,
    *,
    figures: bool = True,
    field_slew_deg: float | None = None,
    svg: bool = False,
) -> tuple[SweepResult, list[Path]]:
    """Run a sweep and write its files into ``out_dir``; what ``railspectrum run`` does.

    ``positions.parquet`` is streamed block by block (one row group per block of slew
    angles), so a fine sweep never holds its whole table. With ``figures`` (default) the
    folder also gets ``figures/`` (the paper's Figs. 3–7, :mod:`railspectrum.render.figures`), the
    lift-capacity chart of every duty (``chart.csv``, :mod:`railspectrum.chart`; its pictures
    are made by ``railspectrum chart``), ``report.html`` (with the duties compared: the
    sweep is repeated for each other duty, without its positions) and ``explorer.html``; on
    canted track or a gradient the report compares the headline results with a second sweep
    on level track. The figures are PNG; with ``svg`` each is also written as SVG.

    The new folder is built beside ``out_dir`` and replaces it as a whole, only when every
    file is complete (:class:`railspectrum.io.StagedOutput`): at any moment ``out_dir``
    holds the complete previous run or the complete new one. ``summary.json`` is
    ``result.summary`` with a ``"manifest"``: ``{"files": {NAME: SHA256, ...}}`` for every
    other file of the folder.

    Returns
    -------
    (SweepResult, list of Path)
        The result (without the per-configuration table) and the files written.

    Raises
    ------
    railspectrum.io.OutputRefused
        If ``out_dir`` is not empty and not a run folder, or holds a file that is not the
        run's (it is never deleted).
    railspectrum.io.OutputBusy
        If another railspectrum process is writing ``out_dir``.
    """
    with StagedOutput(out_dir, kind=RUN_FOLDER,
                      needed_bytes=run_output_bytes(settings, figures=figures)) as stage:
        with write_parquet_stream(stage.path("positions.parquet"), POSITIONS_SCHEMA) as write:
            result = run_sweep(machine, settings, keep_positions=False, on_table=write,
                               progress=progress)
        stage.path("spectrum.csv").write_text(spectrum_csv_text(result.spectrum),
                                              encoding="utf-8")
        if figures:
            _write_pictures(result, stage.stage, field_slew_deg, svg)
        stage.path("summary.json").write_text(
            json_text({**result.summary, "manifest": {"files": stage.manifest()}}),
            encoding="utf-8")
        written = stage.commit()
    return result, written


def _write_pictures(result: SweepResult, folder: Path, field_slew_deg: float | None,
                    svg: bool) -> None:
    """Figures, chart table, report and explorer of a sweep, into ``folder``.

    ``chart.csv`` holds the chart of every duty of the machine; the report shows them all
    and compares the duties: the sweep is repeated, without its positions, for each duty
    other than its own, while the figure workers render the figures, compute the charts
    and draw the machine.
    """
    from railspectrum.chart import lift_chart
    from railspectrum.machine import with_overrides
    from railspectrum.render.chart import chart_csv_text, chart_html
    from railspectrum.render.explorer import write_explorer
    from railspectrum.render.figures import figures_in_background
    from railspectrum.render.report import DutyHeadline, charts_html, drawing_html, write_report

    machine = result.machine
    own = result.engine.duty
    # The charts and the drawing are made by the figure workers, beside the figures (the
    # charts first: they take longest); this process meanwhile sweeps the other duties and
    # level track and writes the explorer.
    tasks: dict[str, Callable[[], Any]] = {
        f"chart {k}": partial(lift_chart, machine, duty=duty)
        for k, duty in enumerate(machine.duties)}
    tasks["drawing"] = partial(drawing_html, result)
    with figures_in_background(result, folder, field_slew_deg, svg=svg,
                               tasks=tasks) as figures:
        headlines = [DutyHeadline(duty, result.summary if duty.name == own.name else run_sweep(
            machine, replace(result.settings, duty=duty.name), keep_positions=False).summary)
            for duty in machine.duties]
        level = None
        if machine.track.cant_mm or machine.track.gradient_permille:
            flat = with_overrides(machine, {"track.cant_mm": 0.0,
                                            "track.gradient_permille": 0.0})
            level = run_sweep(flat, result.settings, keep_positions=False).summary
        write_explorer(result, folder)
    charts = [figures.results[f"chart {k}"] for k in range(len(machine.duties))]
    (folder / "chart.csv").write_text(chart_csv_text(charts), encoding="utf-8")
    fragment = charts_html([(chart.duty, chart_html(chart)) for chart in charts])
    write_report(result, folder, figures.files, chart_fragment=fragment,
                 level_summary=level, drawing=figures.results["drawing"], duties=headlines)
