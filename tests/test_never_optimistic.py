"""The defaults never over-rate: the slew angles cover the circle the case needs, the chart
takes the worse side, no rating is negative, ranges land on their STOP, and the all-round
value is the continuous minimum (docs/model.md, "Which slew angles a sweep covers").
"""

from __future__ import annotations

import copy
import json
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strategies import duty_machine_dicts, machine_dict

from railspectrum import cli
from railspectrum.chart import NOT_PERMITTED, lift_capacity, lift_chart
from railspectrum.engine import Engine
from railspectrum.errors import InputError
from railspectrum.field import field_mask, stroke_grid
from railspectrum.kinematics import arm_pose
from railspectrum.machine import Machine, load_machine, validate_machine, with_overrides
from railspectrum.ranges import parse_range
from railspectrum.sweep import SweepSettings, parse_slew, run_sweep
from railspectrum.symmetry import (
    coverage_warning,
    covers_circle,
    default_slew_deg,
    mirror_conditions,
    slew_symmetry,
)

FULL = tuple(float(a) for a in range(0, 360, 2))


@pytest.fixture(scope="module")
def machine() -> Machine:
    return load_machine()


def _extremes(m: Machine, slews: tuple[float, ...] | None, duty: str | None = None,
              n: int = 5) -> tuple[float, float]:
    r = run_sweep(m, SweepSettings(slews, n, duty=duty)).summary["results"]
    return r["smallest_allowable_mass_kg"]["value"], r["largest_wheel_load_kN"]["value"]


# --------------------------------------------------------------------------------------
# The default slew range


@pytest.mark.parametrize(("overrides", "duty", "symmetry", "count"), [
    ({}, None, "both axes", 46),
    ({"track.cant_mm": 150.0}, None, "x axis", 91),
    ({"track.gradient_permille": 10.0}, None, "z axis", 91),
    ({"track.cant_mm": 150.0, "track.gradient_permille": 10.0}, None, "none", 180),
    ({}, "rail lift-and-carry, axle free", "z axis", 91),
    ({"track.cant_mm": -80.0}, "rail lift-and-carry, axle free", "none", 180),
])
def test_the_default_range_is_decided_by_the_case(machine: Machine, overrides: dict[str, Any],
                                                  duty: str | None, symmetry: str,
                                                  count: int) -> None:
    m = with_overrides(machine, overrides)
    choice = default_slew_deg(m, duty)
    assert choice.symmetry == symmetry == slew_symmetry(m, duty)
    assert len(choice.slew_deg) == count
    assert covers_circle(m, choice.slew_deg, choice.symmetry)


def test_the_reproduction_canted_track_is_rated_over_the_low_rail(machine: Machine) -> None:
    m = with_overrides(machine, {"track.cant_mm": 150.0})
    r = run_sweep(m, SweepSettings()).summary
    low = r["results"]["smallest_allowable_mass_kg"]
    assert round(low["value"]) == 840 and low["slew_deg"] == 180.0
    assert low["limited_by"] == "stability"
    assert r["settings"]["slew_deg"]["symmetry"] == "x axis"
    assert r["settings"]["slew_deg"]["covers_circle"] is True
    assert r["results"]["warnings"] == []
    full = run_sweep(m, SweepSettings(FULL)).summary["results"]
    assert full["smallest_allowable_mass_kg"]["value"] == pytest.approx(low["value"], rel=1e-12)
    assert full["largest_wheel_load_kN"]["value"] == pytest.approx(
        r["results"]["largest_wheel_load_kN"]["value"], rel=1e-12)


def test_a_quadrant_on_canted_track_is_computed_and_said(machine: Machine) -> None:
    m = with_overrides(machine, {"track.cant_mm": 150.0})
    s = run_sweep(m, SweepSettings(tuple(parse_slew("0:90:2")), 5)).summary
    assert s["settings"]["slew_deg"]["covers_circle"] is False
    assert s["results"]["warnings"] == [
        "the slew angles 0–90° cover only part of the circle on this track; the least "
        "rating may lie outside (--slew 0:358:2 covers it)"]


def test_the_level_default_is_the_quadrant(machine: Machine) -> None:
    s = run_sweep(machine, SweepSettings(None, 5)).summary["settings"]["slew_deg"]
    assert (s["start"], s["stop"], s["step"], s["count"]) == (0.0, 90.0, 2.0, 46)
    assert s["symmetry"] == "both axes" and s["covers_circle"] is True


