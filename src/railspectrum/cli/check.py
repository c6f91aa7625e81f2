"""``railspectrum machines`` and ``railspectrum check``: which machines, and can one work."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from railspectrum.cli.common import (
    MACHINE_ARG,
    MAX_MEMORY_OPT,
    check_memory,
    console,
    load,
    overrides_options,
)
from railspectrum.cli.params import OutPath
from railspectrum.errors import CheckFailed
from railspectrum.machine import DEFAULT_MACHINE, builtin_machines

__all__ = ["CHECK_POSITION_BYTES", "check", "machines"]

#: Memory of ``check`` per grid position, bytes (measured): the empty chain's cylinder
#: forces at every slew angle of the circle (180 × 3 per position) and the engine.
CHECK_POSITION_BYTES = 27_000


@click.command()
def machines() -> None:
    """List the built-in machines."""
    for name, title in builtin_machines().items():
        mark = " (default)" if name == DEFAULT_MACHINE else ""
        console.print(f"{name}{mark}  {title}")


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
                 f"checking {n**3 if n < 10**8 else 'so many'} grid positions "
                 f"({n if n < 10**8 else 'so many'} strokes per cylinder)",
                 "give fewer --positions")
    m = load(machine, options)
    if draw_path is not None:
        from railspectrum.field import nominal_strokes
        from railspectrum.render.drawing import draw_machine

        draw_machine(m, 0.0, nominal_strokes(m), draw_path)
        console.print(f"drew the machine at φ2 = 0°, mid-stroke: {draw_path}")
    rep = check_machine(m, n)
    console.print(f"[bold]{m.name}[/]  ({m.source_label}, sha256 {m.sha256[:12]})")
    from rich.table import Table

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
    if tr.oscillating_axle != "none":
        track += f", oscillating axle: {tr.oscillating_axle}"
    t.add_row("track", track)
    t.add_row("empty machine stability",
              f"centre of gravity (projected along g) at least {rep.stability_margin_mm:.0f} mm "
              f"inside the support rectangle (closest: edge {rep.margin_edge}, "
              f"φ2 = {rep.margin_slew_deg:g}°)")
    for d in rep.duties:
        duty = d.duty
        factors = [f"k_s {duty.stability_factor:.4g}"]
        if duty.wheel_lift_factor is not None:
            factors.append(f"k_1 {duty.wheel_lift_factor:.4g}")
        factors.append(f"k_h {duty.hydraulic_factor:.4g}")
        if duty.min_wheel_load_kN is not None:
            factors.append(f"least wheel load {duty.min_wheel_load_kN:g} kN")
        verdict = (f"rated {d.rated_min_kg:.0f} to {d.rated_max_kg:.0f} kg"
                   + (f" (0 in {d.zero_share * 100:.1f} % of the configurations)"
                      if d.zero_share else "")) if d.can_work else \
            "[red]cannot work: rated 0 kg everywhere[/]"
        t.add_row(f"duty {duty.name!r}", f"axle {duty.axle}, {', '.join(factors)}; {verdict}")
    console.print(t)
    if rep.problems:  # printed by main() as "railspectrum: check failed: …" lines, exit 1
        raise CheckFailed(m.source_label, rep.problems)
    console.print("machine check passed")
