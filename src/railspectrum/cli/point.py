"""``railspectrum point`` and ``railspectrum draw``: one configuration of the machine."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from railspectrum.cli.common import (
    DUTY_OPT,
    MACHINE_ARG,
    SUPPORT_OPT,
    check_duty,
    check_strokes,
    console,
    load,
    overrides_options,
)
from railspectrum.cli.params import ANGLE_DEG, PAYLOAD_KG, STROKES_MM, OutPath
from railspectrum.machine import Machine

__all__ = ["draw", "field_note", "point"]

#: How a tip lies beyond each working-field limit, in words.
_BEYOND = {"min_reach_mm": "nearer than", "max_reach_mm": "farther than",
           "min_height_mm": "below", "max_height_mm": "above"}


def field_note(machine: Machine, reach_mm: float, height_mm: float) -> str:
    """Which working-field limits an arm tip at (reach, height) violates, in words.

    ``""`` inside the working field; else for example ``"below min_height_mm = 500 mm"``,
    the limits joined by "and", in the order of
    :func:`railspectrum.field.tip_limits_violated`.
    """
    from railspectrum.field import tip_limits_violated

    wf = machine.working_field
    violated = [key for key, beyond in tip_limits_violated(machine, reach_mm, height_mm).items()
                if bool(beyond)]
    return " and ".join(f"{_BEYOND[key]} {key} = {getattr(wf, key):g} mm" for key in violated)


@click.command()
@MACHINE_ARG
@click.option("--slew", "slew_deg", required=True, type=ANGLE_DEG, help="Slew angle φ2, degrees.")
@click.option("--strokes", required=True, type=STROKES_MM,
              help="Cylinder lengths C3,C4,C5 in mm, e.g. 1200,1500,2000.")
@click.option("--json", "as_json", is_flag=True, help="Print the JSON document instead.")
@SUPPORT_OPT
@DUTY_OPT
@click.option("--payload", type=PAYLOAD_KG, default=None,
              help="Loads with this payload on the tool, kg (default: the allowable load).")
@overrides_options
def point(machine: str | None, slew_deg: float, strokes: tuple[float, float, float],
          as_json: bool, support: str, duty: str | None, payload: float | None,
          **options: Any) -> None:
    """Evaluate one configuration: allowable load, reduced force and moment, wheel loads."""
    from railspectrum.engine import evaluate_point
    from railspectrum.io import json_text

    m = load(machine, options)
    res = evaluate_point(m, slew_deg, check_strokes(strokes, m), support=support,  # type: ignore[arg-type]
                         payload_kg=payload, duty=check_duty(duty, m))
    if as_json:
        sys.stdout.write(json_text(res.to_json_dict()))
        return
    console.print(f"[bold]{m.name}[/]  ({m.source_label})")
    from rich.table import Table

    t = Table(show_header=False, box=None, padding=(0, 2))
    d = res.duty
    factors = [f"k_s {d.stability_factor:.4g}"]
    if d.wheel_lift_factor is not None:
        factors.append(f"k_1 {d.wheel_lift_factor:.4g}")
    factors.append(f"k_h {d.hydraulic_factor:.4g}")
    if d.min_wheel_load_kN is not None:
        factors.append(f"least wheel load {d.min_wheel_load_kN:g} kN")
    t.add_row("duty", f"{d.name!r}: axle {d.axle}, {', '.join(factors)}")
    t.add_row("slew angle φ2", f"{res.slew_deg:g}°")
    t.add_row("strokes C3, C4, C5", ", ".join(f"{c:g} mm" for c in res.strokes_mm))
    t.add_row("joint angles θ3, θ4, θ5", ", ".join(f"{a:.2f}°" for a in res.joint_angles_deg))
    note = field_note(m, res.tip_reach_mm, res.tip_height_mm)
    field = f"  (outside the working field: {note})" if note else ""
    t.add_row("arm tip", f"reach {res.tip_reach_mm:.0f} mm, height {res.tip_height_mm:.0f} mm"
              + field)
    t.add_row("allowable mass, stability",
              "unlimited (load point inside the support rectangle)" if res.mts_kg is None
              else f"{res.mts_kg:.0f} kg")
    if d.wheel_lift_factor is not None:
        t.add_row("allowable mass, wheel lift", "unlimited (no wheel lifts)"
                  if res.wheel_lift_kg is None else f"{res.wheel_lift_kg:.0f} kg")
    if d.min_wheel_load_kN is not None:
        t.add_row("allowable mass, least wheel load", "unlimited"
                  if res.min_wheel_load_kg is None else f"{res.min_wheel_load_kg:.0f} kg")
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


@click.command()
@MACHINE_ARG
@click.option("--slew", "slew_deg", default=0.0, show_default=True, type=ANGLE_DEG,
              help="Slew angle φ2, degrees.")
@click.option("--strokes", type=STROKES_MM, default=None,
              help="Cylinder lengths C3,C4,C5 in mm (default: mid-stroke).")
@click.option("--out", "out_path", default="machine.png", show_default=True,
              type=OutPath(dir_okay=False, path_type=Path),
              help="PNG file to write (replaced in one step).")
@SUPPORT_OPT
@DUTY_OPT
@overrides_options
def draw(machine: str | None, slew_deg: float, strokes: tuple[float, float, float] | None,
         out_path: Path, support: str, duty: str | None, **options: Any) -> None:
    """Draw the machine: side view in the boom plane and plan of the wheels with their loads."""
    from railspectrum.field import nominal_strokes
    from railspectrum.render.drawing import draw_machine

    m = load(machine, options)
    m = m.with_default_duty(check_duty(duty, m))  # the drawing rates for the default duty
    lengths = nominal_strokes(m) if strokes is None else check_strokes(strokes, m)
    draw_machine(m, slew_deg, lengths, out_path, support=support)  # type: ignore[arg-type]
    console.print(f"drew {m.name} at φ2 = {slew_deg:g}°, strokes "
                  f"{', '.join(f'{c:g}' for c in lengths)} mm: {out_path}")