def test_a_mirror_the_engine_does_not_show_is_not_taken(machine: Machine,
                                                         monkeypatch: pytest.MonkeyPatch
                                                         ) -> None:
    # Conditions that claim both mirrors on canted track: the proof on the engine refuses
    # the one that does not hold (x → −x), and keeps the one that does.
    import railspectrum.symmetry as sym

    m = with_overrides(machine, {"track.cant_mm": 150.0})
    monkeypatch.setattr(sym, "mirror_conditions", lambda *a, **k: (True, True))
    assert sym.slew_symmetry(m) == "x axis"
    monkeypatch.setattr(sym, "mirror_conditions", lambda *a, **k: (False, True))
    assert sym.slew_symmetry(m) == "none"


def _asymmetric(raw: dict[str, Any], cant: float, gradient: float, offset: float,
                axle: str) -> Machine:
    raw = copy.deepcopy(raw)
    raw["track"]["cant_mm"] = cant
    raw["track"]["gradient_permille"] = gradient
    raw["track"]["oscillating_axle"] = axle
    raw["undercarriage"]["com_mm"][2] = offset
    return validate_machine(raw, "<random asymmetric machine>")


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(raw=duty_machine_dicts(),
       cant=st.sampled_from([0.0, 60.0, -150.0]),
       gradient=st.sampled_from([0.0, 8.0, -25.0]),
       offset=st.sampled_from([0.0, 150.0, -300.0]),
       axle=st.sampled_from(["front", "rear"]),
       duty=st.sampled_from(["locked", "free"]))
def test_the_default_range_equals_the_full_circle(raw: dict[str, Any], cant: float,
                                                 gradient: float, offset: float, axle: str,
                                                 duty: str) -> None:
    m = _asymmetric(raw, cant, gradient, offset, axle)
    try:
        default = _extremes(m, None, duty)
    except InputError:  # an empty working field: nothing to compare
        return
    full = _extremes(m, FULL, duty)
    for a, b in zip(default, full, strict=True):
        if a is None or b is None:
            assert a is None and b is None
        else:
            assert a == pytest.approx(b, rel=1e-12, abs=1e-9)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(raw=duty_machine_dicts(com_on_axis=True, axis_at_origin=True, symmetric=True))
def test_on_symmetric_cases_the_quadrant_is_the_full_circle(raw: dict[str, Any]) -> None:
    m = validate_machine(raw, "<random symmetric machine>")
    assert slew_symmetry(m, "locked") == "both axes"
    try:
        quadrant = _extremes(m, tuple(parse_slew("0:90:2")), "locked")
    except InputError:
        return
    full = _extremes(m, FULL, "locked")
    for a, b in zip(quadrant, full, strict=True):
        if a is not None:
            assert a == pytest.approx(b, rel=1e-12, abs=1e-9)


def test_the_slew_range_of_the_working_field_is_swept_whole(machine: Machine) -> None:
    raw = machine_dict(machine)
    raw["working_field"] = {**raw.get("working_field", {}), "slew_min_deg": 150.0,
                            "slew_max_deg": 210.0}
    raw["track"]["cant_mm"] = 150.0
    m = validate_machine(raw, "<limited>")
    choice = default_slew_deg(m)
    assert choice.slew_deg[0] == 150.0 and choice.slew_deg[-1] == 210.0
    assert mirror_conditions(m) == (True, False)  # 150°…210° is its own mirror about 180°


# --------------------------------------------------------------------------------------
# Ranges


def test_ranges_land_on_their_stop() -> None:
    assert parse_range("0:90:4").values().tolist()[-3:] == [84.0, 88.0, 90.0]
    assert parse_range("0:90:2").values().size == 46
    assert parse_range("3000:max:1500", allow_max=True).values(6903.0).tolist() == [
        3000.0, 4500.0, 6000.0, 6903.0]
    with pytest.raises(InputError, match="has 3 values; at most 2"):
        parse_range("0:1:0.6", max_count=2).values()


def test_each_direction_is_evaluated_once(machine: Machine) -> None:
    s = run_sweep(machine, SweepSettings(tuple(parse_slew("0:360:2")), 3)).summary
    sl = s["settings"]["slew_deg"]
    assert sl["count"] == 180 and sl["stop"] == 358.0 and sl["repeated_directions"] == 1


