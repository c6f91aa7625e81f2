"""``check``: every duty on its own support, where a duty cannot hold its tool, and the
plausibility warnings of a rail machine."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from railspectrum import load_machine
from railspectrum.check import (
    check_machine,
    plausibility_warnings,
    tool_exceeds_rating,
    tool_not_permitted,
)
from railspectrum.engine import Engine
from railspectrum.field import field_mask, stroke_grid
from railspectrum.kinematics import arm_pose
from railspectrum.machine import Machine, with_overrides

DEFAULT_TEXT = (resources.files("railspectrum.machines") / "default-22t.toml").read_text(
    encoding="utf-8")
FREE = "rail lift-and-carry, axle free"


def _file(tmp_path: Path, text: str, name: str = "m.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _item(key: str, value: str) -> str:
    """A line of ``check``'s list: the keys are as wide as the longest, the built-in
    machine's "duty 'rail lift-and-carry, axle free'"."""
    return f"  {key:<37}  {value}"


def _tonnes(text: str = DEFAULT_TEXT) -> str:
    return (text.replace("mass_kg = 9000 ", "mass_kg = 9 ", 1)
            .replace("mass_kg = 7800 ", "mass_kg = 7.8 ", 1))


@pytest.fixture(scope="module")
def canted() -> Machine:
    return with_overrides(load_machine(None), {"track.cant_mm": 150})


# --------------------------------------------------------------------------------------
# Where the tool alone exceeds the rating


def test_tool_exceeds_rating_is_below_the_tool_or_nothing() -> None:
    rated = np.array([-1.0, 0.0, 199.0, 200.0 * (1 - 1e-13), 200.0, 5000.0])
    assert tool_exceeds_rating(rated, 200.0).tolist() == [True, True, True, False, False,
                                                          False]
    assert tool_exceeds_rating(np.array([0.0, 1.0]), 0.0).tolist() == [True, False]


def test_the_freed_axle_on_cant_cannot_hold_its_tool_toward_the_low_rail(
        canted: Machine) -> None:
    bad = tool_not_permitted(canted, FREE)
    # The same configurations as the engine's: m_t below the hook's 200 kg.
    pose = arm_pose(canted, stroke_grid(canted, 17))
    field_pose = pose.subset(field_mask(canted, pose))
    rated = Engine(canted, field_pose, duty=FREE).evaluate(np.arange(0.0, 360.0, 2.0)).mt_kg
    assert np.array_equal(bad.mask, rated < 200.0)
    assert (bad.count, bad.configurations) == (34_561, 717_300)
    assert bad.slew_arc_deg == (122.0, 220.0)  # around φ2 = 180°, toward the low rail -x
    assert not bad.everywhere
    assert bad.words() == (
        "the hook (200 kg) alone exceeds the rating in 4.8 % of the configurations (34,561 "
        "of 717,300): φ2 = 122° to 220°, reach 2,771 to 6,903 mm, height -2,551 to 4,546 mm")
    assert bad.cures == (
        'lock the axle (axle = "locked")',
        "--slew-min -138 --slew-max 120 (keeps 72.2 % of the configurations)",
        "--max-reach 2,700 (keeps 35.6 % of the configurations)")
    # The cures hold: a working-field limit leaves none of those configurations.
    for values in ({"working_field.slew_min_deg": -138, "working_field.slew_max_deg": 120},
                   {"working_field.max_reach_mm": 2700}):
        assert tool_not_permitted(with_overrides(canted, values), FREE).count == 0
    for duty in ("paper", "rail static, axle locked"):
        assert tool_not_permitted(canted, duty).count == 0


def test_an_arc_across_zero_is_named_from_its_start() -> None:
    from railspectrum.check import _arc

    grid = np.arange(0.0, 360.0, 2.0)
    assert _arc(np.array([0.0, 2.0, 356.0, 358.0]), grid) == (356.0, 2.0)
    assert _arc(grid, grid) == (0.0, 360.0)
    assert _arc(np.array([90.0]), grid) == (90.0, 90.0)
    assert _arc(np.array([]), grid) is None


