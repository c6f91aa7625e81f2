"""The vectorised chart search against the search it replaced, bit for bit.

:func:`railspectrum.chart.lift_capacity` runs the searches of every slew column as lanes of
one golden-section search, the ends of every feasible interval as lanes of one bisection,
and one engine per group of columns and step (issue 11). Each lane must do exactly the
floating-point operations the old per-column search did, so every value, limit, binding,
governing slew angle and stroke is compared with ``==`` (NaN where both are empty) against
:func:`chart_reference.reference_capacity`, the old search kept in the tests.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from chart_reference import reference_capacity, reference_greatest_reach_mm
from duty_machines import duty_machine
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strategies import duty_machines, machines, named, variant

from railspectrum.chart import (
    SectorSpec,
    _tip_pose,
    default_heights_mm,
    default_radii_mm,
    greatest_reach_mm,
    lift_capacity,
    lift_chart,
)
from railspectrum.errors import InputError
from railspectrum.kinematics import arm_pose
from railspectrum.machine import Machine

#: The compared arrays: reference key → LiftCapacity attribute.
FIELDS = {"mass": "mass_kg", "limit": "limit", "binding": "binding",
          "slew": "governing_slew_deg", "strokes": "strokes_mm"}


def _assert_same(machine: Machine, radii: np.ndarray, heights: np.ndarray,
                 **kw: object) -> int:
    """lift_capacity equals the old search at the points; returns the filled cells."""
    ref = reference_capacity(machine, radii, heights, **kw)  # type: ignore[arg-type]
    cap = lift_capacity(machine, radii, heights, **kw)  # type: ignore[arg-type]
    for key, attr in FIELDS.items():
        got = getattr(cap, attr)
        assert got.dtype == ref[key].dtype and got.shape == ref[key].shape, key
        assert np.array_equal(got, ref[key], equal_nan=True), key
    return int(np.isfinite(cap.mass_kg).sum())


def _grid(machine: Machine, radii: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    rr, hh = np.meshgrid(default_radii_mm(machine) if radii is None else radii,
                         default_heights_mm())
    return rr.ravel(), hh.ravel()


@pytest.fixture(scope="module")
def duties(tmp_path_factory: pytest.TempPathFactory) -> Machine:
    return duty_machine(tmp_path_factory.mktemp("duties"))[0]


def test_default_chart_is_the_old_search(duties: Machine) -> None:
    duty = "rail lift-and-carry, axle free"
    assert _assert_same(duties, *_grid(duties), duty=duty) > 0


@pytest.mark.slow
def test_default_chart_of_every_duty_is_the_old_search(duties: Machine) -> None:
    radii, heights = _grid(duties)
    for duty in duties.duties:
        assert _assert_same(duties, radii, heights, duty=duty.name) > 0, duty.name


@pytest.mark.slow
@pytest.mark.parametrize("name", ["default", "compact-offaxis", "long-reach", "fragile"])
def test_named_machines_are_the_old_search(name: str) -> None:
    machine = named(name)
    assert _assert_same(machine, *_grid(machine)) > 0


@pytest.mark.slow
def test_fine_radii_are_the_old_search() -> None:
    # Many lanes: the narrow columns are evaluated apart from all round (_Objective).
    machine = named("default")
    radii = np.arange(1000.0, greatest_reach_mm(machine), 250.0)
    assert _assert_same(machine, *_grid(machine, radii), samples=128) > 100


@pytest.mark.slow
@pytest.mark.parametrize("kw", [
    {"sectors": (SectorSpec("a", -20.0, 35.0), SectorSpec("b", 10.0, 95.0)),
     "all_round_step_deg": 5.0},
    {"gravity": [0.3, -9.7, 0.2]},
    {"all_round_step_deg": 30.0, "sectors": (SectorSpec("c", 88.0, 92.0),)},
])
def test_sectors_and_gravity_are_the_old_search(duties: Machine, kw: dict[str, object]) -> None:
    for duty in duties.duties:
        assert _assert_same(duties, *_grid(duties), duty=duty.name, **kw) > 0


@pytest.mark.slow
def test_cant_and_slew_range_are_the_old_search(duties: Machine) -> None:
    canted = variant(duties, **{"track.cant_mm": 150.0, "track.gradient_permille": 10.0})
    limited = variant(duties, **{"working_field.slew_min_deg": -30.0,
                                 "working_field.slew_max_deg": 100.0})
    for machine in (canted, limited):
        for duty in machine.duties:
            assert _assert_same(machine, *_grid(machine), duty=duty.name) > 0


POINTS = st.lists(st.tuples(st.floats(0.0, 9000.0), st.floats(-4000.0, 7000.0)),
                  min_size=1, max_size=6)


def _random_points(machine: Machine, points: list[tuple[float, float]]
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The drawn points, and a few inside the reach (so that some cells are filled)."""
    try:
        reach = greatest_reach_mm(machine)
    except InputError:
        reach = 3000.0
    r = [p[0] for p in points] + [0.4 * reach, 0.7 * reach, 0.95 * reach]
    h = [p[1] for p in points] + [0.0, 1000.0, -1000.0]
    return np.array(r), np.array(h)