@pytest.mark.parametrize("angle", [1e300, -3600.5, 1e6])
def test_slew_angles_are_bounded(angle: float) -> None:
    with pytest.raises(InputError, match="outside the plausible range ±3,600°"):
        SweepSettings((angle,))
    with pytest.raises(InputError, match="outside the plausible range ±3,600°"):
        parse_slew(f"{angle!r}")


def test_cli_slew_bound_and_warning(capsys: pytest.CaptureFixture[str],
                                    tmp_path: Any) -> None:
    assert cli.main(["run", "--no-figures", "--slew", "1e300", "--positions", "27",
                     "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == ("railspectrum: error: --slew '1e300': 1e+300° is outside the "
                           "plausible range ±3,600° (an angle and the same angle ± 360° "
                           "are one direction)")
    assert cli.main(["run", "--no-figures", "--cant", "150", "--slew", "0:90:2",
                     "--positions", "27", "--out", str(tmp_path / "b")]) == 0
    err = capsys.readouterr().err
    assert ("railspectrum: warning: the slew angles 0–90° cover only part of the circle on "
            "this track") in err
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert summary["results"]["warnings"] == [coverage_warning(np.arange(0.0, 91.0, 2.0))]


# --------------------------------------------------------------------------------------
# The chart


def test_the_chart_takes_the_worse_side(machine: Machine) -> None:
    m = with_overrides(machine, {"track.cant_mm": 150.0, "track.gradient_permille": 10.0})
    ch = lift_chart(m, [0.0, 3000.0], [3000.0, 4500.0])
    names = [s.name for s in ch.sectors]
    assert names[:3] == ["over the side", "over the end", "all round"]
    assert names[3:7] == ["over the +x side", "over the -x side", "over the front end (+z)",
                          "over the rear end (-z)"]
    keys = [s.key for s in ch.sectors]
    assert keys[:2] == ["0,180", "90,270"] and keys[3:7] == ["0", "180", "90", "270"]
    side = np.fmin(ch.mass_kg[3], ch.mass_kg[4])
    end = np.fmin(ch.mass_kg[5], ch.mass_kg[6])
    np.testing.assert_array_equal(ch.mass_kg[0], side)
    np.testing.assert_array_equal(ch.mass_kg[1], end)
    # Over the side on this track is the low (-x) rail's side: φ2 = 180°.
    assert np.all(ch.governing_slew_deg[0][np.isfinite(ch.mass_kg[0])] == 180.0)
    assert np.all(ch.mass_kg[2][np.isfinite(ch.mass_kg[2])]
                  <= ch.mass_kg[0][np.isfinite(ch.mass_kg[2])] * (1 + 1e-12))


def test_the_level_chart_keeps_its_three_columns(machine: Machine) -> None:
    ch = lift_chart(machine, [0.0], [3000.0], duty="paper")
    assert [s.key for s in ch.sectors] == ["0", "90", "all round"]


def test_all_round_is_the_continuous_minimum(machine: Machine) -> None:
    m = with_overrides(machine, {"track.cant_mm": 150.0})
    duty = "rail lift-and-carry, axle free"
    cap = lift_capacity(m, [3000.0, 4500.0], [0.0, 1500.0], duty=duty)
    k = [s.name for s in cap.modes].index("all round")
    pose = arm_pose(m, cap.strokes_mm[:, k, :])
    engine = Engine(m, pose, duty=duty)
    dense = engine.evaluate(np.arange(0.0, 360.0, 0.01)).mt_kg.min(axis=0)
    assert np.all(cap.mass_kg[k] <= dense * (1 + 1e-6))
    assert np.all(cap.governing_slew_deg[k] % 2 != 0)  # found between the 2° samples


def test_no_negative_rating_in_the_chart(machine: Machine) -> None:
    m = with_overrides(machine, {"track.cant_mm": 150.0})
    ch = lift_chart(m, [0.0, 1500.0], [6000.0], duty="rail lift-and-carry, axle free")
    finite = ch.payload_kg[np.isfinite(ch.payload_kg)]
    assert finite.size and np.all(finite >= 0)
    refused = (ch.limit >= 0) & ~ch.permitted
    assert refused.any()
    assert np.all(np.isnan(ch.payload_kg[refused]))
    rows = ch.table.to_pylist()
    assert {r["permitted"] for r in rows if r["limit"] is not None} == {True, False}
    assert all(r["payload_kg"] is None for r in rows if r["permitted"] is False)
    assert NOT_PERMITTED == "not permitted: the tool alone exceeds the rating"


def test_the_default_radii_reach_the_greatest_reach(machine: Machine) -> None:
    from railspectrum.chart import default_radii_mm, greatest_reach_mm

    radii = default_radii_mm(machine)
    assert radii[-1] == math.floor(greatest_reach_mm(machine)) > 6000.0


def test_field_positions_are_unchanged_by_the_proof(machine: Machine) -> None:
    # The proof's own engine is small: 5 strokes per cylinder inside the field.
    pose = arm_pose(machine, stroke_grid(machine, 5))
    assert field_mask(machine, pose).sum() > 0


# --------------------------------------------------------------------------------------
# A machine that fails check is not computed


def _tonnes_file(tmp_path: Any) -> Any:
    import re
    from importlib import resources

    text = (resources.files("railspectrum.machines") / "default-22t.toml").read_text(
        encoding="utf-8")
    text = re.sub(r"(\[undercarriage\][^\[]*?mass_kg = )9000", r"\g<1>9", text, flags=re.S)
    text = re.sub(r"(\[platform\][^\[]*?mass_kg = )7800", r"\g<1>7.8", text, flags=re.S)
    path = tmp_path / "tonnes.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize("command", [
    ["run", "--no-figures", "--positions", "27"],
    pytest.param(["chart", "--radii", "3000", "--heights", "0"], marks=pytest.mark.slow),
    ["tools", "CATALOGUE", "--no-figures", "--positions", "27"],
])
def test_commands_refuse_a_machine_that_fails_check(command: list[str], tmp_path: Any,
                                                    run_cli: Any) -> None:
    path = _tonnes_file(tmp_path)
    catalogue = tmp_path / "tools.toml"
    assert run_cli(["tools", "--example", "--out", str(catalogue)])[0] == 0
    args = [str(catalogue) if a == "CATALOGUE" else a for a in command]
    out = tmp_path / "out"
    at = 2 if args[0] == "tools" else 1
    full = [*args[:at], str(path), *args[at:], "--out", str(out)]
    code, _, err = run_cli(full)
    assert code == 1
    assert err.splitlines() == [
        "railspectrum: check failed: the empty machine tips over edge x+ at slew 0° (centre "
        "of gravity 2369 mm outside)",
        f"railspectrum: see `railspectrum check {path}` for the details; --no-check "
        f"computes anyway, every output marked '(machine failed check)'"]
    assert not out.exists()
    code, _, err = run_cli([*full, "--no-check"])
    assert code == 0, err
    assert err.startswith(f"railspectrum: warning: {path} fails the machine check (the empty "
                          f"machine tips over edge x+")
    if args[0] == "run":
        summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        assert summary["machine"]["file"] == f"{path} (machine failed check)"
    else:
        manifest = json.loads((out / "manifest.json").read_text(encoding="utf-8"))
        assert "(machine failed check)" in json.dumps(manifest)


