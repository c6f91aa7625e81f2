"""``railspectrum run``: the sweep of the whole working space and every file of it."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from railspectrum.cli.common import (
    DUTY_OPT,
    MACHINE_ARG,
    MAX_MEMORY_OPT,
    NO_CHECK_OPT,
    OUT_OPT,
    POSITIONS_OPT,
    QUIET_OPT,
    SLEW_OPT,
    SUPPORT_OPT,
    SVG_OPT,
    check_duty,
    check_memory,
    check_svg,
    checked,
    console,
    duty_words,
    err_console,
    load,
    overrides_options,
    print_items,
    print_text,
    rich_console,
    say_warnings,
    unbroken,
)
from railspectrum.cli.params import ANGLE_DEG, CLASS_WIDTH_KN, PAYLOAD_KG
from railspectrum.errors import InputError
from railspectrum.ranges import common_step
from railspectrum.readable import num

if TYPE_CHECKING:
    from railspectrum.collectives import CollectiveSettings
    from railspectrum.machine import Machine
    from railspectrum.sweep import SweepSettings
    from railspectrum.tools import Catalogue

__all__ = ["load_catalogue", "run", "sweep_settings"]

#: Sweeps of more configurations than this show a progress bar (on a terminal).
PROGRESS_CONFIGURATIONS = 1_000_000


@click.command()
@MACHINE_ARG
@OUT_OPT
@SLEW_OPT
@POSITIONS_OPT
@SUPPORT_OPT
@DUTY_OPT
@click.option("--payload", type=PAYLOAD_KG, default=None,
              help="Evaluate with this payload on the tool, kg, and show where it is "
                   "permitted (default: at the allowable load, as the paper).")
@overrides_options
@click.option("--no-figures", is_flag=True,
              help="Skip figures/, chart, report.html and explorer.html.")
@click.option("--no-positions", is_flag=True,
              help="Skip positions.parquet (one row per configuration: the largest file); "
                   "spectra, summary and pictures are written as ever.")
@SVG_OPT
@click.option("--field-slew", type=ANGLE_DEG, default=None,
              help="Slew angle of the fields of Fig. 7, degrees (default: where the largest "
                   "wheel load occurs).")
@click.option("--tools", "tools", type=click.Path(dir_okay=False, path_type=Path),
              default=None, metavar="CATALOGUE",
              help="Also evaluate the tools of this catalogue (TOML, see `railspectrum tools "
                   "--example`): tools.csv, a figure per tool and a Tools section in the "
                   "report.")
@click.option("--class-width", type=CLASS_WIDTH_KN, default=5.0, show_default=True,
              help="Width of the load classes of collectives.csv, kN.")
@click.option("--collectives-weighting",
              type=click.Choice(("positions", "area", "table", "log")),
              default="positions", show_default=True,
              help="How collectives.csv and equivalent_loads.csv weight the configurations: "
                   "each once, by reached area of the (X6, Y6) field, by a duty-cycle "
                   "table (--collectives-table) or by the time of a rated-capacity "
                   "indicator's log (--collectives-log).")
@click.option("--collectives-table", type=str, default=None, metavar="CSV",
              help="Weights by slew sector and tip-height band (columns slew_from_deg, "
                   "slew_to_deg, height_from_mm, height_to_mm, weight); implies "
                   "--collectives-weighting table.")
@click.option("--collectives-log", type=str, default=None, metavar="LOG.csv",
              help="Weights by the time a log (as railspectrum replay reads it) spent at "
                   "each slew angle and load-point cell; implies --collectives-weighting "
                   "log and, without --slew, the whole circle.")
@NO_CHECK_OPT
@QUIET_OPT
@MAX_MEMORY_OPT
def run(machine: str | None, out_dir: Path, slews: Any, positions: int, support: str,
        duty: str | None, payload: float | None, no_figures: bool, svg: bool,
        no_positions: bool, field_slew: float | None, tools: Path | None, class_width: float,
        collectives_weighting: str, collectives_table: str | None,
        collectives_log: str | None, no_check: bool, quiet: bool, max_memory: int | None,
        **options: Any) -> None:
    """Sweep the whole working space: tables, figures, lift chart, report and explorer.

    Writes spectrum.csv, positions.parquet (unless --no-positions), summary.json,
    collectives.csv and equivalent_loads.csv into --out, and unless --no-figures also
    figures/ (PNG; --svg adds SVG), chart.csv, report.html and explorer.html; with --tools
    also tools.csv (and the tools' figures and report section). A positions.parquet
    expected over 200 MB is announced with its size first. The folder is replaced as a
    whole when every file is complete; a folder that is not one of railspectrum run is
    refused.
    """
    from railspectrum.run import write_run

    check_svg(svg, no_figures)
    m = load(machine, options)
    # The duty asked for first, so that the pictures (chart, drawing) rate for it too.
    m = m.with_default_duty(check_duty(duty, m))
    m = checked(m, no_check, machine)
    catalogue = None if tools is None else load_catalogue(tools)
    collectives = _collective_settings(class_width, collectives_weighting, collectives_table,
                                       collectives_log, m, duty)
    settings = sweep_settings(m, slews, positions, support, payload, duty,
                              figures=not no_figures, quiet=quiet, max_memory=max_memory,
                              level_sweep=True, symmetric=collectives.weighting != "log")
    if not (quiet or no_positions):
        _say_positions_size(m, settings)
    configurations = len(settings.slew_deg or ()) * settings.per_cylinder ** 3
    show = not quiet and console.is_terminal and configurations > PROGRESS_CONFIGURATIONS
    def write(progress: Callable[[int, int], None] | None) -> tuple[Any, list[Path]]:
        return write_run(m, settings, out_dir, progress=progress, figures=not no_figures,
                         field_slew_deg=field_slew, svg=svg, tools=catalogue,
                         positions=not no_positions, collectives=collectives)

    if not show:
        result, written = write(None)
    else:
        from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

        # No refresh thread (auto_refresh=False): the figures are rendered in forked worker
        # processes while the bar is open, and a fork must not copy a thread holding the
        # console's lock. The bar is redrawn from the sweep's progress callback instead.
        with Progress(TextColumn("sweeping"), BarColumn(),
                      TextColumn("{task.percentage:>3.0f} %"), TimeRemainingColumn(),
                      console=rich_console(console), transient=True,
                      auto_refresh=False) as bar:
            task = bar.add_task("sweep", total=1)

            def progress(done: int, total: int) -> None:
                bar.update(task, completed=done, total=max(total, 1))
                bar.refresh()

            result, written = write(progress)
    if not quiet:
        evaluated = tuple(float(x) for x in result.spectrum["slew_deg"].to_pylist())
        _print_summary(result.summary, evaluated, out_dir, written)
        say_warnings(result.summary["results"].get("warnings", ()))


def sweep_settings(m: Machine, slews: Any, positions: int, support: str,
                   payload: float | None, duty: str | None, *, figures: bool, quiet: bool,
                   max_memory: int | None, level_sweep: bool,
                   symmetric: bool = True) -> SweepSettings:
    """The sweep of ``run`` (and ``tools``) from the options, checked before any work.

    Without ``--slew``: the angles that cover the circle for the machine, its track and
    the duty (:func:`railspectrum.symmetry.default_slew_deg`; a slew range of the working
    field, ``--slew-min``/``--slew-max`` or the machine file, whole at the default step).
    ``--positions`` to strokes per cylinder (at least
    :data:`MIN_STROKES_PER_CYLINDER`). A machine whose cylinders cannot hold the empty
    chain fails ``check`` and is refused with check's reasons (exit 1); an empty working
    field stays the sweep's error (exit 2). Work estimated beyond the memory limit is
    refused. The ``--positions`` rounding line is said last, once the sweep is accepted.
    ``level_sweep``: the pictures of a run on cant or a gradient sweep level track too.
    ``symmetric=False``: without ``--slew`` the whole circle whatever the symmetry (the
    collectives weighted by a log: a folded angle would exchange the wheels).

    Raises
    ------
    railspectrum.errors.CheckFailed
        For a machine that fails ``check`` that way.
    railspectrum.errors.InputError
        Too few strokes per cylinder, too much memory.
    """
    from railspectrum.sweep import SweepSettings, sweep_memory_bytes
    from railspectrum.symmetry import default_slew_deg

    ctx = click.get_current_context()
    if slews is None:
        slews = default_slew_deg(m, duty, support, symmetric=symmetric).slew_deg
    given = ctx.get_parameter_source("positions") is not click.core.ParameterSource.DEFAULT
    n = _strokes_per_cylinder(positions)
    settings = SweepSettings(tuple(float(s) for s in slews), n,
                             support, payload, duty)  # type: ignore[arg-type]
    level = bool(m.track.cant_mm or m.track.gradient_permille) and level_sweep
    needed = sweep_memory_bytes(len(slews), n, figures=figures,
                                level_sweep=level and figures)
    check_memory(needed, max_memory,
                 f"this sweep ({len(slews)} slew angle{'s' if len(slews) > 1 else ''} × "
                 f"{_count(n**3)} grid positions, {_count(n)} strokes per cylinder"
                 f"{', with the pictures' if figures else ''})",
                 "give fewer --positions or slew angles (--slew)"
                 + (", or --no-figures" if figures else ""))
    _say_rounding(positions, n, quiet or not given)
    return settings


def load_catalogue(path: Path) -> Catalogue:
    """The tool catalogue at ``path`` (:func:`railspectrum.tools.load_catalogue`), read
    before any sweep so that a bad one ends at once."""
    from railspectrum.tools import load_catalogue as read

    return read(path)


def _collective_settings(width_kN: float, weighting: str, table: str | None,
                         log: str | None, machine: Machine, duty: str | None
                         ) -> CollectiveSettings:
    """The collectives' settings of the options (the weight table or the log read now).

    Raises
    ------
    railspectrum.errors.InputError
        A table or log weighting without its file, a file with another weighting, both
        files, a bad table, a bad log (one for another machine's duties among them).
    """
    from railspectrum.collectives import CollectiveSettings, load_weight_table

    source = click.get_current_context().get_parameter_source("collectives_weighting")
    given = source is not click.core.ParameterSource.DEFAULT
    if table is not None and log is not None:
        raise InputError("give --collectives-table or --collectives-log, not both (one "
                         "weighting of the collectives)")
    for kind, path, what in (("table", table, "CSV (weights by slew sector and tip-height "
                                              "band)"),
                             ("log", log, "LOG.csv (a rated-capacity indicator's log, as "
                                          "railspectrum replay reads it)")):
        if path is None and weighting == kind:
            raise InputError(f"--collectives-weighting {kind} needs --collectives-{kind} "
                             f"{what}")
        if path is not None and given and weighting != kind:
            raise InputError(f"--collectives-{kind} is read only with --collectives-weighting "
                             f"{kind}, not {weighting}")
    if table is not None:
        return CollectiveSettings("table", width_kN, load_weight_table(table))
    if log is not None:
        from railspectrum.replay import log_time, read_log

        return CollectiveSettings("log", width_kN,
                                  log=log_time(read_log(log, machine, duty=duty)))
    return CollectiveSettings(weighting, width_kN)  # type: ignore[arg-type]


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
    ``quiet``: ``--quiet``, or the default :data:`~railspectrum.sweep.DEFAULT_POSITIONS`).
    Said once the sweep is accepted, so that a refused one ends in its one line."""
    if n ** 3 != positions and not quiet:
        err_console.print(f"--positions {positions}: {n} strokes per cylinder ({num(n ** 3)} "
                          f"positions)", soft_wrap=True)


def _say_positions_size(machine: Any, settings: Any) -> None:
    """One line on stderr when ``positions.parquet`` is expected to exceed
    :data:`railspectrum.run.BIG_POSITIONS_FILE_BYTES`
    (:func:`railspectrum.run.positions_file_bytes`)."""
    from railspectrum.run import (
        BIG_POSITIONS_FILE_BYTES,
        POSITIONS_FILE_CONFIGURATION_BYTES,
        positions_file_bytes,
    )

    configurations, size = positions_file_bytes(machine, settings)
    if size > BIG_POSITIONS_FILE_BYTES:
        per = size // configurations if configurations else POSITIONS_FILE_CONFIGURATION_BYTES
        err_console.print(f"positions.parquet will take about {_size(size)} ({configurations:,} "
                          f"configurations × about {per} B); "
                          f"--no-positions skips it", soft_wrap=True)


def _size(n: int) -> str:
    """A file size in decimal units, as a file manager shows it: ``240 MB``, ``1.2 GB``."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= scale:
            value = n / scale
            return f"{value:.1f} {unit}" if value < 10 else f"{value:.0f} {unit}"
    return f"{n / 1e3:.0f} kB"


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
    if len(angles) >= 3 and common_step(angles[:-1]) is not None:
        step, last = angles[1] - angles[0], angles[-1] - angles[-2]
        if 0 < last < step:  # a range that lands on its STOP with a shorter last step
            return (f"{num(angles[0])}° to {num(angles[-1])}° by {num(step)}°, the last "
                    f"step {num(last)}°")
    return ", ".join(f"{num(a)}°" for a in angles)


def _payload_text(pay: dict[str, Any]) -> str:
    """The payload's verdict in words (``results.payload`` of ``summary.json``): where it is
    permitted, or that it is permitted nowhere and the largest payload permitted anywhere,
    where and by which limit."""
    given = f"{num(pay['payload_kg'])} kg (+ tool = {num(pay['total_mass_kg'])} kg)"
    if pay["permitted_nowhere"]:
        big = pay["largest_permitted_payload_kg"]
        strokes = ", ".join(num(c, 0) for c in big["strokes_mm"])
        where = (f"limited by {big['limited_by']}, at φ2 = {num(big['slew_deg'])}°, strokes "
                 f"{strokes} mm, tip reach {num(big['tip_mm']['reach'], 0)} mm, height "
                 f"{num(big['tip_mm']['height'], 0)} mm")
        if big["value"] < 0:
            return (f"{given} is permitted nowhere in the working space; not even the tool "
                    f"alone is (the largest allowable total mass falls "
                    f"{num(-big['value'], 0)} kg short of the tool's mass, {where})")
        return (f"{given} is permitted nowhere in the working space; the largest payload "
                f"permitted anywhere is {num(big['value'], 0)} kg ({where})")
    worst = min(pay["permitted_share_by_slew"], key=lambda x: x["share"])
    return (f"{given} permitted in {_percent(pay['permitted_share'])} of the working space "
            f"(least: {_percent(worst['share'])} at φ2 = {num(worst['slew_deg'])}°); "
            f"wheel loads are for the payload, where permitted")


def _duty_has(settings: dict[str, Any], limit: str) -> bool:
    """Whether the sweep's rating has ``limit`` (a name of ``railspectrum.engine.LIMITS``):
    stability and the cylinders always, the others where the duty or the track sets them."""
    duty = settings["duty"]
    structure = settings["track"].get("structure") or {}
    return {"wheel-lift": duty.get("wheel_lift_factor") is not None,
            "min-wheel-load": duty.get("min_wheel_load_kN") is not None,
            "max-wheel-load": settings["track"].get("max_wheel_load_kN") is not None,
            "max-rail-stress": structure.get("max_rail_stress_MPa") is not None,
            "max-rail-seat-load": structure.get("max_rail_seat_load_kN") is not None,
            "max-ballast-pressure": structure.get("max_ballast_pressure_kPa") is not None,
            }.get(limit, True)


def _track_text(track: dict[str, Any], structure: dict[str, Any]) -> str:
    """The terminal's line of the track's response: the largest rail stress, rail-seat
    load and ballast pressure, where, and the share above each limit given."""
    big = track["largest"]

    def where(item: dict[str, Any]) -> str:
        if item.get("value") is None:
            return "none"
        return f"rail {item['rail']}, φ2 = {num(item['slew_deg'])}°"

    head, foot = big["stress_head_MPa"], big["stress_foot_MPa"]
    stress, fibre = (head, "head") if (head.get("value") or 0) >= (foot.get("value") or 0) \
        else (foot, "foot")
    parts = [f"largest rail stress {num(stress['value'], 1)} MPa ({fibre}, {where(stress)})"
             if stress.get("value") is not None else "no rail stress",
             f"rail-seat load {num(big['seat_load_kN']['value'], 1)} kN"
             if big["seat_load_kN"].get("value") is not None else "",
             f"ballast pressure {num(big['ballast_pressure_kPa']['value'], 0)} kPa"
             if big["ballast_pressure_kPa"].get("value") is not None else ""]
    text = ", ".join(p for p in parts if p) + (
        f" ({structure['rail'] or 'rail'}, sleepers every "
        f"{num(structure['sleeper_spacing_mm'])} mm, u = "
        f"{num(structure['track_modulus_N_mm2'])} N/mm²)")
    for key, share in track["above_limit_share"].items():
        text += f"; above {key} = {num(structure[key])}: {_percent(share)}"
    return text


def _percent(share: float) -> str:
    return f"{num(share * 100, 1)} %"


def _print_summary(summary: dict[str, Any], angles: tuple[float, ...], out_dir: Path,
                   written: list[Path]) -> None:
    s, r = summary["settings"], summary["results"]
    sl = s["slew_deg"]
    print_text(f"{unbroken(summary['machine']['name'])}  ({summary['machine']['file']})",
               style="bold")
    print_text(f"{num(sl['count'])} slew angle{'' if sl['count'] == 1 else 's'} "
               f"({_slew_text(sl, angles)}) × "
               f"{num(s['positions_in_working_field'])} positions in the working field (of "
               f"{num(s['grid_positions'])}: {num(s['strokes_per_cylinder'])} strokes per "
               f"cylinder); support model {s['support_model']}", indent=2)
    d = s["duty"]
    print_text(f"duty {d['name']!r}: {duty_words(d)}", indent=2)
    t: list[tuple[str, str]] = []
    w = r["largest_wheel_load_kN"]
    pay = r.get("payload")
    if not s["positions_in_working_field"]:
        t.append(("largest wheel load", "none (no position in the working field)"))
    else:
        if w["value"] is None and pay is not None:
            t.append(("largest wheel load", f"none: the payload {num(pay['payload_kg'])} kg "
                      f"is permitted nowhere in the working space"))
        elif w["value"] is not None:
            t.append(("largest wheel load",
                      f"{num(w['value'], 1)} kN on {w['support']} at φ2 = "
                      f"{num(w['slew_deg'])}°, tip reach {num(w['tip_mm']['reach'], 0)} mm, "
                      f"height {num(w['tip_mm']['height'], 0)} mm"))
        lo, hi = r["smallest_allowable_mass_kg"], r["largest_allowable_mass_kg"]
        t.append(("allowable total mass",
                  f"{num(lo['value'], 0)} kg ({lo['limited_by']}, φ2 = {num(lo['slew_deg'])}°) "
                  f"to {num(hi['value'], 0)} kg ({hi['limited_by']}, φ2 = "
                  f"{num(hi['slew_deg'])}°), tool included"))
        share = ", ".join(f"{k} {_percent(v)}" for k, v in r["limited_by_share"].items()
                          if _duty_has(s, k))
        t.append(("governing limit", f"{share} of the working space"))
        tr = s["track"]
        f = r["largest_track_force_kN"]
        if (tr["cant_mm"] or tr["gradient_permille"]) and f["value"] is not None:
            t.append(("track", f"cant {num(tr['cant_mm'])} mm, gradient "
                      f"{num(tr['gradient_permille'])} ‰; largest force on the track in its "
                      f"plane {num(f['value'], 1)} kN (φ2 = {num(f['slew_deg'])}°)"))
        if pay is not None:
            t.append(("payload", _payload_text(pay)))
        if "collectives" in r and "collectives" in s:
            c, cs = r["collectives"], s["collectives"]
            eq = c["equivalent_load_kN"]
            rails = ", ".join(f"{item} {num(eq[item]['m3'], 1)} kN"
                              for item in ("rail +x", "rail -x")
                              if eq.get(item, {}).get("m3") is not None)
            lost = ""
            if c.get("log_rows_without_configurations"):
                lost = (f"; {num(c['log_rows_without_configurations'])} rows of "
                        f"{cs['log']['file']} ({num(c['log_time_without_configurations_s'])} s)"
                        f" at no configuration of the sweep, not counted")
            t.append(("load collectives", f"{num(cs['class_width_kN'])} kN classes, weighting "
                      f"{cs['weighting']}; {_percent(c['counted_share'])} of the working "
                      f"space counted" + (f"; F_eq(m = 3) {rails}" if rails else "") + lost))
        if "wheel_load_limit" in r:
            lim = r["wheel_load_limit"]
            t.append(("wheel-load limit", f"{num(lim['max_wheel_load_kN'])} kN: "
                      f"{_percent(lim['within_share'])} of the working space stays within it"))
        if "track" in r:
            t.append(("the track", _track_text(r["track"], s["track"]["structure"])))
    top = [p.relative_to(out_dir) for p in written]
    names = [p.as_posix() for p in top if len(p.parts) == 1]
    figures = [p for p in top if len(p.parts) > 1]
    if figures:
        names.append(f"{figures[0].parts[0]}/ ({len(figures)} files)")
    t.append(("wrote", f"{out_dir}/: {', '.join(names)}"))
    print_items(t)
