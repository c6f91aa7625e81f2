"""The ``railspectrum`` command line: a thin layer over the Python API.

Every failure ends in one line on standard error, ``railspectrum: error: …``, and a
non-zero exit (2 for bad input, 1 for a file that cannot be written, 130 when
interrupted); no traceback unless ``RAILSPECTRUM_DEBUG=1``.
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path
from typing import Any

import click
import numpy as np
from rich.console import Console
from rich.table import Table

from railspectrum.machine import (
    CYLINDER_NAMES,
    DEFAULT_MACHINE,
    Machine,
    MachineFileError,
    builtin_machines,
    load_machine,
    with_overrides,
)
from railspectrum.support import SUPPORT_MODELS

__all__ = ["main"]

def _console(stderr: bool = False) -> Console:
    c = Console(stderr=stderr, highlight=False)
    return c if c.is_terminal else Console(stderr=stderr, highlight=False, width=120)


console = _console()
err_console = _console(stderr=True)


class InputError(Exception):
    """Bad input from the command line: reported as one line, exit 2."""


#: Command-line options that override a key of the machine file: option → (key, help).
OVERRIDES: dict[str, tuple[str, str]] = {
    "cant": ("track.cant_mm", "Cant, mm: positive raises the +x rail (O11, O12)."),
    "gradient": ("track.gradient_permille", "Gradient, ‰: positive rises toward +z."),
    "cant_base": ("track.cant_base_mm", "Distance between rail-head centres for the cant, mm."),
    "max_wheel_load": ("track.max_wheel_load_kN", "Flag wheel loads above this, kN."),
    "min_reach": ("working_field.min_reach_mm", "Leave out tip reach below this, mm."),
    "max_reach": ("working_field.max_reach_mm", "Leave out tip reach above this, mm."),
    "min_height": ("working_field.min_height_mm", "Leave out tip height below this, mm."),
    "max_height": ("working_field.max_height_mm", "Leave out tip height above this, mm."),
    "slew_min": ("working_field.slew_min_deg", "Smallest slew angle allowed, degrees."),
    "slew_max": ("working_field.slew_max_deg", "Largest slew angle allowed, degrees."),
}


def _option_name(param: str) -> str:
    return "--" + param.replace("_", "-")


def overrides_options(func: Any) -> Any:
    """Add the machine-file override options (OVERRIDES) to a command."""
    for param, (_, text) in reversed(list(OVERRIDES.items())):
        func = click.option(_option_name(param), param, type=float, default=None,
                            help=text)(func)
    return func


def _load(machine: str | None, options: dict[str, Any] | None = None) -> Machine:
    """Read the machine and apply the override options; bad values name the option."""
    m = load_machine(machine)
    if not options:
        return m
    values = {OVERRIDES[k][0]: v for k, v in options.items() if k in OVERRIDES}
    try:
        return with_overrides(m, values)
    except MachineFileError as exc:
        by_key = {OVERRIDES[k][0]: _option_name(k) for k, v in options.items()
                  if k in OVERRIDES and v is not None}
        raise MachineFileError(exc.source, tuple(
            (f"{by_key[key]} ({key})" if key in by_key else key, reason)
            for key, reason in exc.problems)) from None


def _slew(text: str) -> Any:
    from railspectrum.sweep import parse_slew

    try:
        return parse_slew(text)
    except ValueError as exc:
        raise InputError(f"--slew: {exc}") from None


def _strokes(text: str, machine: Machine) -> list[float]:
    parts = text.split(",")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise InputError(f"--strokes {text!r}: give three lengths in mm, C3,C4,C5 "
                         f"(for example 1200,1500,2000)") from None
    if len(values) != 3:
        raise InputError(f"--strokes {text!r}: give three lengths in mm, C3,C4,C5, "
                         f"got {len(values)}")
    for k, (value, cyl) in enumerate(zip(values, machine.cylinders, strict=True)):
        if not (cyl.length_min_mm <= value <= cyl.length_max_mm):
            raise InputError(f"--strokes: {CYLINDER_NAMES[k]} length {value:g} mm is outside "
                             f"its range {cyl.length_min_mm:g}…{cyl.length_max_mm:g} mm "
                             f"({machine.source_label})")
    return values


MACHINE_ARG = click.argument("machine", required=False, metavar="[MACHINE]")
OUT_OPT = click.option("--out", "out_dir", default="railspectrum-out", show_default=True,
                       type=click.Path(file_okay=False, path_type=Path), help="Output folder.")
SUPPORT_OPT = click.option(
    "--support", type=click.Choice(SUPPORT_MODELS), default="no-tension", show_default=True,
    help="Wheel-load model: no-tension (a lifted wheel carries nothing) or linear "
         "(eqs. 26-29 as printed, negative = lift-off).")


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="railspectrum")
def cli() -> None:
    """Allowable loads and rail-wheel load spectra of a railroad excavator.

    MACHINE is a machine file (TOML) or the name of a built-in machine
    (see `railspectrum machines`); without it, the built-in 22 t machine.
    """


@cli.command()
def machines() -> None:
    """List the built-in machines."""
    for name, title in builtin_machines().items():
        mark = " (default)" if name == DEFAULT_MACHINE else ""
        console.print(f"{name}{mark}  {title}")


@cli.command()
@MACHINE_ARG
@OUT_OPT
@click.option("--slew", "slew_text", default="0:90:2", show_default=True,
              help="Slew angles START:STOP:STEP (inclusive) or one ANGLE, degrees.")
@click.option("--positions", default=5000, show_default=True, type=click.IntRange(min=1),
              help="Arm positions per slew angle: round(N^(1/3)) strokes per cylinder.")
@SUPPORT_OPT
@click.option("--payload", type=float, default=None,
              help="Evaluate with this payload on the tool, kg, and show where it is "
                   "permitted (default: at the allowable load, as the paper).")
@overrides_options
@click.option("--no-figures", is_flag=True,
              help="Skip figures/, chart, report.html and explorer.html.")
@click.option("--field-slew", type=float, default=None,
              help="Slew angle of the fields of Fig. 7, degrees (default: where the largest "
                   "wheel load occurs).")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def run(machine: str | None, out_dir: Path, slew_text: str, positions: int, support: str,
        payload: float | None, no_figures: bool, field_slew: float | None, quiet: bool,
        **options: Any) -> None:
    """Sweep the whole working space: tables, figures, lift chart, report and explorer.

    Writes spectrum.csv, positions.parquet and summary.json into --out, and unless
    --no-figures also figures/, chart.csv, report.html and explorer.html.
    """
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    from railspectrum.run import write_run
    from railspectrum.sweep import SweepSettings, per_cylinder

    slews = _slew(slew_text)
    if field_slew is not None and not math.isfinite(field_slew):
        raise InputError(f"--field-slew: must be a finite angle in degrees, got {field_slew:g}")
    if payload is not None and not (math.isfinite(payload) and payload >= 0):
        raise InputError(f"--payload: must be a finite number ≥ 0 kg, got {payload:g}")
    m = _load(machine, options)
    settings = SweepSettings(tuple(float(s) for s in slews), per_cylinder(positions),
                             support, payload)  # type: ignore[arg-type]
    configurations = len(slews) * settings.per_cylinder ** 3
    show = not quiet and console.is_terminal and configurations > 1_000_000
    with Progress(TextColumn("sweeping"), BarColumn(), TextColumn("{task.percentage:>3.0f} %"),
                  TimeRemainingColumn(), console=console, transient=True,
                  disable=not show) as bar:
        task = bar.add_task("sweep", total=1)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=max(total, 1))

        result, written = write_run(m, settings, out_dir, progress=progress,
                                    figures=not no_figures, field_slew_deg=field_slew)
    if not quiet:
        _print_run_summary(result.summary, out_dir, written)


def _print_run_summary(summary: dict[str, Any], out_dir: Path, written: list[Path]) -> None:
    s, r = summary["settings"], summary["results"]
    sl = s["slew_deg"]
    slews = (f"{sl['start']:g}° to {sl['stop']:g}° by {sl['step']:g}°" if sl["count"] > 1
             else f"{sl['start']:g}°")
    console.print(f"[bold]{summary['machine']['name']}[/]  ({summary['machine']['file']})")
    console.print(f"  {sl['count']} slew angles ({slews}) × {s['positions_in_working_field']} "
                  f"positions in the working field (of {s['grid_positions']}: "
                  f"{s['strokes_per_cylinder']} strokes per cylinder); "
                  f"support model {s['support_model']}")
    t = Table(show_header=False, box=None, padding=(0, 2))
    w = r["largest_wheel_load_kN"]
    if w["value"] is None:
        t.add_row("largest wheel load", "none (no position in the working field)")
    else:
        t.add_row("largest wheel load",
                  f"{w['value']:.1f} kN on {w['support']} at φ2 = {w['slew_deg']:g}°, "
                  f"tip reach {w['tip_mm']['reach']:.0f} mm, height {w['tip_mm']['height']:.0f} mm")
        lo, hi = r["smallest_allowable_mass_kg"], r["largest_allowable_mass_kg"]
        t.add_row("allowable total mass",
                  f"{lo['value']:.0f} kg ({lo['limited_by']}, φ2 = {lo['slew_deg']:g}°) to "
                  f"{hi['value']:.0f} kg ({hi['limited_by']}, φ2 = {hi['slew_deg']:g}°), "
                  f"tool included")
        share = ", ".join(f"{k} {v * 100:.1f} %" for k, v in r["limited_by_share"].items())
        t.add_row("governing limit", f"{share} of the working space")
        tr = s["track"]
        if tr["cant_mm"] or tr["gradient_permille"]:
            f = r["largest_track_force_kN"]
            t.add_row("track", f"cant {tr['cant_mm']:g} mm, gradient {tr['gradient_permille']:g} "
                      f"‰; largest force on the track in its plane {f['value']:.1f} kN "
                      f"(φ2 = {f['slew_deg']:g}°)")
        if "payload" in r:
            pay = r["payload"]
            worst = min(pay["permitted_share_by_slew"], key=lambda x: x["share"])
            t.add_row("payload", f"{pay['payload_kg']:g} kg (+ tool = {pay['total_mass_kg']:g} kg)"
                      f" permitted in {pay['permitted_share'] * 100:.1f} % of the working space "
                      f"(least: {worst['share'] * 100:.1f} % at φ2 = {worst['slew_deg']:g}°); "
                      f"wheel loads are for the payload, where permitted")
        if "wheel_load_limit" in r:
            lim = r["wheel_load_limit"]
            t.add_row("wheel-load limit", f"{lim['max_wheel_load_kN']:g} kN: "
                      f"{lim['within_share'] * 100:.1f} % of the working space stays within it")
    top = [p.relative_to(out_dir) for p in written]
    names = [p.as_posix() for p in top if len(p.parts) == 1]
    figures = [p for p in top if len(p.parts) > 1]
    if figures:
        names.append(f"{figures[0].parts[0]}/ ({len(figures)} files)")
    t.add_row("wrote", f"{out_dir}/: {', '.join(names)}")
    console.print(t)


@cli.command()
@MACHINE_ARG
@click.option("--slew", "slew_deg", required=True, type=float, help="Slew angle φ2, degrees.")
@click.option("--strokes", "strokes_text", required=True,
              help="Cylinder lengths C3,C4,C5 in mm, e.g. 1200,1500,2000.")
@click.option("--json", "as_json", is_flag=True, help="Print the JSON document instead.")
@SUPPORT_OPT
@click.option("--payload", type=float, default=None,
              help="Loads with this payload on the tool, kg (default: the allowable load).")
@overrides_options
def point(machine: str | None, slew_deg: float, strokes_text: str, as_json: bool,
          support: str, payload: float | None, **options: Any) -> None:
    """Evaluate one configuration: allowable load, reduced force and moment, wheel loads."""
    from railspectrum.engine import evaluate_point
    from railspectrum.io import json_text

    if payload is not None and not (math.isfinite(payload) and payload >= 0):
        raise InputError(f"--payload: must be a finite number ≥ 0 kg, got {payload:g}")
    if not math.isfinite(slew_deg):
        raise InputError(f"--slew: must be a finite angle in degrees, got {slew_deg:g}")
    m = _load(machine, options)
    strokes = _strokes(strokes_text, m)
    res = evaluate_point(m, slew_deg, strokes, support=support,  # type: ignore[arg-type]
                         payload_kg=payload)
    if as_json:
        sys.stdout.write(json_text(res.to_json_dict()))
        return
    console.print(f"[bold]{m.name}[/]  ({m.source_label})")
    t = Table(show_header=False, box=None, padding=(0, 2))
    t.add_row("slew angle φ2", f"{res.slew_deg:g}°")
    t.add_row("strokes C3, C4, C5", ", ".join(f"{c:g} mm" for c in res.strokes_mm))
    t.add_row("joint angles θ3, θ4, θ5", ", ".join(f"{a:.2f}°" for a in res.joint_angles_deg))
    field = "" if res.in_working_field else "  (outside the working field: nearer than " \
        f"min_reach_mm = {m.working_field.min_reach_mm:g} mm)"
    t.add_row("arm tip", f"reach {res.tip_reach_mm:.0f} mm, height {res.tip_height_mm:.0f} mm"
              + field)
    t.add_row("allowable mass, stability",
              "unlimited (load point inside the support rectangle)" if res.mts_kg is None
              else f"{res.mts_kg:.0f} kg")
    for name, value in res.mti_kg.items():
        t.add_row(f"allowable mass, {name}", "unlimited" if value is None else f"{value:.0f} kg")
    t.add_row("allowable total mass m_t", f"{res.mt_kg:.0f} kg, limited by {res.limited_by}")
    t.add_row("payload (m_t − tool)", f"{res.payload_kg:.0f} kg ({m.tool.name} "
              f"{m.tool.mass_kg:g} kg)")
    t.add_row("reduced force F_o", "(" + ", ".join(f"{x:.2f}" for x in res.reduced_force_kn)
              + ") kN")
    t.add_row("reduced moment M_o", "(" + ", ".join(f"{x:.2f}" for x in res.reduced_moment_knm)
              + ") kNm")
    if res.given_payload_kg is not None:
        verdict = "permitted" if res.permitted else f"NOT permitted (limited by {res.limited_by})"
        t.add_row("loads evaluated with", f"payload {res.given_payload_kg:g} kg + tool = "
                  f"{res.load_kg:g} kg: {verdict}")
    else:
        t.add_row("loads evaluated with", f"the allowable total mass {res.mt_kg:.0f} kg")
    loads = ", ".join(f"{k} {v:.1f}" for k, v in res.wheel_loads_kn.items())
    t.add_row(f"wheel loads ({res.support_model})", f"{loads} kN (compressive)")
    limit = m.track.max_wheel_load_kN
    if limit is not None:
        worst = max(res.wheel_loads_kn.values())
        t.add_row("wheel-load limit", f"{limit:g} kN: " + (
            "within" if worst <= limit else f"EXCEEDED ({worst:.1f} kN)"))
    if res.cant_mm or res.gradient_permille:
        across, along = res.track_force_kn
        t.add_row("track", f"cant {res.cant_mm:g} mm, gradient {res.gradient_permille:g} ‰")
        t.add_row("force on the track, in its plane",
                  f"{across:.2f} kN across, {along:.2f} kN along; twist "
                  f"{res.reduced_moment_knm[1]:.2f} kNm")
    console.print(t)


@cli.command()
@MACHINE_ARG
@OUT_OPT
@click.option("--heights", "heights_text", default="-3000:6000:1500", show_default=True,
              help="Load-point heights above the rails, mm: START:STOP:STEP, A,B,C or one.")
@click.option("--radii", "radii_text", default="3000:max:1500", show_default=True,
              help="Load-point radii from the slew axis, mm ('max': the greatest reach).")
@click.option("--all-round-step", default=2.0, show_default=True,
              type=click.FloatRange(min=0.1, max=90.0),
              help="Slew step of the all-round column, degrees.")
@overrides_options
def chart(machine: str | None, out_dir: Path, heights_text: str, radii_text: str,
          all_round_step: float, **options: Any) -> None:
    """Rated lift-capacity chart (ISO 10567): chart.csv and chart.png."""
    from railspectrum.chart import curve_chart, greatest_reach_mm, lift_chart, parse_range_mm
    from railspectrum.io import StagedOutput
    from railspectrum.render.chart import write_chart

    m = _load(machine, options)
    try:
        heights = parse_range_mm(heights_text, what="--heights")
        radii = parse_range_mm(radii_text, what="--radii", max_mm=greatest_reach_mm(m))
    except ValueError as exc:
        raise InputError(str(exc)) from None
    ch = lift_chart(m, heights, radii, all_round_step_deg=all_round_step)
    with StagedOutput(out_dir) as stage:
        write_chart(ch, stage.stage, curves=curve_chart(ch))
        written = stage.commit()
    console.print(f"[bold]{m.name}[/]  ({m.source_label})")
    tr = m.track
    console.print(f"  rated lift capacity, payload in kg (tool {m.tool.name} {m.tool.mass_kg:g} "
                  f"kg not included); * = limited by the hydraulics; cant {tr.cant_mm:g} mm, "
                  f"gradient {tr.gradient_permille:g} ‰")
    for k, mode in enumerate(ch.modes):
        t = Table(title=_chart_title(mode.key), title_justify="left", box=None,
                  padding=(0, 1))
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


def _chart_title(key: str) -> str:
    return {"0": "over the side (φ2 = 0°)", "90": "over the end (φ2 = 90°)"}.get(key, key)


@cli.command()
@MACHINE_ARG
@click.option("--slew", "slew_deg", default=0.0, show_default=True, type=float,
              help="Slew angle φ2, degrees.")
@click.option("--strokes", "strokes_text", default=None,
              help="Cylinder lengths C3,C4,C5 in mm (default: mid-stroke).")
@click.option("--out", "out_path", default="machine.png", show_default=True,
              type=click.Path(dir_okay=False, path_type=Path), help="PNG file to write.")
@SUPPORT_OPT
@overrides_options
def draw(machine: str | None, slew_deg: float, strokes_text: str | None, out_path: Path,
         support: str, **options: Any) -> None:
    """Draw the machine: side view in the boom plane and plan of the wheels with their loads."""
    from railspectrum.field import nominal_strokes
    from railspectrum.render.drawing import draw_machine

    if not math.isfinite(slew_deg):
        raise InputError(f"--slew: must be a finite angle in degrees, got {slew_deg:g}")
    m = _load(machine, options)
    strokes = nominal_strokes(m) if strokes_text is None else _strokes(strokes_text, m)
    draw_machine(m, slew_deg, strokes, out_path, support=support)  # type: ignore[arg-type]
    console.print(f"drew {m.name} at φ2 = {slew_deg:g}°, strokes "
                  f"{', '.join(f'{c:g}' for c in strokes)} mm: {out_path}")


@cli.command()
@MACHINE_ARG
@click.option("--positions", default=5000, show_default=True, type=click.IntRange(min=1),
              help="Grid positions checked: round(N^(1/3)) strokes per cylinder.")
@click.option("--draw", "draw_path", type=click.Path(dir_okay=False, path_type=Path),
              default=None, help="Also draw the machine at mid-stroke into this PNG.")
@overrides_options
def check(machine: str | None, positions: int, draw_path: Path | None,
          **options: Any) -> None:
    """Check a machine: masses, forces, ranges, and whether it can work. Exit 1 if not."""
    from railspectrum.check import check_machine
    from railspectrum.sweep import per_cylinder

    m = _load(machine, options)
    if draw_path is not None:
        from railspectrum.field import nominal_strokes
        from railspectrum.render.drawing import draw_machine

        draw_machine(m, 0.0, nominal_strokes(m), draw_path)
        console.print(f"drew the machine at φ2 = 0°, mid-stroke: {draw_path}")
    rep = check_machine(m, per_cylinder(positions))
    console.print(f"[bold]{m.name}[/]  ({m.source_label}, sha256 {m.sha256[:12]})")
    t = Table(show_header=False, box=None, padding=(0, 2))
    t.add_row("mass", f"{rep.mass_kg:.0f} kg without tool, {rep.mass_with_tool_kg:.0f} kg with "
              f"{m.tool.name}")
    for c in rep.cylinders:
        held = "holds the empty chain everywhere" if c.holds_empty_chain else \
            f"[red]cannot hold the empty chain in {c.positions_not_held} positions[/]"
        t.add_row(f"{c.name} {c.label}",
                  f"push {c.push_n / 1e3:.1f} kN, pull {c.pull_n / 1e3:.1f} kN; "
                  f"θ from {c.theta_min_deg:.1f}° to {c.theta_max_deg:.1f}°; {held}")
    t.add_row("working field",
              f"reach {rep.reach_mm[0]:.0f} to {rep.reach_mm[1]:.0f} mm, height "
              f"{rep.height_mm[0]:.0f} to {rep.height_mm[1]:.0f} mm "
              f"({rep.field_positions} of {rep.grid_positions} grid positions)")
    wf = m.working_field
    limits = [f"reach ≥ {wf.min_reach_mm:g} mm"]
    if wf.max_reach_mm is not None:
        limits.append(f"reach ≤ {wf.max_reach_mm:g} mm")
    if wf.min_height_mm is not None:
        limits.append(f"height ≥ {wf.min_height_mm:g} mm")
    if wf.max_height_mm is not None:
        limits.append(f"height ≤ {wf.max_height_mm:g} mm")
    if wf.slew_min_deg is not None or wf.slew_max_deg is not None:
        limits.append(f"slew {wf.slew_min_deg if wf.slew_min_deg is not None else '…'}° to "
                      f"{wf.slew_max_deg if wf.slew_max_deg is not None else '…'}°")
    t.add_row("working-field limits", ", ".join(limits))
    tr = m.track
    track = f"cant {tr.cant_mm:g} mm over {tr.cant_base_mm:g} mm, gradient " \
        f"{tr.gradient_permille:g} ‰"
    if tr.max_wheel_load_kN is not None:
        track += f", wheel-load limit {tr.max_wheel_load_kN:g} kN"
    t.add_row("track", track)
    t.add_row("empty machine stability",
              f"centre of gravity (projected along g) at least {rep.stability_margin_mm:.0f} mm "
              f"inside the support rectangle (closest: edge {rep.margin_edge}, "
              f"φ2 = {rep.margin_slew_deg:g}°)")
    console.print(t)
    if rep.problems:
        for p in rep.problems:
            err_console.print(f"railspectrum: check failed: {p}", markup=False)
        raise SystemExit(1)
    console.print("machine check passed")


from railspectrum.cli.study import study as _study  # noqa: E402  (issue 12; redone at merge)

cli.add_command(_study)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``railspectrum`` command."""
    debug = os.environ.get("RAILSPECTRUM_DEBUG") == "1"
    try:
        rv = cli.main(args=argv, prog_name="railspectrum", standalone_mode=False)
        return rv if isinstance(rv, int) else 0
    except SystemExit as exc:
        return int(exc.code or 0) if not isinstance(exc.code, str) else 1
    except click.exceptions.Abort:  # click's form of KeyboardInterrupt
        _error("interrupted; nothing was written")
        return 130
    except KeyboardInterrupt:
        _error("interrupted; nothing was written")
        return 130
    except click.ClickException as exc:
        if debug:
            raise
        _error(exc.format_message().replace("\n", " "))
        return 2
    except MachineFileError as exc:
        if debug:
            raise
        for line in exc.lines():
            _error(line)
        return 2
    except (InputError, ValueError) as exc:
        if debug:
            raise
        _error(str(exc))
        return 2
    except OSError as exc:
        if debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        _error(f"{where}{exc.strerror or exc}")
        return 1


def _error(message: str) -> None:
    err_console.print(f"railspectrum: error: {message}", markup=False, soft_wrap=True)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
