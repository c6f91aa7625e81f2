"""``railspectrum chart``: a chart per duty, --duty, --sector, and what the terminal shows."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import pytest
from conftest import RunCli
from duty_machines import duty_machine
from PIL import Image

SMALL = ["--heights", "0,6000", "--radii", "4500", "--all-round-step", "30"]


@pytest.fixture(scope="module")
def machine_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return duty_machine(tmp_path_factory.mktemp("machine"))[1]


def _rows(folder: Path) -> list[dict[str, str]]:
    with (folder / "chart.csv").open(encoding="utf-8") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_a_chart_per_duty(machine_file: Path, tmp_path: Path, run_cli: RunCli) -> None:
    code, out, err = run_cli(["chart", str(machine_file), "--out", str(tmp_path), *SMALL,
                              "--cant", "150"])
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "chart-rail-lift-and-carry-axle-free.png", "chart-rail-static-axle-locked.png",
        "chart.csv", "chart.png", "manifest.json"]
    # Each duty's chart with its name, axle state and factors, and the track.
    for line in ("duty 'paper': axle locked, k_s 1.333, k_h 1.149; cant 150 mm, gradient 0 ‰",
                 "duty 'rail static, axle locked': axle locked, k_s 1.333, k_1 1.111, "
                 "k_h 1.149; cant 150 mm, gradient 0 ‰",
                 "duty 'rail lift-and-carry, axle free': axle free, k_s 1.5, k_h 1.149, "
                 "least wheel load 10 kN; cant 150 mm, gradient 0 ‰"):
        assert line in out
    # On canted track over the side is the worse of the two sides, and each side follows.
    assert out.count("over the side (the worse of φ2 = 0° and 180°)") == 3
    assert out.count("over the -x side (φ2 = 180°, low rail)") == 3
    assert out.count("over the front end (φ2 = 80° to 100°)") == 1
    # The 6 m row is out of reach: not printed.
    assert "+6 m" not in out and "+0 m" in out
    rows = _rows(tmp_path)
    assert [r["duty"] for r in rows] == ["paper"] * 10 + ["rail static, axle locked"] * 12 + [
        "rail lift-and-carry, axle free"] * 14
    assert {r["cant_mm"] for r in rows} == {"150"}
    for r in rows:
        if r["height_mm"] == "0" and r["payload_kg"]:
            assert f"{float(r['payload_kg']):,.0f}" in out
    for png in tmp_path.glob("*.png"):
        with Image.open(png) as img:
            meta: Any = img
            assert "cant 150 mm" in meta.text["Comment"], png.name


def test_one_duty(machine_file: Path, tmp_path: Path, run_cli: RunCli) -> None:
    duty = "rail lift-and-carry, axle free"
    code, out, err = run_cli(["chart", str(machine_file), "--out", str(tmp_path), *SMALL,
                              "--duty", duty])
    assert code == 0, err
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "chart-rail-lift-and-carry-axle-free.png", "chart.csv", "manifest.json"]
    assert {r["duty"] for r in _rows(tmp_path)} == {duty}
    assert "duty 'paper'" not in out and f"duty {duty!r}: axle free" in out
    with Image.open(tmp_path / "chart-rail-lift-and-carry-axle-free.png") as img:
        meta: Any = img
        assert f"duty {duty}" in meta.text["Comment"]
        assert "support three-point" in meta.text["Comment"]


@pytest.mark.slow
def test_sectors(machine_file: Path, tmp_path: Path, run_cli: RunCli) -> None:
    code, out, err = run_cli(["chart", str(machine_file), "--out", str(tmp_path), *SMALL,
                              "--sector", "±10° over the side:-10:10",
                              "--sector", "behind, left:170:200"])
    assert code == 0, err
    rows = [r for r in _rows(tmp_path) if r["duty"] == "paper"]
    assert [(r["slew"], r["sector"]) for r in rows if r["height_mm"] == "0"] == [
        ("0", "over the side"), ("90", "over the end"), ("all round", "all round"),
        ("-10:10", "±10° over the side"), ("170:200", "behind, left")]
    assert out.count("±10° over the side (φ2 = -10° to 10°)") == 3  # every duty's chart
    assert out.count("behind, left (φ2 = 170° to 200°)") == 3


@pytest.mark.parametrize(("args", "line"), [
    (["--sector", ":0:10"], "railspectrum: error: --sector ':0:10': a sector needs a name "
                            "(NAME:FROM:TO, for example 'over the front end:80:100')"),
    (["--sector", "a:10:10"], "railspectrum: error: --sector 'a:10:10': sector 'a': FROM must "
                              "be below TO, got 10° to 10°"),
    (["--sector", "a:20:10"], "railspectrum: error: --sector 'a:20:10': sector 'a': FROM must "
                              "be below TO, got 20° to 10°"),
    (["--sector", "a:x:10"], "railspectrum: error: --sector 'a:x:10': FROM and TO must be "
                             "numbers of degrees, for example 'over the front end:80:100'"),
    (["--sector", "all round:0:10"], "railspectrum: error: --sector: sector 'all round': the "
                                     "name of a default sector; choose another"),
    (["--sector", "a:0:10", "--sector", "a:0:20"], "railspectrum: error: --sector: sector "
                                                   "'a' is given twice, with different angles"),
])
def test_bad_sector(tmp_path: Path, run_cli: RunCli, args: list[str], line: str) -> None:
    code, _, err = run_cli(["chart", "--out", str(tmp_path / "o"), *SMALL, *args])
    assert code == 2
    assert err.splitlines() == [line]
    assert not (tmp_path / "o").exists()


def test_unknown_duty(machine_file: Path, tmp_path: Path, run_cli: RunCli) -> None:
    code, _, err = run_cli(["chart", str(machine_file), "--out", str(tmp_path / "o"), *SMALL,
                            "--duty", "nothere"])
    assert code == 2
    (line,) = err.splitlines()
    assert line.startswith("railspectrum: error: --duty: duty 'nothere' is not a duty of ")
    assert "'rail static, axle locked'" in line
    assert not (tmp_path / "o").exists()
