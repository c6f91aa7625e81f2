"""railspectrum replay: a log's rows against the model, the rainflow count, the equivalent
loads, time weighting and bad logs."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import railspectrum as rs
from railspectrum.engine import evaluate_point
from railspectrum.gravity import gravity_vector
from railspectrum.replay import (
    equivalent_range,
    example_log,
    parse_log,
    rainflow_cycles,
    replay,
)


@pytest.fixture(scope="module")
def machine() -> Any:
    return rs.load_machine(None)


def _log(rows: list[list[Any]], header: list[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return buf.getvalue()


def test_rows_with_strokes_equal_point(machine: Any) -> None:
    rng = np.random.default_rng(3)
    duties = [d.name for d in machine.duties]
    rows = []
    for k in range(60):
        c = [rng.uniform(cy.length_min_mm, cy.length_max_mm) for cy in machine.cylinders]
        rows.append([k, rng.uniform(0, 2500), 4000, 0, rng.uniform(-180, 180),
                     duties[k % len(duties)], rng.choice([0.0, 80.0]),
                     rng.choice([0.0, 12.0]), *c])
    text = _log(rows, ["time_s", "load_kg", "radius_mm", "height_mm", "slew_deg", "duty",
                       "cant_mm", "gradient_permille", "c3_mm", "c4_mm", "c5_mm"])
    log = parse_log(text, "log.csv", machine)
    for support in ("no-tension", "linear"):
        res = replay(machine, log, support)  # type: ignore[arg-type]
        for i in range(log.size):
            g = gravity_vector(log.cant_mm[i], log.gradient_permille[i],
                               machine.track.cant_base_mm)
            p = evaluate_point(machine, log.slew_deg[i], log.strokes_mm[:, i], support,  # type: ignore[arg-type]
                               gravity=g, payload_kg=log.load_kg[i], duty=log.duty[i])
            for name, v in p.wheel_loads_kN.items():
                got = res.columns[f"{name}_kN"][i]
                assert (np.isnan(v) and np.isnan(got)) or abs(got - v) <= 1e-12 * max(1, abs(v))
            assert abs(res.columns["rated_kg"][i] - p.mt_kg) <= 1e-12 * p.mt_kg
            w = p.wheel_loads_kN
            assert res.columns["rail_+x_kN"][i] == pytest.approx(w["O11"] + w["O12"],
                                                                  rel=1e-12, nan_ok=True)
            assert res.columns["axle_rear_kN"][i] == pytest.approx(w["O12"] + w["O14"],
                                                                    rel=1e-12, nan_ok=True)
            assert bool(res.columns["over_rated"][i]) == (not p.permitted)


def test_strokes_check_the_radius_and_height(machine: Any) -> None:
    p = evaluate_point(machine, 0.0, (1200, 1500, 2000))
    r, h = p.tip_reach_mm, p.load_point_mm[1]
    text = _log([[0, 100, r, h, 0, 1200, 1500, 2000], [1, 100, r + 500, h, 0, 1200, 1500, 2000]],
                ["time_s", "load_kg", "radius_mm", "height_mm", "slew_deg", "c3_mm", "c4_mm",
                 "c5_mm"])
    res = replay(machine, parse_log(text, "log.csv", machine))
    assert res.columns["pose_mismatch"].tolist() == [False, True]


def test_rows_without_strokes_take_the_chart_configuration(machine: Any) -> None:
    from railspectrum.chart import ALL_ROUND, lift_capacity

    points = [(3000.0, 0.0), (4500.0, 1500.0), (4000.0, -1000.0)]
    rows = [[k, 800.0, r, h, 15.0 * k] for k, (r, h) in enumerate(points * 2)]
    log = parse_log(_log(rows, ["time_s", "load_kg", "radius_mm", "height_mm", "slew_deg"]),
                    "log.csv", machine)
    res = replay(machine, log)
    cap = lift_capacity(machine, [p[0] for p in points], [p[1] for p in points])
    mode = next(k for k, m in enumerate(cap.modes) if m.name == ALL_ROUND)
    for i in range(log.size):
        chosen = cap.strokes_mm[:, mode, i % 3]
        used = [res.columns[f"used_c{k}_mm"][i] for k in (3, 4, 5)]
        assert np.allclose(used, chosen, rtol=0, atol=1e-9)
        p = evaluate_point(machine, log.slew_deg[i], chosen, payload_kg=800.0)
        for name in ("O11", "O12", "O13", "O14"):
            v = res.columns[f"{name}_kN"][i]
            assert v == pytest.approx(p.wheel_loads_kN[name], rel=1e-12)
            assert res.columns[f"{name}_min_kN"][i] <= v <= res.columns[f"{name}_max_kN"][i]
            assert res.columns[f"{name}_max_kN"][i] > res.columns[f"{name}_min_kN"][i]


def test_rainflow_astm_e1049_example() -> None:
    # ASTM E1049-85 (2017), fig. 6 / table 4: -2, 1, -3, 5, -1, 3, -4, 4, -2.
    rng, mean, cnt = rainflow_cycles([-2, 1, -3, 5, -1, 3, -4, 4, -2])
    got: dict[float, float] = {}
    for r, c in zip(rng, cnt, strict=True):
        got[float(r)] = got.get(float(r), 0.0) + float(c)
    assert got == {3.0: 0.5, 4.0: 1.5, 6.0: 0.5, 8.0: 1.0, 9.0: 0.5}
    # points inside a monotonic run and repeated values change nothing
    rng2, _, cnt2 = rainflow_cycles([-2, -2, 0, 1, -3, 5, 5, 4, -1, 3, -4, 0, 4, -2])
    assert sorted(zip(rng2, cnt2, strict=True)) == sorted(zip(rng, cnt, strict=True))
    assert mean.size == rng.size


def test_equivalent_load_of_identical_cycles_is_their_range() -> None:
    series = np.tile([10.0, 40.0], 500)
    rng, _, cnt = rainflow_cycles(series)
    n = float(cnt.sum())
    for m in (3, 4, 5):
        assert equivalent_range(rng, cnt, m, n) == pytest.approx(30.0, rel=1e-12)
        assert equivalent_range(rng, cnt, m, 2e6) == pytest.approx(
            30.0 * (n / 2e6) ** (1 / m), rel=1e-12)


def test_time_weighting_counts_dwell(machine: Any) -> None:
    from railspectrum.render.replay import summary_document
    from railspectrum.replay import count_items

    text = _log([[0, 100, 4000, 0, 0, 1200, 1500, 2000, "paper"],
                 [1, 100, 4000, 0, 0, 1200, 1500, 2000, "rail static, axle locked"],
                 [3, 100, 4000, 0, 0, 1200, 1500, 2000, "paper"],
                 [4, 100, 4000, 0, 0, 1200, 1500, 2000, "paper"]],
                ["time_s", "load_kg", "radius_mm", "height_mm", "slew_deg", "c3_mm", "c4_mm",
                 "c5_mm", "duty"])
    log = parse_log(text, "log.csv", machine)
    assert log.dwell_s.tolist() == [1.0, 2.0, 1.0, 1.0]
    res = replay(machine, log)
    doc = summary_document(res, count_items(res), "x", {})
    assert doc["time_at_duty_s"] == {"paper": 3.0, "rail static, axle locked": 2.0}


HEADER = "time_s,load_kg,radius_mm,height_mm,slew_deg,c3_mm,c4_mm,c5_mm\n"
GOOD = "0,500,4000,0,0,1200,1500,2000\n"
BAD = [
    ("0,x,4000,0,0,1200,1500,2000\n", "row 2: load_kg: not a number: 'x'"),
    ("0,-5,4000,0,0,1200,1500,2000\n", "row 2: load_kg: negative: -5"),
    ("0,5,-1,0,0,1200,1500,2000\n", "row 2: radius_mm: negative: -1"),
    ("0,5,4000,0,0,1,1500,2000\n", "row 2: c3_mm: 1 mm is outside the cylinder's range"),
    ("0,5,4000,0\n", "row 2: row: 4 cells, the header has 8"),
    ("0,5,4000,nan,0,1200,1500,2000\n", "row 2: height_mm: not a finite number"),
    ("0,5,4000,0,,1200,1500,2000\n", "row 2: slew_deg: empty"),
]


@pytest.mark.parametrize(("row", "line"), BAD)
def test_bad_logs_one_line_nothing_written(tmp_path: Path, run_cli: Any, row: str,
                                           line: str) -> None:
    log = tmp_path / "LOG.csv"
    log.write_text(HEADER + row + "1,500,4000,0,0,1200,1500,2000\n", encoding="utf-8")
    out = tmp_path / "out"
    code, _, err = run_cli(["replay", str(log), "--out", str(out)])
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and f"LOG.csv: {line}" in lines[0], err
    assert not out.exists()


def test_bad_header_and_time(tmp_path: Path, run_cli: Any) -> None:
    for text, line in (("load_kg,radius_mm,height_mm,slew_deg\n1,2,3,4\n",
                        "LOG.csv: row 1: time: missing"),
                       (HEADER + GOOD + GOOD, "LOG.csv: row 3: time_s: not after the "
                                              "previous row's"),
                       ("time,load_kg,radius_mm,height_mm,slew_deg\nyesterday,1,2,3,4\n",
                        "LOG.csv: row 2: time: not an ISO 8601")):
        log = tmp_path / "LOG.csv"
        log.write_text(text, encoding="utf-8")
        code, _, err = run_cli(["replay", str(log), "--out", str(tmp_path / "out")])
        assert code == 2 and line in err and len(err.strip().splitlines()) == 1, err
        assert not (tmp_path / "out").exists()


def test_skip_bad_rows_counts(tmp_path: Path, run_cli: Any) -> None:
    log = tmp_path / "LOG.csv"
    log.write_text(HEADER + GOOD + "1,x,4000,0,0,1200,1500,2000\n"
                   "2,500,4000,0,0,1,1500,2000\n3,500,4000,0,30,1200,1500,2000\n",
                   encoding="utf-8")
    out = tmp_path / "out"
    code, stdout, err = run_cli(["replay", str(log), "--out", str(out), "--skip-bad-rows"])
    assert code == 0, err
    doc = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert doc["log"]["bad_rows_skipped"] == 2 and doc["log"]["rows"] == 2
    assert "2 bad rows skipped" in stdout


def test_example_writes_the_folder(tmp_path: Path, run_cli: Any) -> None:
    import pyarrow.parquet as pq

    out = tmp_path / "ex"
    code, stdout, err = run_cli(["replay", "--example", "--out", str(out)])
    assert code == 0, err
    assert "SYNTHETIC" in stdout
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert {"replay.parquet", "rainflow.csv", "equivalent_loads.csv", "summary.json",
            "report.html", "synthetic-log.csv", "figures/time_history.png",
            "figures/rainflow_matrix.png"} <= names
    doc = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert doc["synthetic"] is True and doc["kind"] == "replay"
    assert "SYNTHETIC" in (out / "report.html").read_text(encoding="utf-8")
    assert (out / "equivalent_loads.csv").read_text(encoding="utf-8").splitlines()[0] == \
        "item,exponent,reference_cycles,equivalent_range_kN,mean_kN,largest_kN"
    assert (out / "rainflow.csv").read_text(encoding="utf-8").splitlines()[0] == \
        "item,range_kN,mean_kN,count"
    table = pq.read_table(out / "replay.parquet")
    for name in ("O11_kN", "O14_kN", "rail_+x_kN", "rail_-x_kN", "rated_kg", "utilisation",
                 "over_rated", "over_max_wheel_load", "under_min_wheel_load"):
        assert name in table.column_names
    assert table.num_rows == len(example_log(rs.load_machine(None)).splitlines()) - 1


@pytest.mark.slow
def test_rows_without_strokes_on_the_chart_grid_against_the_exact_search(machine: Any) -> None:
    """A log with more distinct load points than the grid has nodes around them takes the
    chart's configuration interpolated on the grid (docs/replay.md "Speed"): each row's
    configuration still puts the load exactly at its point, inside the family's spread,
    and near the exact search's (the bounds docs/replay.md states)."""
    from railspectrum.kinematics import arm_pose
    from railspectrum.replay import CHART_GRID_MM

    rng = np.random.default_rng(11)
    radius = np.round(rng.uniform(3050.0, 3650.0, 400))
    height = np.round(rng.uniform(-450.0, 150.0, 400))
    assert len({(r // CHART_GRID_MM, h // CHART_GRID_MM) for r, h in
                zip(radius, height, strict=True)}) < 400  # the grid is taken
    rows = [[k, rng.uniform(0, 2000), radius[k], height[k], rng.uniform(0, 360)]
            for k in range(radius.size)]
    log = parse_log(_log(rows, ["time_s", "load_kg", "radius_mm", "height_mm", "slew_deg"]),
                    "log.csv", machine)
    grid = replay(machine, log)
    exact = replay(machine, log, chart_grid_mm=None)
    used = np.stack([grid.columns[f"used_c{k}_mm"] for k in (3, 4, 5)])
    reached = np.all(np.isfinite(used), axis=0)
    assert reached.all() and np.all(exact.columns["reached"])
    pose = arm_pose(machine, used)
    assert np.max(np.hypot(pose.u["load"] - radius, pose.v["load"] - height)) < 1e-6
    assert np.max(np.abs(used[0] - exact.columns["used_c3_mm"])) <= 60.0
    rel = grid.columns["rated_kg"] / exact.columns["rated_kg"] - 1.0
    assert -0.03 <= rel.min() and rel.max() <= 0.03
    for name in ("O11", "O12", "O13", "O14"):
        v = grid.columns[f"{name}_kN"]
        assert np.max(np.abs(v - exact.columns[f"{name}_kN"])) <= 1.0
        assert np.all(grid.columns[f"{name}_min_kN"] <= v)
        assert np.all(v <= grid.columns[f"{name}_max_kN"])


def test_a_good_log_read_by_columns_equals_it_read_row_by_row(machine: Any) -> None:
    """A log all of whose rows are good is read by columns (faster); a bad row anywhere
    makes it read row by row. The two readings give the same log: here the same rows, once
    alone and once with a bad row after them (skipped)."""
    import dataclasses

    rows = [["2024-05-02T07:00:00", 0, 4000, 0, 0, "rail static, axle locked", "", "",
             1200, 1500, 2000],
            ["2024-05-02T07:00:01Z", 250.5, 4100, 100, 10.5, "", 60, 12, "", "", ""],
            ["2024-05-02T07:00:03+00:00", 1e3, 4200.25, -50, -720, "paper", -30, "", 1250,
             1550, 2100]]
    header = ["time", "load_kg", "radius_mm", "height_mm", "slew_deg", "duty", "cant_mm",
              "gradient_permille", "c3_mm", "c4_mm", "c5_mm"]
    text = _log(rows, header)
    by_columns = parse_log(text, "log.csv", machine, duty="paper")
    by_rows = parse_log(text + "2024-05-02T07:00:04,x,1,1,1,,,,,,\n", "log.csv", machine,
                        duty="paper", skip_bad_rows=True)
    assert by_rows.skipped == 1 and by_columns.skipped == 0
    for f in dataclasses.fields(by_columns):
        a, b = getattr(by_columns, f.name), getattr(by_rows, f.name)
        if f.name in ("skipped", "sha256"):
            continue
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True), f.name
        else:
            assert a == b, f.name
    assert by_columns.duty == ["rail static, axle locked", "paper", "paper"]
    assert by_columns.time_s.tolist() == [0.0, 1.0, 3.0]
    assert by_columns.rows.tolist() == [2, 3, 4]
    assert np.isnan(by_columns.strokes_mm[:, 1]).all()