def test_check_names_where_a_free_axle_cannot_hold_its_tool(run_cli: Any) -> None:
    code, out, err = run_cli(["check", "--cant", "150"])
    assert code == 0, err
    lines = out.splitlines()
    at = lines.index(_item(f"duty {FREE!r}", "axle free, k_s 1.5, k_h 1.149; rated 0 to "
                           "13,869 kg (0 in 0.3 % of the configurations)"))
    assert lines[at + 1] == _item(
        "  not permitted", "the hook (200 kg) alone exceeds the rating in 4.8 % of the "
        "configurations (34,561 of 717,300): φ2 = 122° to 220°, reach 2,771 to 6,903 mm, "
        "height -2,551 to 4,546 mm")
    assert lines[at + 2] == _item(
        "  would cure it", 'lock the axle (axle = "locked"); or --slew-min -138 --slew-max '
        "120 (keeps 72.2 % of the configurations); or --max-reach 2,700 (keeps 35.6 % of the "
        "configurations) (on the check's grid: check again with it)")
    assert out.endswith("machine check passed\n")


def test_check_gives_the_empty_machines_stability_per_support(run_cli: Any) -> None:
    code, out, err = run_cli(["check", "--cant", "150"])
    assert code == 0, err
    assert _item("empty machine stability", "centre of gravity (projected along g) at least "
                 "333 mm inside the support rectangle (closest: edge x-, φ2 = 180°); duties "
                 "'paper', 'rail static, axle locked', 'carry in wind, braking'"
                 ) in out.splitlines()
    assert _item("empty machine, front axle free", "centre of gravity (projected along g) "
                 "outside the three-point support triangle in 0.2 % of the grid's "
                 "configurations, up to 28 mm (edge O14-pivot, φ2 = 172°): the empty machine "
                 "tips there; duty 'rail lift-and-carry, axle free'") in out.splitlines()
    rep = check_machine(load_machine(None))
    rectangle, triangle = rep.margins
    assert (rectangle.free_axle, triangle.free_axle) == ("none", "front")
    assert rectangle.margin_mm == rep.stability_margin_mm
    assert triangle.edge == "O12-pivot" and 0 < triangle.margin_mm < rectangle.margin_mm
    assert [d.margin for d in rep.duties] == [rectangle, rectangle, triangle, rectangle]
    assert rep.ok and not rep.warnings


def test_a_duty_permitted_nowhere_fails(tmp_path: Path, run_cli: Any) -> None:
    # A tool heavier than any rating (factors are at most 10: a heavy tool, not an
    # absurd factor, is what a duty cannot hold).
    text = DEFAULT_TEXT.replace("mass_kg = 200                      # [estimate] m6",
                                "mass_kg = 20000                    # [estimate] m6", 1)
    assert text != DEFAULT_TEXT
    path = _file(tmp_path, text)
    code, out, err = run_cli(["check", str(path)])
    assert code == 1
    assert _item("  not permitted", "the hook (20,000 kg) alone exceeds the rating in 100.0 % "
                 "of the configurations (717,300 of 717,300): all round, reach 1,501 to "
                 "6,903 mm, height -3,084 to 5,127 mm") in out.splitlines()
    assert err.startswith("railspectrum: check failed: duty 'paper' cannot hold its tool: the "
                          "hook (20,000 kg) alone exceeds its rating in every position of the "
                          "working field\n")


def test_masses_typed_in_tonnes_fail_the_check(tmp_path: Path, run_cli: Any) -> None:
    code, out, err = run_cli(["check", str(_file(tmp_path, _tonnes()))])
    assert code == 1
    assert err.startswith("railspectrum: check failed: the empty machine tips over edge x+ ")
    warnings = [ln.split(None, 1)[1] for ln in out.splitlines() if ln.startswith("  warning ")]
    assert warnings == [
        "undercarriage.mass_kg = 9: looks like tonnes (9 t = 9,000 kg); masses are in kg",
        "platform.mass_kg = 7.8: looks like tonnes (7.8 t = 7,800 kg); masses are in kg",
        "machine mass (without the tool) = 3,962 kg: rail-road excavators weigh about 8–40 t",
    ]
    assert "    not permitted " in out


