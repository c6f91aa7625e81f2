"""railspectrum.support against values worked by hand (eqs. 14, 15, 26–29; Table 1).

F_o and M_o of a weight, where the resultant meets the support plane, and the four wheel
loads: W/4 each for a resultant at the centre, the linear distribution of eqs. (26)–(29)
inside the central diamond, and the three-wheel solution where one wheel lifts.
"""

from __future__ import annotations

import math

import handpose as HP
import numpy as np
import pytest

from railspectrum.errors import InputError
from railspectrum.gravity import STANDARD_GRAVITY, gravity_vector
from railspectrum.support import (
    SUPPORT_MODELS,
    WHEEL_SIGNS,
    WHEELS,
    moment_wheel_loads,
    reduced_force,
    reduced_moment,
    resultant_point,
    resultant_xz,
    wheel_loads,
)

G = STANDARD_GRAVITY
LEVEL = gravity_vector()
A1, B1 = HP.A1, HP.B1  # Table 1: 2 × 717, 2 × 2400
#: The machine with its hook and 1.2 t of payload: 20,745 + 200 + 1200 = 22,145 kg, so
#: W = m·g = 22,145 · 9.80665 = 217,168.3 N.
MASS_KG = HP.MACHINE_KG + HP.TOOL_KG + 1200.0
W = MASS_KG * G
#: Same arithmetic as the package, in another order (a few ulp).
REL = 1e-12


def _wheels(w: float, ex: float, ez: float, model: str = "no-tension") -> np.ndarray:
    """Wheel loads for one resultant, N (O11…O14). Passed as arrays of one element: with
    scalars (test_scalar_resultant below)."""
    loads = wheel_loads(np.array([w]), np.array([ex]), np.array([ez]), A1, B1,
                        model)  # type: ignore[arg-type]
    assert loads.shape == (4, 1)
    return loads[:, 0]


def test_scalar_resultant() -> None:
    loads = wheel_loads(W, 0.0, 0.0, A1, B1)
    assert loads.shape == (4,)
    np.testing.assert_array_equal(loads, [W / 4] * 4)
    # A lifted wheel with scalars too: the resultant beyond the diamond (ξ = 0.6, ζ = 0.6).
    lifted = wheel_loads(W, 0.6 * A1, 0.6 * B1, A1, B1)
    assert lifted.shape == (4,)
    np.testing.assert_allclose(lifted, [0.6 * W, 0.2 * W, 0.2 * W, 0.0], rtol=1e-12)


def test_level_gravity_is_minus_g_j() -> None:
    np.testing.assert_array_equal(LEVEL, [0.0, -G, 0.0])
    assert G == 9.80665


def test_reduced_force_is_the_weight() -> None:
    # Eq. (14): F_o = −g·m·j on level track.
    assert W == pytest.approx(217_168.3, abs=0.1)
    np.testing.assert_array_equal(reduced_force(MASS_KG, LEVEL), [0.0, -W, 0.0])
    # Arrays of masses: shape (3, ...).
    f = reduced_force(np.array([1000.0, 2000.0]), LEVEL)
    assert f.shape == (3, 2)
    np.testing.assert_array_equal(f[1], [-1000.0 * G, -2000.0 * G])


def test_reduced_moment_of_a_weight() -> None:
    # Eq. (15): M_o = (Σ m·r) × g. With S = Σ m·r and g = (0, −g, 0):
    #   S × g = (S_y·0 − S_z·(−g), S_z·0 − S_x·0, S_x·(−g) − S_y·0) = (g·S_z, 0, −g·S_x),
    # so M_ox = g·Σ m·z and M_oz = −g·Σ m·x (the paper's signs).
    s = np.array([MASS_KG * 430.2, MASS_KG * 1500.0, MASS_KG * 1920.0])
    np.testing.assert_allclose(reduced_moment(s, LEVEL), [G * s[2], 0.0, -G * s[0]], rtol=REL)


def test_resultant_is_the_centre_of_mass() -> None:
    # W = −F_o·j; e_x = −M_oz/W = g·Σm·x/(g·m) = x̄, e_z = M_ox/W = z̄.
    centre = np.array([430.2, 1500.0, 1920.0])
    force = reduced_force(MASS_KG, LEVEL)
    moment = reduced_moment(MASS_KG * centre, LEVEL)
    w, ex, ez = resultant_point(force, moment)
    assert float(w) == pytest.approx(W, rel=REL)
    assert float(ex) == pytest.approx(430.2, rel=REL)
    assert float(ez) == pytest.approx(1920.0, rel=REL)


