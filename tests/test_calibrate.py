"""``railspectrum calibrate``: the fit recovers keys moved off, says what it cannot
determine, keeps to its bounds, refuses bad input in one line, and its fitted chart is the
fitted machine's own."""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from railspectrum.calibrate import (
    Calibration,
    FitSettings,
    FreeKey,
    calibrate,
    calibrated_toml,
    infer_rounding,
    model_chart_csv,
    parse_chart,
    parse_free,
)
from railspectrum.chart import lift_capacity
from railspectrum.errors import InputError
from railspectrum.machine import Machine, machine_bytes, parse_machine

#: Few samples: a fast chart (the reproduction test uses the same).
FAST = {"samples": 64, "refine_samples": 9}
HEIGHTS = (0.0, 1500.0, 3000.0)
RADII = (3000.0, 4500.0, 6000.0)


def _truth() -> tuple[bytes, Machine]:
    data, label = machine_bytes("default-22t")
    return data, parse_machine(data, label)


def _start(keys: dict[str, float], bounds: float = 0.5
           ) -> tuple[bytes, list[FreeKey], dict[str, float]]:
    """A start with each key multiplied by its share; bounds ±``bounds`` of the truth."""
    data, truth = _truth()
    wide = [parse_free(f"{k}:-1e12:1e12", truth) for k in keys]
    values = {f.key: f.start for f in wide}
    text = calibrated_toml(data.decode(), wide, [f.start * s for f, s in
                                                 zip(wide, keys.values(), strict=True)], None)
    start = parse_machine(text.encode(), "start.toml")
    free = []
    for k, v in values.items():
        lo, hi = sorted(((1 - bounds) * v, (1 + bounds) * v))
        free.append(parse_free(f"{k}:{lo!r}:{hi!r}", start))
    return text.encode(), free, values


def _fit(keys: dict[str, float], round_kg: float = 0.0, **kw: Any
         ) -> tuple[Calibration, dict[str, float]]:
    _, truth = _truth()
    settings = FitSettings(starts=0, **FAST, **kw)
    chart = parse_chart(model_chart_csv(truth, HEIGHTS, RADII, round_kg=round_kg,
                                        settings=settings), "chart.csv")
    start, free, values = _start(keys)
    return calibrate(start, "start.toml", chart, free, settings), values


@pytest.mark.slow
def test_exact_chart_recovers_the_keys() -> None:
    cal, truth = _fit({"platform.com_mm[1]": 1.2, "links[2].com_mm[1]": 0.8,
                       "tool.mass_kg": 1.15})
    for j, f in enumerate(cal.free):
        assert abs(cal.fitted[j] - truth[f.key]) <= 1e-4 * abs(truth[f.key]), f.key
    assert cal.max_abs_rel < 1e-6
    assert cal.converged
    assert all(cal.determined)
    assert cal.round_kg == 0.0


@pytest.mark.slow
def test_rounded_chart_lies_within_three_sigma() -> None:
    for shares in ({"platform.com_mm[1]": 1.2, "links[2].com_mm[1]": 0.8},
                   {"platform.com_mm[1]": 0.85, "links[2].com_mm[1]": 1.2},
                   {"platform.com_mm[1]": 1.1, "links[2].com_mm[1]": 1.25}):
        cal, truth = _fit(shares, round_kg=10.0)
        assert cal.round_kg == 10.0
        for j, f in enumerate(cal.free):
            assert abs(cal.fitted[j] - truth[f.key]) <= 3 * cal.sigma[j], (f.key, shares)


@pytest.mark.slow
def test_an_inseparable_pair_is_not_determined() -> None:
    # The boom cylinders' pressure and the hydraulic factor both scale the force of C3,
    # which governs the hydraulic cells of this chart.
    cal, _ = _fit({"cylinders[1].supply_pressure_mpa": 1.1, "safety.hydraulic_factor": 0.9,
                   "platform.com_mm[1]": 1.1}, round_kg=10.0)
    keys = [f.key for f in cal.free]
    for key in ("cylinders[1].supply_pressure_mpa", "safety.hydraulic_factor"):
        j = keys.index(key)
        assert not cal.determined[j], key
        assert cal.sentences[j].startswith(f"{key} is not determined by this chart"), key
    assert cal.determined[keys.index("platform.com_mm[1]")]


