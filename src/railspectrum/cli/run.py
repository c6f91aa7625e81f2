"""``railspectrum run``: the sweep of the whole working space and every file of it."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from railspectrum.cli.common import (
    DUTY_OPT,
    MACHINE_ARG,
    MAX_MEMORY_OPT,
    OUT_OPT,
    SUPPORT_OPT,
    check_duty,
    check_memory,
    console,
    err_console,
    load,
    overrides_options,
    print_items,
    print_text,
    unbroken,
)
from railspectrum.cli.params import ANGLE_DEG, PAYLOAD_KG, SLEW_RANGE
from railspectrum.errors import CheckFailed, InputError
from railspectrum.ranges import common_step
from railspectrum.readable import num

__all__ = ["run"]

#: Sweeps of more configurations than this show a progress bar (on a terminal).
PROGRESS_CONFIGURATIONS = 1_000_000


@click.command()
@MACHINE_ARG
@OUT_OPT
@click.option("--slew", "slews", type=SLEW_RANGE, default="0:90:2", show_default=True,
              help="Slew angles, degrees: START:STOP:STEP (inclusive), A,B,C or one angle.")
@click.option("--positions", default=5000, show_default=True, type=click.IntRange(min=1),
              help="Arm positions per slew angle: round(N^(1/3)) strokes per cylinder.")
@SUPPORT_OPT
@DUTY_OPT
@click.option("--payload", type=PAYLOAD_KG, default=None,
              help="Evaluate with this payload on the tool, kg, and show where it is "
                   "permitted (default: at the allowable load, as the paper).")
@overrides_options
@click.option("--no-figures", is_flag=True,
              help="Skip figures/, chart, report.html and explorer.html.")
@click.option("--field-slew", type=ANGLE_DEG, default=None,
              help="Slew angle of the fields of Fig. 7, degrees (default: where the largest "
                   "wheel load occurs).")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
@MAX_MEMORY_OPT
def run(machine: str | None, out_dir: Path, slews: Any, positions: int, support: str,
        duty: str | None, payload: float | None, no_figures: bool, field_slew: float | None,
        quiet: bool, max_memory: int | None, **options: Any) -> None:
    """Sweep the whole working space: tables, figures, lift chart, report and explorer.

    Writes spectrum.csv, positions.parquet and summary.json into --out, and unless
    --no-figures also figures/, chart.csv, report.html and explorer.html. The folder is
    replaced as a whole when every file is complete; a folder that is not one of
    railspectrum run is refused.
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from railspectrum.check import check_machine
    from railspectrum.run import write_run
    from railspectrum.sweep import SweepSettings, slews_of_range, sweep_memory_bytes

    m = load(machine, options)
    # The duty asked for first, so that the pictures (chart, drawing) rate for it too.
    m = m.with_default_duty(check_duty(duty, m))
    # A slew range (--slew-min/--slew-max or the machine file) without --slew: sweep that
    # range at the default step.
    wf = m.working_field
    if click.get_current_context().get_parameter_source("slews") is \
            click.core.ParameterSource.DEFAULT and \
            (wf.slew_min_deg is not None or wf.slew_max_deg is not None):
        slews = slews_of_range(wf.slew_min_deg, wf.slew_max_deg)
    given = click.get_current_context().get_parameter_source("positions") is not \
        click.core.ParameterSource.DEFAULT
    n = _strokes_per_cylinder(positions)
    # A machine whose cylinders cannot hold the empty chain fails `check`: refused with
    # check's own reasons (exit 1). An empty working field stays the sweep's error (exit 2).
    report = check_machine(m)
    if not all(c.holds_empty_chain for c in report.cylinders):
        raise CheckFailed(m.source_label, report.problems)
    settings = SweepSettings(tuple(float(s) for s in slews), n,
                             support, payload, duty)  # type: ignore[arg-type]
    level = bool(m.track.cant_mm or m.track.gradient_permille)
    needed = sweep_memory_bytes(len(slews), n, figures=not no_figures,
                                level_sweep=level and not no_figures)
    check_memory(needed, max_memory,
                 f"this sweep ({len(slews)} slew angle{'s' if len(slews) > 1 else ''} × "
                 f"{_count(n**3)} grid positions, {_count(n)} strokes per cylinder"
                 f"{'' if no_figures else ', with the pictures'})",
                 "give fewer --positions or slew angles (--slew)"
                 + ("" if no_figures else ", or --no-figures"))
    _say_rounding(positions, n, quiet or not given)
    configurations = len(slews) * n ** 3
    show = not quiet and console.is_terminal and configurations > PROGRESS_CONFIGURATIONS
    # No refresh thread (auto_refresh=False): the figures are rendered in forked worker
    # processes while the bar is open, and a fork must not copy a thread holding the
    # console's lock. The bar is redrawn from the sweep's progress callback instead.
    with Progress(TextColumn("sweeping"), BarColumn(), TextColumn("{task.percentage:>3.0f} %"),
                  TimeRemainingColumn(), console=console, transient=True, auto_refresh=False,
                  disable=not show) as bar:
        task = bar.add_task("sweep", total=1)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=max(total, 1))
            bar.refresh()

        result, written = write_run(m, settings, out_dir, progress=progress,
                                    figures=not no_figures, field_slew_deg=field_slew)
    if not quiet:
        evaluated = tuple(float(x) for x in result.spectrum["slew_deg"].to_pylist())
        _print_summary(result.summary, evaluated, out_dir, written)


