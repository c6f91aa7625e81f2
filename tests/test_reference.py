"""The vectorised engine against the independent scalar reference (tests/reference.py).

Every quantity of a configuration — joint angles, arm tip, m_ts, m_t3…m_t5, m_t, the
governing limit, F_o, M_o and the wheel loads of both support models — must agree to
1e-9 relative, on random configurations of the three named machines (one with the
undercarriage's centre of mass off the slew axis, one with the slew axis off the track
centre) and of random valid machines; and so must every row of a sweep's positions table.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import reference as ref
import strategies as S
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from railspectrum.engine import LIMITS, Engine, evaluate_point
from railspectrum.kinematics import arm_pose
from railspectrum.machine import Machine
from railspectrum.support import SUPPORT_MODELS
from railspectrum.sweep import (
    POSITION_COLUMNS,
    TRACK_POSITION_COLUMNS,
    SweepSettings,
    first_of_direction,
    run_sweep,
)

REL = 1e-9
MACHINES = list(S.ALL_MACHINES)


def _size(machine: Machine) -> float:
    """A length of the machine's size, mm (scale for coordinates)."""
    return sum(link.length_mm for link in machine.links) + abs(
        machine.undercarriage.slew_joint_mm[0]) + machine.undercarriage.slew_joint_mm[1]


