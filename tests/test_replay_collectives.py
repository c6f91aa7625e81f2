"""Collectives weighted by a log's time: a replay's collectives.csv (rows weighted by their
dwell), run's --collectives-weighting log (the sweep's configurations weighted by the time
a log spent at them), the track's response per row of a replay, and the replay folder."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import railspectrum as rs
from railspectrum.collectives import (
    CollectiveAccumulator,
    CollectiveSettings,
    LogTime,
)
from railspectrum.kinematics import arm_pose
from railspectrum.sweep import SweepSettings, run_sweep


@pytest.fixture(scope="module")
def machine() -> Any:
    return rs.load_machine(None)


def _log_time(slew: list[float], radius: list[float], height: list[float],
              dwell: list[float]) -> LogTime:
    return LogTime(np.array(slew, float), np.array(radius, float), np.array(height, float),
                   np.array(dwell, float), "log.csv")


def _rows_settings(n: int) -> CollectiveSettings:
    return CollectiveSettings("log", 10.0, log=_log_time([0.0] * n, [0.0] * n, [0.0] * n,
                                                        [1.0] * n))


# Whole kN in N: every class sum and every power sum is exact in floating point, so the
# comparisons below hold to the bit, whatever the order of the sums.
WHEELS_N = np.array([[40e3, 55e3, 55e3, 90e3, 12e3],
                     [30e3, 61e3, 61e3, 20e3, 17e3],
                     [22e3, 48e3, 48e3, 35e3, 80e3],
                     [15e3, 70e3, 70e3, 44e3, 5e3]])


def _result(acc: CollectiveAccumulator) -> tuple[Any, Any]:
    res = acc.result()
    return res.table_rows(), res.equivalent_rows()


def test_a_row_dwelling_twice_as_long_counts_twice() -> None:
    twice = CollectiveAccumulator(_rows_settings(4))
    twice.add_rows(WHEELS_N[:, [0, 1, 3, 4]], [1.0, 2.0, 1.0, 1.0])
    repeated = CollectiveAccumulator(_rows_settings(5))
    repeated.add_rows(WHEELS_N, [1.0, 1.0, 1.0, 1.0, 1.0])  # rows 1 and 2 are the same
    assert _result(twice) == _result(repeated)
    # by hand: O11 in 10 kN classes, weights 1 (40), 2 (55), 1 (90), 1 (12) of 5
    o11 = [r for r in twice.result().table_rows() if r["item"] == "O11"]
    assert [(r["class_low_kN"], r["share"]) for r in o11 if r["share"]] == [
        (10.0, 0.2), (40.0, 0.2), (50.0, 0.4), (90.0, 0.2)]
    eq3 = twice.result().item("O11").equivalent_load_kN[3]
    assert eq3 == pytest.approx(((40**3 + 2 * 55**3 + 90**3 + 12**3) / 5) ** (1 / 3),
                                rel=1e-15)


def test_weights_of_one_give_the_unweighted_result(machine: Any) -> None:
    n = WHEELS_N.shape[1]
    rng = np.random.default_rng(5)
    strokes = np.stack([rng.uniform(c.length_min_mm, c.length_max_mm, n)
                        for c in machine.cylinders])
    unweighted = CollectiveAccumulator(CollectiveSettings("positions", 10.0),
                                       arm_pose(machine, strokes), [0.0])
    unweighted.add([0.0], WHEELS_N[:, None, :], None)
    weighted = CollectiveAccumulator(_rows_settings(n))
    weighted.add_rows(WHEELS_N, np.ones(n))
    assert _result(weighted) == _result(unweighted)
    assert weighted.result().counted_share == unweighted.result().counted_share == 1.0


def test_rows_without_a_static_solution_are_not_counted() -> None:
    wheels = WHEELS_N.copy()
    wheels[2, 3] = math.nan
    acc = CollectiveAccumulator(_rows_settings(5))
    acc.add_rows(wheels, [1.0, 1.0, 1.0, 3.0, 1.0])
    res = acc.result()
    assert res.counted_configurations == 4
    assert res.counted_share == pytest.approx(4 / 7, rel=1e-15)
    with pytest.raises(ValueError, match="every weight must be finite and ≥ 0"):
        acc.add_rows(WHEELS_N, [1.0, -1.0, 1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="feed it with add_rows"):
        acc.add([0.0], WHEELS_N[:, None, :], None)


def test_log_weighting_of_a_sweep_is_the_time_at_each_slew_angle_and_cell(
        machine: Any) -> None:
    slews = (0.0, 30.0, 60.0)
    plain = run_sweep(machine, SweepSettings(slew_deg=slews, per_cylinder=7))
    table = plain.positions
    assert table is not None
    y6 = np.asarray(table["y6_mm"])
    x6 = np.asarray(table["x6_mm"])
    at = np.asarray(table["slew_deg"])
    # one row at 31° (→ the sweep's 30°) for 4 s, at the load point of a position
    k = int(np.flatnonzero(at == 30.0)[len(x6) // 6])
    radius, height = x6[k], y6[k] - machine.tool.load_offset_mm
    log = _log_time([31.0, 31.0, 200.0], [radius, radius, radius],
                    [height, height, height], [1.0, 3.0, 5.0])
    res = run_sweep(machine, SweepSettings(slew_deg=slews, per_cylinder=7),
                    keep_positions=False,
                    collectives=CollectiveSettings("log", 10.0, log=log))
    c = res.collectives
    assert c is not None and c.cell_mm is not None
    # 200° is 170° from the nearest angle of the sweep: not counted
    assert c.log_without_configurations == (1, 5.0)
    # the configurations at 30° whose tip is in the row's cell, each the same share
    cell = c.cell_mm
    load_v = y6 - machine.tool.load_offset_mm
    x0 = math.floor(float(x6[at == 30.0].min()) / cell) * cell
    y0 = math.floor(float(load_v[at == 30.0].min()) / cell) * cell
    same = ((at == 30.0) & (np.floor((x6 - x0) / cell) == math.floor((radius - x0) / cell))
            & (np.floor((load_v - y0) / cell) == math.floor((height - y0) / cell)))
    loads = np.asarray(table["F11_kN"])[same]
    assert c.counted_configurations == same.sum() > 0
    classes, counts = np.unique(np.floor(loads / 10.0), return_counts=True)
    o11 = {r["class_low_kN"]: r["share"] for r in c.table_rows() if r["item"] == "O11"}
    assert {k: v for k, v in o11.items() if v} == pytest.approx(
        {float(k * 10.0): n / same.sum() for k, n in zip(classes, counts, strict=True)},
        rel=1e-12)
    summary = res.summary
    assert summary["settings"]["collectives"]["log"] == {"file": "log.csv", "sha256": "",
                                                         "rows": 3}
    assert summary["results"]["collectives"]["log_rows_without_configurations"] == 1
    assert summary["results"]["collectives"]["log_time_without_configurations_s"] == 5.0


def test_log_weighting_without_slew_angles_sweeps_the_whole_circle(machine: Any) -> None:
    log = _log_time([180.0], [4000.0], [0.0], [1.0])
    res = run_sweep(machine, SweepSettings(per_cylinder=5), keep_positions=False,
                    collectives=CollectiveSettings("log", log=log))
    assert res.summary["settings"]["slew_deg"]["count"] == 180  # 0:358:2, not 0:90:2
    assert res.collectives is not None and res.collectives.counted_configurations > 0


LOG = ("time_s,load_kg,radius_mm,height_mm,slew_deg\n0,500,4000,0,0\n10,1500,4500,1000,30\n"
       "20,0,3500,0,60\n60,800,5000,500,180\n")
RUN = ["--no-figures", "--positions", "125", "--slew", "0:358:30"]


def test_run_collectives_weighting_log(tmp_path: Path, run_cli: Any) -> None:
    log = tmp_path / "LOG.csv"
    log.write_text(LOG, encoding="utf-8")
    out = tmp_path / "run"
    code, stdout, err = run_cli(["run", "--out", str(out), *RUN, "--collectives-log",
                                 str(log)])
    assert code == 0, err
    doc = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert doc["settings"]["collectives"]["weighting"] == "log"
    assert doc["settings"]["collectives"]["log"]["rows"] == 4
    assert "weighting log" in stdout
    # the same with the weighting named
    out2 = tmp_path / "run2"
    assert run_cli(["run", "--out", str(out2), *RUN, "--collectives-weighting", "log",
                    "--collectives-log", str(log)])[0] == 0
    assert (out / "collectives.csv").read_bytes() == (out2 / "collectives.csv").read_bytes()


@pytest.mark.parametrize(("args", "line"), [
    (["--collectives-weighting", "log"], "--collectives-weighting log needs "
     "--collectives-log LOG.csv (a rated-capacity indicator's log, as railspectrum replay "
     "reads it)"),
    (["--collectives-weighting", "area", "--collectives-log", "LOG"],
     "--collectives-log is read only with --collectives-weighting log, not area"),
    (["--collectives-table", "LOG", "--collectives-log", "LOG"],
     "give --collectives-table or --collectives-log, not both (one weighting of the "
     "collectives)"),
    (["--collectives-log", "OTHER"], "OTHER.csv: row 2: duty: not a duty of the machine: "
     "'lifting' (its duties: DUTIES)"),
    (["--collectives-log", "FAR"], "FAR.csv: no row of the log lies at a configuration of "
     "the sweep (slew angles 0 to 358°, load-point radii 1516 to 6842 mm): the log is of "
     "other slew angles or load points"),
])
def test_run_collectives_log_bad_combinations(tmp_path: Path, run_cli: Any,
                                              args: list[str], line: str) -> None:
    files = {"LOG": LOG, "OTHER": "time_s,load_kg,radius_mm,height_mm,slew_deg,duty\n"
                                  "0,500,4000,0,0,lifting\n",
             "FAR": "time_s,load_kg,radius_mm,height_mm,slew_deg\n0,500,40000,0,0\n"}
    for name, text in files.items():
        (tmp_path / f"{name}.csv").write_text(text, encoding="utf-8")
    args = [str(tmp_path / f"{a}.csv") if a in files else a for a in args]
    line = line.replace("DUTIES", ", ".join(
        repr(n) for n in sorted(d.name for d in rs.load_machine(None).duties)))
    out = tmp_path / "run"
    code, _, err = run_cli(["run", "--out", str(out), *RUN, *args])
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and line in lines[0], err
    assert not out.exists()


# --------------------------------------------------------------------------------------
# The replay's folder: collectives.csv by time, the track, the exceedance figure


TRACK = ('[track]\nrail = "49E1"\nsleeper_spacing_mm = 650\ntrack_modulus_N_mm2 = 20\n'
         'sleeper_bearing_mm = [250, 900]\n')
HEADER = "time_s,load_kg,radius_mm,height_mm,slew_deg,c3_mm,c4_mm,c5_mm\n"
P1, P2, P3 = "500,4000,0,0,1200,1500,2000", "1500,4000,0,30,1250,1500,2000", \
    "800,4000,0,90,1300,1550,2100"


def _replay(tmp_path: Path, run_cli: Any, name: str, text: str, *extra: str) -> Path:
    log = tmp_path / f"{name}.csv"
    log.write_text(text, encoding="utf-8")
    out = tmp_path / name
    code, _, err = run_cli(["replay", str(log), "--out", str(out), *extra])
    assert code == 0, err
    return out


def test_replay_collectives_count_a_longer_dwell_as_repeated_rows(tmp_path: Path,
                                                                  run_cli: Any) -> None:
    # P2 for 2 s, or P2 logged twice 1 s apart: the same collectives
    twice = _replay(tmp_path, run_cli, "twice", HEADER + f"0,{P1}\n1,{P2}\n3,{P3}\n4,{P3}\n")
    again = _replay(tmp_path, run_cli, "again",
                    HEADER + f"0,{P1}\n1,{P2}\n2,{P2}\n3,{P3}\n4,{P3}\n")
    a = (twice / "collectives.csv").read_text(encoding="utf-8")
    assert a == (again / "collectives.csv").read_text(encoding="utf-8")
    assert a.splitlines()[0] == "item,class_low_kN,class_high_kN,share,exceedance_share"
    items = {line.split(",")[0] for line in a.splitlines()[1:]}
    assert items == {"O11", "O12", "O13", "O14", "rail +x", "rail -x", "axle front",
                     "axle rear", "rail +x stress (MPa)", "rail +x seat load (kN)",
                     "rail +x ballast pressure (kPa)", "rail -x stress (MPa)",
                     "rail -x seat load (kN)", "rail -x ballast pressure (kPa)"}
    doc = json.loads((twice / "summary.json").read_text(encoding="utf-8"))
    assert doc["collectives"]["settings"]["weighting"] == "log"
    assert doc["collectives"]["results"]["counted_share"] == 1.0
    assert "figures/exceedance.png" in doc["manifest"]["files"]
    assert "Collectives by time" in (twice / "report.html").read_text(encoding="utf-8")


def test_replay_track_columns_per_row(tmp_path: Path, run_cli: Any, machine: Any) -> None:
    import pyarrow.parquet as pq

    from railspectrum.track import RAIL_PROFILES, ballast_pressure_kPa, seat_load_n, under_wheel

    track = tmp_path / "track.toml"
    track.write_text(TRACK, encoding="utf-8")
    out = _replay(tmp_path, run_cli, "track", HEADER + f"0,{P1}\n1,{P2}\n2,{P3}\n",
                  "--track", str(track))
    table = pq.read_table(out / "replay.parquet").to_pydict()
    rail = RAIL_PROFILES["49E1"]
    d = 2 * machine.track.half_wheelbase_mm
    for side, (i, j) in (("plus_x", ("O11", "O12")), ("minus_x", ("O13", "O14"))):
        qi = np.array(table[f"{i}_kN"]) * 1e3
        qj = np.array(table[f"{j}_kN"]) * 1e3
        # under the heavier wheel, by the influence lines (track.under_wheel)
        heavy, light = np.maximum(qi, qj), np.minimum(qi, qj)
        w, moment = under_wheel(heavy, light, d, rail.ei_nmm2, 20.0)
        seat = seat_load_n(w, 20.0, 650.0)
        assert np.allclose(table[f"rail_{side}_seat_load_kN"], seat / 1e3, rtol=1e-12)
        assert np.allclose(table[f"rail_{side}_ballast_pressure_kPa"],
                           ballast_pressure_kPa(seat, (250.0, 900.0)), rtol=1e-12)
        assert np.allclose(table[f"rail_{side}_stress_foot_MPa"],
                           moment / (rail.w_foot_cm3 * 1e3), rtol=1e-12)
    doc = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert doc["settings"]["track"]["structure"]["rail"] == "49E1"
    assert doc["settings"]["track"]["file"] == str(track)


def test_replay_folder_is_replaced_again_and_not_taken_for_a_run(tmp_path: Path,
                                                                 run_cli: Any) -> None:
    log = tmp_path / "LOG.csv"
    log.write_text(HEADER + f"0,{P1}\n1,{P2}\n", encoding="utf-8")
    out = tmp_path / "out"
    for _ in range(2):
        code, _, err = run_cli(["replay", str(log), "--out", str(out)])
        assert code == 0, err
    code, _, err = run_cli(["run", "--out", str(out), *RUN])
    assert code == 2
    assert "is a folder of railspectrum replay, not of railspectrum run" in err