#: The fewest strokes per cylinder a sweep may have.
MIN_STROKES_PER_CYLINDER = 3


def _strokes_per_cylinder(positions: int) -> int:
    """Strokes per cylinder for ``--positions`` (:func:`_say_rounding` says how it rounds).

    Raises
    ------
    railspectrum.errors.InputError
        Below :data:`MIN_STROKES_PER_CYLINDER` strokes per cylinder (exit 2).
    """
    from railspectrum.sweep import per_cylinder

    n = per_cylinder(positions)
    if n < MIN_STROKES_PER_CYLINDER:
        low = MIN_STROKES_PER_CYLINDER
        raise InputError(f"--positions {positions}: {n} strokes per cylinder ({num(n ** 3)} "
                         f"positions); at least {low} per cylinder are needed (--positions "
                         f"{low ** 3} or more)")
    return n


def _say_rounding(positions: int, n: int, quiet: bool) -> None:
    """One line on stderr when ``--positions`` rounds to ``n`` strokes per cylinder (unless
    ``quiet``: ``--quiet``, or the default 5000). Said once the sweep is accepted, so that a
    refused one ends in its one line."""
    if n ** 3 != positions and not quiet:
        err_console.print(f"--positions {positions}: {n} strokes per cylinder ({num(n ** 3)} "
                          f"positions)", soft_wrap=True)


def _count(n: int) -> str:
    """A count for a message (:func:`railspectrum.readable.num`), or how many digits it has
    when they are many."""
    digits = str(n)
    return num(n) if len(digits) <= 24 else f"a {len(digits)}-digit number of"


def _slew_text(summary_slew: dict[str, Any], angles: tuple[float, ...]) -> str:
    """The slew angles of a run in words: ``0° to 90° by 2°``, ``38°`` or ``0°, 10°, 90°``."""
    if summary_slew["count"] == 1:
        return f"{num(summary_slew['start'])}°"
    if summary_slew["step"] is not None and common_step(angles) is not None:
        return (f"{num(summary_slew['start'])}° to {num(summary_slew['stop'])}° by "
                f"{num(summary_slew['step'])}°")
    return ", ".join(f"{num(a)}°" for a in angles)


def _duty_text(duty: dict[str, Any]) -> str:
    """A duty's axle and factors in words (``settings.duty`` of ``summary.json``)."""
    parts = [f"axle {duty['axle']}", f"k_s {duty['stability_factor']:.4g}"]
    if duty["wheel_lift_factor"] is not None:
        parts.append(f"k_1 {duty['wheel_lift_factor']:.4g}")
    parts.append(f"k_h {duty['hydraulic_factor']:.4g}")
    if duty["min_wheel_load_kN"] is not None:
        parts.append(f"least wheel load {num(duty['min_wheel_load_kN'])} kN")
    return ", ".join(parts)


