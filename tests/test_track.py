"""Canted track, gradients and the full slewing circle (gravity as a vector)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import reference as ref
import strategies as S
from conftest import RunCli
from hypothesis import given, settings
from hypothesis import strategies as st

from railspectrum.engine import Engine, evaluate_point
from railspectrum.gravity import STANDARD_GRAVITY, gravity_vector, level_gravity
from railspectrum.kinematics import MASS_LUMPS, arm_pose, lump_masses
from railspectrum.machine import MachineFileError, load_machine, with_overrides
from railspectrum.sweep import SweepSettings, run_sweep, stroke_grid

MACHINE = load_machine()
POSE = arm_pose(MACHINE, stroke_grid(MACHINE, 7))
A1, B1 = MACHINE.track.half_gauge_mm, MACHINE.track.half_wheelbase_mm
CORNERS = {"O11": (A1, B1), "O12": (A1, -B1), "O13": (-A1, B1), "O14": (-A1, -B1)}


def tilted(cant: float = 0.0, gradient: float = 0.0):  # type: ignore[no-untyped-def]
    return with_overrides(MACHINE, {"track.cant_mm": cant, "track.gradient_permille": gradient})


def test_gravity_vector_convention() -> None:
    g = gravity_vector(150.0, 0.0)
    assert g[0] < 0 and g[2] == 0  # pulls toward the low rail at −x
    assert np.linalg.norm(g) == pytest.approx(STANDARD_GRAVITY, rel=1e-15)
    assert -g[0] / STANDARD_GRAVITY == pytest.approx(0.1)  # 150 mm over 1500 mm
    g = gravity_vector(0.0, 20.0)
    assert g[0] == 0 and g[2] < 0  # rises toward +z, so gravity pulls toward −z
    assert math.atan2(-g[2], -g[1]) == pytest.approx(math.atan(0.020))
    assert np.array_equal(gravity_vector(0.0, 0.0), level_gravity())


def test_zero_cant_reproduces_level_exactly() -> None:
    level = Engine(MACHINE, POSE).evaluate(np.arange(0.0, 360.0, 15.0))
    zero = Engine(tilted(0.0, 0.0), POSE).evaluate(np.arange(0.0, 360.0, 15.0))
    for name in ("mts_kg", "mt_kg", "limited_by", "moment_nmm", "wheel_n"):
        assert np.array_equal(getattr(level, name), getattr(zero, name), equal_nan=True), name


@pytest.mark.parametrize(("cant", "gradient"), [(150.0, 0.0), (-120.0, 0.0), (0.0, 35.0),
                                                (160.0, -25.0)])
@pytest.mark.parametrize("support", ["no-tension", "linear"])
def test_equilibrium_with_tilted_gravity(cant: float, gradient: float, support: str) -> None:
    """Normal loads, the in-plane moments and the in-plane force all balance."""
    m = tilted(cant, gradient)
    engine = Engine(m, POSE, support=support)  # type: ignore[arg-type]
    b = engine.evaluate(np.arange(0.0, 360.0, 20.0))
    g = engine.gravity
    # Everything recomputed from the mass lumps, independently of the engine's algebra.
    masses = lump_masses(m)
    slew = np.radians(b.slew_deg)[:, None]
    first = np.zeros((3, *b.mt_kg.shape))
    for point, _ in MASS_LUMPS:
        u, v = POSE.u[point], POSE.v[point]
        first += masses[point] * np.stack([u * np.cos(slew), np.broadcast_to(v, first[1].shape),
                                           u * np.sin(slew)])
    first += m.undercarriage.mass_kg * np.asarray(m.undercarriage.com_mm)[:, None, None]
    ut, vt = POSE.u["load"], POSE.v["load"]
    first += b.mt_kg * np.stack([ut * np.cos(slew), np.broadcast_to(vt, first[1].shape),
                                 ut * np.sin(slew)])
    total = m.mass_kg + b.mt_kg
    weight = total[None] * g[:, None, None]  # N
    moment = np.cross(first, np.broadcast_to(g[:, None, None], first.shape), axis=0)  # N·mm
    np.testing.assert_allclose(b.moment_nmm, moment, rtol=1e-10, atol=1e-3)
    f = b.wheel_n
    xs = np.array([c[0] for c in CORNERS.values()])[:, None, None]
    zs = np.array([c[1] for c in CORNERS.values()])[:, None, None]
    # Normal force: Σ f = −W·j.
    np.testing.assert_allclose(f.sum(axis=0), -weight[1], rtol=1e-12)
    # Moments about x and z: the wheel reactions f·j at (x, 0, z) balance M_o.
    np.testing.assert_allclose((f * zs).sum(axis=0), moment[0], rtol=1e-9, atol=1e-3)
    np.testing.assert_allclose((f * xs).sum(axis=0), -moment[2], rtol=1e-9, atol=1e-3)
    # The in-plane force the track takes is the in-plane part of the weight.
    np.testing.assert_allclose(b.force_n[0], weight[0], rtol=1e-12)
    np.testing.assert_allclose(b.force_n[2], weight[2], rtol=1e-12)
    if support == "no-tension":
        assert np.nanmin(f) >= -1e-9


def test_mirror_symmetry_of_cant() -> None:
    """Cant +h at φ2 equals cant −h at 180° − φ2 with the two rails exchanged."""
    slews = np.arange(0.0, 360.0, 10.0)
    plus = Engine(tilted(140.0), POSE).evaluate(slews)
    minus = Engine(tilted(-140.0), POSE).evaluate(180.0 - slews)
    np.testing.assert_allclose(plus.mt_kg, minus.mt_kg, rtol=1e-9)
    assert np.array_equal(plus.limited_by, minus.limited_by)
    swap = [2, 3, 0, 1]  # O11 ↔ O13, O12 ↔ O14 (x → −x)
    np.testing.assert_allclose(plus.wheel_n, minus.wheel_n[swap], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(plus.force_n[0], -minus.force_n[0], rtol=1e-12)


def _tipping_moments(r: np.ndarray, mass: float, g: np.ndarray) -> dict[str, float]:
    """Moment of the weight m·g at r about each edge line of the support rectangle, N·mm.

    Positive tips the machine outward over that edge. Written from the edge's two corners.
    """
    # Right-hand rule: the axis along which a weight beyond the edge turns positively.
    edges = {"x+": ("O11", "O12"), "x-": ("O14", "O13"), "z+": ("O13", "O11"),
             "z-": ("O12", "O14")}
    out = {}
    for name, (p_name, q_name) in edges.items():  # from corner p to corner q
        p = np.array([CORNERS[p_name][0], 0.0, CORNERS[p_name][1]])
        q = np.array([CORNERS[q_name][0], 0.0, CORNERS[q_name][1]])
        axis = (q - p) / np.linalg.norm(q - p)  # oriented so that positive tips outward
        out[name] = float(np.dot(np.cross(r - p, mass * g), axis))
    return out


@settings(max_examples=40, deadline=None)
@given(cant=st.floats(-180, 180), gradient=st.floats(-40, 40),
       slew=st.floats(0, 360), k=st.integers(0, POSE.size - 1))
def test_tipping_moment_about_each_edge(cant: float, gradient: float, slew: float,
                                        k: int) -> None:
    """m_ts against an independent computation of the moments about each edge."""
    m = tilted(cant, gradient)
    strokes = POSE.strokes_mm[:, k]
    res = evaluate_point(m, slew, strokes)
    g = gravity_vector(cant, gradient)
    pose = arm_pose(m, strokes[:, None])
    phi = math.radians(slew)

    def at(u: float, v: float) -> np.ndarray:
        return np.array([u * math.cos(phi), v, u * math.sin(phi)])

    machine_moment = {e: 0.0 for e in ("x+", "x-", "z+", "z-")}
    for point, mass in lump_masses(m).items():
        for e, t in _tipping_moments(at(pose.u[point][0], pose.v[point][0]), mass, g).items():
            machine_moment[e] += t
    for e, t in _tipping_moments(np.asarray(m.undercarriage.com_mm, dtype=float),
                                 m.undercarriage.mass_kg, g).items():
        machine_moment[e] += t
    load = _tipping_moments(at(pose.u["load"][0], pose.v["load"][0]), 1.0, g)
    k_s = m.safety.stability_factor
    ratios = [-machine_moment[e] / (k_s * load[e]) for e in load if load[e] > 0]
    if any(v > 0 for v in machine_moment.values()):
        assert res.mts_kg == 0.0
    elif not ratios:
        assert res.mts_kg is None
    else:
        assert res.mts_kg == pytest.approx(min(ratios), rel=1e-9)


def test_capacity_over_the_low_rail_falls_as_cant_grows() -> None:
    """Boom over the −x rail (φ2 = 180°): raising the +x rail lowers capacity there."""
    slews = np.array([180.0])
    results = [Engine(tilted(c), POSE).evaluate(slews) for c in (0.0, 40.0, 80.0, 120.0, 160.0)]
    far = POSE.u["load"] > 4000.0  # well beyond the −x rail: stability governs
    mts = np.stack([r.mts_kg[0, far] for r in results])
    assert far.sum() > 20
    assert (np.diff(mts, axis=0) < 0).all()
    # ... and over the high rail it grows.
    high = [Engine(tilted(c), POSE).evaluate(np.array([0.0])).mts_kg[0, far]
            for c in (0.0, 80.0, 160.0)]
    assert (np.diff(np.stack(high), axis=0) > 0).all()


def test_full_circle_not_folded() -> None:
    """Level and symmetric: 360° − φ2 mirrors φ2; with cant it does not."""
    s = SweepSettings(slew_deg=tuple(float(x) for x in range(0, 360, 30)), per_cylinder=5)
    level = run_sweep(MACHINE, s).spectrum.to_pylist()
    by = {r["slew_deg"]: r for r in level}
    for phi in (30.0, 60.0, 120.0):
        a, b = by[phi], by[360.0 - phi]
        assert a["mt_min_kg"] == pytest.approx(b["mt_min_kg"], rel=1e-9)
        assert a["F11_max_kN"] == pytest.approx(b["F12_max_kN"], rel=1e-9)
    canted = {r["slew_deg"]: r for r in run_sweep(tilted(150.0), s).spectrum.to_pylist()}
    assert canted[0.0]["mt_min_kg"] > canted[180.0]["mt_min_kg"] * 1.1
    assert canted[0.0]["Ft_max_kN"] > 0


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--cant", "1500"], "railspectrum: error: built-in:default-22t (with command-line "
         "options): --cant (track.cant_mm): cant 1500 mm must be smaller than its base "
         "cant_base_mm = 1500 mm"),
        (["--gradient", "-200"], "railspectrum: error: built-in:default-22t (with command-line "
         "options): --gradient (track.gradient_permille): gradient -200 ‰ is steeper than any "
         "track (at most 150 ‰)"),
        (["--cant", "100", "--cant-base", "0"], "railspectrum: error: built-in:default-22t "
         "(with command-line options): --cant-base (track.cant_base_mm): must be > 0, got 0"),
    ],
)
def test_bad_track_values(args: list[str], expected: str, run_cli: RunCli) -> None:
    code, _, err = run_cli(["point", "--slew", "0", "--strokes", "1200,1500,2000", *args])
    assert code == 2
    assert err.splitlines() == [expected]


def test_bad_track_values_in_the_file() -> None:
    raw = MACHINE.model_dump(exclude_unset=True)
    raw["track"]["cant_mm"] = -1600.0
    from railspectrum.machine import validate_machine

    with pytest.raises(MachineFileError) as info:
        validate_machine(raw, "m.toml")
    assert info.value.lines() == ["m.toml: track.cant_mm: cant -1600 mm must be smaller than "
                                  "its base cant_base_mm = 1500 mm"]


def test_point_reports_the_track_force(run_cli: RunCli) -> None:
    import json

    code, out, _ = run_cli(["point", "--slew", "90", "--strokes", "1200,1500,2000", "--cant",
                            "150", "--gradient", "10", "--json"])
    doc = json.loads(out)
    assert code == 0
    weight = -doc["reduced_force_kN"][1]
    assert doc["track"] == {"cant_mm": 150.0, "gradient_permille": 10.0}
    assert doc["track_force_kN"]["across"] == pytest.approx(-0.1 * np.hypot(
        weight, 0) / math.sqrt(1 - 0.01 - (10 / math.hypot(1000, 10)) ** 2), rel=1e-9)
    assert doc["track_force_kN"]["along"] < 0


def test_chart_for_a_stated_cant() -> None:
    """Over the high rail (φ2 = 0°, cant > 0) capacity grows; over the side (the worse of
    the two) and all round it falls."""
    from railspectrum.chart import lift_chart

    heights, radii = [0.0, 1500.0], [4500.0, 6000.0]
    level = lift_chart(MACHINE, heights, radii, all_round_step_deg=10.0)
    canted = lift_chart(tilted(150.0), heights, radii, all_round_step_deg=10.0)
    names = [m.name for m in canted.modes]
    side, ring = 0, names.index("all round")
    high = names.index("over the +x side")
    stab = level.limit[side] == 0  # index into LIMITS: stability
    assert stab.any()
    assert (canted.mass_kg[high][stab] > level.mass_kg[side][stab]).all()
    assert (canted.mass_kg[side][stab] < level.mass_kg[side][stab]).all()
    assert (canted.mass_kg[ring] < level.mass_kg[ring]).all()


@settings(max_examples=30, deadline=None)
@given(machine=S.machines(), cant=st.floats(-170, 170), gradient=st.floats(-60, 60),
       seed=st.integers(0, 2**32 - 1))
def test_tilted_gravity_on_random_machines(machine, cant: float, gradient: float,  # type: ignore[no-untyped-def]
                                           seed: int) -> None:
    """Equilibrium and the tipping moments about each edge, for random machines on cant."""
    m = with_overrides(machine, {"track.cant_mm": cant, "track.gradient_permille": gradient})
    g = gravity_vector(cant, gradient)
    a1, b1 = m.track.half_gauge_mm, m.track.half_wheelbase_mm
    corners = {"O11": (a1, b1), "O12": (a1, -b1), "O13": (-a1, b1), "O14": (-a1, -b1)}
    rng = np.random.default_rng(seed)
    for slew, strokes in S.random_configurations(m, rng, 4):
        res = evaluate_point(m, slew, strokes)
        pose = arm_pose(m, np.asarray(strokes)[:, None])
        phi = math.radians(slew)
        ax = m.undercarriage.slew_joint_mm[0]

        def at(u: float, v: float, phi: float = phi, ax: float = ax) -> np.ndarray:
            return np.array([ax + u * math.cos(phi), v, u * math.sin(phi)])

        lumps = [(mass, at(pose.u[p][0], pose.v[p][0])) for p, mass in lump_masses(m).items()]
        lumps.append((m.undercarriage.mass_kg, np.asarray(m.undercarriage.com_mm, dtype=float)))
        load_point = at(pose.u["load"][0], pose.v["load"][0])
        # Tipping moments about each edge line, from its two corners (right-hand rule).
        edges = {"x+": ("O11", "O12"), "x-": ("O14", "O13"), "z+": ("O13", "O11"),
                 "z-": ("O12", "O14")}
        machine_t, load_t = {}, {}
        for e, (pn, qn) in edges.items():
            p_ = np.array([corners[pn][0], 0.0, corners[pn][1]])
            q_ = np.array([corners[qn][0], 0.0, corners[qn][1]])
            axis = (q_ - p_) / np.linalg.norm(q_ - p_)
            machine_t[e] = sum(float(np.dot(np.cross(r - p_, mass * g), axis))
                               for mass, r in lumps)
            load_t[e] = float(np.dot(np.cross(load_point - p_, g), axis))
        k_s = m.safety.stability_factor
        if any(t > 0 for t in machine_t.values()):
            assert res.mts_kg == 0.0
        else:
            ratios = [-machine_t[e] / (k_s * load_t[e]) for e in edges if load_t[e] > 0]
            if ratios:
                assert res.mts_kg == pytest.approx(min(ratios), rel=1e-9)
            else:
                assert res.mts_kg is None
        # Equilibrium at the allowable load: normal loads and the moments about x and z.
        total = sum(mass for mass, _ in lumps) + res.mt_kg
        first = sum(mass * r for mass, r in lumps) + res.mt_kg * load_point
        moment = np.cross(first, g) / 1e6  # kNm
        np.testing.assert_allclose(res.reduced_moment_kNm, moment, rtol=1e-9,
                                   atol=1e-9 * total * 9.81 * (a1 + b1) / 1e6)
        loads = res.wheel_loads_kN
        if all(math.isfinite(v) for v in loads.values()):
            w = -total * g[1] / 1e3
            assert sum(loads.values()) == pytest.approx(w, rel=1e-9)
            assert sum(loads[k] * corners[k][1] for k in loads) == pytest.approx(
                moment[0] * 1e3, rel=1e-7, abs=1e-6 * w * b1)
            assert sum(loads[k] * corners[k][0] for k in loads) == pytest.approx(
                -moment[2] * 1e3, rel=1e-7, abs=1e-6 * w * a1)
            assert min(loads.values()) >= -1e-9 * w
        assert res.track_force_kN == pytest.approx((total * g[0] / 1e3, total * g[2] / 1e3),
                                                   rel=1e-12)


@settings(max_examples=30, deadline=None)
@given(machine=S.machines(), cant=st.floats(-170, 170), gradient=st.floats(-60, 60),
       seed=st.integers(0, 2**32 - 1))
def test_hydraulic_limits_with_tilted_gravity(machine, cant: float,  # type: ignore[no-untyped-def]
                                              gradient: float, seed: int) -> None:
    """At m_ti the cylinder force equals its push or pull limit, with the joint torque of the
    tilted gravity computed in 3-D from the reference's geometry (eqs. 6-11)."""
    m = with_overrides(machine, {"track.cant_mm": cant, "track.gradient_permille": gradient})
    g = gravity_vector(cant, gradient)
    k_h = m.safety.hydraulic_factor
    rng = np.random.default_rng(seed)
    for slew, strokes in S.random_configurations(m, rng, 4):
        res = evaluate_point(m, slew, strokes)
        geo = ref.geometry(m, slew, strokes)
        for i, name in ((3, "C3"), (4, "C4"), (5, "C5")):
            mti = res.mti_kg[name]
            axis = geo.e[i]
            chain = sum(float(np.cross(p - geo.r[i], mass * g) @ axis)
                        for mass, p in ref.distal_lumps(m, geo, i))
            per_kg = float(np.cross(geo.r_load - geo.r[i], g) @ axis)
            lever = ref.lever_arm(geo, i)
            push, pull = ref.push_pull(m.cylinders[i - 3])
            empty = -chain / lever
            if mti is None:
                assert abs(per_kg) < 1e-9 * max(abs(chain), 1.0)
            elif mti == 0.0:
                assert not (-pull <= empty <= push) or empty == pytest.approx(
                    push if per_kg * lever < 0 else -pull, rel=1e-9)
            else:
                force = -(chain + k_h * mti * per_kg) / lever
                limit = push if abs(force - push) < abs(force + pull) else -pull
                assert force == pytest.approx(limit, rel=1e-9)
                assert -pull * (1 + 1e-9) <= empty <= push * (1 + 1e-9)


