"""Machines for the tests: three fixed, named ones and hypothesis strategies for random
valid machines.

Every machine is built as the dictionary a TOML machine file would give and validated with
:func:`railspectrum.machine.validate_machine`, so a strategy that produced an invalid
machine would fail loudly rather than test nothing.

Cylinders are specified by their pins and the range of the angle ψ from the joint's
direction to pin B to its direction to pin A (model.md "Kinematics"): with ψ kept well
inside (0°, 180°) or (−180°, 0°), the stroke stays strictly away from both dead centres,
the pins can reach both ends, and ``assembly`` is the sign of ψ.
"""

from __future__ import annotations

import copy
import math
from typing import Any

import numpy as np
from hypothesis import strategies as st

from railspectrum.machine import Machine, load_machine, validate_machine

#: Smallest distance of ψ from a dead centre (0° or 180°) in the random machines, degrees.
PSI_MARGIN_DEG = 12.0


# --------------------------------------------------------------------------------------
# Building blocks


def cylinder_from_psi(*, name: str, count: int, bore: float, rod: float, mass: float,
                      base_pin: tuple[float, float], rod_pin: tuple[float, float],
                      psi_deg: tuple[float, float], efficiency: float = 0.96,
                      supply: float = 33.0, ret: float = 1.0) -> dict[str, Any]:
    """A ``[[cylinders]]`` table whose stroke spans ψ (degrees, same sign, not 0 or ±180)."""
    lo, hi = sorted(psi_deg)
    if not (0 < lo < hi < 180 or -180 < lo < hi < 0):
        raise ValueError(f"psi range {psi_deg} crosses a dead centre")
    ra = math.hypot(*rod_pin)
    rb = math.hypot(*base_pin)

    def length(psi: float) -> float:
        return math.sqrt(ra * ra + rb * rb - 2 * ra * rb * math.cos(math.radians(psi)))

    lengths = sorted((length(lo), length(hi)))
    return {
        "name": name, "count": count, "bore_mm": float(bore), "rod_mm": float(rod),
        "mass_kg": float(mass), "base_pin_mm": [float(x) for x in base_pin],
        "rod_pin_mm": [float(x) for x in rod_pin],
        "length_min_mm": lengths[0], "length_max_mm": lengths[1],
        "assembly": 1 if lo > 0 else -1, "efficiency": float(efficiency),
        "supply_pressure_mpa": float(supply), "return_pressure_mpa": float(ret),
    }


def cylinder_from_theta(*, base_pin: tuple[float, float], rod_pin: tuple[float, float],
                        theta_deg: tuple[float, float], **kw: Any) -> dict[str, Any]:
    """A ``[[cylinders]]`` table whose stroke spans the joint angles θ (degrees)."""
    alpha = math.degrees(math.atan2(rod_pin[1], rod_pin[0]))
    beta = math.degrees(math.atan2(base_pin[1], base_pin[0]))
    lo = theta_deg[0] + alpha - beta
    lo = lo - 360.0 * math.floor((lo + 180.0) / 360.0)  # wrap to [−180, 180)
    hi = lo + (theta_deg[1] - theta_deg[0])
    return cylinder_from_psi(base_pin=base_pin, rod_pin=rod_pin, psi_deg=(lo, hi), **kw)


def machine_dict(machine: Machine) -> dict[str, Any]:
    """A machine back as the dictionary of its file (for variants)."""
    return machine.model_dump(exclude_none=True)


def variant(machine: Machine, **changes: Any) -> Machine:
    """A copy of ``machine`` with dotted keys changed, e.g.
    ``variant(m, **{"safety.stability_factor": 1.0, "cylinders[1].supply_pressure_mpa": 9e3})``.
    """
    raw = copy.deepcopy(machine_dict(machine))
    for key, value in changes.items():
        node: Any = raw
        parts = key.split(".")
        for part in parts[:-1]:
            name, _, index = part.partition("[")
            node = node.setdefault(name, {})
            if index:
                node = node[int(index.rstrip("]")) - 1]
        node[parts[-1]] = value
    return validate_machine(raw, f"<variant of {machine.name}>")


def with_all_cylinders(machine: Machine, **values: Any) -> Machine:
    """A copy with the same keys set on all three cylinders."""
    changes = {f"cylinders[{k}].{key}": v for k in (1, 2, 3) for key, v in values.items()}
    return variant(machine, **changes)


# --------------------------------------------------------------------------------------
# Fixed machines


def default_machine() -> Machine:
    """The built-in 22 t machine of the paper's Table 1 (default-machine.md)."""
    return load_machine()