@pytest.mark.slow
def test_a_study_sweeps_the_circle_each_variant_needs(tmp_path: Any, run_cli: Any) -> None:
    import pyarrow.parquet as pq

    from railspectrum.check import gate_problems

    path = tmp_path / "study.toml"
    path.write_text('machine = "default-22t"\n[sweep]\npositions = 125\n[design]\n'
                    'kind = "grid"\n[variables]\n"track.cant_mm" = [0, 150]\n'
                    '"undercarriage.mass_kg" = [9000, 9]\n"platform.mass_kg" = [7800, 7.8]\n',
                    encoding="utf-8")
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o"),
                            "--scheduler", "sync"])
    assert code == 0, err
    rows = pq.read_table(tmp_path / "o" / "study.parquet").to_pylist()
    assert len(rows) == 8
    raw = machine_dict(load_machine())
    for row in rows:
        r = copy.deepcopy(raw)
        r["track"]["cant_mm"] = float(row["track.cant_mm"])
        r["undercarriage"]["mass_kg"] = float(row["undercarriage.mass_kg"])
        r["platform"]["mass_kg"] = float(row["platform.mass_kg"])
        variant = validate_machine(r, "<variant>")
        problems = gate_problems(variant, 5)
        if problems:  # not computed: the row carries the check's first failure
            assert row["error"] == f"machine failed check: {problems[0]}"
            assert row["smallest_allowable_mass_kg"] is None
            continue
        plain = run_sweep(variant, SweepSettings(None, 5)).summary["results"]
        assert row["error"] is None
        assert row["smallest_allowable_mass_kg"] == plain["smallest_allowable_mass_kg"]["value"]
        assert row["largest_wheel_load_kN"] == plain["largest_wheel_load_kN"]["value"]
    tonnes = [r for r in rows if r["undercarriage.mass_kg"] == 9 and r["platform.mass_kg"] == 7.8]
    assert tonnes and all(r["error"].startswith("machine failed check: the empty machine tips")
                          for r in tonnes)