def _angle_error_deg(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


# --------------------------------------------------------------------------------------
# The reference itself


@pytest.mark.parametrize("name", MACHINES)
def test_reference_closes_the_cylinder_triangles(name: str) -> None:
    """The reference's joint angles reproduce the cylinder lengths, on the assembly's side."""
    machine = S.named(name)
    rng = np.random.default_rng(11)
    for slew, strokes in S.random_configurations(machine, rng, 40):
        geo = ref.geometry(machine, slew, strokes)
        for k, cyl in enumerate(machine.cylinders):
            i = k + 3
            assert geo.cylinder_length(i) == pytest.approx(strokes[k], rel=1e-12)
            turn = np.cross(geo.pin_b[i] - geo.r[i], geo.pin_a[i] - geo.r[i]) @ geo.e[i]
            assert np.sign(turn) == cyl.assembly
        # All of L2…L6 lie in the vertical plane through the slew axis at φ2.
        normal = geo.e[3]
        for p in (*geo.r.values(), geo.rt[2], geo.rt[3], geo.rt[4], geo.rt[5], geo.r_load,
                  *geo.pin_a.values(), *geo.pin_b.values()):
            assert abs((p - geo.r[2]) @ normal) < 1e-9 * _size(machine)


def test_reference_matrices_are_rotations_in_the_boom_plane() -> None:
    rng = np.random.default_rng(2)
    for phi2, phi in rng.uniform(-math.pi, math.pi, size=(20, 2)):
        for mat in (ref.a02(phi2), ref.a0i(phi, phi2)):
            assert np.allclose(mat @ mat.T, np.eye(3), atol=1e-14)
            assert np.linalg.det(mat) == pytest.approx(1.0)
        # model.md: a point (u, v) of the boom plane sits at (u·cos φ2, v, u·sin φ2).
        u = ref.a0i(phi, phi2) @ np.array([1.0, 0.0, 0.0])
        assert np.allclose(u, [math.cos(phi) * math.cos(phi2), math.sin(phi),
                               math.cos(phi) * math.sin(phi2)])
        assert np.allclose(ref.a02(phi2) @ np.array([1.0, 0, 0]),
                           [math.cos(phi2), 0, math.sin(phi2)])


# --------------------------------------------------------------------------------------
# One configuration: evaluate_point


def _compare_point(machine: Machine, slew: float, strokes: tuple[float, float, float],
                   support: str) -> None:
    r = ref.evaluate(machine, slew, strokes, support)
    e = evaluate_point(machine, slew, strokes, support=support)  # type: ignore[arg-type]
    where = f"{machine.name}, slew {slew!r}, strokes {strokes!r}, {support}"
    for k in range(3):
        assert _angle_error_deg(e.joint_angles_deg[k], r.theta_deg[k]) <= REL * 360, where
        assert -180.0 < e.joint_angles_deg[k] <= 180.0, where
    size = _size(machine)
    ref.assert_close(e.tip_reach_mm, r.tip_reach_mm, scale=size, what=f"reach: {where}")
    ref.assert_close(e.tip_height_mm, r.tip_height_mm, scale=size, what=f"height: {where}")
    ref.assert_close(e.load_point_mm, r.load_point_mm, scale=size, what=f"load point: {where}")
    mts = math.inf if e.mts_kg is None else e.mts_kg
    ref.assert_close(mts, r.mts_kg, scale=1.0, what=f"m_ts: {where}")
    mti = [math.inf if e.mti_kg[n] is None else e.mti_kg[n] for n in ("C3", "C4", "C5")]
    ref.assert_close(mti, r.mti_kg, scale=1.0, what=f"m_t3..5: {where}")
    ref.assert_close(e.mt_kg, r.mt_kg, scale=1.0, what=f"m_t: {where}")
    assert e.limited_by == r.limited_by, where
    tool = machine.tool.mass_kg
    if r.mt_kg > 0 and tool <= r.mt_kg * (1 + 1e-9):
        ref.assert_close(e.payload_kg, max(r.mt_kg - tool, 0.0), scale=1.0, what=where)
    elif e.payload_kg is not None:  # within the rounding of the tool's mass
        assert e.payload_kg == pytest.approx(0.0, abs=1e-9 * max(tool, 1.0)), where
    else:  # not permitted: the tool alone exceeds the rating, never a negative payload
        assert not e.tool_permitted, where
    weight = abs(r.force_n[1])
    ref.assert_close(np.array(e.reduced_force_kN) * 1e3, r.force_n, scale=weight,
                     what=f"F_o: {where}")
    ref.assert_close(np.array(e.reduced_moment_kNm) * 1e6, r.moment_nmm,
                     scale=float(np.linalg.norm(r.moment_nmm)), what=f"M_o: {where}")
    wheels = np.array([e.wheel_loads_kN[w] for w in ref.WHEEL_NAMES]) * 1e3
    ref.assert_close(wheels, r.wheels_n(support), scale=weight, what=f"wheels: {where}")
    assert e.support_model == support


@pytest.mark.parametrize("support", SUPPORT_MODELS)
@pytest.mark.parametrize("name", MACHINES)
def test_evaluate_point_matches_reference(name: str, support: str) -> None:
    machine = S.named(name)
    rng = np.random.default_rng(20240 + MACHINES.index(name))
    configs = S.random_configurations(machine, rng, 40)
    # The paper's own range, its ends and a few special angles.
    configs += [(slew, strokes) for slew in (0.0, 38.0, 90.0, -90.0, 180.0, 73.4)
                for _, strokes in configs[:2]]
    # The ends of the strokes.
    ends = [(c.length_min_mm, c.length_max_mm) for c in machine.cylinders]
    configs += [(30.0, s) for s in itertools.product(*ends)]
    for slew, strokes in configs:
        _compare_point(machine, slew, strokes, support)


@pytest.mark.slow
@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(machine=S.machines(), seed=st.integers(0, 2**32 - 1),
       support=st.sampled_from(SUPPORT_MODELS))
def test_random_machines_match_reference(machine: Machine, seed: int, support: str) -> None:
    rng = np.random.default_rng(seed)
    for slew, strokes in S.random_configurations(machine, rng, 6):
        _compare_point(machine, slew, strokes, support)


# --------------------------------------------------------------------------------------
# Many configurations at once: Engine.evaluate


def _compare_block(machine: Machine, support: str, rng: np.random.Generator,
                   positions: int = 25, slews: int = 9) -> None:
    strokes = np.array([[rng.uniform(c.length_min_mm, c.length_max_mm) for c in
                         machine.cylinders] for _ in range(positions)]).T
    slew_deg = rng.uniform(-180.0, 360.0, size=slews)
    pose = arm_pose(machine, strokes)
    engine = Engine(machine, pose, support=support)  # type: ignore[arg-type]
    block = engine.evaluate(slew_deg)
    size = _size(machine)
    for s, slew in enumerate(slew_deg):
        for p in range(positions):
            c = tuple(float(x) for x in strokes[:, p])
            r = ref.evaluate(machine, float(slew), c, support)  # type: ignore[arg-type]
            where = f"{machine.name}, slew {slew!r}, strokes {c!r}, {support}"
            for k in range(3):
                assert _angle_error_deg(math.degrees(pose.theta_rad[k, p]),
                                        r.theta_deg[k]) <= REL * 360, where
            ref.assert_close([pose.u["O6"][p], pose.v["O6"][p]],
                             [r.tip_reach_mm, r.tip_height_mm], scale=size, what=where)
            ref.assert_close(block.mts_kg[s, p], r.mts_kg, scale=1.0, what=f"m_ts {where}")
            ref.assert_close(block.mti_kg[:, s, p], r.mti_kg, scale=1.0, what=f"m_ti {where}")
            ref.assert_close(block.mt_kg[s, p], r.mt_kg, scale=1.0, what=f"m_t {where}")
            assert LIMITS[block.limited_by[s, p]] == r.limited_by, where
            weight = abs(r.force_n[1])
            ref.assert_close(block.force_n[:, s, p], r.force_n, scale=weight, what=where)
            ref.assert_close(block.moment_nmm[:, s, p], r.moment_nmm,
                             scale=float(np.linalg.norm(r.moment_nmm)), what=where)
            ref.assert_close(block.wheel_n[:, s, p], r.wheels_n(support), scale=weight,
                             what=f"wheels {where}")


@pytest.mark.parametrize("support", SUPPORT_MODELS)
@pytest.mark.parametrize("name", MACHINES)
def test_engine_block_matches_reference(name: str, support: str) -> None:
    _compare_block(S.named(name), support, np.random.default_rng(7 + MACHINES.index(name)))


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(machine=S.machines(), seed=st.integers(0, 2**32 - 1),
       support=st.sampled_from(SUPPORT_MODELS))
def test_engine_block_random_machines(machine: Machine, seed: int, support: str) -> None:
    _compare_block(machine, support, np.random.default_rng(seed), positions=8, slews=4)


# --------------------------------------------------------------------------------------
# A sweep's positions table


def _reference_rows(machine: Machine, slews: tuple[float, ...], n: int, support: str
                    ) -> list[dict[str, object]]:
    """The positions table the interfaces describe, computed by the reference."""
    axes = [np.linspace(c.length_min_mm, c.length_max_mm, n) for c in machine.cylinders]
    limit = machine.track.max_wheel_load_kN
    rows = []
    for slew in slews:
        for strokes in itertools.product(*axes):  # C5 fastest
            c = tuple(float(x) for x in strokes)
            geo = ref.geometry(machine, slew, c)  # type: ignore[arg-type]
            if not ref.in_working_field(machine, geo):
                continue
            r = ref.evaluate_geometry(machine, geo, support)
            mo = r.moment_nmm
            wheels = r.wheels_n(support) / 1e3
            rows.append({
                "slew_deg": slew, "c3_mm": c[0], "c4_mm": c[1], "c5_mm": c[2],
                "theta3_deg": r.theta_deg[0], "theta4_deg": r.theta_deg[1],
                "theta5_deg": r.theta_deg[2], "x6_mm": r.tip_reach_mm,
                "y6_mm": r.tip_height_mm,
                "mts_kg": None if math.isinf(r.mts_kg) else r.mts_kg,
                "mt3_kg": None if math.isinf(r.mti_kg[0]) else r.mti_kg[0],
                "mt4_kg": None if math.isinf(r.mti_kg[1]) else r.mti_kg[1],
                "mt5_kg": None if math.isinf(r.mti_kg[2]) else r.mti_kg[2],
                "mt_kg": r.mt_kg, "limited_by": r.limited_by,
                # NaN where the tool alone exceeds the rating: never a negative payload.
                "payload_kg": max(r.mt_kg - machine.tool.mass_kg, 0.0)
                if r.mt_kg > 0 and machine.tool.mass_kg <= r.mt_kg * (1 + 1e-12) else math.nan,
                "Fo_kN": float(np.linalg.norm(r.force_n)) / 1e3,
                "Mox_kNm": mo[0] / 1e6, "Moz_kNm": mo[2] / 1e6,
                "Mo_kNm": float(np.linalg.norm(mo)) / 1e6,
                "F11_kN": wheels[0], "F12_kN": wheels[1], "F13_kN": wheels[2],
                "F14_kN": wheels[3],
                # The compatible extensions (docs/interfaces.md), at the allowable load on
                # level track.
                "Fx_kN": r.force_n[0] / 1e3, "Fz_kN": r.force_n[2] / 1e3,
                "Moy_kNm": mo[1] / 1e6, "load_kg": r.mt_kg, "permitted": True,
                "wheel_max_kN": float(np.max(wheels)),
                # Within to the rounding: a rated mass of the limit puts a wheel on it.
                "within_wheel_limit": None if limit is None else bool(
                    max(wheels) <= limit * (1 + 1e-12)),
            })
    return rows


_SCALES = {"deg": 360.0, "kg": 1.0}

#: The columns of docs/interfaces.md, in order; extensions may follow them.
DOCUMENTED_COLUMNS = (
    "slew_deg", "c3_mm", "c4_mm", "c5_mm", "theta3_deg", "theta4_deg", "theta5_deg",
    "x6_mm", "y6_mm", "mts_kg", "mt3_kg", "mt4_kg", "mt5_kg", "mt_kg", "limited_by",
    "payload_kg", "Fo_kN", "Mox_kNm", "Moz_kNm", "Mo_kNm", "F11_kN", "F12_kN", "F13_kN",
    "F14_kN",
)


def _compare_table(machine: Machine, slews: tuple[float, ...], n: int, support: str,
                   require_rows: bool = True) -> None:
    settings = SweepSettings(slew_deg=slews, per_cylinder=n, support=support)  # type: ignore[arg-type]
    # Each direction once: an angle equal to an earlier one modulo 360° is left out.
    once = first_of_direction(slews)
    slews = tuple(a for a, keep in zip(slews, once, strict=True) if keep)
    expected = _reference_rows(machine, slews, n, support)
    if not expected and not require_rows:
        # No position in the working field: the sweep refuses rather than writing nothing.
        with pytest.raises(ValueError, match=r"none of the [0-9,]+ positions of the stroke grid"):
            run_sweep(machine, settings)
        return
    result = run_sweep(machine, settings)
    assert result.positions is not None
    table = result.positions
    track = () if machine.track.structure is None else TRACK_POSITION_COLUMNS
    assert tuple(table.column_names) == (*POSITION_COLUMNS, *track)
    assert POSITION_COLUMNS[:len(DOCUMENTED_COLUMNS)] == DOCUMENTED_COLUMNS
    assert table.num_rows == len(expected), "the working field keeps other positions"
    assert table.num_rows > 0 or not require_rows
    got = table.to_pylist()
    size = _size(machine)
    for row, want in zip(got, expected, strict=True):
        where = f"{machine.name}, {support}, row {want}"
        weight = want["Fo_kN"]
        for col, b in want.items():
            a = row[col]
            if col in ("limited_by", "permitted", "within_wheel_limit"):
                assert a == b, f"{col}: {where}"
            elif col.startswith("theta"):
                assert _angle_error_deg(a, b) <= REL * 360, f"{col}: {where}"  # type: ignore[arg-type]
            elif b is None:
                assert a is None, f"{col} should be empty (unlimited): {where}"
            else:
                assert a is not None, f"{col} is empty: {where}"
                unit = col.rsplit("_", 1)[1]
                if unit == "mm":
                    scale = size
                elif unit == "kN":
                    scale = weight
                elif unit == "kNm":
                    scale = want["Mo_kNm"]
                else:
                    scale = _SCALES[unit]
                ref.assert_close(a, b, scale=scale, what=f"{col}: {where}")  # type: ignore[arg-type]


@pytest.mark.parametrize("support", SUPPORT_MODELS)
@pytest.mark.parametrize("name", MACHINES)
def test_sweep_positions_match_reference(name: str, support: str) -> None:
    _compare_table(S.named(name), (0.0, 2.0, 38.0, 73.0, 90.0, -45.0, 200.0), 4, support)


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(machine=S.machines(), support=st.sampled_from(SUPPORT_MODELS),
       slews=st.lists(st.floats(-180.0, 360.0), min_size=1, max_size=3))
def test_sweep_positions_random_machines(machine: Machine, support: str,
                                         slews: list[float]) -> None:
    machine = S.variant(machine, **{"working_field.min_reach_mm": 0.0})
    _compare_table(machine, tuple(slews), 3, support, require_rows=False)


@pytest.mark.parametrize("name", MACHINES)
def test_sweep_spectrum_is_the_reduction_of_the_positions(name: str) -> None:
    """spectrum.csv: min and max per slew angle over the positions table."""
    machine = S.named(name)
    result = run_sweep(machine, SweepSettings(slew_deg=(0.0, 30.0, 90.0), per_cylinder=5))
    assert result.positions is not None
    pos = result.positions.to_pydict()
    spec = result.spectrum.to_pylist()
    assert [row["slew_deg"] for row in spec] == [0.0, 30.0, 90.0]
    for row in spec:
        idx = [k for k, s in enumerate(pos["slew_deg"]) if s == row["slew_deg"]]
        assert row["positions"] == len(idx) > 0
        for q, col in (("mt", "mt_kg"), ("Fo", "Fo_kN"), ("Mo", "Mo_kNm"),
                       ("Mox", "Mox_kNm"), ("Moz", "Moz_kNm"), ("F11", "F11_kN"),
                       ("F12", "F12_kN"), ("F13", "F13_kN"), ("F14", "F14_kN")):
            unit = col.split("_")[1]
            values = [pos[col][k] for k in idx if not math.isnan(pos[col][k])]
            if not values:
                assert math.isnan(row[f"{q}_min_{unit}"]), q
                continue
            assert row[f"{q}_min_{unit}"] == min(values), q
            assert row[f"{q}_max_{unit}"] == max(values), q
        gt = [pos["mt_kg"][k] * ref.G / 1e3 for k in idx]
        assert row["Gt_min_kN"] == pytest.approx(min(gt), rel=1e-12)
        assert row["Gt_max_kN"] == pytest.approx(max(gt), rel=1e-12)