def compact_offaxis_dict() -> dict[str, Any]:
    raw: dict[str, Any] = {
        "name": "compact 15 t, undercarriage off the slew axis (test machine)",
        "track": {"half_gauge_mm": 717.0, "half_wheelbase_mm": 1800.0},
        "safety": {"stability_factor": 1.25, "hydraulic_factor": 1.15},
        "undercarriage": {"mass_kg": 6500.0, "com_mm": [120.0, 550.0, 350.0],
                          "slew_joint_mm": [0.0, 1050.0]},
        "platform": {"mass_kg": 5200.0, "com_mm": [-750.0, 550.0],
                     "boom_joint_mm": [450.0, 700.0]},
        "links": [
            {"name": "lower boom", "length_mm": 1500.0, "mass_kg": 700.0,
             "com_mm": [700.0, 80.0]},
            {"name": "upper boom", "length_mm": 2600.0, "mass_kg": 900.0,
             "com_mm": [1200.0, 120.0]},
            {"name": "arm", "length_mm": 1800.0, "mass_kg": 400.0, "com_mm": [700.0, 40.0]},
        ],
        "cylinders": [
            cylinder_from_theta(name="boom", count=1, bore=120, rod=70, mass=110,
                                base_pin=(150, -600), rod_pin=(800, -120),
                                theta_deg=(5, 70), supply=30, ret=0.5, efficiency=0.95),
            cylinder_from_theta(name="upper boom", count=1, bore=130, rod=80, mass=150,
                                base_pin=(-1000, 250), rod_pin=(500, -300),
                                theta_deg=(-110, -25), supply=30, ret=0.5, efficiency=0.95),
            cylinder_from_theta(name="arm", count=1, bore=110, rod=70, mass=120,
                                base_pin=(-1700, 500), rod_pin=(-400, 40),
                                theta_deg=(-150, -35), supply=30, ret=0.5, efficiency=0.95),
        ],
        "tool": {"name": "grab", "mass_kg": 450.0, "load_offset_mm": 600.0},
        "working_field": {"min_reach_mm": 1000.0},
    }
    return raw


def compact_offaxis_machine() -> Machine:
    """A smaller machine on a short wheelbase whose undercarriage's centre of mass is off
    the slew axis (x = 120, z = 350 mm); slew axis through the origin; a grab hanging
    600 mm below the arm tip."""
    return validate_machine(compact_offaxis_dict(), "<compact-offaxis>")


def long_reach_dict() -> dict[str, Any]:
    raw: dict[str, Any] = {
        "name": "long reach 27 t, slew axis off the origin (test machine)",
        "track": {"half_gauge_mm": 760.0, "half_wheelbase_mm": 2600.0,
                  "max_wheel_load_kN": 110.0},
        "safety": {"stability_factor": 1.5, "hydraulic_factor": 1.3},
        "undercarriage": {"mass_kg": 12000.0, "com_mm": [-200.0, 700.0, 0.0],
                          "slew_joint_mm": [-200.0, 1250.0]},
        "platform": {"mass_kg": 9500.0, "com_mm": [-1200.0, 650.0],
                     "boom_joint_mm": [600.0, 950.0]},
        "links": [
            {"name": "lower boom", "length_mm": 2000.0, "mass_kg": 1300.0,
             "com_mm": [1000.0, 120.0]},
            {"name": "upper boom", "length_mm": 3800.0, "mass_kg": 1900.0,
             "com_mm": [1800.0, 180.0]},
            {"name": "arm", "length_mm": 2800.0, "mass_kg": 800.0, "com_mm": [1200.0, 90.0]},
        ],
        "cylinders": [
            cylinder_from_theta(name="boom cylinders", count=2, bore=110, rod=75, mass=180,
                                base_pin=(250, -800), rod_pin=(1100, -180),
                                theta_deg=(-10, 70), supply=35, ret=1.5, efficiency=0.94),
            cylinder_from_theta(name="upper boom", count=1, bore=200, rod=110, mass=380,
                                base_pin=(-1500, 350), rod_pin=(700, -450),
                                theta_deg=(-95, -20), supply=35, ret=1.5, efficiency=0.94),
            cylinder_from_theta(name="arm", count=1, bore=150, rod=90, mass=260,
                                base_pin=(-2300, 700), rod_pin=(-550, 30),
                                theta_deg=(-160, -35), supply=35, ret=1.5, efficiency=0.94),
        ],
        "tool": {"name": "hook", "mass_kg": 250.0, "load_offset_mm": 0.0},
        "working_field": {"min_reach_mm": 1800.0, "max_reach_mm": 9000.0,
                          "min_height_mm": -4000.0},
    }
    return raw