@settings(max_examples=10, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(machines(), POINTS, st.sampled_from([10.0, 45.0]))
def test_random_machines_are_the_old_search(machine: Machine, points: list[tuple[float, float]],
                                            step: float) -> None:
    radii, heights = _random_points(machine, points)
    try:
        _assert_same(machine, radii, heights, all_round_step_deg=step, samples=48,
                     refine_samples=7)
    except InputError:  # a machine whose arm tip never enters its working field
        pass


@settings(max_examples=6, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(duty_machines(), POINTS, st.sampled_from(["locked", "free"]))
def test_random_duties_are_the_old_search(machine: Machine, points: list[tuple[float, float]],
                                          duty: str) -> None:
    radii, heights = _random_points(machine, points)
    try:
        _assert_same(machine, radii, heights, duty=duty, all_round_step_deg=20.0,
                     sectors=(SectorSpec("s", -15.0, 25.0),), samples=48, refine_samples=7)
    except InputError:
        pass


@settings(max_examples=20, deadline=None)
@given(machines(), st.integers(0, 2**32 - 1))
def test_tip_pose_is_arm_poses_tip(machine: Machine, seed: int) -> None:
    rng = np.random.default_rng(seed)
    lo = np.array([c.length_min_mm for c in machine.cylinders])[:, None]
    hi = np.array([c.length_max_mm for c in machine.cylinders])[:, None]
    strokes = lo + (hi - lo) * rng.random((3, 50))
    full, tip = arm_pose(machine, strokes), _tip_pose(machine, strokes)
    for point in ("O6", "load"):
        assert np.array_equal(tip.u[point], full.u[point], equal_nan=True)
        assert np.array_equal(tip.v[point], full.v[point], equal_nan=True)


@settings(max_examples=15, deadline=None)
@given(machines())
def test_greatest_reach_is_the_old_search(machine: Machine) -> None:
    try:
        expected = reference_greatest_reach_mm(machine)
    except InputError:
        with pytest.raises(InputError):
            greatest_reach_mm(machine)
        return
    assert greatest_reach_mm(machine) == expected


@pytest.mark.parametrize("name", ["default", "compact-offaxis", "long-reach", "fragile"])
def test_greatest_reach_of_the_named_machines_is_the_old_search(name: str) -> None:
    assert greatest_reach_mm(named(name)) == reference_greatest_reach_mm(named(name))


def test_greatest_reach_is_remembered_per_machine(tmp_path: Path) -> None:
    machine = named("default")
    first = greatest_reach_mm(machine)
    assert greatest_reach_mm(machine) == first
    other = variant(machine, **{"links[3].length_mm": machine.links[2].length_mm + 500.0})
    assert greatest_reach_mm(other) > first
    assert greatest_reach_mm(machine) == first


def test_chart_of_a_machine_is_unchanged_by_other_charts() -> None:
    # The engine groups and the remembered reach carry nothing from one chart to the next.
    machine = named("default")
    before = lift_chart(machine, [0.0, 3000.0], [4500.0, 6000.0])
    lift_chart(named("long-reach"))
    after = lift_chart(machine, [0.0, 3000.0], [4500.0, 6000.0])
    assert before.table.equals(after.table)
