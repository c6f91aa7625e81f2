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
    duty_words,
    load,
    overrides_options,
    print_items,
    print_text,
    unbroken,
)
from railspectrum.cli.params import ANGLE_DEG, PAYLOAD_KG, STROKES_MM, OutPath
from railspectrum.machine import CYLINDER_NAMES, Machine
from railspectrum.readable import num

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
    return " and ".join(f"{_BEYOND[key]} {key} = {num(getattr(wf, key))} mm"
                        for key in violated)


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
    import numpy as np

    from railspectrum.engine import evaluate_point
    from railspectrum.field import slew_mask

    m = load(machine, options)
    res = evaluate_point(m, slew_deg, check_strokes(strokes, m), support=support,  # type: ignore[arg-type]
                         payload_kg=payload, duty=check_duty(duty, m))
    if as_json:
        from railspectrum.io import json_text  # the table writers: only for --json

        sys.stdout.write(json_text(res.to_json_dict()))
        return
    print_text(f"{unbroken(m.name)}  ({m.source_label})", style="bold")
    t: list[tuple[str, str]] = []
    d = res.duty
    t.append(("duty", f"{d.name!r}: {duty_words(d)}"))
    wf = m.working_field
    slew_note = "" if bool(slew_mask(m, np.array([res.slew_deg]))[0]) else (
        f" (outside the working field's slew range "
        f"{'−∞' if wf.slew_min_deg is None else num(wf.slew_min_deg) + '°'} to "
        f"{'∞' if wf.slew_max_deg is None else num(wf.slew_max_deg) + '°'})")
    t.append(("slew angle φ2", f"{num(res.slew_deg)}°{slew_note}"))
    t.append(("strokes C3, C4, C5", ", ".join(f"{num(c)} mm" for c in res.strokes_mm)))
    t.append(("joint angles θ3, θ4, θ5", ", ".join(f"{num(a, 2)}°"
                                                  for a in res.joint_angles_deg)))
    note = field_note(m, res.tip_reach_mm, res.tip_height_mm)
    field = f" (outside the working field: {note})" if note else ""
    t.append(("arm tip", f"reach {num(res.tip_reach_mm, 0)} mm, height "
              f"{num(res.tip_height_mm, 0)} mm" + field))
    t.append(("allowable mass, stability",
              f"unlimited (load point inside the support "
              f"{'triangle' if res.support_model == 'three-point' else 'rectangle'})"
              if res.mts_kg is None
              else f"{num(res.mts_kg, 0)} kg"))
    if d.wheel_lift_factor is not None:
        t.append(("allowable mass, wheel lift", "unlimited (no wheel lifts)"
                  if res.wheel_lift_kg is None else f"{num(res.wheel_lift_kg, 0)} kg"))
    if d.min_wheel_load_kN is not None:
        t.append(("allowable mass, least wheel load", "unlimited"
                  if res.min_wheel_load_kg is None else f"{num(res.min_wheel_load_kg, 0)} kg"))
    for name, value in res.mti_kg.items():
        t.append((f"allowable mass, {name}",
                  "unlimited" if value is None else f"{num(value, 0)} kg"))
    if res.max_wheel_load_kN is not None:
        t.append((f"allowable mass, wheel load ≤ {num(res.max_wheel_load_kN)} kN", "unlimited"
                  if res.max_wheel_load_kg is None else f"{num(res.max_wheel_load_kg, 0)} kg"))
    for name, (bound, mass) in (res.track_limits or {}).items():
        t.append((f"allowable mass, {TRACK_LIMIT_WORDS[name]} ≤ {num(bound)} "
                  f"{TRACK_LIMIT_UNITS[name]}", "unlimited" if mass is None
                  else f"{num(mass, 0)} kg"))
    t.append(("allowable total mass m_t", f"{num(res.mt_kg, 0)} kg, limited by "
              f"{res.limited_by}"))
    t.append(("payload (m_t − tool)", f"{num(res.payload_kg, 0)} kg ({m.tool.name} "
              f"{num(m.tool.mass_kg)} kg)" if res.payload_kg is not None else
              f"— not permitted: the tool alone exceeds the rating ({m.tool.name} "
              f"{num(m.tool.mass_kg)} kg)"))
    if res.load_case is not None:
        lc = res.load_case
        if lc["wind_direction_deg"] is not None:
            t.append(("wind (governing)", f"q {num(lc['wind_pressure_Pa'])} Pa toward "
                      f"{num(lc['wind_direction_deg'], 1)}° (from +x toward +z): ("
                      + ", ".join(num(x, 2) for x in lc["wind_force_kN"]) + ") kN"))
        if any(lc["inertia_force_kN"]):
            t.append(("inertia (slewing, braking)", "(" + ", ".join(
                num(x, 2) for x in lc["inertia_force_kN"]) + ") kN, the worse senses"))
    t.append(("reduced force F_o", "(" + ", ".join(num(x, 2) for x in res.reduced_force_kN)
              + ") kN"))
    t.append(("reduced moment M_o", "(" + ", ".join(num(x, 2)
                                                    for x in res.reduced_moment_kNm) + ") kNm"))
    if res.given_payload_kg is not None:
        verdict = "permitted" if res.permitted else f"NOT permitted (limited by {res.limited_by})"
        t.append(("loads evaluated with", f"payload {num(res.given_payload_kg)} kg + tool = "
                  f"{num(res.load_kg)} kg: {verdict}"))
    else:
        t.append(("loads evaluated with", f"the allowable total mass {num(res.mt_kg, 0)} kg"))
    loads = ", ".join(f"{k} {num(v, 1)}" for k, v in res.wheel_loads_kN.items())
    t.append((f"wheel loads ({res.support_model})", f"{loads} kN (compressive)"))
    limit = m.track.max_wheel_load_kN
    if limit is not None:
        worst = max(res.wheel_loads_kN.values())
        t.append(("wheel-load limit", f"{num(limit)} kN: " + (
            "within" if worst <= limit * (1 + 1e-12) else f"EXCEEDED ({num(worst, 1)} kN)")))
    if res.rail_response is not None:
        t.extend(rail_items(res.rail_response, res.track_limits or {}))
    if res.cant_mm or res.gradient_permille:
        across, along = res.track_force_kN
        t.append(("track", f"cant {num(res.cant_mm)} mm, gradient "
                  f"{num(res.gradient_permille)} ‰"))
        t.append(("force on the track, in its plane",
                  f"{num(across, 2)} kN across, {num(along, 2)} kN along; twist "
                  f"{num(res.reduced_moment_kNm[1], 2)} kNm"))
    print_items(t)