# --------------------------------------------------------------------------------------
# Plausibility warnings


@pytest.mark.parametrize(("old", "new", "warning"), [
    ("half_gauge_mm = 717 ", "half_gauge_mm = 7170 ",
     "track.half_gauge_mm = 7,170 mm: a rail gauge of 14,340 mm; standard gauge is 1,435 mm "
     "(a1 about 717 mm; gauges in use 600–1,676 mm)"),
    ("supply_pressure_mpa = 33 ", "supply_pressure_mpa = 330 ",
     "cylinders[1].supply_pressure_mpa = 330 MPa: looks like bar (330 bar = 33 MPa); "
     "excavator hydraulics work at 20–45 MPa"),
    ("supply_pressure_mpa = 33 ", "supply_pressure_mpa = 12 ",
     "cylinders[1].supply_pressure_mpa = 12 MPa: outside the usual 20–45 MPa of excavator "
     "hydraulics"),
    ("com_mm = [-900, 600]", "com_mm = [200, 600]",
     "platform.com_mm[0] = 200 mm: the platform's centre of mass (with its counterweight) "
     "should be behind the slew axis, x < 0 in the platform frame"),
    ("half_wheelbase_mm = 2400 ", "half_wheelbase_mm = 24000 ",
     "track.half_wheelbase_mm = 24,000 mm: a wheelbase of 48,000 mm between the rail axles; "
     "rail-road excavators have 1,500–8,000 mm (the paper's machine 4,800 mm)"),
    ("half_wheelbase_mm = 2400 ", "half_wheelbase_mm = 700 ",
     "track.half_wheelbase_mm = 700 mm: a wheelbase of 1,400 mm between the rail axles; "
     "rail-road excavators have 1,500–8,000 mm (the paper's machine 4,800 mm)"),
    ("mass_kg = 9000 ", "mass_kg = 39000 ",
     "machine mass (without the tool) = 50,745 kg: rail-road excavators weigh about 8–40 t"),
])
def test_plausibility_warnings(old: str, new: str, warning: str, tmp_path: Path) -> None:
    assert old in DEFAULT_TEXT
    machine = load_machine(_file(tmp_path, DEFAULT_TEXT.replace(old, new, 1)))
    assert warning in plausibility_warnings(machine)


def test_a_wheelbase_shorter_than_the_gauge_is_said(tmp_path: Path) -> None:
    text = (DEFAULT_TEXT.replace("half_gauge_mm = 717 ", "half_gauge_mm = 838 ", 1)
            .replace("half_wheelbase_mm = 2400 ", "half_wheelbase_mm = 800 ", 1))
    assert plausibility_warnings(load_machine(_file(tmp_path, text))) == [
        "track.half_wheelbase_mm = 800 mm: shorter than the half gauge a1 = 838 mm; a "
        "rail-road excavator's rail axles are farther apart than its wheels across the track"]


def test_plausibility_of_the_track(default_machine: Machine) -> None:
    assert plausibility_warnings(default_machine) == []
    assert plausibility_warnings(with_overrides(default_machine, {"track.cant_mm": 180})) == []
    assert plausibility_warnings(with_overrides(default_machine, {"track.cant_mm": -200})) == [
        "track.cant_mm = -200 mm: beyond the usual maximum cant of 0–180 mm"]
    assert plausibility_warnings(with_overrides(
        default_machine, {"track.gradient_permille": 60})) == [
        "track.gradient_permille = 60 ‰: steeper than the usual 0–40 ‰ of railway lines"]


def test_check_prints_the_warnings_and_passes(tmp_path: Path, run_cli: Any) -> None:
    text = DEFAULT_TEXT.replace("half_gauge_mm = 717 ", "half_gauge_mm = 7170 ", 1)
    code, out, err = run_cli(["check", str(_file(tmp_path, text))])
    assert (code, err) == (0, "")
    assert _item("warning", "track.half_gauge_mm = 7,170 mm: a rail gauge of 14,340 mm; "
                 "standard gauge is 1,435 mm (a1 about 717 mm; gauges in use 600–1,676 mm)") \
        in out.splitlines()
    assert out.endswith("machine check passed\n")
