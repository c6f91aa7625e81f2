"""Load cases of a duty: hoisting, wind, slewing and braking (docs/model.md "Load cases").

Held against the static engine where a load case must reduce to it, against tilted gravity
(braking), against a dense search over wind directions (the closed-form worst direction),
and against an independent point-by-point sum of every force (tests/reference.py).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
import reference as ref

from railspectrum.engine import LIMITS, Engine, evaluate_point
from railspectrum.kinematics import arm_pose
from railspectrum.loadcase import LoadCase, horizontal_basis, largest_mass
from railspectrum.machine import Machine, load_machine, with_overrides

STATIC = {"hoist_factor": 1.0, "wind_speed_m_s": 0.0, "wind_direction_deg": None,
          "slew_speed_rpm": 0.0, "slew_acceleration_deg_s2": 0.0,
          "travel_deceleration_m_s2": 0.0}
WINDY = "carry in wind, braking"


def _with_duty(machine: Machine, **keys: Any) -> Machine:
    """The machine with ``keys`` set in every duty (as the command-line options do)."""
    return with_overrides(machine, {f"duties.{k}": v for k, v in keys.items()})


def _machine() -> Machine:
    """The built-in machine on cant with a wheel-load limit, every duty static."""
    m = load_machine()
    m = with_overrides(m, {"track.cant_mm": 60.0, "track.max_wheel_load_kN": 130.0,
                           "track.max_rail_stress_MPa": 90.0})
    entries = [e.model_copy(update=STATIC) for e in m.duty_entries or []]
    return m.model_copy(update={"duty_entries": entries})


def _pose(machine: Machine, n: int, seed: int) -> Any:
    rng = np.random.default_rng(seed)
    c = np.array([rng.uniform(cy.length_min_mm, cy.length_max_mm, n)
                  for cy in machine.cylinders])
    return c, arm_pose(machine, c)


def _rel(a: Any, b: Any) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert np.array_equal(np.isfinite(a), np.isfinite(b))
    both = np.isfinite(a)
    if not both.any():
        return 0.0
    # Relative to each value, or to the array's scale where a value is near zero (a wheel
    # about to lift: its load is a difference of large terms).
    scale = np.maximum(np.abs(b[both]), 1e-3 * np.max(np.abs(b[both])))
    return float(np.max(np.abs(a[both] - b[both]) / np.maximum(1.0, scale)))


def test_the_example_duty_has_a_load_case_and_the_others_none() -> None:
    m = load_machine()
    cases = {d.name: LoadCase.of(d, m).static for d in m.duties}
    assert cases == {"paper": True, "rail static, axle locked": True,
                     "rail lift-and-carry, axle free": True, WINDY: False}
    assert Engine(m, arm_pose(m, np.array([[1200.0], [1500.0], [2000.0]]))).load_case is None


@pytest.mark.parametrize("support", ["no-tension", "linear"])
@pytest.mark.parametrize("load", [None, 3000.0])
def test_the_load_case_kernel_at_zero_is_the_static_engine(support: str, load: float | None
                                                           ) -> None:
    """The load case's kernel, forced on a static duty, gives the static engine's
    results (every limit, the rated mass, its governing limit, M_o, F_o, wheel loads)."""
    m = _machine()
    _, pose = _pose(m, 150, 2)
    slews = np.arange(0.0, 360.0, 10.0)
    for duty in m.duties:
        plain = Engine(m, pose, duty=duty.name, support=support).evaluate(slews, load)  # type: ignore[arg-type]
        forced = Engine(_with_duty(m, hoist_factor=1.0 + 1e-300), pose, duty=duty.name,
                        support=support)  # type: ignore[arg-type]
        assert forced.load_case is None  # 1 + 1e-300 is 1: still static
        forced.load_case = LoadCase(load_area_m2_per_t=m.wind.load_area_m2_per_t)
        from railspectrum.loadcase import machine_loads
        from railspectrum.stability import support_edges
        forced._loads = machine_loads(m, pose)
        forced._basis = horizontal_basis(forced.gravity)
        forced._edges = support_edges(forced.a1, forced.b1, forced.free_axle)
        forced._windy = False
        b = forced.evaluate(slews, load)
        assert np.array_equal(plain.limited_by, b.limited_by), duty.name
        for name in ("mts_kg", "mti_kg", "mt_kg", "moment_nmm", "wheel_n", "force_n",
                     "wheel_lift_kg", "min_wheel_load_kg"):
            x, y = getattr(plain, name), getattr(b, name)
            if x is None:
                assert y is None
                continue
            assert _rel(y, x) < 1e-11, (duty.name, name)
        # The no-tension wheel-load limit ends at tipping, found by bisection in the static
        # kernel (to its tolerance) and in closed form here.
        assert _rel(b.max_wheel_load_kg, plain.max_wheel_load_kg) < 1e-8
        assert _rel(b.track_limits_kg[0], plain.track_limits_kg[0]) < 1e-8 or \
            support == "no-tension"  # with a wheel lifted: a bound, never above


def test_the_track_limits_of_a_load_case_are_never_above_the_static_ones() -> None:
    m = _machine()
    _, pose = _pose(m, 150, 3)
    slews = np.arange(0.0, 360.0, 10.0)
    plain = Engine(m, pose).evaluate(slews)
    forced = Engine(_with_duty(m, hoist_factor=1.0 + 1e-12), pose).evaluate(slews)
    lim = forced.track_limits_kg[0]
    assert np.all(lim <= plain.track_limits_kg[0] * (1 + 1e-9) + 1e-9)


def test_the_hoisting_factor_divides_every_limit_and_loads_phi_times_m() -> None:
    m = _machine()
    _, pose = _pose(m, 200, 4)
    slews = np.arange(0.0, 360.0, 15.0)
    hoisted = _with_duty(m, hoist_factor=1.25)
    for duty in m.duties:
        base = Engine(m, pose, duty=duty.name).evaluate(slews)
        b = Engine(hoisted, pose, duty=duty.name).evaluate(slews)
        positive = base.mt_kg > 0
        assert np.allclose(b.mt_kg[positive] * 1.25, base.mt_kg[positive], rtol=1e-12, atol=0)
        assert np.array_equal(b.limited_by[positive], base.limited_by[positive])
        # At a given load m the wheel loads are the static ones at φ_h·m.
        at = Engine(hoisted, pose, duty=duty.name).evaluate(slews, 2000.0)
        static = Engine(m, pose, duty=duty.name).evaluate(slews, 2500.0)
        assert _rel(at.wheel_n, static.wheel_n) < 1e-11
        assert _rel(at.force_n, static.force_n) < 1e-12


def test_braking_is_the_worse_of_the_two_tilted_gravities() -> None:
    m = _machine()
    _, pose = _pose(m, 200, 5)
    slews = np.arange(0.0, 360.0, 15.0)
    a = 0.8
    braked = _with_duty(m, travel_deceleration_m_s2=a)
    g = Engine(m, pose).gravity
    for duty in m.duties:
        b = Engine(braked, pose, duty=duty.name).evaluate(slews)
        tilts = [Engine(m, pose, gravity=g + s * a * np.array([0.0, 0.0, 1.0]),
                        duty=duty.name).evaluate(slews) for s in (1.0, -1.0)]
        worse = np.minimum(tilts[0].limits_kg, tilts[1].limits_kg)
        assert _rel(b.limits_kg[:6], worse[:6]) < 1e-11, duty.name
        assert _rel(b.mt_kg, np.minimum(tilts[0].mt_kg, tilts[1].mt_kg)) < 1e-11


def _windy_machine() -> Machine:
    m = _machine()
    return m.model_copy(update={
        "undercarriage": m.undercarriage.model_copy(update={"wind_area_m2": 9.0,
                                                            "wind_centre_mm": [100, 900, 300]}),
        "platform": m.platform.model_copy(update={"wind_area_m2": 7.0,
                                                  "wind_centre_mm": [-400, 1100]}),
        "links": [link.model_copy(update={"wind_area_m2": area})
                  for link, area in zip(m.links, (1.3, 2.3, 1.2), strict=True)]})


CASE = {"wind_speed_m_s": 25.0, "slew_speed_rpm": 3.0, "slew_acceleration_deg_s2": 15.0,
        "travel_deceleration_m_s2": 0.8, "hoist_factor": 1.15}


def test_the_worst_wind_direction_is_never_beaten_by_a_dense_search() -> None:
    m = _windy_machine()
    _, pose = _pose(m, 40, 6)
    slews = np.arange(0.0, 360.0, 30.0)
    for duty in m.duties:
        worst = Engine(_with_duty(m, **CASE), pose, duty=duty.name).evaluate(slews)
        dense = np.full(worst.limits_kg.shape, np.inf)
        for psi in np.arange(0.0, 360.0, 1.0):
            fixed = _with_duty(m, **CASE, wind_direction_deg=float(psi))
            dense = np.minimum(dense, Engine(fixed, pose, duty=duty.name).evaluate(slews)
                               .limits_kg)
        both = np.isfinite(worst.limits_kg) & (dense > 0)
        assert np.array_equal(np.isfinite(worst.limits_kg), np.isfinite(dense))
        gap = (dense[both] - worst.limits_kg[both]) / dense[both]
        assert gap.min() > -1e-12, duty.name      # no direction is worse than the worst
        assert gap.max() < 1e-3, duty.name        # and a 1° search comes close to it
        # At its governing direction, the fixed-direction engine gives the same rating.
        s, p = np.unravel_index(np.argmax(np.where(worst.mt_kg > 0, worst.mt_kg, 0)),
                                worst.mt_kg.shape)
        psi = float(worst.wind_direction_deg[s, p])
        fixed = _with_duty(m, **CASE, wind_direction_deg=psi)
        at = Engine(fixed, pose, duty=duty.name).evaluate(slews)
        assert at.mt_kg[s, p] == pytest.approx(worst.mt_kg[s, p], rel=1e-9)


def test_wind_along_a_symmetric_boom_plane_gives_symmetric_results() -> None:
    """Level track, the machine's mirror z → −z: the slew angles φ2 and −φ2 with the wind
    toward ψ and −ψ give mirrored wheel loads and equal ratings."""
    m = _windy_machine()
    m = with_overrides(m, {"track.cant_mm": 0.0})
    m = m.model_copy(update={"undercarriage": m.undercarriage.model_copy(
        update={"wind_centre_mm": [100, 900, 0]})})
    _, pose = _pose(m, 60, 7)
    # One sense only (no braking, no slew acceleration): the governing case is unique.
    case = {k: v for k, v in CASE.items()
            if k not in ("slew_acceleration_deg_s2", "travel_deceleration_m_s2")}
    for psi in (0.0, 30.0):
        a = Engine(_with_duty(m, **case, wind_direction_deg=psi), pose).evaluate([25.0], 3000.)
        b = Engine(_with_duty(m, **case, wind_direction_deg=-psi), pose).evaluate([-25.0],
                                                                                  3000.)
        assert _rel(a.limits_kg, b.limits_kg) < 1e-10
        assert _rel(a.wheel_n[[1, 0, 3, 2]], b.wheel_n) < 1e-10
    worst = Engine(_with_duty(m, **case), pose).evaluate([25.0, -25.0])
    assert _rel(worst.mt_kg[0], worst.mt_kg[1]) < 1e-10


def test_largest_mass_against_a_dense_search_on_random_conditions() -> None:
    rng = np.random.default_rng(8)
    n = 2000
    c0 = rng.uniform(0.0, 10.0, n)
    c1 = rng.uniform(-2.0, 0.5, n)
    d0 = (rng.normal(0, 2, n), rng.normal(0, 2, n))
    d1 = (rng.normal(0, 0.5, n), rng.normal(0, 0.5, n))
    m, ux, uy = largest_mass(c0, c1, d0, d1)
    psi = np.radians(np.arange(0.0, 360.0, 0.05))[:, None]
    c, s = np.cos(psi), np.sin(psi)
    a0 = c0 + d0[0] * c + d0[1] * s
    a1 = c1 + d1[0] * c + d1[1] * s
    with np.errstate(divide="ignore", invalid="ignore"):
        each = np.where(a0 < 0, 0.0, np.where(a1 < 0, -a0 / a1, np.inf))
    dense = each.min(axis=0)
    fin = np.isfinite(dense)
    assert np.array_equal(np.isfinite(m), fin)
    assert np.all(m[fin] <= dense[fin] * (1 + 1e-12) + 1e-12)
    # A 0.05° search is close where the worst direction is not sharp (c0 near |d0|).
    assert np.all(m[fin] >= dense[fin] * (1 - 1e-5) - 1e-5)
    # At m* the condition holds with equality in the returned direction.
    at = np.isfinite(m) & (m > 0)
    m_, x_, y_ = m[at], ux[at], uy[at]
    val = (c0[at] + c1[at] * m_ + (d0[0][at] + d1[0][at] * m_) * x_
           + (d0[1][at] + d1[1][at] * m_) * y_)
    assert np.max(np.abs(val)) < 1e-9


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_every_force_against_the_point_by_point_reference(seed: int) -> None:
    """F_o and M_o of the engine with every load case are those of the reference's sum of
    each force at its point (for one of the four senses, in the governing direction); the
    wheel loads balance them; each cylinder's limit makes its force reach push or pull."""
    m = _windy_machine()
    strokes, pose = _pose(m, 6, seed)
    slews = np.array([17.0, 133.0, 251.0])
    lcm = _with_duty(m, **CASE)
    load = 1500.0
    engine = Engine(lcm, pose)
    b = engine.evaluate(slews, load + 0.0)
    lc = engine.load_case
    assert lc is not None
    h1, h2 = horizontal_basis(engine.gravity)
    for s, slew in enumerate(slews):
        for p in range(pose.size):
            geo = ref.geometry(m, float(slew), tuple(strokes[:, p]))
            psi = math.radians(float(b.wind_direction_deg[s, p]))
            d = math.cos(psi) * h1 + math.sin(psi) * h2
            best = math.inf
            for brake in (1.0, -1.0):
                for turn in (1.0, -1.0):
                    forces = ref.load_case_point_forces(
                        m, geo, load, engine.gravity, hoist=lc.hoist_factor,
                        wind_pa=lc.pressure_pa, wind_dir=d, omega=lc.omega_rad_s,
                        alpha=turn * lc.alpha_rad_s2, decel=brake * lc.travel_deceleration_m_s2)
                    f, mo = ref.resultant(forces)
                    err = max(np.max(np.abs(f - b.force_n[:, s, p])) / np.max(np.abs(f)),
                              np.max(np.abs(mo - b.moment_nmm[:, s, p])) / np.max(np.abs(mo)))
                    best = min(best, err)
            assert best < 1e-9, (slew, p, best)
            wheels = b.wheel_n[:, s, p]
            if np.all(np.isfinite(wheels)):
                assert wheels.sum() == pytest.approx(-b.force_n[1, s, p], rel=1e-12)