@pytest.mark.parametrize(("cant", "gradient"), [(0.0, 0.0), (150.0, -30.0)])
def test_stability_limit_function_matches_the_engine(cant: float, gradient: float) -> None:
    """The public edge-form function and the engine's split form give the same m_ts."""
    from railspectrum.stability import stability_limit

    m = tilted(cant, gradient)
    engine = Engine(m, POSE)
    slews = np.array([0.0, 37.0, 90.0, 200.0, 311.0])
    b = engine.evaluate(slews)
    rad = np.radians(slews)[:, None]
    first = np.stack([engine.G0[0] + engine.U * np.cos(rad),
                      np.broadcast_to(engine.G0[1] + engine.V, b.mt_kg.shape),
                      engine.G0[2] + engine.U * np.sin(rad)])
    load = np.stack([engine.axis_x + POSE.u["load"] * np.cos(rad),
                     np.broadcast_to(POSE.v["load"], b.mt_kg.shape),
                     POSE.u["load"] * np.sin(rad)])
    mts, edge = stability_limit(first, engine.mass, load, A1, B1, engine.gravity,
                                m.safety.stability_factor)
    np.testing.assert_allclose(mts, b.mts_kg, rtol=1e-10)
    assert set(np.unique(edge)) <= {-1, 0, 1, 2, 3}