@pytest.mark.slow
def test_bounds_are_respected() -> None:
    _, truth = _truth()
    settings = FitSettings(starts=0, **FAST)
    chart = parse_chart(model_chart_csv(truth, HEIGHTS, RADII, settings=settings), "c.csv")
    data, _, _ = _start({"platform.com_mm[1]": 0.8})
    # The truth (-900) lies outside these bounds: the fit stops at -800.
    key = parse_free("platform.com_mm[1]:-800:-600", parse_machine(data, "s.toml"))
    cal = calibrate(data, "s.toml", chart, [key], settings)
    assert -800.0 <= cal.fitted[0] <= -600.0
    assert cal.fitted[0] == pytest.approx(-800.0, abs=1e-3)
    assert cal.at_bound[0]


@pytest.mark.slow
def test_fitted_kg_is_the_fitted_machines_own_chart(tmp_path: Path) -> None:
    cal, _ = _fit({"platform.com_mm[1]": 1.2, "tool.mass_kg": 1.1}, round_kg=10.0)
    machine = parse_machine(cal.toml.encode(), "calibrated.toml")
    rows = cal.chart.rows
    for sector in {r.sector for r in rows}:
        ks = [k for k, r in enumerate(rows) if r.sector == sector]
        cap = lift_capacity(machine, [rows[k].radius_mm for k in ks],
                            [rows[k].height_mm for k in ks], **FAST)
        m = [mode.name for mode in cap.modes].index(sector)
        for i, k in enumerate(ks):
            v = cap.payload_kg[m, i]
            expected = v if cap.limit[m, i] >= 0 and np.isfinite(v) and v > 0 else math.nan
            assert (np.isnan(expected) and np.isnan(cal.fitted_kg[k])) or \
                expected == cal.fitted_kg[k]
    # The fitted values are the file's, and the file keeps every other line.
    start = machine_bytes("default-22t")[0].decode().splitlines()
    new = cal.toml.splitlines()
    assert len(new) == len(start)
    changed = [b for a, b in zip(start, new, strict=True) if a != b]
    assert len(changed) == 2 and all("[calibrated" in line for line in changed)


def test_rounding_is_inferred() -> None:
    assert infer_rounding([1230.0, 4500.0, math.nan]) == 10.0
    assert infer_rounding([1200.0, 4500.0]) == 100.0
    assert infer_rounding([1201.5]) == 0.0


# --------------------------------------------------------------------------------------
# The command


def _chart_file(tmp: Path) -> Path:
    _, truth = _truth()
    path = tmp / "chart.csv"
    path.write_text(model_chart_csv(truth, (0.0,), (3000.0, 4500.0), round_kg=10.0,
                                    settings=FitSettings(**FAST)), encoding="utf-8")
    return path


@pytest.mark.slow
def test_command_writes_its_folder(tmp_path: Path, run_cli: Any) -> None:
    chart = _chart_file(tmp_path)
    out = tmp_path / "out"
    code, stdout, err = run_cli(["calibrate", "default-22t", str(chart), "--free",
                                 "platform.com_mm[1]:-1200:-600", "--starts", "0",
                                 "--out", str(out)])
    assert code == 0, err
    names = sorted(p.name for p in out.iterdir())
    assert names == ["calibrated.toml", "calibration.csv", "calibration.html",
                     "calibration.png", "correlation.csv", "parameters.csv", "summary.json"]
    doc = json.loads((out / "summary.json").read_text())
    assert set(doc["fit"]) == {"rms_rel", "max_abs_rel", "evaluations", "converged",
                               "starts", "cost"}
    assert doc["chart"]["sha256"] and doc["machine"]["sha256"]
    rows = list(csv.DictReader(io.StringIO((out / "parameters.csv").read_text())))
    assert list(rows[0]) == ["key", "start", "fitted", "sigma", "low", "high", "at_bound",
                             "determined"]
    head = (out / "calibration.csv").read_text().splitlines()[0]
    assert head == ("sector,height_mm,radius_mm,duty,published_kg,fitted_kg,residual_rel,"
                    "limit,hydraulic_published")
    assert "platform.com_mm[1]" in stdout


