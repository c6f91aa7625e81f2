"""railspectrum.hydraulics (and the cylinder forces of railspectrum.machine) against values
worked by hand: eq. (24) from Table 1, eqs. (17)–(19), (22), (23) at the pose of
tests/handpose.py.
"""

from __future__ import annotations

import math

import handpose as HP
import numpy as np
import pytest

from railspectrum.gravity import STANDARD_GRAVITY, gravity_vector
from railspectrum.hydraulics import JointStatics, cylinder_forces, joint_statics
from railspectrum.kinematics import arm_pose
from railspectrum.machine import Machine

G = STANDARD_GRAVITY
PI_4 = math.pi / 4

# Eq. (24), Table 1: bore/rod d1/d2 (mm), supply/return p1/p2 = 33/1 MPa, η = 0.96, count n.
#   push = π/4·[d1²·p1 − (d1² − d2²)·p2]·η·n
#   pull = π/4·[(d1² − d2²)·p1 − d1²·p2]·η·n      (printed: d_3l² in the last term; d_i1 meant)
# mm²·MPa = N.
# C3, 2 × 100/70: d1² = 10,000, d1² − d2² = 5100.
#   push = π/4·(330,000 − 5100)·0.96·2 = π·81,225·1.92 = π·155,952 = 489,937.7 N
#   pull = π/4·(168,300 − 10,000)·0.96·2 = π·39,575·1.92 = π·75,984 = 238,710.8 N
# C4, 180/90: d1² = 32,400, d1² − d2² = 24,300.
#   push = π/4·(1,069,200 − 24,300)·0.96 = π·250,776 = 787,836.0 N
#   pull = π/4·(801,900 − 32,400)·0.96 = π·184,680 = 580,189.3 N
# C5, 140/80: d1² = 19,600, d1² − d2² = 13,200.
#   push = π/4·(646,800 − 13,200)·0.96 = π·152,064 = 477,723.1 N
#   pull = π/4·(435,600 − 19,600)·0.96 = π·99,840 = 313,656.6 N
PUSH_N = (math.pi * 155_952.0, math.pi * 250_776.0, math.pi * 152_064.0)
PULL_N = (math.pi * 75_984.0, math.pi * 184_680.0, math.pi * 99_840.0)


def test_table_1_cylinders_are_the_machines(default_machine: Machine) -> None:
    # The numbers above are Table 1's: guard them against a changed machine file.
    got = [(c.count, c.bore_mm, c.rod_mm, c.supply_pressure_mpa, c.return_pressure_mpa,
            c.efficiency) for c in default_machine.cylinders]
    assert got == [(2, 100, 70, 33, 1, 0.96), (1, 180, 90, 33, 1, 0.96),
                   (1, 140, 80, 33, 1, 0.96)]


def test_push_and_pull_forces_of_eq_24(default_machine: Machine) -> None:
    push, pull = cylinder_forces(default_machine)
    assert push.shape == pull.shape == (3,)
    for k, cyl in enumerate(default_machine.cylinders):
        # Same arithmetic in another order: to a few ulp.
        assert cyl.push_force_n == pytest.approx(PUSH_N[k], rel=1e-12), cyl.name
        assert cyl.pull_force_n == pytest.approx(PULL_N[k], rel=1e-12), cyl.name
        assert push[k] == cyl.push_force_n and pull[k] == cyl.pull_force_n
    # The figures of default-machine.md, kN: 489.9/238.7, 787.8/580.2, 477.7/313.7.
    assert [round(x / 1e3, 1) for x in PUSH_N] == [489.9, 787.8, 477.7]
    assert [round(x / 1e3, 1) for x in PULL_N] == [238.7, 580.2, 313.7]


def test_pull_force_has_the_erratum_applied(default_machine: Machine) -> None:
    # As printed, with d_31² = 100² = 10,000 in place of d_41² = 32,400 for C4:
    #   π/4·(801,900 − 10,000)·0.96 = π·190,056 = 597,081 N, 16.9 kN more than the model's.
    printed_c4 = PI_4 * ((180**2 - 90**2) * 33 - 100**2 * 1) * 0.96
    assert printed_c4 == pytest.approx(math.pi * 190_056.0, rel=1e-12)
    c4 = default_machine.cylinders[1]
    assert c4.pull_force_n == pytest.approx(PULL_N[1], rel=1e-12)
    assert printed_c4 - c4.pull_force_n == pytest.approx(math.pi * 5376.0, rel=1e-9)
    # For C3 itself d_3l is d_31: the printed formula and the model agree.
    c3 = default_machine.cylinders[0]
    printed_c3 = PI_4 * ((100**2 - 70**2) * 33 - 100**2 * 1) * 0.96 * 2
    assert c3.pull_force_n == pytest.approx(printed_c3, rel=1e-12)