# --------------------------------------------------------------------------------------
# --max-wheel-load is a limit of the rating


def _with_limit(m: Machine, kn: float) -> Machine:
    return with_overrides(m, {"track.max_wheel_load_kN": kn})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(raw=duty_machine_dicts(), support=st.sampled_from(["no-tension", "linear"]),
       duty=st.sampled_from(["locked", "free"]), share=st.floats(0.3, 0.9),
       cant=st.sampled_from([0.0, 120.0]))
def test_the_rated_mass_puts_the_largest_wheel_on_the_limit(
        raw: dict[str, Any], support: str, duty: str, share: float, cant: float) -> None:
    from railspectrum.engine import LIMITS

    raw = copy.deepcopy(raw)
    raw["track"]["cant_mm"] = cant
    m0 = validate_machine(raw, "<random>")
    pose = arm_pose(m0, stroke_grid(m0, 4))
    pose = pose.subset(field_mask(m0, pose))
    if pose.size == 0:
        return
    angles = np.arange(0.0, 360.0, 30.0)
    free = Engine(m0, pose, support=support, duty=duty).evaluate(angles)  # type: ignore[arg-type]
    peak = float(np.fmax.reduce(free.wheel_n.ravel())) / 1e3
    if not math.isfinite(peak):
        return
    limit = max(share * peak, 1.0)
    m = _with_limit(m0, limit)
    block = Engine(m, pose, support=support, duty=duty).evaluate(angles)  # type: ignore[arg-type]
    code = LIMITS.index("max-wheel-load")
    wheel = np.fmax.reduce(block.wheel_n, axis=0) / 1e3
    governs = block.limited_by == code
    positive = block.mt_kg > 0
    np.testing.assert_allclose(wheel[governs & positive], limit, rtol=1e-9)
    stands = positive & np.isfinite(wheel)
    assert np.all(wheel[stands] <= limit * (1 + 1e-9))
    # The limit only lowers the rating, and where it does not govern, nothing changes.
    assert np.all(block.mt_kg <= free.mt_kg * (1 + 1e-12))
    np.testing.assert_array_equal(block.mt_kg[~governs], free.mt_kg[~governs])


def test_max_wheel_load_acts_in_point_chart_run_and_tools(machine: Machine, tmp_path: Any,
                                                          run_cli: Any) -> None:
    from railspectrum.engine import evaluate_point
    from railspectrum.tools import evaluate_tools, load_catalogue

    m = _with_limit(machine, 130.0)
    p = evaluate_point(m, 38.0, [1200.0, 1500.0, 2000.0])
    assert p.limited_by == "max-wheel-load"
    assert max(p.wheel_loads_kN.values()) == pytest.approx(130.0, rel=1e-9)
    doc = p.to_json_dict()
    assert doc["max_wheel_load_kN"] == 130.0 and doc["wheel_load_limit_exceeded"] is False
    assert doc["allowable_mass_kg"]["max_wheel_load"] == pytest.approx(p.mt_kg)
    plain = lift_chart(machine, [-1500.0, 0.0], [3000.0, 4500.0], duty="paper")
    at = evaluate_point(machine, float(plain.governing_slew_deg[0, 1, 0]),
                        plain.strokes_mm[:, 0, 1, 0])
    cap = 0.9 * max(at.wheel_loads_kN.values())  # below that cell's largest wheel load
    mc = _with_limit(machine, cap)
    ch = lift_chart(mc, [-1500.0, 0.0], [3000.0, 4500.0], duty="paper")
    assert "max-wheel-load" in ch.table.column("limit").to_pylist()
    governed = 0
    for k in range(len(ch.sectors)):
        for h in range(2):
            for r in range(2):
                if ch.limit[k, h, r] == 6:
                    governed += 1
                    q = evaluate_point(mc, float(ch.governing_slew_deg[k, h, r]),
                                       ch.strokes_mm[:, k, h, r])
                    assert max(q.wheel_loads_kN.values()) == pytest.approx(cap, rel=1e-9)
    assert governed
    assert np.all(np.nan_to_num(ch.mass_kg) <= np.nan_to_num(plain.mass_kg) * (1 + 1e-12))
    s = run_sweep(m, SweepSettings(None, 5)).summary["results"]
    assert s["largest_wheel_load_kN"]["value"] <= 130.0 * (1 + 1e-9)
    assert s["limited_by_share"]["max-wheel-load"] > 0
    code_, _, _ = run_cli(["tools", "--example", "--out", str(tmp_path / "t.toml")])
    assert code_ == 0
    cat = load_catalogue(tmp_path / "t.toml")
    for res in evaluate_tools(m, cat, SweepSettings(None, 5)):
        w = res.sweep.summary["results"]["largest_wheel_load_kN"]["value"]
        assert w is None or w <= 130.0 * (1 + 1e-9)