def long_reach_machine() -> Machine:
    """A heavier, longer machine whose slew axis is 200 mm off the track centre (x = −200)
    with the undercarriage's centre of mass on that axis (so symmetric about z = 0), two
    boom cylinders, reach and height limits on the working field and a wheel-load limit."""
    return validate_machine(long_reach_dict(), "<long-reach>")


def fragile_machine() -> Machine:
    """The default machine with its counterweight moved forward (platform centre of mass
    700 mm ahead of the slew axis), so that the empty machine tips over the near rail at
    long transverse reach (m_ts = 0, no static wheel loads), and with its boom cylinders on
    12 MPa, too weak to hold the empty chain in some poses (m_t3 = 0): the zero limits and
    their ties."""
    return variant(default_machine(), **{
        "name": "fragile 22 t: counterweight forward, weak boom cylinders (test machine)",
        "platform.com_mm": [700.0, 600.0],
        "cylinders[1].supply_pressure_mpa": 12.0,
    })


NAMED_MACHINES = {
    "default": default_machine,
    "compact-offaxis": compact_offaxis_machine,
    "long-reach": long_reach_machine,
}

#: Machines that cannot work everywhere, for the paths of the zero limits.
EDGE_CASE_MACHINES = {"fragile": fragile_machine}
ALL_MACHINES = {**NAMED_MACHINES, **EDGE_CASE_MACHINES}


def named(name: str) -> Machine:
    """The fixed machine called ``name`` in :data:`ALL_MACHINES`, built afresh."""
    return ALL_MACHINES[name]()


# --------------------------------------------------------------------------------------
# Random machines


