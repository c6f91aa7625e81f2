"""railspectrum.kinematics against values worked by hand (eqs. 4–11, Table 1).

Joint angles from cylinder lengths by the law of cosines, the inverse and its mirror
branch, the chain's points at a pose worked out by hand (tests/handpose.py), the mass
lumps, and the angle wrap.
"""

from __future__ import annotations

import math

import handpose as HP
import numpy as np
import pytest

from railspectrum.kinematics import (
    MASS_LUMPS,
    arm_pose,
    cylinder_length,
    joint_angle,
    lump_masses,
    wrap_angle,
)
from railspectrum.machine import Cylinder, Machine

#: Points of the pose are compared to 1e-12 of their size, or 1e-9 mm near zero: the
#: package gets them through arccos of the cylinder triangles, the hand values do not.
POINT_REL, POINT_ABS = 1e-12, 1e-9


def _law_of_cosines(a: tuple[float, float], b: tuple[float, float], c: float,
                    assembly: int) -> float:
    """θ from a cylinder length: ψ = ±arccos((|a|² + |b|² − c²)/(2|a||b|)), θ = ψ − α + β,
    wrapped to (−π, π]."""
    ra, rb = math.hypot(*a), math.hypot(*b)
    psi = assembly * math.acos((ra * ra + rb * rb - c * c) / (2 * ra * rb))
    theta = psi - math.atan2(a[1], a[0]) + math.atan2(b[1], b[0])
    while theta > math.pi:
        theta -= 2 * math.pi
    while theta <= -math.pi:
        theta += 2 * math.pi
    return theta


def test_boom_cylinder_angle_range_by_the_law_of_cosines(default_machine: Machine) -> None:
    # C3: a3 = (950, −150), b3 = (200, −700) (estimates), assembly +1.
    #   |a3|² = 950² + 150² = 925,000;  |b3|² = 200² + 700² = 530,000.
    #   α = atan2(−150, 950) = −8.973°;  β = atan2(−700, 200) = −74.055°.
    # Retracted, c = 930: cos ψ = (925,000 + 530,000 − 864,900)/(2·√925,000·√530,000)
    #   = 590,100/1,400,357 = 0.42139, ψ = 65.077°, θ3 = 65.077 + 8.973 − 74.055 = −0.005°.
    # Extended, c = 1535: cos ψ = (1,455,000 − 2,356,225)/1,400,357 = −0.64357,
    #   ψ = 130.058°, θ3 = 130.058 + 8.973 − 74.055 = 64.976°.
    c3 = default_machine.cylinders[0]
    assert (c3.rod_pin_mm, c3.base_pin_mm, c3.assembly) == ([950, -150], [200, -700], 1)
    for length, expected_deg in ((930.0, -0.0045), (1535.0, 64.976)):
        hand = _law_of_cosines((950.0, -150.0), (200.0, -700.0), length, 1)
        got = float(joint_angle(c3, length))
        assert got == pytest.approx(hand, rel=1e-12, abs=1e-15)
        assert math.degrees(got) == pytest.approx(expected_deg, abs=5e-4)
    # default-machine.md: θ3 from 0° to 65°.
    assert [round(math.degrees(float(joint_angle(c3, x)))) for x in (930, 1535)] == [0, 65]


def test_every_stroke_range_is_the_documented_angle_range(default_machine: Machine) -> None:
    # default-machine.md: θ3 0…65°, θ4 −100…−30°, θ5 −155…−40° (C5 folds the arm in as it
    # extends: assembly −1).
    expected = ((0, 65), (-100, -30), (-40, -155))
    for cyl, (lo, hi) in zip(default_machine.cylinders, expected, strict=True):
        a = (float(cyl.rod_pin_mm[0]), float(cyl.rod_pin_mm[1]))
        b = (float(cyl.base_pin_mm[0]), float(cyl.base_pin_mm[1]))
        got = [float(joint_angle(cyl, x)) for x in (cyl.length_min_mm, cyl.length_max_mm)]
        hand = [_law_of_cosines(a, b, x, cyl.assembly)
                for x in (cyl.length_min_mm, cyl.length_max_mm)]
        assert got == pytest.approx(hand, rel=1e-12)
        assert [round(math.degrees(x)) for x in got] == [lo, hi], cyl.name


