"""railspectrum.stability against values worked by hand (eqs. 12, 16, 20, 21; Table 1).

The switch angle of eq. (12) and the point S, the edge vectors, and the stability limit
m_ts at the pose of tests/handpose.py over the side, over the end, over both, on canted
track, in the paper's own projection form.
"""

from __future__ import annotations

import math

import handpose as HP
import numpy as np
import pytest

from railspectrum.gravity import STANDARD_GRAVITY, gravity_vector
from railspectrum.stability import (
    EDGES,
    edge_vectors,
    penetration_point,
    stability_limit,
    stability_limit_projection,
)

G = STANDARD_GRAVITY
LEVEL = np.array([0.0, -G, 0.0])
A1, B1 = HP.A1, HP.B1
#: Same arithmetic as the package, in another order (a few ulp).
REL = 1e-12


# --------------------------------------------------------------------------------------
# Eq. (12): the point S


def test_switch_angle_of_eq_12_is_arctan_b1_over_a1() -> None:
    # The ray at φ2 meets x = a1 at z = a1·tan φ2, on the edge while a1·tan φ2 ≤ b1, i.e.
    # φ2 ≤ arctan(b1/a1) = arctan(2400/717) = 73.37° (the printed arctan(a1/b1) is 16.63°).
    switch = math.atan2(B1, A1)
    assert round(math.degrees(switch), 1) == 73.4
    assert round(math.degrees(math.atan2(A1, B1)), 1) == 16.6
    below, above = switch - 1e-9, switch + 1e-9
    s = penetration_point(np.array([below, above]), A1, B1)
    # Below the switch S is on the rail x = a1, above it on the wheel line z = b1 ...
    assert s[0, 0] == A1 and s[2, 1] == B1
    # ... and both are the corner (717, 2400) there: S does not jump.
    np.testing.assert_allclose(s[[0, 2]], [[A1, A1], [B1, B1]], rtol=1e-8)


@pytest.mark.parametrize(("slew_deg", "expected"), [
    (0.0, (717.0, 0.0, 0.0)),
    # 30°: (a1, a1·tan 30°) = (717, 717/√3) = (717, 413.96).
    (30.0, (717.0, 0.0, 717.0 / math.sqrt(3.0))),
    # 45°: (717, 717).
    (45.0, (717.0, 0.0, 717.0)),
    # 80° > 73.4°: (b1/tan 80°, b1) = (2400·0.17633, 2400) = (423.18, 2400).
    (80.0, (2400.0 / math.tan(math.radians(80.0)), 0.0, 2400.0)),
    # 90°: (0, 0, b1) (b1/tan 90° is 1.5e-13 mm in floating point).
    (90.0, (0.0, 0.0, 2400.0)),
])
def test_penetration_point(slew_deg: float, expected: tuple[float, float, float]) -> None:
    got = penetration_point(np.array(math.radians(slew_deg)), A1, B1)
    assert got.shape == (3,)
    assert tuple(got) == pytest.approx(expected, rel=REL, abs=1e-9)


def test_penetration_point_with_the_printed_switch_would_jump() -> None:
    # With the printed switch arctan(a1/b1) = 16.63°, at 17° S would already be on z = b1:
    # |r_s| = b1/sin 17° = 8209 mm, against a1/cos 17° = 750 mm just below. The model keeps
    # S on the rail: |r_s| = 717/cos 17° = 749.8 mm.
    s = penetration_point(np.array(math.radians(17.0)), A1, B1)
    assert float(np.hypot(s[0], s[2])) == pytest.approx(A1 / math.cos(math.radians(17.0)),
                                                        rel=REL)
    assert B1 / math.sin(math.radians(17.0)) > 8000.0


# --------------------------------------------------------------------------------------
# The edges


def test_edge_vectors_on_level_track() -> None:
    # Edge x = +a1: axis ê = j × i = −k, w = g × ê = (0, −g, 0) × (0, 0, −1) = (g, 0, 0),
    # c = (a1, 0, 0)·w = g·a1; tipping moment m·(r·w − c) = g·m·(x − a1). Likewise
    # x = −a1: w = (−g, 0, 0), c = g·a1; z = +b1: w = (0, 0, g), c = g·b1; z = −b1:
    # w = (0, 0, −g), c = g·b1.
    w, c = edge_vectors(A1, B1, LEVEL)
    assert EDGES == ("x+", "x-", "z+", "z-")
    np.testing.assert_array_equal(w, [[G, 0, 0], [-G, 0, 0], [0, 0, G], [0, 0, -G]])
    np.testing.assert_array_equal(c, [G * A1, G * A1, G * B1, G * B1])