# --------------------------------------------------------------------------------------
# The joints at the hand pose


def _cross(a: tuple[float, float], b: tuple[float, float]) -> float:
    return a[0] * b[1] - a[1] * b[0]


def _hand_statics(joint: str) -> dict[str, float]:
    """su, sv, du, dv and the lever arm λ of a joint at the hand pose, by eqs. (13), (17)–(19).

    su = Σ m·(u − u_O), sv = Σ m·(v − v_O) over what the joint carries; (du, dv) the load
    point from the joint; λ = ((A − O) × (A − B))/|A − B|, the moment of a unit push
    (e_c from pin B to pin A) about the joint.
    """
    ou, ov = HP.POINTS[joint]
    i = joint[1]
    su = sum(HP.MASSES[p] * (HP.POINTS[p][0] - ou) for p in HP.DISTAL[joint])
    sv = sum(HP.MASSES[p] * (HP.POINTS[p][1] - ov) for p in HP.DISTAL[joint])
    lu, lv = HP.POINTS["load"]
    (au, av), (bu, bv) = HP.POINTS[f"A{i}"], HP.POINTS[f"B{i}"]
    lever = _cross((au - ou, av - ov), (au - bu, av - bv)) / math.hypot(au - bu, av - bv)
    return {"su": su, "sv": sv, "du": lu - ou, "dv": lv - ov, "lever": lever}


@pytest.fixture(scope="module")
def statics(default_machine: Machine) -> JointStatics:
    return joint_statics(default_machine, arm_pose(default_machine, HP.STROKES_MM))


def test_joint_statics_at_the_hand_pose(statics: JointStatics) -> None:
    # E.g. the arm joint O5 carries A5 (110 kg) and G5 (625 kg):
    #   su5 = 110·(249.5 + 13·√3) + 625·(−450 + 40·√3) = −208,027 kg·mm,
    #   du5 = 2200·cos(−120°) = −1100 mm, dv5 = 2200·sin(−120°) = −1100·√3 = −1905.3 mm.
    for k, joint in enumerate(("O3", "O4", "O5")):
        hand = _hand_statics(joint)
        for name in ("su", "sv", "du", "dv", "lever"):
            got = float(getattr(statics, name)[k, 0])
            # The package's points come through arccos (test_kinematics): 1e-12 of the
            # joint's size in mm, times the masses for the sums.
            assert got == pytest.approx(hand[name], rel=1e-11, abs=1e-6), (joint, name)
    assert float(statics.su[2, 0]) == pytest.approx(-208_026.9, abs=0.1)
    assert float(statics.du[2, 0]) == pytest.approx(-1100.0, rel=1e-12)
    np.testing.assert_allclose(statics.push[:, 0], PUSH_N, rtol=1e-12)
    np.testing.assert_allclose(statics.pull[:, 0], PULL_N, rtol=1e-12)
    assert statics.hydraulic_factor == HP.K_H


def _hand_limit(k: int) -> float:
    """m_ti at the hand pose on level track, by the moment balance about the joint (eq. 22).

    The force the cylinder needs with m at the load point is
        F(m) = g·(su + k_h·m·du)/λ        (push positive; gravity −g·j);
    it rises with m where du/λ > 0 and is then bounded by the push force:
        m = (F_push·λ/g − su)/(k_h·du);
    where du/λ < 0 it is bounded by the pull force, F(m) = −F_pull:
        m = (−F_pull·λ/g − su)/(k_h·du).
    """
    joint = ("O3", "O4", "O5")[k]
    h = _hand_statics(joint)
    limit = PUSH_N[k] if h["du"] / h["lever"] > 0 else -PULL_N[k]
    return (limit * h["lever"] / G - h["su"]) / (HP.K_H * h["du"])


