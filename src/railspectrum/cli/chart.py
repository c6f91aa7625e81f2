"""``railspectrum chart``: the rated lift-capacity chart (ISO 10567).

The chart has its own folder (default ``railspectrum-chart``): ``chart.csv``, ``chart.png``
and ``manifest.json`` (the program and the sha256 of the other two), replaced as a whole
as a run's folder is (:class:`railspectrum.io.StagedOutput`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import click
import numpy as np
from rich.table import Table

from railspectrum.chart import DEFAULT_RADII_START_MM, DEFAULT_RADII_STEP_MM, default_heights_mm
from railspectrum.cli.common import (
    MACHINE_ARG,
    MAX_MEMORY_OPT,
    check_memory,
    console,
    load,
    out_option,
    overrides_options,
)
from railspectrum.cli.params import HEIGHTS_MM, RADII_MM, FiniteFloat
from railspectrum.ranges import RangeSpec, range_text

__all__ = ["chart"]

#: The step of the all-round column, degrees.
ALL_ROUND_STEP = FiniteFloat("an angle from 0.1° to 90°", minimum=0.1, maximum=90.0,
                             metavar="DEGREES")


#: The folder of ``railspectrum chart`` unless ``--out`` names another.
DEFAULT_CHART_FOLDER = "railspectrum-chart"
#: The step of the radii of the capacity curves of chart.png, mm.
CURVE_STEP_MM = 250.0


@click.command()
@MACHINE_ARG
@out_option(DEFAULT_CHART_FOLDER, "Output folder of the chart, replaced as a whole.")
@click.option("--heights", "heights_mm", type=HEIGHTS_MM, default=None,
              help="Load-point heights above the rails, mm: START:STOP:STEP, A,B,C or one."
                   f"  [default: {range_text(default_heights_mm())}]")
@click.option("--radii", "radii", type=RADII_MM, default=None,
              help="Load-point radii from the slew axis, mm ('max' as STOP: the greatest "
                   f"reach).  [default: {DEFAULT_RADII_START_MM:g}:max:"
                   f"{DEFAULT_RADII_STEP_MM:g}]")
@click.option("--all-round-step", default=2.0, show_default=True, type=ALL_ROUND_STEP,
              help="Slew step of the all-round column, degrees.")
@overrides_options
@MAX_MEMORY_OPT
def chart(machine: str | None, out_dir: Path, heights_mm: Any, radii: RangeSpec | None,
          all_round_step: float, max_memory: int | None, **options: Any) -> None:
    """Rated lift-capacity chart (ISO 10567): chart.csv and chart.png, in its own folder."""
    from railspectrum._version import __version__
    from railspectrum.chart import (
        chart_memory_bytes,
        curve_chart,
        default_radii_mm,
        greatest_reach_mm,
        lift_chart,
    )
    from railspectrum.io import CHART_FOLDER, StagedOutput, json_text
    from railspectrum.render.chart import write_chart

    m = load(machine, options)
    # Without --radii the chart's own default (railspectrum.chart.default_radii_mm); 'max'
    # is the machine's greatest reach, and only its checks are left to do here. The count
    # of a range is known before its values are made.
    reach = greatest_reach_mm(m)
    n_heights = default_heights_mm().size if heights_mm is None else len(heights_mm)
    n_radii = default_radii_mm(m).size if radii is None else radii.count(
        reach if radii.needs_max else None)
    n_curves = math.floor(reach / CURVE_STEP_MM) + 1  # the radii of curve_chart, at most
    n_cells = n_heights * max(n_radii, n_curves)
    check_memory(chart_memory_bytes(n_cells, all_round_step), max_memory,
                 f"this chart ({n_heights} heights × {n_radii} radii, and {n_curves} radii "
                 f"for the curves; all round by {all_round_step:g}°)",
                 "give fewer --heights or --radii, or a larger --all-round-step")
    radii_mm = None if radii is None else radii.values(reach if radii.needs_max else None)
    ch = lift_chart(m, heights_mm, radii_mm, all_round_step_deg=all_round_step)
    curves = curve_chart(ch, CURVE_STEP_MM)
    with StagedOutput(out_dir, kind=CHART_FOLDER, needed_bytes=4 << 20) as stage:
        write_chart(ch, stage.stage, curves=curves)
        stage.path("manifest.json").write_text(json_text({
            "program": f"railspectrum {__version__}", "kind": "chart",
            "machine": {"name": m.name, "file": m.source_label, "sha256": m.sha256},
            "manifest": {"files": stage.manifest()}}), encoding="utf-8")
        written = stage.commit()
    console.print(f"[bold]{m.name}[/]  ({m.source_label})")
    tr = m.track
    console.print(f"  rated lift capacity, payload in kg (tool {m.tool.name} {m.tool.mass_kg:g} "
                  f"kg not included); * = limited by the hydraulics; cant {tr.cant_mm:g} mm, "
                  f"gradient {tr.gradient_permille:g} ‰")
    for k, mode in enumerate(ch.modes):
        t = Table(title=_title(mode.key), title_justify="left", box=None, padding=(0, 1))
        t.add_column("height \\ radius")
        for r in ch.radii_mm:
            t.add_column(f"{r / 1000:g} m", justify="right")
        for h_i, h in enumerate(ch.heights_mm[::-1]):
            row = ch.heights_mm.size - 1 - h_i
            cells = []
            for r_i in range(ch.radii_mm.size):
                v = ch.payload_kg[k, row, r_i]
                star = "*" if ch.hydraulic[k, row, r_i] else ""
                cells.append("" if not np.isfinite(v) else f"{v:.0f}{star}")
            t.add_row(f"{h / 1000:+g} m", *cells)
        console.print(t)
    names = ", ".join(p.relative_to(out_dir).as_posix() for p in written)
    console.print(f"  wrote {out_dir}/: {names}")


def _title(key: str) -> str:
    return {"0": "over the side (φ2 = 0°)", "90": "over the end (φ2 = 90°)"}.get(key, key)
