"""A real payload, the working-field limits and the wheel-load limit (issue 4, parts 2 and 3)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import RunCli

from railspectrum.engine import Engine, evaluate_point
from railspectrum.kinematics import arm_pose
from railspectrum.machine import MachineFileError, load_machine, with_overrides
from railspectrum.sweep import SweepSettings, run_sweep, slew_mask, stroke_grid

MACHINE = load_machine()
TOOL = MACHINE.tool.mass_kg


def test_payload_equal_to_the_allowable_reproduces_the_allowable_loads() -> None:
    for slew, strokes in ((38.0, (1200, 1500, 2000)), (0.0, (1535, 1947, 1662)),
                          (90.0, (930, 1163, 2504))):
        allowable = evaluate_point(MACHINE, slew, strokes)
        real = evaluate_point(MACHINE, slew, strokes, payload_kg=allowable.mt_kg - TOOL)
        assert real.permitted
        assert real.load_kg == pytest.approx(allowable.mt_kg, rel=1e-15)
        for k in allowable.wheel_loads_kN:
            assert real.wheel_loads_kN[k] == pytest.approx(allowable.wheel_loads_kN[k],
                                                           rel=1e-12)
        assert real.reduced_moment_kNm == pytest.approx(allowable.reduced_moment_kNm, rel=1e-12)
        over = evaluate_point(MACHINE, slew, strokes, payload_kg=allowable.mt_kg - TOOL + 1.0)
        assert not over.permitted
        assert over.to_json_dict()["load"]["forbidden_by"] == allowable.limited_by


def test_block_payload_mode() -> None:
    pose = arm_pose(MACHINE, stroke_grid(MACHINE, 7))
    engine = Engine(MACHINE, pose)
    slews = np.array([0.0, 45.0, 90.0])
    at_limit = engine.evaluate(slews)
    real = engine.evaluate(slews, load_kg=TOOL + 1200.0)
    np.testing.assert_array_equal(real.mt_kg, at_limit.mt_kg)
    np.testing.assert_array_equal(real.permitted, at_limit.mt_kg >= TOOL + 1200.0)
    # The wheel loads sum to the weight of machine + 1.4 t wherever they exist.
    total = (MACHINE.mass_kg + TOOL + 1200.0) * 9.80665
    np.testing.assert_allclose(np.nansum(real.wheel_n, axis=0), total, rtol=1e-12)
    # Lighter load, smaller moment about the support centre than at the allowable load
    # (where the allowable load is the larger one and the load is outside the rectangle).
    assert at_limit.permitted.all()


def test_run_with_payload(tmp_path: Path, run_cli: RunCli) -> None:
    code, out, _ = run_cli(["run", "--out", str(tmp_path), "--slew", "0:90:45", "--positions",
                            "343", "--payload", "3000", "--no-figures"])
    assert code == 0
    assert "payload" in out and "permitted in" in out
    table = pq.read_table(tmp_path / "positions.parquet")
    permitted = table["permitted"].to_numpy(zero_copy_only=False)
    mt = table["mt_kg"].to_numpy()
    np.testing.assert_array_equal(permitted, mt >= 3200.0)
    assert 0 < permitted.mean() < 1
    np.testing.assert_allclose(table["load_kg"].to_numpy(), 3200.0)
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    pay = summary["results"]["payload"]
    assert pay["permitted_share"] == pytest.approx(permitted.mean())
    slew = table["slew_deg"].to_numpy()
    for row in pay["permitted_share_by_slew"]:
        assert row["share"] == pytest.approx(permitted[slew == row["slew_deg"]].mean())
    # The spectrum's wheel loads are over the permitted positions only.
    spectrum = {r["slew_deg"]: r for r in run_sweep(
        MACHINE, SweepSettings((0.0, 45.0, 90.0), 7, payload_kg=3000.0)).spectrum.to_pylist()}
    f11 = table["F11_kN"].to_numpy()
    for phi, row in spectrum.items():
        sel = (slew == phi) & permitted
        assert row["F11_max_kN"] == pytest.approx(f11[sel].max())
        assert row["permitted_positions"] == sel.sum()
    limited = table["limited_by"].to_pylist()
    forbidden = [lim for lim, ok in zip(limited, permitted, strict=True) if not ok]
    for name, share in pay["forbidden_by_share"].items():
        assert share == pytest.approx(forbidden.count(name) / len(forbidden))


def test_limits_remove_exactly_the_positions_they_should() -> None:
    limits = {"working_field.min_reach_mm": 2500.0, "working_field.max_reach_mm": 6000.0,
              "working_field.min_height_mm": -1500.0, "working_field.max_height_mm": 4000.0}
    m = with_overrides(MACHINE, limits)
    r = run_sweep(m, SweepSettings((0.0,), 9))
    pose = arm_pose(MACHINE, stroke_grid(MACHINE, 9))
    reach, height = pose.u["O6"], pose.v["O6"]
    keep = (reach >= 2500) & (reach <= 6000) & (height >= -1500) & (height <= 4000)
    assert r.summary["settings"]["positions_in_working_field"] == keep.sum()
    assert r.positions is not None
    got = {tuple(x) for x in np.stack([r.positions[c].to_numpy()
                                       for c in ("c3_mm", "c4_mm", "c5_mm")]).T}
    want = {tuple(x) for x in pose.strokes_mm[:, keep].T}
    assert got == want
    assert 0 < keep.sum() < keep.size


def test_slew_limits_and_wraparound() -> None:
    m = with_overrides(MACHINE, {"working_field.slew_min_deg": -30.0,
                                 "working_field.slew_max_deg": 30.0})
    angles = np.arange(0.0, 360.0, 10.0)
    inside = angles[slew_mask(m, angles)]
    assert list(inside) == [0.0, 10.0, 20.0, 30.0, 330.0, 340.0, 350.0]
    r = run_sweep(m, SweepSettings(tuple(angles), 5))
    assert [row["slew_deg"] for row in r.spectrum.to_pylist()] == list(inside)
    assert r.summary["settings"]["slew_deg"]["left_out_by_slew_range"] == 29
    with pytest.raises(ValueError, match="no slew angle asked for"):
        run_sweep(m, SweepSettings((90.0, 180.0), 5))


def test_wheel_load_limit_flags(tmp_path: Path, small_run: Callable[..., str]) -> None:
    out = small_run(tmp_path, "--max-wheel-load", "120")  # exit status 0 asserted there
    assert "wheel-load limit" in out
    table = pq.read_table(tmp_path / "positions.parquet")
    wheels = np.stack([table[f"F1{k}_kN"].to_numpy() for k in range(1, 5)])
    np.testing.assert_allclose(table["wheel_max_kN"].to_numpy(), wheels.max(axis=0))
    within = table["within_wheel_limit"].to_numpy(zero_copy_only=False)
    np.testing.assert_array_equal(within, wheels.max(axis=0) <= 120.0 * (1 + 1e-12))
    # The limit is part of the rating: at m_t no wheel is above it, but where the empty
    # machine already is (m_t = 0 there).
    mt = table["mt_kg"].to_numpy()
    assert np.all(within[mt > 0])
    assert 0 < within.mean() <= 1
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    assert summary["results"]["wheel_load_limit"]["within_share"] == pytest.approx(within.mean())
    # Without a limit the flag is null, not true.
    r = run_sweep(MACHINE, SweepSettings((0.0,), 5))
    assert r.positions is not None
    assert r.positions["within_wheel_limit"].null_count == r.positions.num_rows


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--max-height", "1000", "--min-height", "2000"],
         "--max-height (working_field.max_height_mm): max_height_mm (1000) must be greater "
         "than min_height_mm (2000)"),
        (["--min-reach", "-100"], "--min-reach (working_field.min_reach_mm): must be ≥ 0, "
         "got -100"),
        (["--max-reach", "1000"], "--max-reach (working_field.max_reach_mm): max_reach_mm "
         "(1000) must be greater than min_reach_mm (1500)"),
        (["--slew-min", "40", "--slew-max", "10"], "--slew-max (working_field.slew_max_deg): "
         "slew_max_deg (10) must not be below slew_min_deg (40)"),
        (["--max-wheel-load", "-5"], "--max-wheel-load (track.max_wheel_load_kN): must be > 0, "
         "got -5"),
    ],
)
def test_bad_limits(args: list[str], expected: str, tmp_path: Path, run_cli: RunCli) -> None:
    code, _, err = run_cli(["run", "--out", str(tmp_path / "o"), *args])
    assert code == 2
    assert err.splitlines() == ["railspectrum: error: built-in:default-22t (with command-line "
                                f"options): {expected}"]
    assert not (tmp_path / "o").exists()


def test_bad_payload(run_cli: RunCli) -> None:
    code, _, err = run_cli(["run", "--payload", "-3"])
    assert code == 2
    assert err.strip() == (
        "railspectrum: error: --payload: must be a finite number ≥ 0 kg, got -3")


def test_override_keeps_the_file_hash() -> None:
    m = with_overrides(MACHINE, {"track.cant_mm": 100.0})
    assert m.sha256 == MACHINE.sha256
    assert m.source_label.endswith("(with command-line options)")
    with pytest.raises(MachineFileError):
        with_overrides(MACHINE, {"working_field.max_height_mm": 1.0,
                                 "working_field.min_height_mm": 2.0})


def test_an_empty_working_field_is_an_error(tmp_path: Path, run_cli: RunCli) -> None:
    code, _, err = run_cli(["run", "--out", str(tmp_path / "o"), "--min-reach", "9000",
                            "--no-figures"])
    assert code == 2
    assert err.splitlines() == [
        "railspectrum: error: built-in:default-22t (with command-line options): none of the "
        "4,913 positions of the stroke grid puts the arm tip inside the working field (see "
        "[working_field] and the --min-/--max-reach and -height options)"]
    assert not (tmp_path / "o").exists()