@pytest.mark.parametrize("model", SUPPORT_MODELS)
def test_resultant_at_the_centre_loads_each_wheel_with_a_quarter(model: str) -> None:
    # W/4 = 217,168.3/4 = 54,292.1 N on each wheel, in both models.
    loads = _wheels(W, 0.0, 0.0, model)
    np.testing.assert_array_equal(loads, [W / 4] * 4)
    assert round(W / 4 / 1e3, 1) == 54.3


@pytest.mark.parametrize("model", SUPPORT_MODELS)
def test_inside_the_diamond_both_models_are_eqs_26_to_29(model: str) -> None:
    # e = (0.3·a1, −0.2·b1) = (215.1, −480): |ξ| + |ζ| = 0.5 ≤ 1, no wheel lifts.
    #   f_k = W/4·(1 + sx·ξ + sz·ζ):  O11 (+,+) W/4·1.1 = 0.275·W,  O12 (+,−) W/4·1.5 = 0.375·W,
    #   O13 (−,+) W/4·0.5 = 0.125·W,  O14 (−,−) W/4·0.9 = 0.225·W.
    loads = _wheels(W, 0.3 * A1, -0.2 * B1, model)
    np.testing.assert_allclose(loads, [0.275 * W, 0.375 * W, 0.125 * W, 0.225 * W], rtol=REL)


def test_one_wheel_lifts_the_three_wheel_solution() -> None:
    # e = (0.6·a1, 0.8·b1) = (430.2, 1920): ξ + ζ = 1.4 > 1, the far wheel O14 (−a1, −b1) lifts.
    # Linear (eqs. 26–29): O11 W/4·2.4 = 0.6·W, O12 W/4·0.8 = 0.2·W, O13 W/4·1.2 = 0.3·W,
    #   O14 W/4·(1 − 1.4) = −0.1·W (tension: the wheel would pull the rail).
    # No tension: the other three carry W, statically determinate:
    #   nearest O11:          W/2·(ξ + ζ) = 0.7·W
    #   same rail, O12:       W/2·(1 − ζ) = 0.1·W
    #   same end, O13:        W/2·(1 − ξ) = 0.2·W
    #   O14:                  0
    # Check: 0.7 + 0.1 + 0.2 = 1; Σ f·x = a1·(0.7 + 0.1 − 0.2)·W = 0.6·a1·W = e_x·W;
    #   Σ f·z = b1·(0.7 − 0.1 + 0.2)·W = 0.8·b1·W = e_z·W.
    ex, ez = 0.6 * A1, 0.8 * B1
    linear = _wheels(W, ex, ez, "linear")
    np.testing.assert_allclose(linear, [0.6 * W, 0.2 * W, 0.3 * W, -0.1 * W], rtol=REL)
    three = _wheels(W, ex, ez, "no-tension")
    np.testing.assert_allclose(three, [0.7 * W, 0.1 * W, 0.2 * W, 0.0], rtol=REL, atol=0)
    # Both carry the weight and its moment exactly.
    x = np.array([sx * A1 for sx, _ in WHEEL_SIGNS])
    z = np.array([sz * B1 for _, sz in WHEEL_SIGNS])
    for loads in (linear, three):
        assert loads.sum() == pytest.approx(W, rel=REL)
        assert (loads * x).sum() == pytest.approx(W * ex, rel=REL)
        assert (loads * z).sum() == pytest.approx(W * ez, rel=REL)


@pytest.mark.parametrize(("sx", "sz"), WHEEL_SIGNS)
def test_the_far_wheel_lifts_in_every_quadrant(sx: int, sz: int) -> None:
    # The same resultant mirrored into each quadrant: the wheel opposite it lifts, and the
    # loads follow the mirror (0.7·W nearest, 0.1·W on the same rail, 0.2·W at the same end).
    loads = _wheels(W, sx * 0.6 * A1, sz * 0.8 * B1)
    expected = {(sx, sz): 0.7 * W, (sx, -sz): 0.1 * W, (-sx, sz): 0.2 * W, (-sx, -sz): 0.0}
    for k, corner in enumerate(WHEEL_SIGNS):
        assert loads[k] == pytest.approx(expected[corner], rel=REL, abs=1e-9), WHEELS[k]


def test_the_papers_printed_equations_are_the_linear_model() -> None:
    # Eqs. (26)–(29) with F_o and M_o of the paper (F along +j, negative when pressing):
    #   F11 = F_o·j/4 − M_o·i/(4·b1) + M_o·k/(4·a1),   F12 = F_o·j/4 + M_o·i/(4·b1) + M_o·k/(4·a1),
    #   F13 = F_o·j/4 − M_o·i/(4·b1) − M_o·k/(4·a1),   F14 = F_o·j/4 + M_o·i/(4·b1) − M_o·k/(4·a1);
    # the wheel loads are −F11 … −F14.
    centre = np.array([250.0, 1400.0, -900.0])
    fo = reduced_force(MASS_KG, LEVEL)
    mo = reduced_moment(MASS_KG * centre, LEVEL)
    fj, mi, mk = fo[1], mo[0], mo[2]
    printed = np.array([fj / 4 - mi / (4 * B1) + mk / (4 * A1),
                        fj / 4 + mi / (4 * B1) + mk / (4 * A1),
                        fj / 4 - mi / (4 * B1) - mk / (4 * A1),
                        fj / 4 + mi / (4 * B1) - mk / (4 * A1)])
    w, ex, ez = resultant_point(fo, mo)
    np.testing.assert_allclose(_wheels(float(w), float(ex), float(ez), "linear"), -printed,
                               rtol=REL)