def test_edge_vectors_on_canted_track() -> None:
    # Cant 150 mm over 1500 mm: g = (−0.1·g, −√0.99·g, 0). About x = +a1:
    # w = (g_x, g_y, 0) × (0, 0, −1) = (−g_y, g_x, 0), c = −g_y·a1: a mass high up tips
    # less over the high rail, m·(|g_y|·(x − a1) + g_x·y).
    g = gravity_vector(150.0)
    w, c = edge_vectors(A1, B1, g)
    gy = math.sqrt(0.99) * G
    np.testing.assert_allclose(w[0], [gy, -0.1 * G, 0.0], rtol=1e-15)
    assert c[0] == pytest.approx(gy * A1, rel=1e-15)


# --------------------------------------------------------------------------------------
# m_ts at the hand pose


def _moment(slew_deg: float) -> np.ndarray:
    return np.array(HP.machine_first_moment(slew_deg))


def _load(slew_deg: float) -> np.ndarray:
    return np.array(HP.load_point(slew_deg))


def _limit(slew_deg: float, gravity: np.ndarray = LEVEL) -> tuple[float, int]:
    mts, edge = stability_limit(_moment(slew_deg), HP.MACHINE_KG, _load(slew_deg), A1, B1,
                                gravity, HP.K_S)
    assert mts.shape == edge.shape == ()
    return float(mts), int(edge)


def test_stability_limit_over_the_side() -> None:
    # Slew 0: the load point is at x_t = 570 + 2420·√3 − 1100 = 3661.56 mm, beyond the rail at
    # a1 = 717; only that edge can tip. The machine's first moment Σ m·x = Σ m·u (the
    # undercarriage is on the slew axis) = 3,730,204 kg·mm: its centre of mass is 179.8 mm
    # toward the load. On level track
    #   m_ts = (M·a1 − Σ m·x) / (k_s·(x_t − a1))
    #        = (20,745·717 − 3,730,204) / (1.333333·(3661.56 − 717))
    #        = 11,143,961 / 3926.08 = 2838.4 kg.
    su, _ = HP.slewing_first_moment()
    assert su == pytest.approx(3_730_203.7, abs=0.1)
    x_t = HP.POINTS["load"][0]
    hand = (HP.MACHINE_KG * A1 - su) / (HP.K_S * (x_t - A1))
    mts, edge = _limit(0.0)
    assert mts == pytest.approx(hand, rel=REL)
    assert round(hand, 1) == 2838.4
    assert EDGES[edge] == "x+"
    # Over the other rail (slew 180°), by the symmetry of the machine: the same value.
    mts, edge = _limit(180.0)
    assert mts == pytest.approx(hand, rel=1e-11)
    assert EDGES[edge] == "x-"


def test_stability_limit_over_the_end() -> None:
    # Slew 90°: z_t = 3661.56 > b1 = 2400, only the wheel line z = b1 can tip:
    #   m_ts = (M·b1 − Σ m·z) / (k_s·(z_t − b1)) = (49,788,000 − 3,730,204)/(1.333333·1261.56)
    #        = 27,381 kg: ten times more over the end than over the side.
    su, _ = HP.slewing_first_moment()
    z_t = HP.POINTS["load"][0]
    hand = (HP.MACHINE_KG * B1 - su) / (HP.K_S * (z_t - B1))
    mts, edge = _limit(90.0)
    assert mts == pytest.approx(hand, rel=REL)
    assert round(hand) == 27_381
    assert EDGES[edge] == "z+"


def test_stability_limit_beyond_two_edges_takes_the_smaller() -> None:
    # Slew 60°: x_t = u·cos 60° = 1830.8 > a1 and z_t = u·sin 60° = 3171.0 > b1.
    #   x = a1: (M·a1 − Σm·u·cos 60°)/(k_s·(x_t − a1)) = 13,009,063/1485.1 = 8760 kg
    #   z = b1: (M·b1 − Σm·u·sin 60°)/(k_s·(z_t − b1)) = 46,557,547/1028.0 = 45,289 kg
    su, _ = HP.slewing_first_moment()
    u = HP.POINTS["load"][0]
    cos, sin = 0.5, math.sqrt(3.0) / 2
    over_x = (HP.MACHINE_KG * A1 - su * cos) / (HP.K_S * (u * cos - A1))
    over_z = (HP.MACHINE_KG * B1 - su * sin) / (HP.K_S * (u * sin - B1))
    assert (round(over_x), round(over_z)) == (8760, 45_289)
    mts, edge = _limit(60.0)
    # cos 60° and sin 60° of the package come from radians(60): a few ulp from 1/2, √3/2.
    assert mts == pytest.approx(over_x, rel=1e-11)
    assert EDGES[edge] == "x+"