def _percent(share: float) -> str:
    return f"{num(share * 100, 1)} %"


def _print_summary(summary: dict[str, Any], angles: tuple[float, ...], out_dir: Path,
                   written: list[Path]) -> None:
    s, r = summary["settings"], summary["results"]
    sl = s["slew_deg"]
    print_text(f"{unbroken(summary['machine']['name'])}  ({summary['machine']['file']})",
               style="bold")
    print_text(f"{num(sl['count'])} slew angles ({_slew_text(sl, angles)}) × "
               f"{num(s['positions_in_working_field'])} positions in the working field (of "
               f"{num(s['grid_positions'])}: {num(s['strokes_per_cylinder'])} strokes per "
               f"cylinder); support model {s['support_model']}", indent=2)
    d = s["duty"]
    print_text(f"duty {d['name']!r}: {_duty_text(d)}", indent=2)
    t: list[tuple[str, str]] = []
    w = r["largest_wheel_load_kN"]
    if w["value"] is None and s["positions_in_working_field"] and "payload" in r:
        t.append(("largest wheel load", f"none: the payload {num(r['payload']['payload_kg'])} "
                  f"kg is permitted nowhere in the working space"))
    elif w["value"] is None:
        t.append(("largest wheel load", "none (no position in the working field)"))
    else:
        t.append(("largest wheel load",
                  f"{num(w['value'], 1)} kN on {w['support']} at φ2 = {num(w['slew_deg'])}°, "
                  f"tip reach {num(w['tip_mm']['reach'], 0)} mm, height "
                  f"{num(w['tip_mm']['height'], 0)} mm"))
        lo, hi = r["smallest_allowable_mass_kg"], r["largest_allowable_mass_kg"]
        t.append(("allowable total mass",
                  f"{num(lo['value'], 0)} kg ({lo['limited_by']}, φ2 = {num(lo['slew_deg'])}°) "
                  f"to {num(hi['value'], 0)} kg ({hi['limited_by']}, φ2 = "
                  f"{num(hi['slew_deg'])}°), tool included"))
        share = ", ".join(f"{k} {_percent(v)}" for k, v in r["limited_by_share"].items())
        t.append(("governing limit", f"{share} of the working space"))
        tr = s["track"]
        if tr["cant_mm"] or tr["gradient_permille"]:
            f = r["largest_track_force_kN"]
            t.append(("track", f"cant {num(tr['cant_mm'])} mm, gradient "
                      f"{num(tr['gradient_permille'])} ‰; largest force on the track in its "
                      f"plane {num(f['value'], 1)} kN (φ2 = {num(f['slew_deg'])}°)"))
        if "payload" in r:
            pay = r["payload"]
            worst = min(pay["permitted_share_by_slew"], key=lambda x: x["share"])
            t.append(("payload", f"{num(pay['payload_kg'])} kg (+ tool = "
                      f"{num(pay['total_mass_kg'])} kg) permitted in "
                      f"{_percent(pay['permitted_share'])} of the working space (least: "
                      f"{_percent(worst['share'])} at φ2 = {num(worst['slew_deg'])}°); wheel "
                      f"loads are for the payload, where permitted"))
        if "wheel_load_limit" in r:
            lim = r["wheel_load_limit"]
            t.append(("wheel-load limit", f"{num(lim['max_wheel_load_kN'])} kN: "
                      f"{_percent(lim['within_share'])} of the working space stays within it"))
    top = [p.relative_to(out_dir) for p in written]
    names = [p.as_posix() for p in top if len(p.parts) == 1]
    figures = [p for p in top if len(p.parts) > 1]
    if figures:
        names.append(f"{figures[0].parts[0]}/ ({len(figures)} files)")
    t.append(("wrote", f"{out_dir}/: {', '.join(names)}"))
    print_items(t)
