"""``railspectrum machines`` and ``railspectrum check``: which machines, and can one work."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from railspectrum.cli.common import (
    MACHINE_ARG,
    MAX_MEMORY_OPT,
    check_memory,
    load,
    overrides_options,
    print_items,
    print_text,
    unbroken,
)
from railspectrum.cli.params import OutPath
from railspectrum.errors import CheckFailed
from railspectrum.machine import DEFAULT_MACHINE, builtin_machines
from railspectrum.readable import num

__all__ = ["CHECK_POSITION_BYTES", "check", "machines"]

#: Memory of ``check`` per grid position, bytes (measured): the empty chain's cylinder
#: forces at every slew angle of the circle (180 × 3 per position) and the engine.
CHECK_POSITION_BYTES = 27_000


@click.command()
def machines() -> None:
    """List the built-in machines."""
    for name, title in builtin_machines().items():
        mark = " (default)" if name == DEFAULT_MACHINE else ""
        print_text(f"{name}{mark}  {title}")


@click.command()
@MACHINE_ARG
@click.option("--positions", default=5000, show_default=True, type=click.IntRange(min=1),
              help="Grid positions checked: round(N^(1/3)) strokes per cylinder.")
@click.option("--draw", "draw_path", type=OutPath(dir_okay=False, path_type=Path),
              default=None, help="Also draw the machine at mid-stroke into this PNG.")
@overrides_options
@MAX_MEMORY_OPT
def check(machine: str | None, positions: int, draw_path: Path | None,
          max_memory: int | None, **options: Any) -> None:
    """Check a machine: masses, forces, ranges, and whether it can work. Exit 1 if not."""
    from railspectrum.check import check_machine
    from railspectrum.sweep import BASE_BYTES, per_cylinder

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
    t.append(("empty machine stability",
              f"centre of gravity (projected along g) at least "
              f"{num(rep.stability_margin_mm, 0)} mm inside the support rectangle (closest: "
              f"edge {rep.margin_edge}, φ2 = {num(rep.margin_slew_deg)}°)"))
    for d in rep.duties:
        duty = d.duty
        factors = [f"k_s {duty.stability_factor:.4g}"]
        if duty.wheel_lift_factor is not None:
            factors.append(f"k_1 {duty.wheel_lift_factor:.4g}")
        factors.append(f"k_h {duty.hydraulic_factor:.4g}")
        if duty.min_wheel_load_kN is not None:
            factors.append(f"least wheel load {num(duty.min_wheel_load_kN)} kN")
        verdict = (f"rated {num(d.rated_min_kg, 0)} to {num(d.rated_max_kg, 0)} kg"
                   + (f" (0 in {num(d.zero_share * 100, 1)} % of the configurations)"
                      if d.zero_share else "")) if d.can_work else \
            "cannot work: rated 0 kg everywhere"
        t.append((f"duty {duty.name!r}", f"axle {duty.axle}, {', '.join(factors)}; {verdict}",
                  None if d.can_work else "red"))
    print_items(t)
    if rep.problems:  # printed by main() as "railspectrum: check failed: …" lines, exit 1
        raise CheckFailed(m.source_label, rep.problems)
    print_text("machine check passed")
