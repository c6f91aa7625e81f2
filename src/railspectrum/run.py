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

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from railspectrum.collectives import (
    COLLECTIVES_COLUMNS,
    EQUIVALENT_COLUMNS,
    CollectiveSettings,
)
from railspectrum.io import (
    RUN_FOLDER,
    StagedOutput,
    json_text,
    rows_csv_text,
    spectrum_csv_text,
    write_parquet_stream,
)
from railspectrum.machine import Machine
from railspectrum.sweep import (
    PARQUET_CONFIGURATION_BYTES,
    POSITION_POSE_COLUMNS,
    SweepResult,
    SweepSettings,
    positions_schema,
    resolve_settings,
    run_output_bytes,
    run_sweep,
    weighs_by_log,
)

if TYPE_CHECKING:
    from railspectrum.chart import LiftChart
    from railspectrum.machine import Duty
    from railspectrum.render.report import DutyHeadline
    from railspectrum.render.workers import BackgroundCall
    from railspectrum.tools import Catalogue, ToolResult


#: The disk space of one tool's files in a run (its row, its figure's PNG and SVG), bytes.
TOOL_FILES_BYTES = 2 << 20
__all__ = ["BIG_POSITIONS_FILE_BYTES", "POSITIONS_DICTIONARY_COLUMNS",
           "POSITIONS_FILE_CONFIGURATION_BYTES", "POSITIONS_PLAIN_COLUMNS", "TOOL_FILES_BYTES",
           "duty_headlines", "positions_file_bytes", "write_run"]

#: The expected size of ``positions.parquet`` per configuration (slew angle × position in
#: the working field), bytes: 98–135 B measured (zstd; the default machine, 46 × 17³ to
#: 10 × 50³, with and without a payload and cant).
POSITIONS_FILE_CONFIGURATION_BYTES = 120
#: What the twelve columns of the track's response add to it, bytes per configuration
#: (where the track has a structure): 62 B measured (the default machine, 10 × 30³).
TRACK_POSITIONS_FILE_CONFIGURATION_BYTES = 60
#: The columns of ``positions.parquet`` dictionary-encoded (the tip of each position,
#: repeated at every slew angle; and ``limited_by``, by its type) and plain (the other pose
#: columns: few values in runs or short cycles, which zstd packs as small as a dictionary
#: does, in half the time); the result floats are BYTE_STREAM_SPLIT
#: (:class:`railspectrum.io.write_parquet_stream`).
POSITIONS_DICTIONARY_COLUMNS = ("x6_mm", "y6_mm")
POSITIONS_PLAIN_COLUMNS = tuple(c for c in POSITION_POSE_COLUMNS
                                if c not in POSITIONS_DICTIONARY_COLUMNS)
#: A run whose ``positions.parquet`` is expected to be larger than this says so before it
#: starts (``railspectrum run``), bytes.
BIG_POSITIONS_FILE_BYTES = 200_000_000


def positions_file_bytes(machine: Machine, settings: SweepSettings) -> tuple[int, int]:
    """The configurations of a sweep and the expected size of its ``positions.parquet``.

    The configurations are counted as the sweep will evaluate them: the slew angles inside
    the working field's slew range times the positions of the stroke grid inside the
    working field (:func:`railspectrum.sweep.working_positions`); the size is
    :data:`POSITIONS_FILE_CONFIGURATION_BYTES` per configuration (and
    :data:`TRACK_POSITIONS_FILE_CONFIGURATION_BYTES` more where the track has a structure).

    Returns
    -------
    (int, int)
        Configurations, and bytes.
    """
    from railspectrum.field import slew_mask
    from railspectrum.sweep import working_positions

    settings = resolve_settings(machine, settings)
    assert settings.slew_deg is not None
    pose, _ = working_positions(machine, settings.per_cylinder)
    slews = int(slew_mask(machine, np.asarray(settings.slew_deg, dtype=float)).sum())
    configurations = slews * pose.size
    per = POSITIONS_FILE_CONFIGURATION_BYTES + (
        0 if machine.track.structure is None else TRACK_POSITIONS_FILE_CONFIGURATION_BYTES)
    return configurations, per * configurations