def test_stability_limit_inside_the_rectangle_and_when_the_machine_tips() -> None:
    # A load point inside the support rectangle cannot tip the machine: unlimited.
    mts, edge = stability_limit(_moment(0.0), HP.MACHINE_KG, np.array([500.0, 0.0, 1000.0]),
                                A1, B1, LEVEL, HP.K_S)
    assert float(mts) == math.inf and int(edge) == -1
    # An empty machine whose centre of mass is beyond the rail (800 mm > 717 mm) tips: 0.
    tipping = np.array([HP.MACHINE_KG * 800.0, 0.0, 0.0])
    mts, _ = stability_limit(tipping, HP.MACHINE_KG, _load(0.0), A1, B1, LEVEL, HP.K_S)
    assert float(mts) == 0.0
    # Many load points at once: the shape follows the points.
    loads = np.stack([_load(0.0), _load(90.0), np.array([0.0, 0.0, 0.0])], axis=1)
    mts, edge = stability_limit(_moment(0.0)[:, None], HP.MACHINE_KG, loads, A1, B1, LEVEL,
                                HP.K_S)
    assert mts.shape == edge.shape == (3,)
    assert float(mts[2]) == math.inf and edge.tolist()[2] == -1


def test_stability_limit_on_canted_track() -> None:
    # Cant 150 mm raises the +x rail: g = (−0.1·g, −√0.99·g, 0). Over the high rail at
    # slew 0 (edge x = a1), a mass m at (x, y) has the tipping moment
    # m·(|g_y|·(x − a1) − 0.1·g·y), so
    #   m_ts = [|g_y|·(M·a1 − Σm·x) + 0.1·g·Σm·y] / (k_s·[|g_y|·(x_t − a1) − 0.1·g·y_t]).
    # The machine's centre of mass is high (Σ m·y = 9000·600 + Σ m·v), the load below the rail
    # head (y_t = −685 mm): both make the high rail the safer side.
    g = gravity_vector(150.0)
    gy = math.sqrt(0.99) * G
    sx, sy, _ = HP.machine_first_moment(0.0)
    x_t, y_t, _ = HP.load_point(0.0)
    hand = ((gy * (HP.MACHINE_KG * A1 - sx) + 0.1 * G * sy)
            / (HP.K_S * (gy * (x_t - A1) - 0.1 * G * y_t)))
    mts, edge = _limit(0.0, g)
    assert mts == pytest.approx(hand, rel=REL)
    assert EDGES[edge] == "x+"
    assert mts > _limit(0.0)[0]  # more than on level track
    # Over the low rail (slew 180°) less than on level track.
    assert _limit(180.0, g)[0] < _limit(180.0)[0]


# --------------------------------------------------------------------------------------
# The paper's form (eqs. 16, 21)


def _lumps(slew_deg: float) -> tuple[np.ndarray, np.ndarray]:
    """Masses and absolute points of the machine without the tool at the hand pose."""
    phi = math.radians(slew_deg)
    masses = [HP.UNDERCARRIAGE_KG, *HP.MASSES.values()]
    points = [HP.UNDERCARRIAGE_MM, *((HP.POINTS[p][0] * math.cos(phi), HP.POINTS[p][1],
                                      HP.POINTS[p][0] * math.sin(phi)) for p in HP.MASSES)]
    return np.array(masses), np.array(points)


@pytest.mark.parametrize("slew_deg", [0.0, 30.0, 60.0, 80.0, 90.0])
def test_projection_form_is_the_edge_form_in_the_boom_plane(slew_deg: float) -> None:
    # Every mass in the boom plane (the undercarriage on the slew axis): eq. (21) about the
    # normal e of the boom plane through S gives, with |r_s| the distance of S from the axis,
    #   m_ts = Σ m·(|r_s| − u) / (k_s·(u_t − |r_s|)) = (M·|r_s| − Σ m·u)/(k_s·(u_t − |r_s|)),
    # and the edge form gives the same (each moment about the edge is cos φ2 or sin φ2 times
    # the one about e).
    s = penetration_point(np.array(math.radians(slew_deg)), A1, B1)
    rs = float(np.hypot(s[0], s[2]))
    su, _ = HP.slewing_first_moment()
    u_t = HP.POINTS["load"][0]
    hand = (HP.MACHINE_KG * rs - su) / (HP.K_S * (u_t - rs))
    masses, points = _lumps(slew_deg)
    paper = stability_limit_projection(masses, points, _load(slew_deg), math.radians(slew_deg),
                                       A1, B1, HP.K_S)
    assert paper == pytest.approx(hand, rel=1e-11)
    assert _limit(slew_deg)[0] == pytest.approx(paper, rel=1e-11)