def test_each_cylinder_limit_reaches_push_or_pull_in_the_reference() -> None:
    m = _windy_machine()
    strokes, pose = _pose(m, 5, 14)
    lcm = _with_duty(m, **CASE)
    engine = Engine(lcm, pose)
    lc = engine.load_case
    assert lc is not None
    slews = np.array([40.0, 200.0])
    b = engine.evaluate(slews)
    h1, h2 = horizontal_basis(engine.gravity)
    k_h = lcm.duty().hydraulic_factor
    for s, slew in enumerate(slews):
        for p in range(pose.size):
            geo = ref.geometry(m, float(slew), tuple(strokes[:, p]))
            for k in range(3):
                mass = float(b.mti_kg[k, s, p])
                if not (math.isfinite(mass) and mass > 0):
                    continue
                push, pull = ref.push_pull(m.cylinders[k])
                worst = 0.0
                for psi in np.radians(np.arange(0.0, 360.0, 0.5)):
                    d = math.cos(psi) * h1 + math.sin(psi) * h2
                    for brake in (1.0, -1.0):
                        for turn in (1.0, -1.0):
                            forces = ref.load_case_point_forces(
                                m, geo, mass, engine.gravity, hoist=lc.hoist_factor,
                                wind_pa=lc.pressure_pa, wind_dir=d, omega=lc.omega_rad_s,
                                alpha=turn * lc.alpha_rad_s2,
                                decel=brake * lc.travel_deceleration_m_s2)
                            tau = ref.joint_moment(forces, geo, k + 3, k_h)
                            force = -tau / ref.lever_arm(geo, k + 3)
                            worst = max(worst, force / push, -force / pull)
                assert worst == pytest.approx(1.0, abs=1e-4), (slew, p, k)
                assert worst < 1.0 + 1e-9