def _right_angle_cylinder(base: Cylinder, assembly: int) -> Cylinder:
    """Pins a = (300, 0) and b = (0, 400): a 3-4-5 triangle at c = 500."""
    return base.model_copy(update={"rod_pin_mm": [300.0, 0.0], "base_pin_mm": [0.0, 400.0],
                                   "assembly": assembly})


def test_mirror_branch_of_the_cylinder_triangle(default_machine: Machine) -> None:
    # |a| = 300, |b| = 400, α = 0, β = 90°. At c = 500: cos ψ = (300² + 400² − 500²)/(2·300·400)
    # = 0, so ψ = ±90°: assembly +1 gives θ = 90° − 0 + 90° = 180°, assembly −1 gives
    # θ = −90° + 90° = 0 (A on the x axis, B straight above O: a right angle at O).
    base = default_machine.cylinders[0]
    up = _right_angle_cylinder(base, 1)
    down = _right_angle_cylinder(base, -1)
    assert float(joint_angle(up, 500.0)) == pytest.approx(math.pi, rel=1e-15)
    assert float(joint_angle(down, 500.0)) == pytest.approx(0.0, abs=1e-15)
    # At ψ = ±120°: c² = 300² + 400² − 2·300·400·cos 120° = 250,000 + 120,000 = 370,000, and
    # θ = ±120° + 90°: 210°, wrapped to −150° (assembly +1), or −30° (assembly −1).
    c = math.sqrt(370_000.0)
    assert math.degrees(float(joint_angle(up, c))) == pytest.approx(-150.0, rel=1e-12)
    assert math.degrees(float(joint_angle(down, c))) == pytest.approx(-30.0, rel=1e-12)
    # Pins that cannot be that far apart (c > |a| + |b| = 700): NaN, not an angle.
    assert np.isnan(joint_angle(up, 700.5))
    # And back: the cylinder law gives the lengths again.
    assert float(cylinder_length(up, math.pi)) == pytest.approx(500.0, rel=1e-15)
    assert float(cylinder_length(down, math.radians(-30.0))) == pytest.approx(c, rel=1e-15)


def test_joint_angle_and_cylinder_length_are_inverse(default_machine: Machine) -> None:
    for cyl in default_machine.cylinders:
        lengths = np.linspace(cyl.length_min_mm, cyl.length_max_mm, 101)
        theta = joint_angle(cyl, lengths)
        assert np.all(np.isfinite(theta))
        np.testing.assert_allclose(cylinder_length(cyl, theta), lengths, rtol=1e-12)
        np.testing.assert_allclose(joint_angle(cyl, cylinder_length(cyl, theta)), theta,
                                   rtol=1e-9)


def test_cylinder_length_is_the_pin_distance_at_the_hand_pose(default_machine: Machine) -> None:
    # c_i = |A_i − B_i| with the pins worked out by hand, e.g.
    # c3 = |(645 + 475·√3 − 770, 2485 − 75·√3 − 1310)| = |(697.72, 1045.10)| = 1256.60 mm.
    assert HP.STROKES_MM[0] == pytest.approx(1256.6006, abs=1e-4)
    for cyl, theta, length in zip(default_machine.cylinders, HP.THETA_DEG, HP.STROKES_MM,
                                  strict=True):
        assert float(cylinder_length(cyl, math.radians(theta))) == pytest.approx(length,
                                                                                 rel=1e-12)
        assert math.degrees(float(joint_angle(cyl, length))) == pytest.approx(theta, rel=1e-12)