@pytest.mark.parametrize(("args", "message"), [
    (["--free", "platform.mas_kg:1:2"],
     "--free 'platform.mas_kg:1:2': platform.mas_kg: not a key of the machine file nor a "
     "condition (did you mean platform.mass_kg?); conditions: payload_kg, support, duty"),
    (["--free", "platform.mass_kg:8000:9000"],
     "--free 'platform.mass_kg:8000:9000': the start, platform.mass_kg = 7800 in "
     "built-in:default-22t, is outside 8000 to 9000"),
    (["--free", "platform.mass_kg:9000:8000"],
     "--free 'platform.mass_kg:9000:8000': LOW must be below HIGH, got 9000 and 8000"),
    (["--free", "cylinders[1].count:1:3"],
     "--free 'cylinders[1].count:1:3': cylinders[1].count takes whole numbers; only keys "
     "of real numbers can be fitted"),
    (["--free", "platform.mass_kg:7000:9000", "--duty", "nope"],
     "--duty: duty 'nope' is not a duty of built-in:default-22t (its duties: 'paper', "
     "'rail static, axle locked', 'rail lift-and-carry, axle free', 'carry in wind, braking')"),
])
def test_bad_options_one_line(tmp_path: Path, run_cli: Any, args: list[str],
                              message: str) -> None:
    chart = _chart_file(tmp_path)
    out = tmp_path / "out"
    code, _, err = run_cli(["calibrate", "default-22t", str(chart), "--out", str(out), *args])
    assert code == 2
    assert err == f"railspectrum: error: {message}\n"
    assert not out.exists()


@pytest.mark.parametrize(("text", "message"), [
    ("sector,height_mm,radius_mm,rated_kg\nover the side,0,3000,abc\n",
     "C.csv: row 2: rated_kg: not a number: 'abc'"),
    ("sector,height_mm,radius_mm,rated_kg\nover the top,0,3000,100\n",
     "C.csv: row 2: sector: 'over the top' is not a sector of duty 'paper' (its sectors: "
     "over the side, over the end, all round; or give NAME:FROM:TO in degrees)"),
    ("sector,height_mm,radius_mm,rated_kg,duty\nover the side,0,3000,100,nope\n",
     "C.csv: row 2: duty: duty 'nope' is not a duty of built-in:default-22t (its duties: "
     "'paper', 'rail static, axle locked', 'rail lift-and-carry, axle free', "
     "'carry in wind, braking')"),
    ("sector,height_mm,radius_mm\nover the side,0,3000\n",
     "C.csv: row 1: the header must name the columns sector, height_mm, radius_mm, "
     "rated_kg (and optionally duty, hydraulic): no column rated_kg"),
    ("sector,height_mm,radius_mm,rated_kg\nover the side,0,-3000,100\n",
     "C.csv: row 2: radius_mm: a radius cannot be negative, got -3000"),
    ("sector,height_mm,radius_mm,rated_kg,hydraulic\nover the side,0,3000,100,maybe\n",
     "C.csv: row 2: hydraulic: 'maybe' is not true or false (also yes/no, 1/0, *; empty: "
     "not said)"),
    ("sector,height_mm,radius_mm,rated_kg\nfront:80:70,0,3000,100\n",
     "C.csv: row 2: sector: sector 'front': FROM must be below TO, got 80° to 70°"),
])
def test_bad_chart_one_line(tmp_path: Path, run_cli: Any, text: str, message: str) -> None:
    chart = tmp_path / "C.csv"
    chart.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    code, _, err = run_cli(["calibrate", "default-22t", str(chart), "--free",
                            "platform.mass_kg:7000:9000", "--out", str(out)])
    assert (code, err) == (2, f"railspectrum: error: {message.replace('C.csv', str(chart))}\n")
    assert not out.exists()


def test_parse_chart_refuses_a_cell_twice() -> None:
    with pytest.raises(InputError, match=r"^c: row 3: sector: the cell 'over the side' at "
                       r"height 0 mm, radius 3000 mm is already row 2$"):
        parse_chart("sector,height_mm,radius_mm,rated_kg\nover the side,0,3000,1\n"
                    "over the side,0,3000,2\n", "c")


@pytest.mark.slow
def test_example_recovers_the_moved_keys(tmp_path: Path, run_cli: Any) -> None:
    out = tmp_path / "ex"
    code, stdout, err = run_cli(["calibrate", "--example", "--starts", "0", "--out", str(out)])
    assert code == 0, err
    rows = list(csv.DictReader(io.StringIO((out / "parameters.csv").read_text())))
    from railspectrum.cli.calibrate import EXAMPLE_FREE

    _, truth = _truth()
    for row, (key, _) in zip(rows, EXAMPLE_FREE, strict=True):
        true = parse_free(f"{key}:-1e12:1e12", truth).start
        assert abs(float(row["fitted"]) - true) <= 3 * float(row["sigma"]), key
    assert "chart.csv" in stdout