def test_point_json_says_the_load_case() -> None:
    m = load_machine()
    res = evaluate_point(m, 38.0, (1200.0, 1500.0, 2000.0), duty=WINDY)
    doc = res.to_json_dict()
    lc = doc["load_case"]
    assert lc["hoist_factor"] == 1.10 and lc["wind_speed_m_s"] == 15.0
    assert lc["wind_pressure_Pa"] == pytest.approx(0.5 * 1.25 * 15.0 ** 2)
    assert doc["duty_factors"]["wind_direction_deg"] is None  # the duty's: the worst
    assert isinstance(lc["wind_direction_deg"], float)
    # The wind's size: q·(machine's areas + a·m) with m the rated total mass.
    area = 8.0 + 7.0 + 1.3 + 2.3 + 1.2 + 1.2 * res.mt_kg / 1000.0
    assert np.linalg.norm(lc["wind_force_kN"]) * 1e3 == pytest.approx(lc["wind_pressure_Pa"] * area)
    assert doc["limited_by"] in LIMITS
    static = evaluate_point(m, 38.0, (1200.0, 1500.0, 2000.0), duty="paper").to_json_dict()
    assert "load_case" not in static
    assert set(static["duty_factors"]) == {"stability_factor", "wheel_lift_factor",
                                           "hydraulic_factor", "min_wheel_load_kN"}


