"""``railspectrum machines`` and ``railspectrum check``: which machines, and can one work."""

from __future__ import annotations

import contextlib
import os
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from railspectrum.cli.common import (
    MACHINE_ARG,
    MAX_MEMORY_OPT,
    check_memory,
    duty_words,
    load,
    overrides_options,
    print_items,
    print_text,
    unbroken,
)
from railspectrum.cli.params import OutPath
from railspectrum.errors import CheckFailed, InputError
from railspectrum.field import DEFAULT_POSITIONS
from railspectrum.machine import DEFAULT_MACHINE, builtin_machines
from railspectrum.readable import num

if TYPE_CHECKING:
    from railspectrum.check import StabilityMargin

__all__ = ["CHECK_POSITION_BYTES", "check", "keys", "machines"]

#: Memory of ``check`` per grid position, bytes (measured): the empty chain's cylinder
#: forces at every slew angle of the circle (180 × 3 per position) and the engine.
CHECK_POSITION_BYTES = 27_000


@click.command()
@click.option("--export", "export", nargs=2, type=(str, OutPath(dir_okay=False, path_type=Path)),
              default=None, metavar="NAME FILE",
              help="Write the built-in machine NAME, with its comments, into FILE: a machine "
                   "file to start your own from.")
@click.option("--force", is_flag=True, help="With --export: replace FILE if it exists.")
def machines(export: tuple[str, Path] | None, force: bool) -> None:
    """List the built-in machines, or write one into a file (--export NAME FILE)."""
    if export is None:
        if force:
            raise InputError("--force: only with --export NAME FILE")
        for name, title in builtin_machines().items():
            mark = " (default)" if name == DEFAULT_MACHINE else ""
            print_text(f"{name}{mark}  {title}")
        return
    name, target = export
    _export_machine(name, target, force)
    print_text(f"wrote the built-in machine {name} into {target}; edit it (railspectrum "
               f"keys lists every key), then: railspectrum check {target}")


def _export_machine(name: str, target: Path, force: bool) -> None:
    """Write the bytes of the built-in machine ``name`` into ``target``, in one step.

    The file is the built-in file byte for byte (its comments, the ``[estimate]`` marks, the
    same sha256). It is written beside ``target`` and renamed into place; an existing
    ``target`` is refused (checked just before the rename, by a hard link that fails if the
    name exists), unless ``force``.

    Raises
    ------
    InputError
        If ``name`` is not a built-in machine, or ``target`` exists and not ``force``.
    """
    from importlib import resources

    from railspectrum.io import atomic_path

    builtins = builtin_machines()
    if name not in builtins:
        raise InputError(f"--export: {name!r} is not a built-in machine (built-in machines: "
                         f"{', '.join(builtins)})")
    data = resources.files("railspectrum.machines").joinpath(f"{name}.toml").read_bytes()
    exists = f"{target}: exists; give another FILE, or --force to replace it"
    _refuse_unless_regular(target)
    if not force and os.path.lexists(target):
        raise InputError(exists)
    staged = target.with_name(f".railspectrum-export-{os.getpid()}")  # short: any FILE fits
    try:
        with atomic_path(staged) as tmp:
            tmp.write_bytes(data)
    except OSError as exc:  # named by the user's path, not the temporary one
        raise OSError(exc.errno, exc.strerror, str(target)) from None
    try:
        if force:
            _refuse_unless_regular(target)  # once more, just before
            os.replace(staged, target)
        else:
            try:
                os.link(staged, target)  # fails if target appeared meanwhile: never replaced
            except FileExistsError:
                raise InputError(exists) from None
            except OSError:  # no hard links here: the check above is the last word
                os.replace(staged, target)
    except IsADirectoryError:
        raise InputError(f"{target}: is a folder; give a file name") from None
    finally:
        with contextlib.suppress(OSError):
            os.unlink(staged)


def _refuse_unless_regular(target: Path) -> None:
    """Refuse a ``target`` that exists and is not a regular file (a device, a pipe, a
    symbolic link): never replaced, not even with ``--force``."""
    import stat

    try:
        mode = os.lstat(target).st_mode
    except FileNotFoundError:
        return
    if stat.S_ISDIR(mode):
        raise InputError(f"{target}: is a folder; give a file name")
    if not stat.S_ISREG(mode):
        raise InputError(f"{target}: exists and is not a regular file; --export writes only a "
                         f"new file or (with --force) replaces a regular one: give another FILE")