def write_run(
    machine: Machine,
    settings: SweepSettings,
    out_dir: str | Path,
    progress: Callable[[int, int], None] | None = None,
    *,
    figures: bool = True,
    field_slew_deg: float | None = None,
    tools: Catalogue | None = None,
    positions: bool = True,
    collectives: CollectiveSettings | None = None,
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

    The load collectives of the track (:mod:`railspectrum.collectives`), counted as
    ``collectives`` says (default: weighting ``positions``, 5 kN classes), are written as
    ``collectives.csv`` and ``equivalent_loads.csv`` always, and with the pictures as
    ``figures/fig8.png``/``.svg`` (:mod:`railspectrum.render.collectives`) in the report.

    The new folder is built beside ``out_dir`` and replaces it as a whole, only when every
    file is complete (:class:`railspectrum.io.StagedOutput`): at any moment ``out_dir``
    holds the complete previous run or the complete new one. ``summary.json`` is
    ``result.summary`` with a ``"manifest"``: ``{"files": {NAME: SHA256, ...}}`` for every
    other file of the folder.

    With ``tools`` (a tool catalogue, :mod:`railspectrum.tools`) the folder also gets
    ``tools.csv`` (each tool evaluated with the sweep's settings, its rated payload in
    place of ``settings.payload_kg``) and, with ``figures``, ``figures/tool-NN-SLUG.png``
    and ``.svg`` (:mod:`railspectrum.render.tools`) and a Tools section in the report.
    Without it, the folder's bytes are those of a run without tools.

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
    settings = resolve_settings(machine, settings, symmetric=not weighs_by_log(collectives))
    assert settings.slew_deg is not None
    needed = run_output_bytes(settings, figures=figures) + (
        0 if tools is None else TOOL_FILES_BYTES * len(tools.tools))
    if not positions:
        needed -= PARQUET_CONFIGURATION_BYTES * len(settings.slew_deg) * settings.per_cylinder ** 3
    counting = collectives or CollectiveSettings()
    with _charts_in_background(machine, figures) as charts, \
            StagedOutput(out_dir, kind=RUN_FOLDER, needed_bytes=needed) as stage:
        if positions:
            # Written by a thread of its own while the sweep goes on, and hashed as it is
            # written (the manifest does not read it again).
            stream = write_parquet_stream(stage.path("positions.parquet"),
                                          positions_schema(machine, settings.duty),
                                          POSITIONS_DICTIONARY_COLUMNS,
                                          plain_columns=POSITIONS_PLAIN_COLUMNS)
            with stream as write:
                result = run_sweep(machine, settings, keep_positions=False, on_table=write,
                                   progress=progress, collectives=counting)
            assert stream.sha256 is not None
            stage.record_sha256("positions.parquet", stream.sha256)
        else:
            result = run_sweep(machine, settings, keep_positions=False, progress=progress,
                               collectives=counting)
            summary = result.summary
            result = replace(result, summary={
                **summary, "settings": {**summary["settings"], "positions_file": False}})
        stage.path("spectrum.csv").write_text(spectrum_csv_text(result.spectrum),
                                              encoding="utf-8")
        assert result.collectives is not None
        stage.path("collectives.csv").write_text(rows_csv_text(
            COLLECTIVES_COLUMNS, result.collectives.table_rows()), encoding="utf-8")
        stage.path("equivalent_loads.csv").write_text(rows_csv_text(
            EQUIVALENT_COLUMNS, result.collectives.equivalent_rows()), encoding="utf-8")
        tool_results = None
        if tools is not None:
            from railspectrum.render.tools import tools_csv_text
            from railspectrum.tools import evaluate_tools

            tool_results = evaluate_tools(machine, tools, settings)
            stage.path("tools.csv").write_text(tools_csv_text(tool_results), encoding="utf-8")
        if figures:
            assert charts is not None
            _write_pictures(result, stage.stage, field_slew_deg, svg, charts, tool_results)
        stage.path("summary.json").write_text(
            json_text({**result.summary, "manifest": {"files": stage.manifest()}}),
            encoding="utf-8")
        written = stage.commit()
    return result, written


@contextmanager
def _charts_in_background(machine: Machine, figures: bool
                          ) -> Iterator[BackgroundCall | None]:
    """The lift charts of every duty (:func:`railspectrum.chart.lift_chart`), started in
    a child process before the sweep (:class:`railspectrum.render.workers.BackgroundCall`),
    where a run makes its pictures: they need only the machine, and the core the sweep and
    the pictures' imports leave idle computes them. ``None`` without pictures."""
    if not figures:
        yield None
        return
    from railspectrum.render.workers import BackgroundCall

    with BackgroundCall(partial(_lift_charts, machine)) as charts:
        yield charts


def _lift_charts(machine: Machine) -> list[LiftChart]:
    """The lift chart of every duty of ``machine``, in the order of its duties."""
    from railspectrum.chart import lift_chart

    return [lift_chart(machine, duty=duty) for duty in machine.duties]


def _write_pictures(result: SweepResult, folder: Path, field_slew_deg: float | None,
                    svg: bool, charts: BackgroundCall,
                    tool_results: list[ToolResult] | None = None) -> None:
    """Figures, chart table, report and explorer of a sweep, into ``folder``.

    ``chart.csv`` holds the chart of every duty of the machine; the report shows them all
    and compares the duties: the sweep is repeated, without its positions, for each duty
    other than its own, while the figure workers render the figures and draw the machine;
    the charts come from ``charts``, computed since before the sweep. With
    ``tool_results`` the tools' figures are drawn too (in this process, while the paper's
    figures render) and the report gains its Tools section.
    """
    from railspectrum.machine import with_overrides
    from railspectrum.render.chart import chart_csv_text
    from railspectrum.render.collectives import write_collectives_figure
    from railspectrum.render.explorer import write_explorer
    from railspectrum.render.figures import figures_in_background
    from railspectrum.render.report import drawing_html, write_report

    machine = result.machine
    # The drawing is made by the figure workers, beside the figures (first: it takes
    # longest; the charts have been computed since before the sweep, ``charts``); this
    # process meanwhile sweeps the other duties and level track and writes the explorer.
    tasks: dict[str, Callable[[], Any]] = {"drawing": partial(drawing_html, result)}
    with figures_in_background(result, folder, field_slew_deg, svg=svg,
                               tasks=tasks) as figures:
        headlines = duty_headlines(result)
        level = None
        if machine.track.cant_mm or machine.track.gradient_permille:
            flat = with_overrides(machine, {"track.cant_mm": 0.0,
                                            "track.gradient_permille": 0.0})
            level = run_sweep(flat, result.settings, keep_positions=False).summary
        write_explorer(result, folder)
        tool_section = None
        if tool_results is not None:
            from railspectrum.render.report import tools_html
            from railspectrum.render.tools import write_tool_figures

            tool_files = write_tool_figures(tool_results, folder / "figures", svg=svg)
            tool_section = tools_html([r.row() for r in tool_results], tool_files)
        collectives = write_collectives_figure(result, folder, svg=svg)
    duty_charts: list[LiftChart] = charts.result()
    (folder / "chart.csv").write_text(chart_csv_text(duty_charts), encoding="utf-8")
    write_report(result, folder, [*figures.files, *collectives], duty_charts,
                 level_summary=level,
                 drawing=figures.results["drawing"], duties=headlines, tools=tool_section)


def duty_headlines(result: SweepResult) -> list[DutyHeadline]:
    """The report's duties table: the sweep rated for each duty of the machine.

    The run's own duty is ``result``; every other duty is swept over the slew angles that
    cover the circle for it (its own symmetry: a free axle has fewer mirrors than a locked
    one, :func:`railspectrum.symmetry.default_slew_deg`) unless angles were asked for. A
    duty with a load case is swept also without it, for the rating's reduction.
    """
    from railspectrum.loadcase import LoadCase
    from railspectrum.render.report import DutyHeadline
    from railspectrum.symmetry import default_slew_deg

    machine, own = result.machine, result.engine.duty
    defaulted = result.settings.slew_deg == default_slew_deg(
        machine, own, result.settings.support).slew_deg

    def rated(m: Machine, duty: Duty) -> dict[str, Any]:
        settings = replace(result.settings, duty=duty.name,
                           slew_deg=None if defaulted else result.settings.slew_deg)
        return run_sweep(m, settings, keep_positions=False).summary

    return [DutyHeadline(
        duty, result.summary if duty.name == own.name else rated(machine, duty),
        None if LoadCase.of(duty, machine).static
        else rated(machine.without_load_case(duty.name), duty))
        for duty in machine.duties]
