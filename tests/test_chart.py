"""Tests of the rated lift-capacity chart (railspectrum.chart)."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np
import pytest
from duty_machines import duty_machine
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

from railspectrum import load_machine
from railspectrum.chart import (
    ALL_ROUND,
    CHART_COLUMNS,
    LiftChart,
    SectorSpec,
    chart_modes,
    chart_sectors,
    curve_chart,
    default_radii_mm,
    greatest_reach_mm,
    lift_capacity,
    lift_chart,
    parse_range_mm,
    parse_sector,
    sector_angles,
)
from railspectrum.engine import LIMITS, Engine, evaluate_point
from railspectrum.kinematics import arm_pose, cylinder_length, joint_angle
from railspectrum.machine import Machine, validate_machine
from railspectrum.render.chart import (
    chart_csv_text,
    chart_figure,
    chart_html,
    chart_png_names,
    write_chart,
)
from railspectrum.sweep import field_mask, stroke_grid

FloatArray = NDArray[np.float64]


@pytest.fixture(scope="module")
def machine() -> Machine:
    return load_machine()


@pytest.fixture(scope="module")
def chart(machine: Machine) -> LiftChart:
    return lift_chart(machine)


def _variant(machine: Machine, **changes: object) -> Machine:
    """The machine with some keys changed, e.g. ``working_field={...}``."""
    raw = machine.model_dump(exclude={"source_label", "sha256"})
    for key, value in changes.items():
        section, _, name = key.partition("__")
        if name:
            raw[section][name] = value
        else:
            raw[section] = value
    return validate_machine(raw, "<test>")


# --------------------------------------------------------------------------------------
# An independent brute force over the redundancy


def _wrap(a: FloatArray) -> FloatArray:
    out: FloatArray = np.angle(np.exp(1j * a))
    return out


def _configurations(machine: Machine, radius: float, height: float,
                    theta3: FloatArray) -> tuple[FloatArray, NDArray[np.intp]]:
    """Strokes of every configuration with the given θ3 values that puts the load point at
    (radius, height): law of cosines at the elbow O5, both branches, the stroke of each
    joint angle checked by converting it back. Also the index into ``theta3`` of each."""
    s3, s4, s5 = (link.length_mm for link in machine.links)
    ox = machine.platform.boom_joint_mm[0]
    oy = machine.undercarriage.slew_joint_mm[1] + machine.platform.boom_joint_mm[1]
    tx, ty = radius, height + machine.tool.load_offset_mm
    x4 = ox + s3 * np.cos(theta3)
    y4 = oy + s3 * np.sin(theta3)
    cos5 = ((tx - x4) ** 2 + (ty - y4) ** 2 - s4**2 - s5**2) / (2 * s4 * s5)
    found, which = [], []
    for sign in (1.0, -1.0):
        with np.errstate(invalid="ignore"):
            th5 = sign * np.arccos(cos5)
        phi4 = np.arctan2(ty - y4, tx - x4) - np.arctan2(s5 * np.sin(th5), s4 + s5 * np.cos(th5))
        th4 = _wrap(phi4 - theta3)
        thetas = (theta3, th4, th5)
        c = np.stack([cylinder_length(cyl, th) for cyl, th in zip(machine.cylinders, thetas,
                                                                    strict=True)])
        ok = np.isfinite(th5)
        for k, cyl in enumerate(machine.cylinders):
            ok &= (c[k] >= cyl.length_min_mm - 1e-9) & (c[k] <= cyl.length_max_mm + 1e-9)
            with np.errstate(invalid="ignore"):
                ok &= np.abs(_wrap(joint_angle(cyl, c[k]) - thetas[k])) < 1e-7
        found.append(c[:, ok])
        which.append(np.nonzero(ok)[0])
    strokes = np.concatenate(found, axis=1)
    lo = np.array([[cyl.length_min_mm] for cyl in machine.cylinders])
    hi = np.array([[cyl.length_max_mm] for cyl in machine.cylinders])
    return np.clip(strokes, lo, hi), np.concatenate(which)


def _capacity(machine: Machine, strokes: FloatArray, slews: FloatArray,
              duty: str | None = None) -> FloatArray:
    """Smallest m_t (of ``duty``) over the slew angles of each configuration; −inf outside
    the field."""
    if strokes.shape[1] == 0:
        return np.zeros(0)
    pose = arm_pose(machine, strokes)
    mt = Engine(machine, pose, duty=duty).evaluate(slews).mt_kg.min(axis=0)
    out: FloatArray = np.where(field_mask(machine, pose), mt, -np.inf)
    return out


def _brute_force_fast(machine: Machine, radius: float, height: float, slews: FloatArray,
                      n: int = 4000, duty: str | None = None) -> float:
    """Best allowable load (of ``duty``) at a point: dense θ3 samples, then two dense zooms
    around the five best samples. NaN where no configuration reaches the point."""
    c3 = machine.cylinders[0]
    lo, hi = (float(joint_angle(c3, x)) for x in (c3.length_min_mm, c3.length_max_mm))
    theta = np.linspace(lo, hi, n)
    spacing = (hi - lo) / (n - 1)
    best = -np.inf
    for _zoom in range(3):
        strokes, which = _configurations(machine, radius, height, theta)
        values = _capacity(machine, strokes, slews, duty)
        if values.size == 0 or not np.isfinite(values).any():
            break
        best = max(best, float(values.max()))
        tops = theta[which[np.argsort(values)[-5:]]]
        theta = np.clip(np.concatenate([np.linspace(t - spacing, t + spacing, 81)
                                        for t in tops]), lo, hi)
        spacing /= 40.0
    return best if math.isfinite(best) else math.nan


CELLS = [  # (slew column, height mm, radius mm)
    ("0", 0.0, 3000.0), ("0", 0.0, 4500.0), ("0", 1500.0, 6000.0), ("0", -3000.0, 3000.0),
    ("0", 4500.0, 6000.0), ("90", -1500.0, 4500.0), ("90", 3000.0, 6000.0),
    ("90", -3000.0, 3000.0), ("90", 1500.0, 2250.0), ("0", 1000.0, 1800.0),
    ("0", 4500.0, 3000.0), ("90", -3000.0, 4500.0), ("0", 6000.0, 6000.0),
]


def test_cell_equals_a_dense_local_search(machine: Machine) -> None:
    modes = {m.key: m for m in chart_modes(machine)}
    radii = np.array([r for _, _, r in CELLS])
    heights = np.array([h for _, h, _ in CELLS])
    cap = lift_capacity(machine, radii, heights)
    keys = [m.key for m in cap.modes]
    reachable = 0
    for p, (key, height, radius) in enumerate(CELLS):
        expected = _brute_force_fast(machine, radius, height, modes[key].slew_deg)
        got = float(cap.mass_kg[keys.index(key), p])
        if math.isnan(expected):
            assert math.isnan(got), (key, height, radius)
            continue
        reachable += 1
        assert got == pytest.approx(expected, rel=1e-7, abs=2e-3), (key, height, radius)
    assert 0 < reachable < len(CELLS)


def test_all_round_cell_equals_a_dense_local_search(machine: Machine) -> None:
    cap = lift_capacity(machine, [3000.0, 6000.0], [-1500.0, 3000.0], all_round_step_deg=15.0)
    ring = cap.modes[2].slew_deg
    assert ring.size == 24 and ring[0] == 0.0 and 90.0 in ring
    for p, (height, radius) in enumerate(((-1500.0, 3000.0), (3000.0, 6000.0))):
        expected = _brute_force_fast(machine, radius, height, ring, n=1500)
        assert cap.mass_kg[2, p] == pytest.approx(expected, rel=1e-7, abs=2e-3)


def test_disjoint_feasible_intervals(machine: Machine) -> None:
    # With a long arm-cylinder stroke the arm folds far enough that, close to the boom, the
    # points reachable along the redundancy split into two intervals of the C3 stroke.
    c5 = machine.cylinders[2]
    ra, rb = math.hypot(*c5.rod_pin_mm), math.hypot(*c5.base_pin_mm)
    wide = _variant(machine, working_field__min_reach_mm=0.0)
    raw = wide.model_dump(exclude={"source_label", "sha256"})
    raw["cylinders"][2].update(length_min_mm=abs(ra - rb) + 20, length_max_mm=ra + rb - 20)
    wide = validate_machine(raw, "<test>")
    c3 = wide.cylinders[0]
    theta = np.linspace(float(joint_angle(c3, c3.length_min_mm)),
                        float(joint_angle(c3, c3.length_max_mm)), 4000)
    points = [(3000.0, 1400.0), (2900.0, 2900.0)]
    for radius, height in points:
        reached = np.zeros(theta.size, dtype=bool)
        reached[_configurations(wide, radius, height, theta)[1]] = True
        runs = int(np.sum(reached[1:] & ~reached[:-1]) + reached[0])
        assert runs == 2, (radius, height)
    cap = lift_capacity(wide, [r for r, _ in points], [h for _, h in points])
    for m, mode in enumerate(cap.modes):
        for p, (radius, height) in enumerate(points):
            expected = _brute_force_fast(wide, radius, height, mode.slew_deg,
                                         n=4000 if mode.slew_deg.size == 1 else 1000)
            assert cap.mass_kg[m, p] == pytest.approx(expected, rel=1e-7, abs=2e-3)


# --------------------------------------------------------------------------------------
# Against the sweep


def _sweep_points(machine: Machine) -> FloatArray:
    """Poses of the default stroke grid in the working field: every corner and edge of the
    stroke box (where a point is reached by one configuration only) and a random sample."""
    grid = stroke_grid(machine, 17)
    inside = field_mask(machine, arm_pose(machine, grid))
    lo = np.array([c.length_min_mm for c in machine.cylinders])[:, None]
    hi = np.array([c.length_max_mm for c in machine.cylinders])[:, None]
    extreme = ((grid == lo) | (grid == hi)).sum(axis=0) >= 2
    rng = np.random.default_rng(7)
    pick = np.nonzero(inside & extreme)[0]
    rest = rng.choice(np.nonzero(inside & ~extreme)[0], 40, replace=False)
    return grid[:, np.concatenate([pick, rest])]


def test_chart_is_never_below_the_sweep(machine: Machine) -> None:
    strokes = _sweep_points(machine)
    pose = arm_pose(machine, strokes)
    cap = lift_capacity(machine, pose.u["load"], pose.v["load"])
    engine = Engine(machine, pose)
    assert pose.size > 100
    for m, mode in enumerate(cap.modes):
        sweep = engine.evaluate(mode.slew_deg).mt_kg.min(axis=0)
        assert np.all(np.isfinite(cap.mass_kg[m])), mode.key
        assert np.all(cap.mass_kg[m] >= sweep * (1 - 1e-9)), mode.key
    # ... and strictly above it somewhere: the redundancy is used.
    assert np.any(cap.mass_kg[0] > engine.evaluate([0.0]).mt_kg[0] * 1.01)


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.tuples(*[st.floats(0.0, 1.0) for _ in range(3)]), st.integers(0, 179))
@pytest.mark.slow
def test_chart_is_never_below_any_configuration(fractions: tuple[float, float, float],
                                                 ring_index: int) -> None:
    machine = load_machine()
    strokes = np.array([[c.length_min_mm + f * (c.length_max_mm - c.length_min_mm)]
                        for c, f in zip(machine.cylinders, fractions, strict=True)])
    pose = arm_pose(machine, strokes)
    if not field_mask(machine, pose)[0]:
        if pose.u["load"][0] >= 0:
            cap = lift_capacity(machine, pose.u["load"], pose.v["load"])
            assert np.all(np.isnan(cap.mass_kg))
        return
    cap = lift_capacity(machine, pose.u["load"], pose.v["load"])
    engine = Engine(machine, pose)
    for m, mode in enumerate(cap.modes):
        own = float(engine.evaluate(mode.slew_deg).mt_kg.min())
        assert cap.mass_kg[m, 0] >= own * (1 - 1e-9)
    # The all-round configuration holds the all-round value at every angle of the ring.
    slew = float(cap.modes[2].slew_deg[ring_index])
    held = Engine(machine, arm_pose(machine, cap.strokes_mm[:, 2, :])).evaluate([slew])
    assert cap.mass_kg[2, 0] <= float(held.mt_kg[0, 0]) * (1 + 1e-9)


# --------------------------------------------------------------------------------------
# The chart's shape


def test_default_chart_layout(machine: Machine, chart: LiftChart) -> None:
    assert chart.heights_mm.tolist() == [-3000.0, -1500.0, 0.0, 1500.0, 3000.0, 4500.0, 6000.0]
    reach = greatest_reach_mm(machine)
    assert 6000 < reach < 7500
    # The radii land on the greatest reach (rounded down to the mm).
    assert chart.radii_mm.tolist() == [3000.0, 4500.0, 6000.0, float(math.floor(reach))]
    assert [m.key for m in chart.modes] == ["0", "90", ALL_ROUND]
    assert chart.modes[0].slew_deg.tolist() == [0.0]
    assert chart.modes[1].slew_deg.tolist() == [90.0]
    assert chart.modes[2].slew_deg.tolist() == [float(a) for a in range(0, 360, 2)]
    assert chart.table.num_rows == 3 * 7 * 4
    assert tuple(chart.table.column_names) == CHART_COLUMNS


def test_greatest_reach_is_the_greatest(machine: Machine) -> None:
    reach = greatest_reach_mm(machine)
    rng = np.random.default_rng(3)
    lo = np.array([c.length_min_mm for c in machine.cylinders])
    hi = np.array([c.length_max_mm for c in machine.cylinders])
    strokes = np.concatenate([stroke_grid(machine, 17),
                              lo[:, None] + rng.random((3, 20000)) * (hi - lo)[:, None]], axis=1)
    u = arm_pose(machine, strokes).u["load"]
    assert u.max() <= reach + 1e-6
    assert u.max() > reach - 5.0


def test_capacity_does_not_grow_with_radius_where_stability_governs(machine: Machine) -> None:
    fine = lift_chart(machine, np.arange(-3000.0, 5001.0, 1000.0), np.arange(1500.0, 7001.0, 250.0))
    stability_only = fine.binding == 1  # bit 0: stability, and no cylinder as well
    pairs = stability_only[:, :, :-1] & stability_only[:, :, 1:]
    assert pairs.sum() > 50
    ahead, behind = fine.mass_kg[:, :, 1:], fine.mass_kg[:, :, :-1]
    assert np.all(ahead[pairs] <= behind[pairs] * (1 + 1e-9))


def test_all_round_is_never_above_side_or_end(chart: LiftChart) -> None:
    side, end, ring = chart.mass_kg
    reach = np.isfinite(side)
    assert np.array_equal(reach, np.isfinite(ring)) and np.array_equal(reach, np.isfinite(end))
    assert np.all(ring[reach] <= side[reach] * (1 + 1e-9))
    assert np.all(ring[reach] <= end[reach] * (1 + 1e-9))


def test_unreachable_points_are_empty(machine: Machine, chart: LiftChart) -> None:
    h6 = list(chart.heights_mm).index(6000.0)  # the arm tip never gets above 5.2 m
    assert np.all(np.isnan(chart.mass_kg[:, h6, :]))
    assert np.all(chart.limit[:, h6, :] == -1)
    rows = [r for r in chart.table.to_pylist() if r["height_mm"] == 6000.0]
    assert rows and all(r["mass_kg"] is None and r["limit"] is None and r["payload_kg"] is None
                        for r in rows)
    # Beyond the greatest reach, and nearer than the working field allows.
    cap = lift_capacity(machine, [greatest_reach_mm(machine) + 1.0, 1000.0], [0.0, 0.0])
    assert np.all(np.isnan(cap.mass_kg)) and np.all(cap.limit == -1)
    assert np.all(np.isnan(cap.strokes_mm))
    # Reachable cells are not empty.
    assert np.isfinite(chart.mass_kg).sum() == 3 * 13


def test_working_field_limits_apply(machine: Machine) -> None:
    low = _variant(machine, working_field__max_height_mm=2000.0)
    limited = lift_chart(low, [0.0, 3000.0], [4500.0])
    free = lift_chart(machine, [0.0, 3000.0], [4500.0])
    assert np.all(np.isfinite(free.mass_kg))
    assert np.all(np.isnan(limited.mass_kg[:, 1, 0]))  # tip above 2 m: outside the field
    assert np.all(np.isfinite(limited.mass_kg[:, 0, 0]))


def test_every_cell_is_a_configuration_of_the_engine(machine: Machine, chart: LiftChart) -> None:
    for m, h, r in zip(*np.nonzero(np.isfinite(chart.mass_kg)), strict=True):
        strokes = chart.strokes_mm[:, m, h, r]
        pose = arm_pose(machine, strokes[:, None])
        assert float(pose.u["load"][0]) == pytest.approx(chart.radii_mm[r], abs=1e-3)
        assert float(pose.v["load"][0]) == pytest.approx(chart.heights_mm[h], abs=1e-3)
        slew = float(chart.governing_slew_deg[m, h, r])
        assert slew in chart.modes[m].slew_deg
        point = evaluate_point(machine, slew, strokes)
        assert point.mt_kg == pytest.approx(chart.mass_kg[m, h, r], rel=1e-9)
        assert chart.payload_kg[m, h, r] == pytest.approx(point.payload_kg, rel=1e-9)
        assert point.limited_by in chart.cell(chart.modes[m].key, chart.heights_mm[h],
                                              chart.radii_mm[r])["binding"].split("+")


def test_hydraulic_limits_are_marked(chart: LiftChart) -> None:
    hydraulic = chart.limit > 0
    assert hydraulic[1].sum() >= 10  # over the end the cylinders govern almost everywhere
    assert (chart.limit[0] == 0).sum() >= 10  # over the side stability governs mostly
    html_text = chart_html(chart)
    starred = html_text.count("*</td>")
    assert starred == int(hydraulic.sum())
    for row in chart.table.to_pylist():
        if row["limit"] is not None:
            assert row["limit"] in LIMITS
            assert row["limit"] in row["binding"].split("+")
    # A value limited by a cylinder alone carries the asterisk; one where stability binds
    # does not, even if a cylinder binds as well.
    cell = chart.cell("90", 0.0, 3000.0)
    assert cell["limit"] in ("C3", "C4", "C5") and "stability" not in cell["binding"]
    assert f"{cell['payload_kg']:,.0f}*" in html_text


def test_ties_between_limits_go_to_stability(chart: LiftChart) -> None:
    both = (chart.binding & 1).astype(bool) & (chart.binding > 1)
    assert both.any()  # the best configuration often sits where two limits cross
    assert np.all(chart.limit[both] == 0)


def test_load_offset_moves_the_tip_not_the_load(machine: Machine) -> None:
    hanging = _variant(machine, tool__load_offset_mm=500.0)
    a = lift_capacity(hanging, [4500.0], [0.0])
    b = lift_capacity(machine, [4500.0], [500.0])
    np.testing.assert_allclose(a.mass_kg, b.mass_kg, rtol=1e-9)
    np.testing.assert_allclose(a.strokes_mm, b.strokes_mm, rtol=1e-9)


def test_slew_range_of_the_machine(machine: Machine) -> None:
    narrow = _variant(machine, working_field__slew_min_deg=-30.0,
                      working_field__slew_max_deg=30.0)
    side, end, ring = chart_modes(narrow, 7.0)
    assert side.slew_deg.tolist() == [0.0]
    assert end.slew_deg.size == 0
    assert ring.slew_deg[0] == -30.0 and ring.slew_deg[-1] == 30.0 and 0.0 in ring.slew_deg
    ch = lift_chart(narrow, [0.0], [4500.0])
    assert np.isnan(ch.mass_kg[1, 0, 0]) and ch.limit[1, 0, 0] == -1
    assert np.isfinite(ch.mass_kg[0, 0, 0]) and ch.mass_kg[2, 0, 0] <= ch.mass_kg[0, 0, 0]
    aside = _variant(machine, working_field__slew_min_deg=45.0, working_field__slew_max_deg=135.0)
    side, end, ring = chart_modes(aside)
    assert side.slew_deg.size == 0 and end.slew_deg.tolist() == [90.0]
    assert ring.slew_deg.min() == 45.0 and ring.slew_deg.max() == 135.0


def test_a_canted_track_breaks_the_symmetry(machine: Machine) -> None:
    # Gravity tilted 3° across the track: lifting over the low side (toward the tilt) is
    # worse than on level track, over the high side better; all round takes the worse one.
    g, tilt = 9.80665, math.radians(3.0)
    level = lift_capacity(machine, [4500.0], [0.0])
    low_at_0 = lift_capacity(machine, [4500.0], [0.0],
                             gravity=[g * math.sin(tilt), -g * math.cos(tilt), 0.0])
    low_at_180 = lift_capacity(machine, [4500.0], [0.0],
                               gravity=[-g * math.sin(tilt), -g * math.cos(tilt), 0.0])
    names = [m.name for m in low_at_0.modes]
    plus, minus = names.index("over the +x side"), names.index("over the -x side")
    assert low_at_180.mass_kg[plus, 0] > level.mass_kg[0, 0] > low_at_0.mass_kg[plus, 0]
    # Over the side is the worse side, whichever it is.
    assert low_at_0.mass_kg[0, 0] == low_at_0.mass_kg[plus, 0] < low_at_0.mass_kg[minus, 0]
    assert low_at_180.mass_kg[0, 0] == low_at_180.mass_kg[minus, 0]
    assert low_at_0.governing_slew_deg[0, 0] == 0.0
    assert low_at_180.governing_slew_deg[0, 0] == 180.0
    assert low_at_0.governing_slew_deg[2, 0] == 0.0
    assert low_at_180.governing_slew_deg[2, 0] == 180.0
    assert low_at_180.mass_kg[2, 0] == pytest.approx(low_at_0.mass_kg[2, 0], rel=1e-6)
    assert low_at_180.mass_kg[2, 0] < level.mass_kg[2, 0]


def test_cell_lookup(chart: LiftChart) -> None:
    cell = chart.cell("0", 0.0, 4500.0)
    assert cell["limit"] in LIMITS and cell["payload_kg"] == pytest.approx(
        cell["mass_kg"] - chart.tool_mass_kg)
    assert chart.cell(ALL_ROUND, 6000.0, 3000.0)["mass_kg"] is None
    with pytest.raises(KeyError, match="no slew column"):
        chart.cell("45", 0.0, 4500.0)
    with pytest.raises(KeyError, match="no cell"):
        chart.cell("0", 100.0, 4500.0)


# --------------------------------------------------------------------------------------
# Ranges and errors


def test_parse_range() -> None:
    assert parse_range_mm("3000:6000:1500").tolist() == [3000.0, 4500.0, 6000.0]
    assert parse_range_mm("-3000:6000:1500").tolist()[0] == -3000.0
    assert parse_range_mm("3000, 4500").tolist() == [3000.0, 4500.0]
    assert parse_range_mm("2500").tolist() == [2500.0]
    assert parse_range_mm("3000:max:1500", max_mm=6902.8).tolist() == [3000.0, 4500.0, 6000.0,
                                                                       6902.8]


@pytest.mark.parametrize(("text", "message"), [
    ("3000:1000:500", "below the start"),
    ("0:6000:0", "step must be positive"),
    ("0:6000:-5", "step must be positive"),
    ("3 m", "START:STOP:STEP"),
    ("1000:2000", "START:STOP:STEP"),
    ("", "START:STOP:STEP"),
    ("3000:max:1500", "'max' is not available"),
    ("0:1e9:1", "at most 10000"),
])
def test_parse_range_errors(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        parse_range_mm(text, what="radii")


@pytest.mark.parametrize(("heights", "radii", "message"), [
    ([0.0], [-100.0], "cannot be negative"),
    ([0.0, 0.0], [3000.0], "given twice"),
    ([math.nan], [3000.0], "finite"),
    ([], [3000.0], "at least one value"),
    ([[0.0]], [3000.0], "1-D"),
])
def test_chart_errors(machine: Machine, heights: list[float], radii: list[float],
                      message: str) -> None:
    with pytest.raises(ValueError, match=message):
        lift_chart(machine, heights, radii)


@pytest.mark.parametrize("step", [0.0, -2.0, 91.0, math.inf])
def test_bad_slew_step(machine: Machine, step: float) -> None:
    with pytest.raises(ValueError, match="slew step"):
        lift_chart(machine, [0.0], [3000.0], all_round_step_deg=step)


def test_default_radii_follow_the_reach(machine: Machine) -> None:
    short = _variant(machine, working_field__max_reach_mm=5000.0)
    assert default_radii_mm(short).tolist() == [3000.0, 4500.0, 4999.0]
    assert greatest_reach_mm(short) == pytest.approx(5000.0, abs=1e-3)


# --------------------------------------------------------------------------------------
# Output


def test_write_chart(tmp_path: Path, chart: LiftChart) -> None:
    written = write_chart(chart, tmp_path / "out")
    assert [p.name for p in written] == ["chart.csv", "chart.png"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["chart.csv", "chart.png"]
    text = (tmp_path / "out" / "chart.csv").read_text(encoding="utf-8")
    assert text == chart_csv_text(chart)
    rows = list(csv.DictReader(io.StringIO(text)))
    assert tuple(rows[0]) == CHART_COLUMNS and len(rows) == chart.table.num_rows
    empty = [r for r in rows if r["height_mm"] == "6000"]
    assert empty and all(r["mass_kg"] == r["limit"] == r["payload_kg"] == "" for r in empty)
    full = next(r for r in rows if r["slew"] == "0" and r["height_mm"] == "0"
                and r["radius_mm"] == "4500")
    assert float(full["mass_kg"]) == pytest.approx(chart.cell("0", 0, 4500)["mass_kg"],
                                                   rel=1e-8)
    assert float(full["mass_kg"]) - float(full["payload_kg"]) == pytest.approx(
        chart.tool_mass_kg)
    png = (tmp_path / "out" / "chart.png").read_bytes()
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    # The same chart gives the same bytes.
    write_chart(chart, tmp_path / "again")
    assert (tmp_path / "again" / "chart.png").read_bytes() == png
    assert (tmp_path / "again" / "chart.csv").read_text(encoding="utf-8") == text


def test_write_chart_with_curves(tmp_path: Path, machine: Machine) -> None:
    small = lift_chart(machine, [0.0, 3000.0], [3000.0, 6000.0], all_round_step_deg=30.0)
    curves = curve_chart(small, step_mm=1000.0)
    assert curves.radii_mm.tolist() == [2000.0, 3000.0, 4000.0, 5000.0, 6000.0]
    assert np.array_equal(curves.heights_mm, small.heights_mm)
    np.testing.assert_allclose(curves.mass_kg[:, :, [1, 4]], small.mass_kg, rtol=1e-9)
    written = write_chart(small, tmp_path, curves=curves, quantity="mass")
    assert all(p.stat().st_size > 0 for p in written)


def test_write_chart_refuses_a_file(tmp_path: Path, chart: LiftChart) -> None:
    target = tmp_path / "file"
    target.write_text("x")
    with pytest.raises(NotADirectoryError):
        write_chart(chart, target)


def test_html_is_escaped(machine: Machine) -> None:
    odd = machine.model_copy(update={"name": "A <b> & \"c\""})
    small = lift_chart(odd, [0.0], [3000.0], all_round_step_deg=45.0)
    text = chart_html(small)
    assert "A &lt;b&gt; &amp; &quot;c&quot;" in text and "<b>" not in text
    assert text.count("<tr>") == 1 + 2 and "lift-chart" in text


# --------------------------------------------------------------------------------------
# Slew sectors


def test_a_sector_is_the_minimum_over_its_angles(machine: Machine) -> None:
    """A sector's cell is the best configuration's smallest m_t over the sector's angles,
    the arm holding its pose while the load slews: the dense local search over those
    angles, never above a default sector it contains, and held at each of its angles."""
    spec = SectorSpec("over the front end", 80.0, 100.0)
    angles = sector_angles(machine, spec, 5.0)
    assert angles.tolist() == [80.0, 85.0, 90.0, 95.0, 100.0]
    points = [(4500.0, 0.0), (3000.0, -1500.0), (6000.0, 3000.0)]
    cap = lift_capacity(machine, [r for r, _ in points], [h for _, h in points],
                        all_round_step_deg=5.0, sectors=[spec])
    assert [m.name for m in cap.modes] == ["over the side", "over the end", ALL_ROUND,
                                           "over the front end"]
    sector = cap.modes[3]
    assert sector.key == "80:100" and sector.span_deg == (80.0, 100.0)
    np.testing.assert_array_equal(sector.slew_deg, angles)
    for p, (radius, height) in enumerate(points):
        expected = _brute_force_fast(machine, radius, height, angles, n=1500)
        assert cap.mass_kg[3, p] == pytest.approx(expected, rel=1e-7, abs=2e-3)
        assert cap.mass_kg[3, p] <= cap.mass_kg[1, p] * (1 + 1e-9)  # 90° is in the sector
        held = Engine(machine, arm_pose(machine, cap.strokes_mm[:, 3, p:p + 1])).evaluate(
            angles).mt_kg[:, 0]
        assert held.min() == pytest.approx(cap.mass_kg[3, p], rel=1e-9)
        assert float(cap.governing_slew_deg[3, p]) == float(angles[int(np.argmin(held))])


def test_sector_angles() -> None:
    machine = load_machine()
    # The step from FROM, TO included, and every multiple of 90° inside.
    assert sector_angles(machine, SectorSpec("a", 85.0, 95.0), 4.0).tolist() == [
        85.0, 89.0, 90.0, 93.0, 95.0]
    assert sector_angles(machine, SectorSpec("b", -10.0, 10.0), 10.0).tolist() == [
        -10.0, 0.0, 10.0]
    # Only the angles the machine's slew range allows.
    narrow = _variant(machine, working_field__slew_min_deg=-30.0,
                      working_field__slew_max_deg=30.0)
    assert sector_angles(narrow, SectorSpec("c", 20.0, 60.0), 10.0).tolist() == [20.0, 30.0]
    assert sector_angles(narrow, SectorSpec("d", 40.0, 60.0), 10.0).size == 0


@pytest.mark.parametrize(("text", "message"), [
    (":80:100", "--sector ':80:100': a sector needs a name"),
    ("  :80:100", "a sector needs a name"),
    ("front:100:80", "--sector 'front:100:80': sector 'front': FROM must be below TO, got "
                     "100° to 80°"),
    ("front:80:80", "FROM must be below TO"),
    ("front:0:361", "spans at most 360°"),
    ("front:a:100", "FROM and TO must be numbers of degrees"),
    ("front:80", "give NAME:FROM:TO in degrees"),
    ("front:80:inf", "inf is not a finite number"),
])
def test_bad_sectors(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message) as info:
        parse_sector(text)
    assert "\n" not in str(info.value)


def test_sector_names() -> None:
    machine = load_machine()
    spec = parse_sector("a: b:10:20")  # the name may hold a colon
    assert (spec.name, spec.from_deg, spec.to_deg) == ("a: b", 10.0, 20.0)
    twice = chart_sectors(machine, 10.0, [spec, SectorSpec("a: b", 10.0, 20.0)])
    assert [s.name for s in twice].count("a: b") == 1
    with pytest.raises(ValueError, match="'a: b' is given twice, with different angles"):
        chart_sectors(machine, 10.0, [spec, SectorSpec("a: b", 10.0, 30.0)])
    with pytest.raises(ValueError, match="the name of a default sector"):
        chart_sectors(machine, 10.0, [SectorSpec("all round", 10.0, 30.0)])


# --------------------------------------------------------------------------------------
# A chart per duty


@pytest.fixture(scope="module")
def duties(tmp_path_factory: pytest.TempPathFactory) -> Machine:
    return duty_machine(tmp_path_factory.mktemp("duties"))[0]


DUTY_CELLS = [(4500.0, 0.0), (3000.0, 3000.0), (6000.0, 1500.0), (3000.0, -3000.0)]


@pytest.mark.parametrize("duty", ["rail static, axle locked", "rail lift-and-carry, axle free"])
def test_duty_cell_equals_a_dense_local_search(duties: Machine, duty: str) -> None:
    """Each duty's cells against the brute force with ``Engine(..., duty=...)``, in every
    sector (the duty's own included)."""
    cap = lift_capacity(duties, [r for r, _ in DUTY_CELLS], [h for _, h in DUTY_CELLS],
                        all_round_step_deg=15.0, duty=duty)
    assert cap.duty == duties.duty(duty)
    own = [s.name for s in duties.duty(duty).sectors]
    # A free axle rates the two ends apart (the sides alike: the pivot is at x = 0).
    ends = ["over the front end (+z)", "over the rear end (-z)"] if "free" in duty else []
    assert [m.name for m in cap.modes] == ["over the side", "over the end", ALL_ROUND, *ends,
                                           *own]
    for m, mode in enumerate(cap.modes):
        for p, (radius, height) in enumerate(DUTY_CELLS):
            if mode.least_of:  # the worse of its two directions, each a column here
                expected = min(_brute_force_fast(duties, radius, height, cap.modes[k].slew_deg,
                                                 n=4000, duty=duty) for k in mode.least_of)
            else:
                expected = _brute_force_fast(duties, radius, height, mode.slew_deg,
                                             n=4000 if mode.slew_deg.size == 1 else 800,
                                             duty=duty)
            got = float(cap.mass_kg[m, p])
            if math.isnan(expected):
                assert math.isnan(got), (mode.name, radius, height)
            elif mode.slew_deg.size > 1 and not mode.least_of:
                # The continuous minimum over the sector: never above the samples' brute
                # force, and within 0.1 % of a brute force over every 0.5° of the sector.
                assert got <= expected * (1 + 1e-7) + 2e-3, (mode.name, radius, height)
                a, b = float(mode.slew_deg.min()), float(mode.slew_deg.max())
                dense = np.union1d(np.arange(a, b + 1e-9, 0.5), mode.slew_deg)
                fine = _brute_force_fast(duties, radius, height, dense, n=800, duty=duty)
                assert got <= fine * (1 + 1e-7) + 2e-3, (mode.name, radius, height)
                assert got >= fine * (1 - 1e-3), (mode.name, radius, height)
            else:
                assert got == pytest.approx(expected, rel=1e-7, abs=2e-3), (mode.name, radius,
                                                                            height)
    assert np.isfinite(cap.mass_kg).any()


def test_duty_chart_cells_are_the_engines(duties: Machine) -> None:
    duty = "rail lift-and-carry, axle free"
    chart = lift_chart(duties, [0.0, 3000.0], [4500.0], all_round_step_deg=30.0, duty=duty)
    assert chart.duty.name == duty and chart.duty.axle == "free"
    for m, h, r in zip(*np.nonzero(np.isfinite(chart.mass_kg)), strict=True):
        slew = float(chart.governing_slew_deg[m, h, r])
        point = evaluate_point(duties, slew, chart.strokes_mm[:, m, h, r], duty=duty)
        assert point.mt_kg == pytest.approx(chart.mass_kg[m, h, r], rel=1e-9)
        assert point.limited_by in chart.table["binding"][int(
            (m * chart.heights_mm.size + h) * chart.radii_mm.size + r)].as_py().split("+")
    rows = chart.table.to_pylist()
    assert {r["duty"] for r in rows} == {duty}
    # The duty's own factors rate the chart: k_s 1.5 with the axle free is below the paper.
    paper = lift_chart(duties, [0.0, 3000.0], [4500.0], all_round_step_deg=30.0)
    assert paper.duty.name == "paper"
    assert np.all(chart.mass_kg[0] <= paper.mass_kg[0] * (1 + 1e-9))


def test_default_duty_is_the_first(machine: Machine, chart: LiftChart) -> None:
    assert chart.duty == machine.duties[0] and chart.duty.name == "paper"
    assert chart.duty.axle == "locked"
    with pytest.raises(ValueError, match="not a duty of"):
        lift_chart(machine, [0.0], [3000.0], duty="nothere")


# --------------------------------------------------------------------------------------
# chart.csv


def test_chart_csv_columns(machine: Machine, chart: LiftChart) -> None:
    assert CHART_COLUMNS == (
        "slew", "height_mm", "radius_mm", "mass_kg", "payload_kg", "limit", "binding",
        "governing_slew_deg", "c3_mm", "c4_mm", "c5_mm", "duty", "sector", "cant_mm",
        "gradient_permille", "permitted")
    rows = list(csv.DictReader(io.StringIO(chart_csv_text(chart))))
    assert len(rows) == 3 * 7 * 4
    sectors = {"0": "over the side", "90": "over the end", ALL_ROUND: ALL_ROUND}
    for row in rows:
        assert row["duty"] == "paper"
        assert row["sector"] == sectors[row["slew"]]
        assert row["cant_mm"] == "0" and row["gradient_permille"] == "0"
    canted = lift_chart(_variant(machine, track__cant_mm=150.0, track__gradient_permille=-8.0),
                        [0.0], [4500.0], all_round_step_deg=45.0,
                        sectors=[SectorSpec("front, ±10°", 80.0, 100.0)])
    rows = list(csv.DictReader(io.StringIO(chart_csv_text(canted))))
    assert [(r["slew"], r["sector"]) for r in rows] == [
        ("0,180", "over the side"), ("90,270", "over the end"), (ALL_ROUND, ALL_ROUND),
        ("0", "over the +x side"), ("180", "over the -x side"),
        ("90", "over the front end (+z)"), ("270", "over the rear end (-z)"),
        ("80:100", "front, ±10°")]
    assert {r["permitted"] for r in rows} <= {"true", "false", ""}
    assert {(r["cant_mm"], r["gradient_permille"]) for r in rows} == {("150", "-8")}
    assert '"front, ±10°"' in chart_csv_text(canted)  # quoted: the name has a comma
    tilted = lift_chart(machine, [0.0], [4500.0], gravity=[0.5, -9.79, 0.0],
                        all_round_step_deg=45.0)
    rows = list(csv.DictReader(io.StringIO(chart_csv_text(tilted))))
    assert {(r["cant_mm"], r["gradient_permille"]) for r in rows} == {("", "")}


@pytest.mark.slow
def test_chart_csv_of_every_duty(duties: Machine, tmp_path: Path) -> None:
    charts = [lift_chart(duties, [0.0, 6000.0], [4500.0], all_round_step_deg=45.0, duty=d)
              for d in duties.duties]
    written = write_chart(charts, tmp_path)
    assert [p.name for p in written] == [
        "chart.csv", "chart.png", "chart-rail-static-axle-locked.png",
        "chart-rail-lift-and-carry-axle-free.png"]
    text = (tmp_path / "chart.csv").read_text(encoding="utf-8")
    assert text == chart_csv_text(charts)
    rows = list(csv.DictReader(io.StringIO(text)))
    per_duty = [2 * 1 * len(c.modes) for c in charts]
    # The locked duty has its sector over the front end; the free one rates each end.
    assert per_duty == [6, 8, 10]
    assert [r["duty"] for r in rows] == [d.name for d, n in zip(duties.duties, per_duty,
                                                                strict=True) for _ in range(n)]
    assert [r["sector"] for r in rows if r["duty"] == "rail static, axle locked"][-2:] == [
        "over the front end"] * 2
    assert chart_png_names([d.name for d in duties.duties]) == {
        "paper": "chart.png", "rail static, axle locked": "chart-rail-static-axle-locked.png",
        "rail lift-and-carry, axle free": "chart-rail-lift-and-carry-axle-free.png"}
    assert chart_png_names(["a", "A!", "a?"]) == {"a": "chart.png", "A!": "chart-a.png",
                                                  "a?": "chart-a-2.png"}


def test_drawn_tables_leave_out_unreached_heights(chart: LiftChart) -> None:
    assert chart.reached_heights.tolist() == [True] * 6 + [False]  # the 6 m row
    html_text = chart_html(chart)
    assert '<th scope="row">6</th>' not in html_text
    assert '<th scope="row">4.5</th>' in html_text
    assert html_text.count('<th scope="row">') == 6
    fig = chart_figure(chart)
    table = fig.axes[0]
    labels = [t.get_text() for t in table.texts]
    assert "6" not in labels and "4.5" in labels and "-3" in labels


def test_a_duty_sector_named_like_a_default_one(duties: Machine) -> None:
    raw = duties.model_dump(exclude={"source_label", "sha256"}, by_alias=True)
    raw["duties"][1]["sectors"] = [{"name": "all round", "slew_deg": [0, 90]}]
    odd = validate_machine(raw, "odd.toml")
    with pytest.raises(ValueError, match=r"^odd.toml: duty 'rail static, axle locked': "
                                         r"sector 'all round': the name of a default sector"):
        lift_chart(odd, [0.0], [4500.0], duty="rail static, axle locked")