@click.command()
def keys() -> None:
    """Every key of a machine file: its kind, unit, default, bounds and meaning."""
    from railspectrum.machine import key_reference

    lines = [
        "The keys of a machine file (TOML; `railspectrum machines --export NAME FILE` writes "
        "one to start from).",
        "Units are in the names: _mm mm, _kg kg, _mpa MPa, _kN kN, _deg degrees, "
        "_permille ‰. [*] is any item of a list of tables ([[links]]: links[1], links[2], "
        "links[3]).",
        "Unknown keys are errors; a key left out takes its default.",
    ]
    width = 92
    for doc in key_reference():
        facts = [doc.kind, *([doc.unit] if doc.unit else []),
                 doc.default if doc.default == "required" else f"default {doc.default}",
                 *([doc.bounds] if doc.bounds else [])]
        lines.append("")
        lines.append(f"{doc.key}  ({'; '.join(facts)})")
        lines.extend(textwrap.wrap(doc.description, width=width, initial_indent="    ",
                                   subsequent_indent="    "))
    click.echo("\n".join(lines))


@click.command()
@MACHINE_ARG
@click.option("--positions", default=DEFAULT_POSITIONS, show_default=True,
              type=click.IntRange(min=1),
              help="Grid positions checked: round(N^(1/3)) strokes per cylinder.")
@click.option("--draw", "draw_path", type=OutPath(dir_okay=False, path_type=Path),
              default=None, help="Also draw the machine at mid-stroke into this picture "
                   "(.png, .svg or .pdf).")