#: How the terminal names the track structure's limits, and their units.
TRACK_LIMIT_WORDS = {"max-rail-stress": "rail stress", "max-rail-seat-load": "rail-seat load",
                     "max-ballast-pressure": "ballast pressure"}
TRACK_LIMIT_UNITS = {"max-rail-stress": "MPa", "max-rail-seat-load": "kN",
                     "max-ballast-pressure": "kPa"}


def rail_items(response: dict[str, dict[str, float]],
               limits: dict[str, tuple[float, float | None]]) -> list[tuple[str, str]]:
    """The terminal's lines of the track's response: one per rail, and the limits given
    with whether the response is within them."""
    out = []
    for rail, name in (("plus_x", "+x (O11, O12)"), ("minus_x", "−x (O13, O14)")):
        r = response[rail]
        out.append((f"rail {name}",
                    f"deflection {num(r['deflection_mm'], 2)} mm, moment "
                    f"{num(r['moment_kNm'], 1)} kNm, stress foot "
                    f"{num(r['stress_foot_MPa'], 1)} / head {num(r['stress_head_MPa'], 1)} "
                    f"MPa, seat load {num(r['seat_load_kN'], 1)} kN, ballast "
                    f"{num(r['ballast_pressure_kPa'], 0)} kPa"))
    quantity = {"max-rail-stress": ("stress_foot_MPa", "stress_head_MPa"),
                "max-rail-seat-load": ("seat_load_kN",),
                "max-ballast-pressure": ("ballast_pressure_kPa",)}
    for name, (limit, _) in limits.items():
        worst = max(response[rail][q] for rail in response for q in quantity[name])
        out.append((f"{TRACK_LIMIT_WORDS[name]} limit", f"{num(limit)} "
                    f"{TRACK_LIMIT_UNITS[name]}: " + (
                        "within" if worst <= limit * (1 + 1e-9)
                        else f"EXCEEDED ({num(worst, 1)} {TRACK_LIMIT_UNITS[name]})")))
    return out


@click.command()
@MACHINE_ARG
@click.option("--slew", "slew_deg", default=0.0, show_default=True, type=ANGLE_DEG,
              help="Slew angle φ2, degrees.")
@click.option("--strokes", type=STROKES_MM, default=None,
              help="Cylinder lengths C3,C4,C5 in mm (default: mid-stroke).")
@click.option("--out", "out_path", default="machine.png", show_default=True,
              type=OutPath(dir_okay=False, path_type=Path),
              help="Picture to write, PNG, SVG or PDF by its suffix (.png, .svg, .pdf; "
                   "replaced in one step).")
@SUPPORT_OPT
@DUTY_OPT
@overrides_options
def draw(machine: str | None, slew_deg: float, strokes: tuple[float, float, float] | None,
         out_path: Path, support: str, duty: str | None, **options: Any) -> None:
    """Draw the machine: side view in the boom plane and plan of the wheels with their loads."""
    from railspectrum.field import nominal_strokes
    from railspectrum.render.drawing import draw_machine, drawing_format

    drawing_format(out_path, "--out")  # an unknown suffix is refused before any work
    m = load(machine, options)
    m = m.with_default_duty(check_duty(duty, m))  # the drawing rates for the default duty
    lengths = nominal_strokes(m) if strokes is None else check_strokes(strokes, m)
    draw_machine(m, slew_deg, lengths, out_path, support=support)  # type: ignore[arg-type]
    print_text(f"drew {m.name} at φ2 = {num(slew_deg)}°, strokes "
               f"{', '.join(f'{CYLINDER_NAMES[k]} {num(c)} mm' for k, c in enumerate(lengths))}: "
               f"{out_path}")
    if m.track.structure is not None:  # the drawing's loads: what the track feels
        from railspectrum.engine import evaluate_point

        res = evaluate_point(m, slew_deg, lengths, support=support)  # type: ignore[arg-type]
        assert res.rail_response is not None
        print_items(rail_items(res.rail_response, res.track_limits or {}))