def test_hydraulic_limits_at_the_hand_pose(statics: JointStatics) -> None:
    # O3: λ3 = +555.0 mm, du3 = 3091.6 mm, su3 = 8,471,554 kg·mm: push-limited,
    #   m_t3 = (489,937.7·555.01/9.80665 − 8,471,554)/(1.149425·3091.56) = 5419.0 kg.
    # O4: λ4 = +629.5, du4 = 1679.9: push-limited, m_t4 = 24,045 kg.
    # O5: λ5 = −499.6, du5 = −1100 (load behind the arm joint): push-limited again,
    #   m_t5 = (477,723.1·(−499.60)/9.80665 + 208,027)/(1.149425·(−1100)) = 19,084 kg.
    limits = statics.limits(0.0, -G)
    hand = [_hand_limit(k) for k in range(3)]
    np.testing.assert_allclose(limits[:, 0], hand, rtol=1e-11)
    assert [round(x) for x in hand] == [5419, 24045, 19084]
    # At m_ti the cylinder gives exactly its push force; with no load it gives g·su/λ.
    needed = statics.needed_force(limits[:, 0][:, None], 0.0, -G)
    np.testing.assert_allclose(needed[:, 0], PUSH_N, rtol=1e-12)
    empty = statics.needed_force(0.0, 0.0, -G)[:, 0]
    hand_empty = [G * h["su"] / h["lever"] for h in map(_hand_statics, ("O3", "O4", "O5"))]
    np.testing.assert_allclose(empty, hand_empty, rtol=1e-11)
    # The boom cylinders hold the empty chain with 149.7 kN of their 489.9 kN push.
    assert round(empty[0] / 1e3, 1) == 149.7


def test_chain_and_load_moments_on_level_and_tilted_track(statics: JointStatics) -> None:
    # τ_chain = g_v·su − g_u·sv and τ_load = g_v·du − g_u·dv (moments about the joint axis,
    # N·mm, with the in-plane gravity (g_u, g_v)); level: g_u = 0, g_v = −g.
    h = _hand_statics("O3")
    assert float(statics.chain_moment(0.0, -G)[0, 0]) == pytest.approx(-G * h["su"], rel=1e-11)
    assert float(statics.load_moment(0.0, -G)[0, 0]) == pytest.approx(-G * h["du"], rel=1e-11)
    # Canted 150 mm over 1500 mm at slew 0: the boom plane is the x-y plane, so the in-plane
    # gravity is (g_x, g_y) = (−0.1·g, −√0.99·g).
    g = gravity_vector(150.0)
    assert (g[0], g[1], g[2]) == pytest.approx((-0.1 * G, -math.sqrt(0.99) * G, 0.0),
                                               rel=1e-15)
    tau = float(statics.chain_moment(g[0], g[1])[0, 0])
    assert tau == pytest.approx(g[1] * h["su"] - g[0] * h["sv"], rel=1e-11)


def test_limits_at_the_edges_of_the_range() -> None:
    # A JointStatics built by hand, one joint, three positions, k_h = 1, g = 10 m/s² down:
    #   position 0: su = 1000 kg·mm, du = 2000 mm, λ = 500 mm: F(m) = 10·(1000 + 2000·m)/500
    #     = 20 + 40·m N; push 420 N → m = (420 − 20)/40 = 10 kg.
    #   position 1: the empty chain needs 10·(300,000)/500 = 6000 N > 420 N push: m = 0.
    #   position 2: the load point straight above or below the joint (du = 0): no limit.
    #   position 3: du < 0 (load behind): F falls with m to the pull −100 N:
    #     m = (−100 − 20)/(10·(−1000)/500) = 6 kg.
    js = JointStatics(
        su=np.array([[1000.0, 300_000.0, 1000.0, 1000.0]]), sv=np.zeros((1, 4)),
        du=np.array([[2000.0, 2000.0, 0.0, -1000.0]]), dv=np.full((1, 4), -500.0),
        lever=np.full((1, 4), 500.0), push=np.array([[420.0]]), pull=np.array([[100.0]]),
        hydraulic_factor=1.0)
    got = js.limits(0.0, -10.0)[0]
    assert got[0] == pytest.approx(10.0, rel=1e-15)
    assert got[1] == 0.0
    assert got[2] == math.inf
    assert got[3] == pytest.approx(6.0, rel=1e-15)
    np.testing.assert_allclose(js.needed_force(np.array([[10.0, 0.0, 5.0, 6.0]]), 0.0, -10.0)[0],
                               [420.0, 6000.0, 20.0, -100.0], rtol=1e-15)
    # k_h scales the load, not the chain: with k_h = 2 position 0 holds (420 − 20)/80 = 5 kg.
    js2 = JointStatics(js.su, js.sv, js.du, js.dv, js.lever, js.push, js.pull, 2.0)
    assert js2.limits(0.0, -10.0)[0, 0] == pytest.approx(5.0, rel=1e-15)