@overrides_options
@MAX_MEMORY_OPT
def check(machine: str | None, positions: int, draw_path: Path | None,
          max_memory: int | None, **options: Any) -> None:
    """Check a machine: masses, forces, ranges, and whether it can work. Exit 1 if not."""
    from railspectrum.check import check_machine
    from railspectrum.sweep import BASE_BYTES, per_cylinder

    if draw_path is not None:
        from railspectrum.render.drawing import drawing_format

        drawing_format(draw_path, "--draw")  # an unknown suffix is refused before any work
    n = per_cylinder(positions)
    check_memory(BASE_BYTES + CHECK_POSITION_BYTES * n**3, max_memory,
                 f"checking {num(n**3) if n < 10**8 else 'so many'} grid positions "
                 f"({num(n) if n < 10**8 else 'so many'} strokes per cylinder)",
                 "give fewer --positions")
    m = load(machine, options)
    if draw_path is not None:
        from railspectrum.field import nominal_strokes
        from railspectrum.render.drawing import draw_machine

        draw_machine(m, 0.0, nominal_strokes(m), draw_path)
        print_text(f"drew the machine at φ2 = 0°, mid-stroke: {draw_path}")
    rep = check_machine(m, n)
    print_text(f"{unbroken(m.name)}  ({m.source_label}, sha256 {m.sha256[:12]})", style="bold")
    t: list[tuple[str, str] | tuple[str, str, str | None]] = []
    t.append(("mass", f"{num(rep.mass_kg, 0)} kg without tool, "
              f"{num(rep.mass_with_tool_kg, 0)} kg with {m.tool.name}"))
    for c in rep.cylinders:
        held = "holds the empty chain everywhere" if c.holds_empty_chain else \
            f"cannot hold the empty chain in {num(c.positions_not_held)} positions"
        t.append((f"{c.name} {c.label}",
                  f"push {num(c.push_n / 1e3, 1)} kN, pull {num(c.pull_n / 1e3, 1)} kN; "
                  f"θ from {num(c.theta_min_deg, 1)}° to {num(c.theta_max_deg, 1)}°; {held}",
                  None if c.holds_empty_chain else "red"))
    t.append(("working field",
              f"reach {num(rep.reach_mm[0], 0)} to {num(rep.reach_mm[1], 0)} mm, height "
              f"{num(rep.height_mm[0], 0)} to {num(rep.height_mm[1], 0)} mm "
              f"({num(rep.field_positions)} of {num(rep.grid_positions)} grid positions)"))
    wf = m.working_field
    limits = [f"reach ≥ {num(wf.min_reach_mm)} mm"]
    if wf.max_reach_mm is not None:
        limits.append(f"reach ≤ {num(wf.max_reach_mm)} mm")
    if wf.min_height_mm is not None:
        limits.append(f"height ≥ {num(wf.min_height_mm)} mm")
    if wf.max_height_mm is not None:
        limits.append(f"height ≤ {num(wf.max_height_mm)} mm")
    if wf.slew_min_deg is not None or wf.slew_max_deg is not None:
        limits.append(f"slew {num(wf.slew_min_deg) if wf.slew_min_deg is not None else '…'}° "
                      f"to {num(wf.slew_max_deg) if wf.slew_max_deg is not None else '…'}°")
    t.append(("working-field limits", ", ".join(limits)))
    tr = m.track
    track = f"cant {num(tr.cant_mm)} mm over {num(tr.cant_base_mm)} mm, gradient " \
        f"{num(tr.gradient_permille)} ‰"
    if tr.max_wheel_load_kN is not None:
        track += f", wheel-load limit {num(tr.max_wheel_load_kN)} kN"
    if tr.oscillating_axle != "none":
        track += f", oscillating axle: {tr.oscillating_axle}"
    t.append(("track", track))
    st = tr.structure
    if st is not None:
        rail = tr.rail or f"E·I {num(st.ei_nmm2 / 1e9)} kN·m²"
        limits_given = [f"{w} ≤ {num(v)} {u}" for w, v, u in (
            ("rail stress", st.max_stress_MPa, "MPa"),
            ("rail-seat load", st.max_seat_load_kN, "kN"),
            ("ballast pressure", st.max_ballast_pressure_kPa, "kPa")) if v is not None]
        t.append(("track structure",
                  f"rail {rail}, sleepers every {num(st.spacing_mm)} mm, u = "
                  f"{num(st.modulus_n_mm2)} N/mm², bearing {num(st.bearing_mm[0])} × "
                  f"{num(st.bearing_mm[1])} mm, φ_d {num(st.dynamic_factor)}, L = "
                  f"{num(st.length_mm, 0)} mm" +
                  (f"; limits {', '.join(limits_given)}" if limits_given else "")))
    areas = [(n, a) for n, a in (("undercarriage", m.undercarriage.wind_area_m2),
                                 ("platform", m.platform.wind_area_m2),
                                 *((link.name, link.wind_area_m2) for link in m.links)) if a]
    windy = [d.name for d in m.duties if d.wind_speed_m_s > 0.0]
    if areas or windy:
        t.append(("wind areas", ", ".join(f"{n} {num(a)} m²" for n, a in areas)
                  + f"; load {num(m.wind.load_area_m2_per_t)} m²/t" if areas else
                  "none: the machine file gives no wind_area_m2, so a duty's wind acts on "
                  f"the load only ({num(m.wind.load_area_m2_per_t)} m²/t; duties "
                  + ", ".join(repr(n) for n in windy) + ")"))
    for margin in rep.margins:
        names = [d.duty.name for d in rep.duties if d.margin == margin]
        t.append(_margin_item(margin, names))
    for d in rep.duties:
        verdict = (f"rated {num(d.rated_min_kg, 0)} to {num(d.rated_max_kg, 0)} kg"
                   + (f" (0 in {num(d.zero_share * 100, 1)} % of the configurations)"
                      if d.zero_share else "")) if d.can_work else \
            "cannot work: rated 0 kg everywhere"
        t.append((f"duty {d.duty.name!r}", f"{duty_words(d.duty)}; {verdict}",
                  None if d.can_work else "red"))
        bad = d.not_permitted
        if d.can_work and bad is not None and bad.count:
            t.append(("  not permitted", bad.words(), "red" if bad.everywhere else "yellow"))
            if bad.cures:
                t.append(("  would cure it", "; or ".join(bad.cures)
                          + " (on the check's grid: check again with it)"))
    for warning in rep.warnings:
        t.append(("warning", warning, "yellow"))
    print_items(t)
    if rep.problems:  # printed by main() as "railspectrum: check failed: …" lines, exit 1
        raise CheckFailed(m.source_label, rep.problems)
    print_text("machine check passed")


def _margin_item(margin: StabilityMargin, duties: list[str]) -> tuple[str, str, str | None]:
    """The empty machine's stability on one support polygon, and the duties on it."""
    which = ", ".join(repr(name) for name in duties)
    on = f"; duties {which}" if len(duties) > 1 else f"; duty {which}" if duties else ""
    key = "empty machine stability" if margin.free_axle == "none" else \
        f"empty machine, {margin.free_axle} axle free"
    where = f"edge {margin.edge}, φ2 = {num(margin.slew_deg)}°"
    if margin.margin_mm > 0:
        return (key, f"centre of gravity (projected along g) at least "
                     f"{num(margin.margin_mm, 0)} mm inside the {margin.polygon} (closest: "
                     f"{where}){on}", None)
    share = margin.tips_share * 100
    return (key, f"centre of gravity (projected along g) outside the {margin.polygon} in "
                 f"{'< 0.1' if 0 < share < 0.1 else num(share, 1)} % of the grid's "
                 f"configurations, up to {num(-margin.margin_mm, 0)} mm ({where}): the empty "
                 f"machine tips there{on}", "red")