def test_no_static_solution_outside_the_rectangle() -> None:
    # The resultant beyond the rail (e_x = 1.1·a1): the machine tips. No tension: NaN;
    # linear: the printed values, two of them negative.
    assert np.all(np.isnan(_wheels(W, 1.1 * A1, 0.0)))
    linear = _wheels(W, 1.1 * A1, 0.0, "linear")
    np.testing.assert_allclose(linear, [0.525 * W, 0.525 * W, -0.025 * W, -0.025 * W],
                               rtol=REL)
    # On the edge itself (k_s = 1 at the stability limit) the rail carries everything.
    on_edge = _wheels(W, A1, 0.0)
    np.testing.assert_allclose(on_edge, [0.5 * W, 0.5 * W, 0.0, 0.0], rtol=REL, atol=1e-9)


def test_many_resultants_and_the_out_argument() -> None:
    ex = np.array([0.0, 0.3 * A1, 0.6 * A1])
    ez = np.array([0.0, -0.2 * B1, 0.8 * B1])
    out = np.full((4, 3), -1.0)
    got = wheel_loads(W, ex, ez, A1, B1, out=out)
    assert got is out
    np.testing.assert_allclose(out[:, 0], [W / 4] * 4, rtol=REL)
    np.testing.assert_allclose(out[:, 1], [0.275 * W, 0.375 * W, 0.125 * W, 0.225 * W],
                               rtol=REL)
    np.testing.assert_allclose(out[:, 2], [0.7 * W, 0.1 * W, 0.2 * W, 0.0], rtol=REL, atol=0)


def test_unknown_support_model() -> None:
    with pytest.raises(InputError) as info:
        wheel_loads(W, 0.0, 0.0, A1, B1, "rigid")  # type: ignore[arg-type]
    assert str(info.value) == "model: must be 'no-tension' or 'linear', got 'rigid'"
    assert isinstance(info.value, ValueError)


def test_tilted_gravity_keeps_the_normal_component() -> None:
    # Cant 150 mm: g = (−0.1·g, −√0.99·g, 0). The rails carry only the normal part of the
    # weight, W = m·√0.99·g, the rest (m·0.1·g across the track) the flanges.
    g = gravity_vector(150.0)
    w, _, _ = resultant_point(reduced_force(MASS_KG, g),
                              reduced_moment(np.zeros(3), g))
    assert float(w) == pytest.approx(MASS_KG * math.sqrt(0.99) * G, rel=1e-15)
    assert float(reduced_force(MASS_KG, g)[0]) == pytest.approx(-0.1 * W, rel=1e-15)


@pytest.mark.parametrize("model", ["no-tension", "linear"])
@pytest.mark.parametrize("contiguous", [True, False])
def test_moment_wheel_loads_is_wheel_loads_at_the_resultant(model: str, contiguous: bool) -> None:
    """The engine's fused form gives the bytes of wheel_loads(W, *resultant_xz(W, M_o)),
    inside the diamond, with a wheel lifted, on the edges and beyond them (NaN)."""
    rng = np.random.default_rng(11)
    n = 4000
    w = rng.uniform(1e5, 4e5, n)
    xi = rng.uniform(-1.3, 1.3, n)
    zeta = rng.uniform(-1.3, 1.3, n)
    xi[:8] = [1.0, -1.0, 0.0, -0.0, 1.0 + 1e-12, 0.5, -0.5, 2.0]
    zeta[:8] = [0.0, -0.0, 1.0, -1.0, 0.0, 0.5, -0.5, 0.0]
    moment = np.stack([zeta * B1 * w, np.zeros(n), -xi * A1 * w])
    expected = wheel_loads(w, *resultant_xz(w, moment), A1, B1, model)
    if contiguous:
        got = moment_wheel_loads(w, moment, A1, B1, model)
    else:  # strided views, as a caller's out= may be
        got = np.full((4, 2 * n), 7.0)[:, ::2]
        moment_wheel_loads(w[None, :], moment[:, None, :], A1, B1, model,
                           out=got[:, None, :])
    assert np.asarray(got).tobytes() == expected.tobytes()