def test_positions_say_the_governing_wind_direction(tmp_path: Any) -> None:
    import pyarrow.parquet as pq

    from railspectrum import cli

    out = tmp_path / "run"
    assert cli.main(["run", "--no-figures", "--quiet", "--positions", "27", "--out",
                     str(out), "--duty", WINDY]) == 0
    table = pq.read_table(out / "positions.parquet")
    assert table.schema.names[-1] == "wind_direction_deg"
    way = table.column("wind_direction_deg").to_numpy()
    assert np.all((way > -180.0 - 1e-9) & (way <= 180.0 + 1e-9))
    static = tmp_path / "static"
    assert cli.main(["run", "--no-figures", "--quiet", "--positions", "27", "--out",
                     str(static)]) == 0
    assert "wind_direction_deg" not in pq.read_table(static / "positions.parquet").schema.names


@pytest.mark.parametrize(("args", "line"), [
    (["--wind-speed", "150"], "--wind-speed (duties.wind_speed_m_s): 150 m/s is outside the "
                              "plausible range 0…100 m/s"),
    (["--hoist-factor", "0.5"], "--hoist-factor (duties.hoist_factor): must be ≥ 1, got 0.5"),
])
def test_a_bad_load_case_option_is_one_line(run_cli: Any, args: list[str], line: str) -> None:
    code, out, err = run_cli(["point", "--slew", "38", "--strokes", "1200,1500,2000", *args])
    assert code == 2 and out == ""
    assert err == ("railspectrum: error: built-in:default-22t (with command-line options): "
                   f"{line}\n")
