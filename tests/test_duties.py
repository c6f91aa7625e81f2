"""Duties (issue 8): wheel lift, the oscillating axle, the minimum wheel load.

* the machine file: the duties of the built-in machine, the default duty "paper", factors
  taken from [safety], and the exact message of each bad duty or axle value;
* the engine held to the independent reference (tests/reference.py: tipping over polygons
  built from their corners, the 3×3 three-point equilibrium by numpy.linalg.solve, the
  wheel-unloading masses by bisection) to 1e-9, on the named machines with duties and on
  random ones, level and tilted;
* the physics: at m_1 the least linear wheel load is 0; at the free axle's tipping load
  the resultant lies on an edge of the support triangle; the three-point loads balance W
  and both moments, the pivot's two wheels equal; one wheel lifts before two; a duty's
  rated mass is the least of its limits and never above any;
* the paper's duty is the paper's engine, bit for bit (the golden test holds the files);
* the command line: ``--duty`` on ``run``, ``point``, ``draw``; ``check`` lists the duties.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
import reference as ref
import strategies as S
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from railspectrum.engine import LIMITS, TRACK_LIMITS, Block, Engine, evaluate_point
from railspectrum.errors import InputError
from railspectrum.kinematics import arm_pose
from railspectrum.machine import Duty, Machine, load_machine, parse_machine, with_overrides
from railspectrum.stability import stability_limit, support_edges
from railspectrum.support import (
    resultant_point,
    three_point_loads,
    wheel_load_coefficients,
    wheel_load_mass,
    wheel_loads,
)

ROOT = Path(__file__).resolve().parents[1]
PAPER_FILE = ROOT / "tests" / "data" / "paper-22t.toml"
PAPER_TEXT = PAPER_FILE.read_text(encoding="utf-8")
REL = 1e-9
#: (cant mm, gradient ‰): level and tilted.
TRACKS = [(0.0, 0.0), (120.0, 0.0), (0.0, -25.0), (-90.0, 18.0)]
PROPERTY = settings(max_examples=12, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _on_track(machine: Machine, cant: float, gradient: float) -> Machine:
    return with_overrides(machine, {"track.cant_mm": cant, "track.gradient_permille": gradient})


def _with_duties_text(extra: str, track: str = "") -> str:
    """The paper's machine file with ``extra`` before [undercarriage] and ``track`` lines
    in [track]."""
    text = PAPER_TEXT.replace("[undercarriage]", f"{extra}\n[undercarriage]", 1)
    return text.replace("half_wheelbase_mm = 2400 ", f"{track}\nhalf_wheelbase_mm = 2400 ", 1)


def _problems(text: str) -> list[str]:
    with pytest.raises(InputError) as info:
        parse_machine(text.encode(), "m.toml")
    return info.value.lines()  # type: ignore[attr-defined, no-any-return]


# --------------------------------------------------------------------------------------
# The machine file


def test_builtin_machine_has_the_paper_duty_first_and_two_rail_duties() -> None:
    m = load_machine()
    assert m.track.oscillating_axle == "front"
    assert [d.name for d in m.duties] == ["paper", "rail static, axle locked",
                                         "rail lift-and-carry, axle free",
                                         "carry in wind, braking"]
    paper, static, carry, windy = m.duties
    assert (windy.hoist_factor, windy.wind_speed_m_s, windy.travel_deceleration_m_s2) == (
        1.10, 15.0, 0.5)
    assert m.duty() == paper and m.duty("paper") == paper
    assert (paper.axle, paper.stability_factor, paper.hydraulic_factor) == (
        "locked", m.safety.stability_factor, m.safety.hydraulic_factor)
    assert paper.wheel_lift_factor is None and paper.min_wheel_load_kN is None
    assert static.axle == "locked"
    assert static.stability_factor == pytest.approx(4 / 3, rel=1e-11)
    assert static.wheel_lift_factor == pytest.approx(1 / 0.9, rel=1e-11)
    assert static.hydraulic_factor == pytest.approx(1 / 0.87, rel=1e-11)
    assert carry.axle == "free" and carry.stability_factor == 1.5
    assert carry.wheel_lift_factor is None
    assert carry.hydraulic_factor == pytest.approx(1 / 0.87, rel=1e-11)
    # The estimates are marked in the file's estimated_keys.
    for key in ("track.oscillating_axle", "duties[2].wheel_lift_factor", "duties[3].axle"):
        assert key in m.estimated_keys


def test_without_duties_one_paper_duty_with_the_safety_factors() -> None:
    m = parse_machine(PAPER_TEXT.encode(), "m.toml")
    assert m.track.oscillating_axle == "none"
    (duty,) = m.duties
    assert duty == Duty(name="paper", axle="locked",
                        stability_factor=m.safety.stability_factor, wheel_lift_factor=None,
                        hydraulic_factor=m.safety.hydraulic_factor, min_wheel_load_kN=None)


def test_a_duty_without_factors_takes_those_of_safety() -> None:
    m = parse_machine(_with_duties_text(
        '[[duties]]\nname = "a"\nwheel_lift_factor = 1.2\n'
        '[[duties]]\nname = "b"\nhydraulic_factor = 1.3\nmin_wheel_load_kN = 10\n'
        'sectors = [{ name = "over the end", slew_deg = [80, 100] }]\n').encode(), "m.toml")
    a, b = m.duties
    assert (a.stability_factor, a.hydraulic_factor, a.wheel_lift_factor) == (
        m.safety.stability_factor, m.safety.hydraulic_factor, 1.2)
    assert (b.stability_factor, b.hydraulic_factor, b.min_wheel_load_kN) == (
        m.safety.stability_factor, 1.3, 10.0)
    assert b.sectors[0].name == "over the end" and b.sectors[0].slew_deg == (80.0, 100.0)
    assert b.sectors[0].span_deg == 20.0
    assert m.with_default_duty("b").duty().name == "b"
    assert [d.name for d in m.with_default_duty("b").duties] == ["b", "a"]
    assert m.with_default_duty(None) is m


def test_unknown_duty_name_lists_the_duties() -> None:
    with pytest.raises(InputError) as info:
        load_machine().duty("rail")
    assert str(info.value) == (
        "duty 'rail' is not a duty of built-in:default-22t (its duties: 'paper', "
        "'rail static, axle locked', 'rail lift-and-carry, axle free', 'carry in wind, braking')")
    with pytest.raises(InputError, match="its duties: 'paper'"):
        Engine(load_machine(PAPER_FILE), arm_pose(load_machine(PAPER_FILE),
                                                  np.array([[1200.0], [1500.0], [2000.0]])),
               duty="rail static, axle locked")


BAD_DUTIES = {
    "free axle, none oscillates": (
        '[[duties]]\nname = "f"\naxle = "free"\n', "",
        ["m.toml: duties[1].axle: duty 'f': a free axle needs an oscillating one, and "
         "track.oscillating_axle is \"none\""]),
    "stability factor below 1": (
        '[[duties]]\nname = "a"\nstability_factor = 0.9\n', "",
        ["m.toml: duties[1].stability_factor: must be ≥ 1, got 0.9"]),
    "wheel-lift factor below 1": (
        '[[duties]]\nname = "a"\nwheel_lift_factor = 0.5\n', "",
        ["m.toml: duties[1].wheel_lift_factor: must be ≥ 1, got 0.5"]),
    "hydraulic factor below 1": (
        '[[duties]]\nname = "a"\nhydraulic_factor = 0\n', "",
        ["m.toml: duties[1].hydraulic_factor: must be ≥ 1, got 0"]),
    "huge stability factor": (
        '[[duties]]\nname = "a"\nstability_factor = 1e300\n', "",
        ["m.toml: duties[1].stability_factor: 1e+300 is outside the plausible range 1…10"]),
    "wheel-lift factor above 10": (
        '[[duties]]\nname = "a"\n[[duties]]\nname = "b"\nwheel_lift_factor = 10.5\n', "",
        ["m.toml: duties[2].wheel_lift_factor: 10.5 is outside the plausible range 1…10"]),
    "hydraulic factor above 10": (
        '[[duties]]\nname = "a"\nhydraulic_factor = 1e6\n', "",
        ["m.toml: duties[1].hydraulic_factor: 1,000,000 is outside the plausible range 1…10"]),
    "negative least wheel load": (
        '[[duties]]\nname = "a"\nmin_wheel_load_kN = -1\n', "",
        ["m.toml: duties[1].min_wheel_load_kN: must be ≥ 0, got -1"]),
    "duplicate name": (
        '[[duties]]\nname = "a"\n[[duties]]\nname = "b"\n[[duties]]\nname = "a"\n', "",
        ["m.toml: duties[3].name: duty 'a' is named twice (also duties[1])"]),
    "blank name": (
        '[[duties]]\nname = " "\n', "", ["m.toml: duties[1].name: a duty needs a name"]),
    "no name": (
        '[[duties]]\naxle = "locked"\n', "",
        ["m.toml: duties[1].name: required key is missing"]),
    "bad axle": (
        '[[duties]]\nname = "a"\naxle = "half"\n', "",
        ["m.toml: duties[1].axle: must be 'locked' or 'free', got 'half'"]),
    "bad oscillating axle": (
        "", 'oscillating_axle = "middle"',
        ["m.toml: track.oscillating_axle: must be 'none', 'front' or 'rear', got 'middle'"]),
    "unknown duty key": (
        '[[duties]]\nname = "a"\nstabilty_factor = 2\n', "",
        ["m.toml: duties[1].stabilty_factor: unknown key (a typo? railspectrum keys lists "
         "the keys)"]),
    "empty sector": (
        '[[duties]]\nname = "a"\nsectors = [{ name = "s", slew_deg = [80, 80] }]\n', "",
        ["m.toml: duties[1].sectors[1].slew_deg: sector 's': [80, 80] is empty; a sector "
         "runs from the first angle up to the second, which must be greater (across 0°, "
         "write for example [350, 370])"]),
    "backward sector": (
        '[[duties]]\nname = "a"\nsectors = [{ name = "s", slew_deg = [100, 80] }]\n', "",
        ["m.toml: duties[1].sectors[1].slew_deg: sector 's': [100, 80] is empty; a sector "
         "runs from the first angle up to the second, which must be greater (across 0°, "
         "write for example [350, 370])"]),
    "sector beyond the circle": (
        '[[duties]]\nname = "a"\nsectors = [{ name = "s", slew_deg = [-20, 400] }]\n', "",
        ["m.toml: duties[1].sectors[1].slew_deg: sector 's': [-20, 400] spans 420°, more "
         "than the full circle (at most 360°)"]),
    "sector of one angle": (
        '[[duties]]\nname = "a"\nsectors = [{ name = "s", slew_deg = [10] }]\n', "",
        ["m.toml: duties[1].sectors[1].slew_deg: must be two angles [from, to] in degrees, "
         "got [10]"]),
    "duplicate sector": (
        '[[duties]]\nname = "a"\nsectors = [{ name = "s", slew_deg = [0, 10] }, '
        '{ name = "s", slew_deg = [20, 30] }]\n', "",
        ["m.toml: duties[1].sectors[2].name: sector 's' is named twice in duty 'a' (also "
         "sectors[1])"]),
    "unknown sector key": (
        '[[duties]]\nname = "a"\nsectors = [{ name = "s", slew_deg = [0, 10], '
        'span = 3 }]\n', "",
        ["m.toml: duties[1].sectors[1].span: unknown key (a typo? railspectrum keys "
         "lists the keys)"]),
    "a [duties] table": (
        '[duties]\nname = "a"\n', "",
        ["m.toml: duties: must be [[duties]] tables (double brackets), got a table"]),
}


@pytest.mark.parametrize("case", list(BAD_DUTIES))
def test_bad_duty_values_have_exact_messages(case: str) -> None:
    extra, track, expected = BAD_DUTIES[case]
    assert _problems(_with_duties_text(extra, track)) == expected


def test_an_empty_duties_list_is_refused() -> None:
    assert _problems("duties = []\n" + PAPER_TEXT) == [
        "m.toml: duties: give at least one [[duties]] table, or leave the key out for the "
        "paper's duty"]


def test_every_bad_duty_value_is_reported_at_once() -> None:
    lines = _problems(_with_duties_text(
        '[[duties]]\nname = "a"\naxle = "free"\n[[duties]]\nname = "a"\n'
        'sectors = [{ name = "s", slew_deg = [5, 5] }]\n'))
    assert [line.split(": ")[1] for line in lines] == [
        "duties[1].axle", "duties[2].name", "duties[2].sectors[1].slew_deg"]


# --------------------------------------------------------------------------------------
# The engine against the reference


def _cap(x: float | None) -> float:
    """None (unlimited) and masses beyond 1e12 kg as +inf (the reference's bisection stops
    at 1e13 kg)."""
    return math.inf if x is None or x > 1e12 else float(x)


def _compare(machine: Machine, slew: float, strokes: tuple[float, float, float],
             duty: Duty, support: str = "no-tension") -> None:
    e = evaluate_point(machine, slew, strokes, support=support, duty=duty)  # type: ignore[arg-type]
    r = ref.evaluate_duty(machine, slew, strokes, duty, support)
    where = f"{machine.name}, {duty.name}, slew {slew!r}, strokes {strokes!r}"
    got = {"stability": e.mts_kg, "wheel-lift": e.wheel_lift_kg,
           "min-wheel-load": e.min_wheel_load_kg, **e.mti_kg,
           "max-wheel-load": None if e.max_wheel_load_kN is None else e.max_wheel_load_kg,
           **{name: None for name in TRACK_LIMITS},
           **{name: mass for name, (_, mass) in (e.track_limits or {}).items()}}
    for name in LIMITS:
        expected = r.limits_kg[name]
        if math.isnan(expected):  # not part of the duty
            assert got[name] is None, f"{name}: {where}"
        else:
            ref.assert_close(_cap(got[name]), _cap(expected), scale=1.0,
                             what=f"{name}: {where}")
    ref.assert_close(_cap(e.mt_kg), _cap(r.mt_kg), scale=1.0, what=f"m_t: {where}")
    if e.limited_by != r.limited_by:  # a tie within rounding: both limits equal m_t
        assert _cap(got[r.limited_by]) == pytest.approx(_cap(e.mt_kg), rel=REL), where
    weight = abs(e.reduced_force_kN[1]) * 1e3
    wheels = np.array([e.wheel_loads_kN[w] for w in ref.WHEEL_NAMES]) * 1e3
    ref.assert_close(wheels, r.wheels_n, scale=weight, what=f"wheels: {where}")
    assert e.duty == duty


@pytest.mark.parametrize(("cant", "gradient"), TRACKS)
@pytest.mark.parametrize("axle", ["front", "rear"])
@pytest.mark.parametrize("name", list(S.NAMED_MACHINES))
def test_engine_matches_reference_for_every_duty(name: str, axle: str, cant: float,
                                                 gradient: float) -> None:
    machine = _on_track(S.with_duties(S.NAMED_MACHINES[name](), axle), cant, gradient)
    rng = np.random.default_rng(8 + len(name) + int(abs(cant)) + int(abs(gradient)))
    seen: set[str] = set()
    for slew, strokes in S.random_configurations(machine, rng, 12):
        for duty in machine.duties:
            _compare(machine, slew, strokes, duty)
            seen.add(evaluate_point(machine, slew, strokes, duty=duty).limited_by)
    assert len(seen) >= 2  # not vacuous: more than one limit governs somewhere


@PROPERTY
@given(machine=S.duty_machines(), seed=st.integers(0, 2**32 - 1),
       track=st.sampled_from(TRACKS), support=st.sampled_from(["no-tension", "linear"]))
def test_engine_matches_reference_on_random_machines(machine: Machine, seed: int,
                                                     track: tuple[float, float],
                                                     support: str) -> None:
    machine = _on_track(machine, *track)
    for slew, strokes in S.random_configurations(machine, np.random.default_rng(seed), 4):
        for duty in machine.duties:
            _compare(machine, slew, strokes, duty, support)


# --------------------------------------------------------------------------------------
# The physics


def _engine(machine: Machine, duty: Duty | str | None, seed: int, n: int = 40,
            support: str = "no-tension") -> tuple[Engine, np.ndarray, Block]:
    pairs = S.random_configurations(machine, np.random.default_rng(seed), n)
    slews = np.array([s for s, _ in pairs] + [0.0, 38.0, 90.0, 180.0, 270.0])
    strokes = np.array([c for _, c in pairs]).T
    engine = Engine(machine, arm_pose(machine, strokes), support=support,  # type: ignore[arg-type]
                    duty=duty)
    return engine, slews, engine.evaluate(slews)


def _one_config_block(engine: Engine, slew: float, p: int, load_kg: float) -> Block:
    """The engine at one slew angle and one of its positions, loaded with ``load_kg``."""
    one = Engine(engine.machine, engine.pose.subset(np.arange(engine.size) == p),
                 support=engine.support, duty=engine.duty)
    return one.evaluate([slew], load_kg=load_kg)


@pytest.mark.parametrize(("cant", "gradient"), TRACKS)
def test_at_m1_the_least_linear_wheel_load_is_zero(cant: float, gradient: float) -> None:
    duty = {"name": "lift", "axle": "locked", "stability_factor": 1.0,
            "wheel_lift_factor": 1.0}
    machine = _on_track(S.with_duties(S.compact_offaxis_machine(), duties=[duty]), cant,
                        gradient)
    engine, slews, block = _engine(machine, None, seed=3, support="linear")
    assert block.wheel_lift_kg is not None
    checked = 0
    for i, slew in enumerate(slews):
        for p in range(0, engine.size, 4):
            m1 = float(block.wheel_lift_kg[i, p])
            if not (0.0 < m1 < math.inf):
                continue
            b = _one_config_block(engine, float(slew), p, m1)
            w = float(np.sum(b.wheel_n[:, 0, 0]))
            assert float(np.min(b.wheel_n[:, 0, 0])) == pytest.approx(0.0, abs=1e-9 * w)
            # One wheel lifts before two: m_1 ≤ m_tip.
            assert m1 <= block.mts_kg[i, p] * (1 + 1e-12)
            checked += 1
    assert checked >= 30


@pytest.mark.parametrize("axle", ["front", "rear"])
@pytest.mark.parametrize(("cant", "gradient"), TRACKS)
def test_at_the_free_tipping_load_the_resultant_is_on_a_triangle_edge(
        axle: str, cant: float, gradient: float) -> None:
    duty = {"name": "tip", "axle": "free", "stability_factor": 1.0}
    machine = _on_track(S.with_duties(S.default_machine(), axle, duties=[duty]), cant,
                        gradient)
    engine, slews, block = _engine(machine, None, seed=5)
    a1, b1 = engine.a1, engine.b1
    zp = b1 if axle == "front" else -b1
    corners = [(a1, -zp), (-a1, -zp), (0.0, zp)]
    checked = 0
    for i, slew in enumerate(slews):
        for p in range(0, engine.size, 3):
            tip = float(block.mts_kg[i, p])
            if not (0.0 < tip < math.inf):
                continue
            b = _one_config_block(engine, float(slew), p, tip)
            _, ex, ez = resultant_point(b.force_n[:, 0, 0], b.moment_nmm[:, 0, 0])
            # Signed distances (inside positive) from the resultant to the three sides.
            dist = []
            for k in range(3):
                (x0, z0), (x1, z1) = corners[k], corners[(k + 1) % 3]
                (xc, zc) = corners[(k + 2) % 3]
                nx, nz = z1 - z0, -(x1 - x0)
                norm = math.hypot(nx, nz)
                side = (xc - x0) * nx + (zc - z0) * nz
                sign = 1.0 if side > 0 else -1.0
                dist.append(sign * ((float(ex) - x0) * nx + (float(ez) - z0) * nz) / norm)
            assert min(dist) == pytest.approx(0.0, abs=1e-9 * b1), (slew, p, dist)
            loads = b.wheel_n[:, 0, 0]
            assert np.all(np.isfinite(loads))
            assert float(np.min(loads)) == pytest.approx(0.0, abs=1e-9 * float(np.sum(loads)))
            checked += 1
    assert checked >= 30


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_three_point_loads_balance_and_the_pivot_wheels_are_equal(axle: str) -> None:
    rng = np.random.default_rng(17)
    a1, b1 = 717.0, 2400.0
    w = rng.uniform(1e5, 4e5, 500)
    # Resultants inside the triangle (barycentric combinations of its corners).
    zp = b1 if axle == "front" else -b1
    corners = np.array([[a1, -zp], [-a1, -zp], [0.0, zp]])
    lam = rng.dirichlet(np.ones(3), 500)
    ex, ez = (lam @ corners).T
    loads = three_point_loads(w, ex, ez, a1, b1, axle)  # type: ignore[arg-type]
    x = np.array([a1, a1, -a1, -a1])[:, None]
    z = np.array([b1, -b1, b1, -b1])[:, None]
    np.testing.assert_allclose(loads.sum(axis=0), w, rtol=1e-12)
    np.testing.assert_allclose((loads * x).sum(axis=0), w * ex, rtol=0, atol=1e-9 * w.max() * a1)
    np.testing.assert_allclose((loads * z).sum(axis=0), w * ez, rtol=0, atol=1e-9 * w.max() * b1)
    pivot = (0, 2) if axle == "front" else (1, 3)
    assert np.array_equal(loads[pivot[0]], loads[pivot[1]])
    assert np.all(loads >= 0)
    # At ξ = 0 they are the four-wheel loads of eqs. (26)–(29).
    np.testing.assert_allclose(three_point_loads(w, 0 * ex, ez, a1, b1, axle),  # type: ignore[arg-type]
                               wheel_loads(w, 0 * ex, ez, a1, b1, "linear"), rtol=1e-12)
    # Outside the triangle: no static solution.
    outside = three_point_loads(2e5, a1, 0.9 * zp, a1, b1, axle)  # type: ignore[arg-type]
    assert np.all(np.isnan(outside))


@pytest.mark.parametrize(("cant", "gradient"), TRACKS)
def test_engine_three_point_loads_balance_the_machine(cant: float, gradient: float) -> None:
    machine = _on_track(S.with_duties(S.long_reach_machine(), "rear"), cant, gradient)
    engine, _, block = _engine(machine, "free, all limits", seed=9)
    w, ex, ez = resultant_point(block.force_n, block.moment_nmm)
    loads = block.wheel_n
    ok = np.all(np.isfinite(loads), axis=0)
    # No static solution only where the empty machine already tips over the triangle (the
    # counterweight over the free axle): rated 0 there.
    assert ok.mean() > 0.5
    assert np.all(block.mt_kg[~ok] == 0.0)
    np.testing.assert_allclose(loads.sum(axis=0)[ok], w[ok], rtol=1e-12)
    np.testing.assert_allclose(((loads[0] + loads[1] - loads[2] - loads[3]) * engine.a1)[ok],
                               (w * ex)[ok], rtol=0, atol=1e-9 * float(w.max()) * engine.b1)
    np.testing.assert_allclose(((loads[0] - loads[1] + loads[2] - loads[3]) * engine.b1)[ok],
                               (w * ez)[ok], rtol=0, atol=1e-9 * float(w.max()) * engine.b1)
    assert np.array_equal(loads[1][ok], loads[3][ok])  # the rear pivot's wheels


@PROPERTY
@given(machine=S.duty_machines(), seed=st.integers(0, 2**32 - 1),
       track=st.sampled_from(TRACKS))
def test_rated_mass_is_the_least_limit_and_never_above_any(
        machine: Machine, seed: int, track: tuple[float, float]) -> None:
    machine = _on_track(machine, *track)
    for duty in machine.duties:
        _, _, block = _engine(machine, duty, seed, n=20)
        limits = block.limits_kg
        assert np.all(block.mt_kg[None] <= limits)
        assert np.array_equal(block.mt_kg, np.min(limits, axis=0))
        chosen = np.take_along_axis(limits, block.limited_by[None].astype(np.intp), 0)[0]
        assert np.array_equal(chosen, block.mt_kg)
        # Ties go to the earlier name: no earlier limit equals m_t.
        for k in range(len(LIMITS)):
            earlier = block.limited_by > k
            assert not np.any(limits[k][earlier] == block.mt_kg[earlier])
        if duty.wheel_lift_factor is None:
            assert block.wheel_lift_kg is None
        if duty.min_wheel_load_kN is None:
            assert block.min_wheel_load_kg is None


@pytest.mark.parametrize("axle", ["front", "rear"])
@pytest.mark.parametrize(("cant", "gradient"), TRACKS)
def test_on_three_points_one_wheel_lifting_is_tipping(axle: str, cant: float,
                                                      gradient: float) -> None:
    """The mass that unloads a wheel of the three-point loads (closed form) is the
    triangle's tipping load (edge form), and the rectangle's m_1 is below its m_tip."""
    machine = _on_track(S.with_duties(S.compact_offaxis_machine(), axle), cant, gradient)
    engine, slews, _ = _engine(machine, "free, k_s only", seed=13)
    rad = np.radians(slews)[:, None]
    cos, sin = np.cos(rad), np.sin(rad)
    g = engine.gravity
    gm = [engine.G0[0] + engine.U * cos, engine.G0[1] + engine.V + 0 * cos,
          engine.G0[2] + engine.U * sin]
    rt = [engine.axis_x + engine.ut * cos, engine.vt + 0 * cos, engine.ut * sin]
    tip_tri, _ = stability_limit(np.stack(gm), engine.mass, np.stack(rt), engine.a1,
                                 engine.b1, g, 1.0, axle)  # type: ignore[arg-type]
    a, b = wheel_load_coefficients(engine.mass, gm, rt, g, engine.a1, engine.b1,
                                   axle)  # type: ignore[arg-type]
    lift = wheel_load_mass(a, b)
    finite = np.isfinite(tip_tri) & (tip_tri > 0)
    assert finite.mean() > 0.3
    np.testing.assert_allclose(lift[finite], tip_tri[finite], rtol=1e-9)
    assert np.array_equal(np.isinf(lift), np.isinf(tip_tri))
    # Locked: one wheel lifts (m_1) before two (m_tip over the rectangle).
    tip_rect, _ = stability_limit(np.stack(gm), engine.mass, np.stack(rt), engine.a1,
                                  engine.b1, g, 1.0)
    a4, b4 = wheel_load_coefficients(engine.mass, gm, rt, g, engine.a1, engine.b1)
    m1 = wheel_load_mass(a4, b4)
    assert np.all(m1 <= tip_rect * (1 + 1e-12))
    assert np.any(m1 < tip_rect * 0.99)
    # The least wheel load of 5 kN comes before m_1.
    assert np.all(wheel_load_mass(a4, b4, 5e3) <= m1)


def test_support_edges_of_the_triangle() -> None:
    front = support_edges(717.0, 2400.0, "front")
    assert front.names == ("z-", "O12-pivot", "O14-pivot") and not front.paired
    rear = support_edges(717.0, 2400.0, "rear")
    assert rear.names == ("z+", "O11-pivot", "O13-pivot")
    for edges, corners in ((front, [(717, -2400), (-717, -2400), (0, 2400)]),
                           (rear, [(717, 2400), (-717, 2400), (0, -2400)])):
        np.testing.assert_allclose(np.linalg.norm(edges.normals, axis=1), 1.0, rtol=1e-15)
        for n, p in zip(edges.normals, edges.points, strict=True):
            # Two corners on the edge, the third inside.
            d = sorted(float((np.array([x, 0, z]) - p) @ n) for x, z in corners)
            assert d[1] == pytest.approx(0.0, abs=1e-9) and d[2] == pytest.approx(0.0, abs=1e-9)
            assert d[0] < 0


def test_wheel_load_mass_closed_form_cases() -> None:
    a = np.array([[1000.0], [-5.0], [1000.0], [1000.0]])
    b = np.array([[-2.0], [1.0], [3.0], [0.0]])
    assert wheel_load_mass(a, b)[0] == 0.0  # the empty machine has unloaded O12
    a[1] = 400.0  # O12 never unloads (B ≥ 0); O11 at 1000 N / 2 N/kg
    assert wheel_load_mass(a, b)[0] == 500.0
    assert wheel_load_mass(a, b, 200.0)[0] == 400.0
    b[0] = 0.0
    assert wheel_load_mass(a, b)[0] == math.inf  # the load never unloads a wheel


# --------------------------------------------------------------------------------------
# The paper's duty is the paper's engine


def _same_block(a: Block, b: Block) -> None:
    for name in ("mts_kg", "mti_kg", "mt_kg", "limited_by", "moment_nmm", "wheel_n",
                 "load_kg"):
        x, y = np.asarray(getattr(a, name)), np.asarray(getattr(b, name))
        assert x.tobytes() == y.tobytes(), name
    assert a.wheel_lift_kg is None and a.min_wheel_load_kg is None


@pytest.mark.parametrize(("cant", "gradient"), TRACKS)
def test_the_paper_duty_of_the_new_file_is_the_file_without_duties(cant: float,
                                                                   gradient: float) -> None:
    new = _on_track(load_machine(), cant, gradient)
    old = _on_track(load_machine(PAPER_FILE), cant, gradient)
    pairs = S.random_configurations(old, np.random.default_rng(4), 200)
    strokes = np.array([c for _, c in pairs]).T
    slews = np.arange(0.0, 360.0, 7.5)
    b_old = Engine(old, arm_pose(old, strokes)).evaluate(slews)
    for duty in (None, "paper", new.duty("paper")):
        _same_block(Engine(new, arm_pose(new, strokes), duty=duty).evaluate(slews), b_old)
    payload = Engine(new, arm_pose(new, strokes)).evaluate(slews, load_kg=1400.0)
    _same_block(payload, Engine(old, arm_pose(old, strokes)).evaluate(slews, load_kg=1400.0))


# --------------------------------------------------------------------------------------
# The command line


def test_point_json_names_the_duty_and_its_limits(run_cli: Any) -> None:
    code, out, err = run_cli(["point", "--slew", "38", "--strokes", "1200,1500,2000",
                              "--json", "--duty", "rail static, axle locked"])
    assert code == 0, err
    doc = json.loads(out)
    assert (doc["duty"], doc["axle"]) == ("rail static, axle locked", "locked")
    allowable = doc["allowable_mass_kg"]
    assert list(allowable) == ["stability", "wheel_lift", "min_wheel_load", "C3", "C4", "C5",
                               "total"]
    assert allowable["min_wheel_load"] is None
    assert allowable["wheel_lift"] < allowable["stability"]
    assert doc["limited_by"] == "wheel-lift" and allowable["total"] == allowable["wheel_lift"]
    code, out, _ = run_cli(["point", "--slew", "38", "--strokes", "1200,1500,2000", "--json",
                            "--duty", "rail lift-and-carry, axle free"])
    doc = json.loads(out)
    assert (doc["duty"], doc["axle"]) == ("rail lift-and-carry, axle free", "free")
    assert doc["wheel_loads_kN"]["O11"] == doc["wheel_loads_kN"]["O13"]  # the front pivot
    assert doc["limited_by"] in LIMITS
    assert doc["support_model"] == "three-point"
    for duty in ("paper", "rail static, axle locked"):
        code, out, _ = run_cli(["point", "--slew", "38", "--strokes", "1200,1500,2000",
                                "--json", "--duty", duty, "--support", "linear"])
        assert json.loads(out)["support_model"] == "linear"


def test_point_text_names_the_three_point_support(run_cli: Any) -> None:
    args = ["point", "--slew", "38", "--strokes", "1200,1500,2000"]
    code, out, err = run_cli([*args, "--duty", "rail lift-and-carry, axle free"])
    assert code == 0, err
    (line,) = [ln for ln in out.splitlines() if "wheel loads (" in ln]
    assert line.split()[:4] == ["wheel", "loads", "(three-point)", "O11"]
    code, out, err = run_cli([*args, "--duty", "paper"])
    (line,) = [ln for ln in out.splitlines() if "wheel loads (" in ln]
    assert line.split()[:4] == ["wheel", "loads", "(no-tension)", "O11"]


@pytest.mark.parametrize("command", [
    ["point", "--slew", "38", "--strokes", "1200,1500,2000"],
    ["draw", "--out", "never.png"],
    ["run", "--no-figures", "--out", "never"],
])
def test_unknown_duty_is_one_line(run_cli: Any, command: list[str], tmp_path: Path,
                                  monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, out, err = run_cli([*command, "--duty", "nope"])
    assert code == 2 and out == ""
    assert err == ("railspectrum: error: --duty: duty 'nope' is not a duty of "
                   "built-in:default-22t (its duties: 'paper', 'rail static, axle locked', "
                   "'rail lift-and-carry, axle free', 'carry in wind, braking')\n")
    assert not list(tmp_path.iterdir())


def test_run_with_a_duty_writes_its_limits(small_run: Any, tmp_path: Path) -> None:
    stdout = small_run(tmp_path / "out", "--duty", "rail static, axle locked")
    assert "duty 'rail static, axle locked': axle locked, k_s 1.333, k_1 1.111" in stdout
    summary = json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    duty = summary["settings"]["duty"]
    assert duty["name"] == "rail static, axle locked" and duty["axle"] == "locked"
    assert duty["wheel_lift_factor"] == pytest.approx(1 / 0.9)
    share = summary["results"]["limited_by_share"]
    assert list(share) == list(LIMITS) and share["wheel-lift"] > 0.1
    table = pq.read_table(tmp_path / "out" / "positions.parquet")
    # the built-in machine's track structure adds its twelve columns after these
    assert table.column_names[-14:-12] == ["wheel_lift_kg", "min_wheel_load_kg"]
    assert table["min_wheel_load_kg"].null_count == table.num_rows
    wl = np.asarray(table["wheel_lift_kg"].to_numpy(zero_copy_only=False), dtype=float)
    mt = np.asarray(table["mt_kg"].to_numpy(), dtype=float)
    assert np.all(mt <= np.nan_to_num(wl, nan=np.inf))


def test_draw_with_a_duty(run_cli: Any, tmp_path: Path) -> None:
    code, _, err = run_cli(["draw", "--duty", "rail lift-and-carry, axle free", "--out",
                              str(tmp_path / "m.png")])
    assert code == 0, err
    assert (tmp_path / "m.png").stat().st_size > 1000


def test_check_lists_the_duties_and_fails_one_that_cannot_work(run_cli: Any,
                                                               tmp_path: Path) -> None:
    code, out, err = run_cli(["check", "--positions", "343"])
    assert code == 0, err
    for name in ("paper", "rail static, axle locked", "rail lift-and-carry, axle free"):
        assert f"duty '{name}'" in out
    path = tmp_path / "m.toml"
    path.write_text(_with_duties_text('[[duties]]\nname = "paper"\n[[duties]]\n'
                                      'name = "heavy"\nmin_wheel_load_kN = 500\n'),
                    encoding="utf-8")
    code, out, err = run_cli(["check", str(path), "--positions", "343"])
    assert code == 1
    assert "duty 'heavy'" in out and "cannot work" in out
    assert err == ("railspectrum: check failed: duty 'heavy' cannot work: its rated mass is 0 "
                   "in every position of the working field\n")