def _f(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(min_value=lo, max_value=hi, allow_nan=False, allow_infinity=False)


@st.composite
def cylinder_dicts(draw: st.DrawFn, name: str) -> dict[str, Any]:
    """A random valid ``[[cylinders]]`` table."""
    bore = draw(_f(80.0, 250.0))
    rod = bore * draw(_f(0.35, 0.75))
    ra = draw(_f(250.0, 1500.0))
    rb = draw(_f(250.0, 2500.0))
    alpha = draw(_f(-179.0, 180.0))
    beta = draw(_f(-179.0, 180.0))
    lo = draw(_f(PSI_MARGIN_DEG, 180.0 - PSI_MARGIN_DEG - 15.0))
    hi = draw(_f(lo + 15.0, 180.0 - PSI_MARGIN_DEG))
    sign = draw(st.sampled_from((1, -1)))
    supply = draw(_f(20.0, 40.0))
    return cylinder_from_psi(
        name=name, count=draw(st.integers(1, 2)), bore=bore, rod=rod,
        mass=draw(_f(0.0, 400.0)),
        base_pin=(rb * math.cos(math.radians(beta)), rb * math.sin(math.radians(beta))),
        rod_pin=(ra * math.cos(math.radians(alpha)), ra * math.sin(math.radians(alpha))),
        psi_deg=(sign * lo, sign * hi), efficiency=draw(_f(0.8, 1.0)), supply=supply,
        ret=draw(_f(0.0, 0.08)) * supply)


@st.composite
def machine_dicts(draw: st.DrawFn, *, com_on_axis: bool | None = None,
                  axis_at_origin: bool | None = None,
                  symmetric: bool | None = None) -> dict[str, Any]:
    """A random machine file as a dictionary.

    ``com_on_axis``: the undercarriage's centre of mass on the slew axis; ``axis_at_origin``:
    the slew axis through the centre of the support rectangle; ``symmetric``: the
    undercarriage's centre of mass at z = 0 (the machine is symmetric about the x axis).
    ``None`` draws each.
    """
    if axis_at_origin is None:
        axis_at_origin = draw(st.booleans())
    if com_on_axis is None:
        com_on_axis = draw(st.booleans())
    if symmetric is None:
        symmetric = com_on_axis or draw(st.booleans())
    axis_x = 0.0 if axis_at_origin else draw(_f(-600.0, 600.0))
    if com_on_axis:
        com = [axis_x, draw(_f(200.0, 1000.0)), 0.0]
    else:
        com = [axis_x + draw(_f(-400.0, 400.0)), draw(_f(200.0, 1000.0)),
               0.0 if symmetric else draw(_f(-400.0, 400.0))]
    links = []
    for name in ("lower boom", "upper boom", "arm"):
        length = draw(_f(800.0, 4000.0))
        links.append({"name": name, "length_mm": length, "mass_kg": draw(_f(50.0, 3000.0)),
                      "com_mm": [length * draw(_f(0.1, 0.9)), draw(_f(-250.0, 300.0))]})
    raw: dict[str, Any] = {
        "name": "random test machine",
        "track": {"half_gauge_mm": draw(_f(500.0, 1200.0)),
                  "half_wheelbase_mm": draw(_f(1200.0, 3500.0))},
        "safety": {"stability_factor": draw(_f(1.0, 2.0)),
                   "hydraulic_factor": draw(_f(1.0, 1.5))},
        "undercarriage": {"mass_kg": draw(_f(3000.0, 15000.0)), "com_mm": com,
                          "slew_joint_mm": [axis_x, draw(_f(700.0, 1600.0))]},
        "platform": {"mass_kg": draw(_f(2000.0, 12000.0)),
                     "com_mm": [draw(_f(-1500.0, 300.0)), draw(_f(200.0, 1000.0))],
                     "boom_joint_mm": [draw(_f(0.0, 800.0)), draw(_f(300.0, 1200.0))]},
        "links": links,
        "cylinders": [draw(cylinder_dicts(name)) for name in ("C3", "C4", "C5")],
        "tool": {"name": "tool", "mass_kg": draw(_f(0.0, 600.0)),
                 "load_offset_mm": draw(st.one_of(st.just(0.0), _f(0.0, 1500.0)))},
    }
    if draw(st.booleans()):
        raw["working_field"] = {"min_reach_mm": draw(_f(0.0, 1500.0))}
    return raw


def machines(**kw: bool | None) -> st.SearchStrategy[Machine]:
    """Random valid machines (keywords as :func:`machine_dicts`)."""
    return machine_dicts(**kw).map(lambda raw: validate_machine(raw, "<random machine>"))


def random_configurations(machine: Machine, rng: np.random.Generator, n: int,
                          slew_deg: tuple[float, float] = (-180.0, 360.0)
                          ) -> list[tuple[float, tuple[float, float, float]]]:
    """n random (slew angle, strokes) pairs, strokes uniform within each cylinder's range."""
    out = []
    for _ in range(n):
        slew = float(rng.uniform(*slew_deg))
        strokes = tuple(float(rng.uniform(c.length_min_mm, c.length_max_mm))
                        for c in machine.cylinders)
        out.append((slew, strokes))
    return out  # type: ignore[return-value]


# --------------------------------------------------------------------------------------
# Duties (issue 8)

#: Duties for the tests, by the axle state: every limit of issue 8 present.
TEST_DUTIES: list[dict[str, Any]] = [
    {"name": "locked, all limits", "axle": "locked", "stability_factor": 1.25,
     "wheel_lift_factor": 1.1, "hydraulic_factor": 1.2, "min_wheel_load_kN": 8.0},
    {"name": "free, all limits", "axle": "free", "stability_factor": 1.4,
     "wheel_lift_factor": 1.6, "hydraulic_factor": 1.1, "min_wheel_load_kN": 5.0},
    {"name": "free, k_s only", "axle": "free", "stability_factor": 1.5},
]


def with_duties(machine: Machine, oscillating_axle: str = "front",
                duties: list[dict[str, Any]] | None = None) -> Machine:
    """``machine`` with an oscillating axle and ``duties`` (default :data:`TEST_DUTIES`)."""
    raw = copy.deepcopy(machine_dict(machine))
    raw["track"]["oscillating_axle"] = oscillating_axle
    raw["duties"] = copy.deepcopy(TEST_DUTIES if duties is None else duties)
    raw.pop("estimated_keys", None)
    return validate_machine(raw, f"<{machine.name} with duties>")


@st.composite
def duty_machine_dicts(draw: st.DrawFn, **kw: bool | None) -> dict[str, Any]:
    """A random machine file (:func:`machine_dicts`) with an oscillating axle and a locked
    and a free duty, each with random factors and optional limits."""
    raw = draw(machine_dicts(**kw))
    raw["track"]["oscillating_axle"] = draw(st.sampled_from(("front", "rear")))
    duties = []
    for axle in ("locked", "free"):
        duty: dict[str, Any] = {"name": axle, "axle": axle,
                                "stability_factor": draw(_f(1.0, 2.0)),
                                "hydraulic_factor": draw(_f(1.0, 1.5))}
        if draw(st.booleans()):
            duty["wheel_lift_factor"] = draw(_f(1.0, 2.0))
        if draw(st.booleans()):
            duty["min_wheel_load_kN"] = draw(_f(0.0, 40.0))
        duties.append(duty)
    raw["duties"] = duties
    return raw


def duty_machines(**kw: bool | None) -> st.SearchStrategy[Machine]:
    """Random valid machines with duties (keywords as :func:`machine_dicts`)."""
    return duty_machine_dicts(**kw).map(lambda raw: validate_machine(raw, "<random machine>"))