def test_public_per_model_functions_match_the_engine() -> None:
    """support.reduced_force / reduced_moment / resultant_point and kinematics.to_absolute,
    composed by hand, give the engine's F_o, M_o and resultant (cant and gradient on)."""
    from railspectrum.kinematics import to_absolute
    from railspectrum.support import reduced_force, reduced_moment, resultant_point

    m = tilted(120.0, 25.0)
    engine = Engine(m, POSE)
    slews = np.array([15.0, 100.0, 260.0])
    b = engine.evaluate(slews)
    rad = np.radians(slews)[:, None]
    first = m.undercarriage.mass_kg * np.asarray(m.undercarriage.com_mm)[:, None, None]
    for point, mass in lump_masses(m).items():
        first = first + mass * np.stack(to_absolute(POSE.u[point], POSE.v[point], rad))
    first = first + b.mt_kg * np.stack(to_absolute(POSE.u["load"], POSE.v["load"], rad))
    force = reduced_force(m.mass_kg + b.mt_kg, engine.gravity)
    moment = reduced_moment(first, engine.gravity)
    np.testing.assert_allclose(force, b.force_n, rtol=1e-12)
    np.testing.assert_allclose(moment, b.moment_nmm, rtol=1e-9, atol=1e-3)
    res = evaluate_point(m, 100.0, POSE.strokes_mm[:, 7])
    w, ex, ez = resultant_point(np.asarray(res.reduced_force_kN) * 1e3,
                                np.asarray(res.reduced_moment_kNm) * 1e6)
    assert (float(ex), float(ez)) == pytest.approx(res.resultant_mm, rel=1e-12)
    assert float(w) == pytest.approx(sum(res.wheel_loads_kN.values()) * 1e3, rel=1e-12)