@pytest.mark.parametrize(("args", "message"), [
    (["point", "--slew", "1e300"],
     "railspectrum: error: --slew: must be a finite angle in degrees within ±3,600°, got "
     "1e+300"),
    (["run", "--no-figures", "--positions", "27", "--field-slew", "1e6"],
     "railspectrum: error: --field-slew: must be a finite angle in degrees within ±3,600°, "
     "got 1e+06"),
    (["run", "--no-figures", "--positions", "27", "--slew", "1e15"],
     "railspectrum: error: --slew '1e15': 1e+15° is outside the plausible range ±3,600° (an "
     "angle and the same angle ± 360° are one direction)"),
])
def test_every_slew_angle_is_bounded(args: list[str], message: str, tmp_path: Any,
                                     run_cli: Any) -> None:
    code, _, err = run_cli([*args, *(["--out", str(tmp_path / "o")] if args[0] == "run"
                                     else [])])
    assert code == 2 and err.strip() == message
    assert not (tmp_path / "o").exists()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(raw=duty_machine_dicts(), cant=st.sampled_from([0.0, 150.0]),
       tonnes=st.booleans())
def test_the_gate_finds_the_checks_problems(raw: dict[str, Any], cant: float,
                                            tonnes: bool) -> None:
    """The commands' gate (four slew angles for the empty machine's rectangle, duties until
    the tool is held) gives check_machine's problems, word for word."""
    from railspectrum.check import check_machine, gate_problems

    raw = copy.deepcopy(raw)
    raw["track"]["cant_mm"] = cant
    if tonnes:
        raw["undercarriage"]["mass_kg"] /= 1000.0
        raw["platform"]["mass_kg"] /= 1000.0
    m = validate_machine(raw, "<random>")
    full = check_machine(m, 5)
    expected = [] if full.field_positions == 0 else list(full.problems)
    assert gate_problems(m, 5) == expected


def test_the_duties_table_rates_each_duty_over_its_own_circle(machine: Machine) -> None:
    """The report's duties table sweeps each duty over the slew angles that cover the circle
    for it: the free axle (one mirror) over 90…270°, not over the run's quadrant, so that
    its largest wheel load is the full circle's, not a quarter's."""
    from railspectrum.run import duty_headlines

    settings = SweepSettings(per_cylinder=7)
    result = run_sweep(machine, settings, keep_positions=False)
    rows = duty_headlines(result)
    for row in rows:
        circle = run_sweep(machine, SweepSettings(per_cylinder=7, duty=row.duty.name,
                                                  slew_deg=parse_slew("0:358:2")),
                           keep_positions=False).summary["results"]
        r = row.summary["results"]
        assert row.summary["settings"]["slew_deg"]["covers_circle"], row.duty.name
        for key in ("largest_wheel_load_kN", "smallest_allowable_mass_kg"):
            assert r[key]["value"] == pytest.approx(circle[key]["value"], rel=1e-12), (
                row.duty.name, key)
    windy = [row for row in rows if row.static_summary is not None]
    assert [row.duty.name for row in windy] == ["carry in wind, braking"]
    least = windy[0].summary["results"]["smallest_allowable_mass_kg"]["value"]
    static = windy[0].static_summary["results"]["smallest_allowable_mass_kg"]["value"]
    assert 0 < least < static