def test_arm_pose_is_the_hand_pose(default_machine: Machine) -> None:
    pose = arm_pose(default_machine, HP.STROKES_MM)
    assert pose.size == 1
    np.testing.assert_allclose(pose.strokes_mm[:, 0], HP.STROKES_MM, rtol=0)
    np.testing.assert_allclose(np.degrees(pose.theta_rad[:, 0]), HP.THETA_DEG, rtol=1e-12)
    np.testing.assert_allclose(np.degrees(pose.phi_rad[:, 0]), HP.PHI_DEG, rtol=1e-12)
    assert set(pose.u) == set(HP.POINTS)
    for name, (u, v) in HP.POINTS.items():
        assert float(pose.u[name][0]) == pytest.approx(u, rel=POINT_REL, abs=POINT_ABS), name
        assert float(pose.v[name][0]) == pytest.approx(v, rel=POINT_REL, abs=POINT_ABS), name
    # The arm tip: reach 570 + 2420·√3 − 1100 = 3661.56 mm, height 1220 − 1100·√3 = −685.26 mm
    # (below the rail head: digging beside the track).
    assert float(pose.u["O6"][0]) == pytest.approx(3661.5630, abs=1e-4)
    assert float(pose.v["O6"][0]) == pytest.approx(-685.2559, abs=1e-4)


def test_arm_pose_takes_many_positions_and_their_subset(default_machine: Machine) -> None:
    lows = [c.length_min_mm for c in default_machine.cylinders]
    strokes = np.array([HP.STROKES_MM, lows]).T  # shape (3, 2)
    pose = arm_pose(default_machine, strokes)
    assert pose.size == 2
    assert arm_pose(default_machine, strokes.T).size == 2  # (P, 3) is taken as well
    first = pose.subset(np.array([True, False]))
    for name, (u, v) in HP.POINTS.items():
        assert first.u[name].tolist() == [pose.u[name][0]]
        assert float(first.v[name][0]) == pytest.approx(v, rel=POINT_REL, abs=POINT_ABS)
        assert float(first.u[name][0]) == pytest.approx(u, rel=POINT_REL, abs=POINT_ABS)
    with pytest.raises(ValueError, match="shape"):
        arm_pose(default_machine, np.zeros((2, 2)))


def test_load_offset_lowers_the_load_point(default_machine: Machine) -> None:
    hanging = default_machine.model_copy(update={"tool": default_machine.tool.model_copy(
        update={"load_offset_mm": 500.0})})
    pose = arm_pose(hanging, HP.STROKES_MM)
    u6, v6 = HP.POINTS["O6"]
    assert float(pose.u["load"][0]) == pytest.approx(u6, rel=POINT_REL)
    assert float(pose.v["load"][0]) == pytest.approx(v6 - 500.0, rel=POINT_REL)


def test_lump_masses_from_table_1(default_machine: Machine) -> None:
    # Members at their centres (Table 1: m2 7800, m3 1000, m4 1500, m5 625 kg); each
    # cylinder half at each pin (estimates: C3 2 × 150, C4 300, C5 220 kg).
    assert lump_masses(default_machine) == HP.MASSES
    assert {p for p, _ in MASS_LUMPS} == set(HP.MASSES)
    # Slewing mass 7800 + 1000 + 1500 + 625 + 300 + 300 + 220 = 11,745 kg; with the
    # undercarriage (m1 = 9000) the machine is 20,745 kg, with the 200 kg hook 20,945 kg
    # ("about 22,000 kg", default-machine.md).
    assert sum(HP.MASSES.values()) == 11_745.0
    assert default_machine.slewing_mass_kg == 11_745.0
    assert default_machine.mass_kg == HP.MACHINE_KG == 20_745.0
    assert default_machine.mass_kg + default_machine.tool.mass_kg == 20_945.0
    # The lumps each joint carries (eqs. 17–19): member index ≥ the joint's.
    for i, joint in ((3, "O3"), (4, "O4"), (5, "O5")):
        assert {p for p, member in MASS_LUMPS if member >= i} == set(HP.DISTAL[joint])


def test_wrap_angle() -> None:
    pi = math.pi
    got = wrap_angle(np.array([0.0, pi, -pi, 3 * pi / 2, -3 * pi / 2, 5 * pi, 2 * pi]))
    np.testing.assert_allclose(got, [0.0, pi, pi, -pi / 2, pi / 2, pi, 0.0], rtol=1e-15,
                               atol=1e-15)
    assert np.all((got > -pi) & (got <= pi))
