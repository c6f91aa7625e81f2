"""The command line: outputs as docs/interfaces.md specifies, one clear line for bad input,
an exit status for each kind of failure (railspectrum.errors), one grammar for ranges."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable
from importlib import resources
from io import StringIO
from pathlib import Path
from typing import Any

import click
import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import RunCli
from rich.console import Console

from railspectrum.chart import default_heights_mm, greatest_reach_mm
from railspectrum.cli import cli
from railspectrum.engine import evaluate_point
from railspectrum.errors import ExitStatus
from railspectrum.machine import load_machine
from railspectrum.ranges import RangeSpec

SmallRun = Callable[..., str]

# The contract, copied from docs/interfaces.md (not imported, so that drift is caught).
SPECTRUM_COLUMNS = (
    "slew_deg, positions, mt_min_kg, mt_max_kg, Gt_min_kN, Gt_max_kN, Fo_min_kN, Fo_max_kN, "
    "Mo_min_kNm, Mo_max_kNm, Mox_min_kNm, Mox_max_kNm, Moz_min_kNm, Moz_max_kNm, "
    "F11_min_kN, F11_max_kN, F12_min_kN, F12_max_kN, F13_min_kN, F13_max_kN, F14_min_kN, "
    "F14_max_kN").split(", ")
POSITION_COLUMNS = (
    "slew_deg, c3_mm, c4_mm, c5_mm, theta3_deg, theta4_deg, theta5_deg, x6_mm, y6_mm, "
    "mts_kg, mt3_kg, mt4_kg, mt5_kg, mt_kg, limited_by, payload_kg, Fo_kN, Mox_kNm, Moz_kNm, "
    "Mo_kNm, F11_kN, F12_kN, F13_kN, F14_kN").split(", ")
DEFAULT_TEXT = (resources.files("railspectrum.machines") / "default-22t.toml").read_text(
    encoding="utf-8")


def test_run_writes_the_five_files(tmp_path: Path, small_run: SmallRun) -> None:
    out = tmp_path / "out"
    stdout = small_run(out)
    assert sorted(p.name for p in out.iterdir()) == [
        "collectives.csv", "equivalent_loads.csv", "positions.parquet", "spectrum.csv",
        "summary.json"]
    assert "largest wheel load" in stdout and "kN on O1" in stdout
    with (out / "spectrum.csv").open(encoding="utf-8") as f:
        rows = list(csv.reader(f))
    # The contract's columns first, extensions after them (compatible).
    assert rows[0][: len(SPECTRUM_COLUMNS)] == SPECTRUM_COLUMNS
    assert [float(r[0]) for r in rows[1:]] == [0.0, 30.0, 60.0, 90.0]
    table = pq.read_table(out / "positions.parquet")
    assert table.column_names[: len(POSITION_COLUMNS)] == POSITION_COLUMNS
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    m = load_machine()
    assert summary["machine"]["sha256"] == m.sha256
    assert summary["settings"]["strokes_per_cylinder"] == 7
    assert summary["settings"]["support_model"] == "no-tension"
    n_field = summary["settings"]["positions_in_working_field"]
    assert table.num_rows == 4 * n_field
    assert all(int(r[1]) == n_field for r in rows[1:])
    # The spectrum is the min / max of the positions table per slew angle.
    slew = table["slew_deg"].to_numpy()
    f11 = table["F11_kN"].to_numpy()
    for r in rows[1:]:
        sel = slew == float(r[0])
        assert float(r[SPECTRUM_COLUMNS.index("F11_max_kN")]) == pytest.approx(f11[sel].max(),
                                                                                rel=1e-8)
    # The headline wheel load is the table's largest, and names where it occurs.
    loads = np.stack([table[f"F1{k}_kN"].to_numpy() for k in range(1, 5)])
    biggest = summary["results"]["largest_wheel_load_kN"]
    assert biggest["value"] == pytest.approx(loads.max())
    k, i = np.unravel_index(loads.argmax(), loads.shape)
    assert biggest["support"] == f"O1{k + 1}"
    assert biggest["slew_deg"] == slew[i]
    assert biggest["strokes_mm"] == [table[c][i].as_py() for c in ("c3_mm", "c4_mm", "c5_mm")]
    # No staging leftovers.
    assert not list(out.glob(".*"))


@pytest.mark.slow
def test_same_inputs_same_bytes(tmp_path: Path, run_cli: RunCli) -> None:
    """Every file of a full run, figures and report included, byte for byte."""
    for name in ("a", "b"):
        code, _, err = run_cli(["run", "--out", str(tmp_path / name), "--slew", "0:90:45",
                                "--positions", "125"])
        assert code == 0, err
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*"))
    assert {"spectrum.csv", "positions.parquet", "summary.json", "report.html",
            "explorer.html", "chart.csv", "figures/fig7b.png"} <= {
        f.as_posix() for f in files}
    assert files == sorted(p.relative_to(tmp_path / "b") for p in (tmp_path / "b").rglob("*"))
    for f in files:
        if (tmp_path / "a" / f).is_file():
            assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


@pytest.mark.slow
def test_svg_is_opt_in(tmp_path: Path, run_cli: RunCli) -> None:
    """PNG only by default, and a report that links no SVG; ``--svg`` adds an SVG of each
    figure, linked from the report, and leaves every PNG's bytes as they were."""
    from railspectrum.render.figures import FIGURE_NAMES, TRACK_FIGURE_NAMES

    small = ["--slew", "0:90:45", "--positions", "125"]
    code, _, err = run_cli(["run", "--out", str(tmp_path / "png"), *small])
    assert code == 0, err
    code, _, err = run_cli(["run", "--out", str(tmp_path / "svg"), "--svg", *small])
    assert code == 0, err
    # Fig. 8, the load collectives (render.collectives); Figs. 9a, 9b, the built-in track
    names = (*FIGURE_NAMES, "fig8", *TRACK_FIGURE_NAMES)
    pngs = {f"{n}.png" for n in names}
    assert {p.name for p in (tmp_path / "png" / "figures").iterdir()} == pngs
    assert {p.name for p in (tmp_path / "svg" / "figures").iterdir()} == \
        pngs | {f"{n}.svg" for n in names}
    for name in pngs:
        assert (tmp_path / "png" / "figures" / name).read_bytes() == \
            (tmp_path / "svg" / "figures" / name).read_bytes(), name
    report = (tmp_path / "png" / "report.html").read_text(encoding="utf-8")
    assert "(figures/fig7b.png)" in report and ".svg" not in report
    report = (tmp_path / "svg" / "report.html").read_text(encoding="utf-8")
    assert "(figures/fig7b.png, figures/fig7b.svg)" in report
    manifest = json.loads((tmp_path / "svg" / "summary.json").read_text(
        encoding="utf-8"))["manifest"]["files"]
    assert "figures/fig7b.svg" in manifest


def test_svg_needs_the_figures(tmp_path: Path, run_cli: RunCli) -> None:
    code, _, err = run_cli(["run", "--out", str(tmp_path / "o"), "--svg", "--no-figures"])
    assert code == ExitStatus.BAD_INPUT == 2
    assert err == ("railspectrum: error: --svg: the figures are not written with "
                   "--no-figures; give one of the two\n")
    assert not (tmp_path / "o").exists()


def test_positions_option_and_working_field(tmp_path: Path, run_cli: RunCli) -> None:
    code, _, err = run_cli(["run", "--out", str(tmp_path), "--slew", "38", "--positions", "729",
                            "--no-figures"])
    assert code == 0, err
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    assert summary["settings"]["strokes_per_cylinder"] == 9
    assert summary["settings"]["grid_positions"] == 729
    table = pq.read_table(tmp_path / "positions.parquet")
    assert table["x6_mm"].to_numpy().min() >= 1500.0  # min_reach_mm of the default machine
    assert set(np.unique(table["c3_mm"].to_numpy())) == set(np.linspace(930, 1535, 9))


def test_linear_support_keeps_lift_off(tmp_path: Path, small_run: SmallRun) -> None:
    small_run(tmp_path / "nt")
    small_run(tmp_path / "lin", "--support", "linear")
    nt = pq.read_table(tmp_path / "nt" / "positions.parquet")
    lin = pq.read_table(tmp_path / "lin" / "positions.parquet")
    f_nt = np.stack([nt[f"F1{k}_kN"].to_numpy() for k in range(1, 5)])
    f_lin = np.stack([lin[f"F1{k}_kN"].to_numpy() for k in range(1, 5)])
    assert f_lin.min() < 0 <= f_nt.min()  # the default machine lifts a wheel somewhere
    agree = (f_lin >= 0).all(axis=0)
    np.testing.assert_allclose(f_nt[:, agree], f_lin[:, agree], rtol=1e-12)
    np.testing.assert_allclose(f_nt.sum(axis=0), f_lin.sum(axis=0), rtol=1e-12)


def test_point_json_matches_the_api(run_cli: RunCli) -> None:
    code, out, err = run_cli(["point", "--slew", "38", "--strokes", "1200,1500,2000", "--json"])
    assert code == 0, err
    doc = json.loads(out)
    for key in ("slew_deg", "strokes_mm", "joint_angles_deg", "tip_mm", "allowable_mass_kg",
                "limited_by", "payload_kg", "reduced_force_kN", "reduced_moment_kNm",
                "wheel_loads_kN", "support_model", "duty", "axle"):
        assert key in doc
    assert list(doc["allowable_mass_kg"]) == ["stability", "wheel_lift", "min_wheel_load",
                                              "C3", "C4", "C5", "total"]
    assert (doc["duty"], doc["axle"]) == ("paper", "locked")
    assert doc["allowable_mass_kg"]["wheel_lift"] is None  # not part of the paper's duty
    assert doc["allowable_mass_kg"]["min_wheel_load"] is None
    assert set(doc["wheel_loads_kN"]) == {"O11", "O12", "O13", "O14"}
    ref = evaluate_point(load_machine(), 38.0, [1200, 1500, 2000])
    assert doc["allowable_mass_kg"]["total"] == ref.mt_kg
    assert doc["payload_kg"] == pytest.approx(ref.mt_kg - 200.0)
    assert sum(doc["wheel_loads_kN"].values()) == pytest.approx(-doc["reduced_force_kN"][1])
    assert all(-180 < a <= 180 for a in doc["joint_angles_deg"])


def test_point_table(run_cli: RunCli) -> None:
    code, out, _ = run_cli(["point", "--slew", "0", "--strokes", "930,1163,1662"])
    assert code == 0
    assert "allowable total mass m_t" in out and "kN (compressive)" in out


def test_check_passes_the_default(run_cli: RunCli) -> None:
    code, out, _ = run_cli(["check"])
    assert code == 0
    assert "20,745 kg without tool" in out
    assert "push 489.9 kN, pull 238.7 kN" in out
    assert "machine check passed" in out


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        ("bore_mm = 100 ", "bore_mm = 40 ",
         "railspectrum: check failed: C3 (boom cylinders) cannot hold the empty chain in"),
        ("com_mm = [-900, 600]", "com_mm = [-3000, 600]",
         "railspectrum: check failed: the empty machine tips over edge x+ at slew 180° "
         "(centre of gravity 107 mm outside)"),
    ],
)
def test_check_fails_a_machine_that_cannot_work(old: str, new: str, message: str,
                                                tmp_path: Path, run_cli: RunCli) -> None:
    path = tmp_path / "m.toml"
    text = DEFAULT_TEXT.replace(old, new, 1).replace("rod_mm = 70 ", "rod_mm = 30 ", 1)
    path.write_text(text, encoding="utf-8")
    code, _, err = run_cli(["check", str(path)])
    assert code == ExitStatus.FAILED == 1
    assert err.startswith(message)
    assert all(line.startswith("railspectrum: check failed: ") for line in err.splitlines())


def test_machines_lists_builtins(run_cli: RunCli) -> None:
    code, out, _ = run_cli(["machines"])
    assert code == 0 and out.startswith("default-22t (default)")


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["run", "--slew", "0:90"], "railspectrum: error: --slew '0:90' must be "
         "START:STOP:STEP (inclusive), A,B,C or one value, in degrees (for example 0:90:2)"),
        (["run", "--slew", "0:90:0"], "railspectrum: error: --slew '0:90:0': the step must be "
         "positive, got 0"),
        (["run", "--slew", "90:0:2"], "railspectrum: error: --slew '90:0:2': the stop (0) is "
         "below the start (90)"),
        (["run", "--slew", "0:90:2:4"], "railspectrum: error: --slew '0:90:2:4' must be "
         "START:STOP:STEP (inclusive), A,B,C or one value, in degrees (for example 0:90:2)"),
        (["run", "--slew", "0,,90"], "railspectrum: error: --slew '0,,90' must be "
         "START:STOP:STEP (inclusive), A,B,C or one value, in degrees (for example 0:90:2)"),
        (["run", "--slew", "0,90,45"], "railspectrum: error: --slew '0,90,45': the values must "
         "increase, each given once"),
        (["run", "--slew", "0:1e9:1"], "railspectrum: error: --slew '0:1e9:1' has 1000000001 "
         "values; at most 100000"),
        (["run", "--slew", "0:90:1e-320"], "railspectrum: error: --slew '0:90:1e-320' has too "
         "many values (more than 100000)"),
        (["run", "--slew", "0:1e300:1e-300"], "railspectrum: error: --slew '0:1e300:1e-300' has "
         "too many values (more than 100000)"),
        (["chart", "--heights", "0:1e300:1"], "railspectrum: error: --heights '0:1e300:1' has "
         "too many values (more than 10000)"),
        (["chart", "--radii", "0:max:1e-300"], "railspectrum: error: --radii '0:max:1e-300' has "
         "too many values (more than 10000)"),
        (["run", "--slew", "1e400"], "railspectrum: error: --slew '1e400': 1e400 is not a "
         "finite number"),
        (["run", "--slew", "0:nan:1"], "railspectrum: error: --slew '0:nan:1': nan is not a "
         "finite number"),
        (["run", "--slew", "0:max:2"], "railspectrum: error: --slew '0:max:2': 'max' is not "
         "available here"),
        (["chart", "--heights", "-3000:max:1500"], "railspectrum: error: --heights "
         "'-3000:max:1500': 'max' is not available here"),
        (["chart", "--radii", "3000:max:-1500"], "railspectrum: error: --radii "
         "'3000:max:-1500': the step must be positive, got -1500"),
        (["chart", "--radii", "3 m"], "railspectrum: error: --radii '3 m' must be "
         "START:STOP:STEP (inclusive), A,B,C or one value, in mm (for example 3000:6000:1500 or "
         "3000,4500,6000)"),
        (["chart", "--all-round-step", "nan"], "railspectrum: error: --all-round-step: must be "
         "an angle from 0.1° to 90°, got nan"),
        (["run", "--support", "elastic"], "railspectrum: error: Invalid value for '--support': "
         "'elastic' is not one of 'no-tension', 'linear'."),
        (["run", "--positions", "0"], "railspectrum: error: Invalid value for '--positions': 0 "
         "is not in the range x>=1."),
        (["run", "--bogus"], "railspectrum: error: No such option '--bogus'."),
        (["run", "missing.toml"], "railspectrum: error: missing.toml: no such file or built-in "
         "machine (built-in machines: default-22t)"),
        (["point", "--slew", "0", "--strokes", "1200,1500"], "railspectrum: error: --strokes "
         "'1200,1500': give three lengths in mm, C3,C4,C5, got 2"),
        (["point", "--slew", "0", "--strokes", "a,b,c"], "railspectrum: error: --strokes "
         "'a,b,c': give three lengths in mm, C3,C4,C5 (for example 1200,1500,2000)"),
        (["point", "--slew", "0", "--strokes", "1200,1500,3000"], "railspectrum: error: "
         "--strokes: C5 length 3000 mm is outside its range 1662…2504 mm "
         "(built-in:default-22t)"),
        (["point", "--strokes", "1200,1500,2000"], "railspectrum: error: Missing option "
         "'--slew'."),
        (["point", "--slew", "nan", "--strokes", "1200,1500,2000"], "railspectrum: error: "
         "--slew: must be a finite angle in degrees within ±3,600°, got nan"),
        (["run", "--payload", "inf"], "railspectrum: error: --payload: must be a finite "
         "number ≥ 0 kg, got inf"),
        (["run", "--field-slew", "nan"], "railspectrum: error: --field-slew: must be a finite "
         "angle in degrees within ±3,600°, got nan"),
        (["run", "--payload", "nan"], "railspectrum: error: --payload: must be a finite "
         "number ≥ 0 kg, got nan"),
        (["run", "--payload", "-1"], "railspectrum: error: --payload: must be a finite "
         "number ≥ 0 kg, got -1"),
        (["point", "--slew", "0", "--strokes", "1200,1500,2000", "--payload", "heavy"],
         "railspectrum: error: --payload: must be a finite number ≥ 0 kg, got 'heavy'"),
        (["run", "--cant", "nan"], "railspectrum: error: --cant: must be a finite number, got "
         "nan"),
        (["run", "--cant", "1e400"], "railspectrum: error: --cant: must be a finite number, got "
         "inf"),
        (["point", "--slew", "0", "--strokes", "1200,inf,2000"], "railspectrum: error: "
         "--strokes '1200,inf,2000': inf is not a finite number"),
        (["draw", "--strokes", "1,2,3"], "railspectrum: error: --strokes: C3 length 1 mm is "
         "outside its range 930…1535 mm (built-in:default-22t)"),
    ],
)
def test_bad_input_is_one_line(args: list[str], expected: str, tmp_path: Path,
                               run_cli: RunCli, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(args)
    assert code == ExitStatus.BAD_INPUT == 2
    assert err.splitlines() == [expected] or (
        expected.endswith("'--bogus'.") and err.startswith(expected[:-1]))
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "railspectrum-out").exists()


def test_interrupted_run_leaves_nothing(tmp_path: Path, run_cli: RunCli, small_run: SmallRun,
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """A run stopped half-way (Ctrl-C) leaves the output folder as it was."""
    import railspectrum.run as outputs

    out = tmp_path / "out"
    small_run(out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real = outputs.run_sweep

    def interrupted(*args: object, **kwargs: object) -> object:
        def stop(done: int, total: int) -> None:
            raise KeyboardInterrupt

        kwargs["progress"] = stop
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(outputs, "run_sweep", interrupted)
    # With figures: nothing of them may appear either.
    code, _, err = run_cli(["run", "--out", str(out), "--slew", "0:90:2", "--positions", "343"])
    assert code == ExitStatus.interrupted() == 130
    assert err.strip() == "railspectrum: error: interrupted (SIGINT); nothing was written"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def _swallowing_a_sigint(real: Callable[..., Any], *, after: bool = False
                         ) -> Callable[..., Any]:
    """``real``, before (or ``after``) a SIGINT to this process whose interrupt is caught
    and dropped on the spot, as a library that catches every exception (or C code that
    clears one) does."""
    import signal
    import time

    def swallow() -> None:
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)  # the interrupt is raised here, at once
        except BaseException:  # swallowed, on purpose
            pass

    def call(*args: Any, **kwargs: Any) -> Any:
        if not after:
            swallow()
        value = real(*args, **kwargs)
        if after:
            swallow()
        return value

    return call


def test_an_interrupt_swallowed_before_the_commit_still_stops_the_run(
        tmp_path: Path, run_cli: RunCli, small_run: SmallRun,
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Ctrl-C whose interrupt a library swallowed on its way: the run is not committed (the
    check before the swap raises it again), the folder stays as it was, and the command says
    so, with exit 130."""
    import railspectrum.run as outputs

    out = tmp_path / "out"
    small_run(out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    monkeypatch.setattr(outputs, "spectrum_csv_text",
                        _swallowing_a_sigint(outputs.spectrum_csv_text))
    code, stdout, err = run_cli(["run", "--out", str(out), "--slew", "0:90:30", "--positions",
                                 "343", "--no-figures", "--quiet"])
    assert (code, stdout) == (ExitStatus.interrupted(), "") and code == 130
    assert err.strip() == "railspectrum: error: interrupted (SIGINT); nothing was written"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert [p.name for p in tmp_path.iterdir()] == ["out"]  # no staging left


def test_an_interrupt_swallowed_after_the_commit_is_still_reported(
        tmp_path: Path, run_cli: RunCli, monkeypatch: pytest.MonkeyPatch) -> None:
    """Swallowed once the folder is in place: the run is complete, and the command ends as
    interrupted after writing it in full (exit 130), not as if nothing had happened."""
    from railspectrum.io.files import StagedOutput

    out = tmp_path / "out"
    monkeypatch.setattr(StagedOutput, "commit",
                        _swallowing_a_sigint(StagedOutput.commit, after=True))
    code, _, err = run_cli(["run", "--out", str(out), "--slew", "0:90:30", "--positions",
                            "343", "--no-figures", "--quiet"])
    assert code == 130
    assert err.strip() == (f"railspectrum: error: interrupted (SIGINT); after writing {out} "
                           f"in full")
    assert json.loads((out / "summary.json").read_text(encoding="utf-8"))["manifest"]


def test_unwritable_output_is_one_line(tmp_path: Path, run_cli: RunCli) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    code, _, err = run_cli(["run", "--out", str(blocker), "--slew", "0"])
    assert code == 2
    assert err.splitlines() == [f"railspectrum: error: Invalid value for '--out': Directory "
                                f"'{blocker}' is a file."]


def test_installed_command_runs_without_traceback(tmp_path: Path) -> None:
    """The real console script, as a user calls it."""
    proc = subprocess.run([sys.executable, "-m", "railspectrum", "run", "nothere.toml"],
                          capture_output=True, text=True, cwd=tmp_path, check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("railspectrum: error: nothere.toml: no such file or "
                                   "built-in machine (built-in machines: default-22t)")
    assert "Traceback" not in proc.stderr


@pytest.mark.slow
def test_chart_command(tmp_path: Path, run_cli: RunCli) -> None:
    code, out, err = run_cli(["chart", "--out", str(tmp_path), "--heights", "0",
                              "--radii", "3000,4500", "--all-round-step", "10"])
    assert code == 0, err
    assert "over the side (φ2 = 0°)" in out and "* = limited by the hydraulics" in out
    with (tmp_path / "chart.csv").open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    rows = [r for r in rows if r["duty"] == rows[0]["duty"]]  # the default duty's chart
    assert [(r["slew"], float(r["radius_mm"])) for r in rows] == [
        ("0", 3000.0), ("0", 4500.0), ("90", 3000.0), ("90", 4500.0),
        ("all round", 3000.0), ("all round", 4500.0)]
    for r in rows:
        assert float(r["payload_kg"]) == pytest.approx(float(r["mass_kg"]) - 200.0)
        # The printed table shows the same payloads.
        assert f"{float(r['payload_kg']):,.0f}" in out
    assert (tmp_path / "chart.png").stat().st_size > 10_000


def test_chart_bad_range(tmp_path: Path, run_cli: RunCli) -> None:
    code, _, err = run_cli(["chart", "--out", str(tmp_path / "o"), "--radii", "6000:3000:500"])
    assert code == 2
    assert err.splitlines() == ["railspectrum: error: --radii '6000:3000:500': the stop (3000) "
                                "is below the start (6000)"]
    assert not (tmp_path / "o").exists()


def test_chart_radii_beyond_the_reach(tmp_path: Path, run_cli: RunCli) -> None:
    """'max' is the machine's greatest reach; a start beyond it is refused once, by name."""
    reach = greatest_reach_mm(load_machine())
    code, _, err = run_cli(["chart", "--out", str(tmp_path / "o"), "--radii", "9000:max:1500"])
    assert code == 2
    assert err.splitlines() == [f"railspectrum: error: --radii '9000:max:1500': the stop "
                                f"({reach:g}) is below the start (9000)"]
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------------------------
# One grammar for the ranges: the values the commands are given


def _command(name: str) -> click.Command:
    """A command of the group (its module loaded now: the group loads them lazily)."""
    cmd = cli.get_command(click.Context(cli), name)
    assert cmd is not None
    return cmd


def _params(command: str, args: list[str]) -> dict[str, Any]:
    """The values click gives ``command`` for ``args`` (parsed, not run)."""
    cmd = _command(command)
    with cmd.make_context(command, args) as ctx:
        return dict(ctx.params)


@pytest.mark.parametrize(("text", "expected"), [
    ("0:90:4.5e1", [0.0, 45.0, 90.0]),
    ("0,45,90", [0.0, 45.0, 90.0]),
    ("-.5", [-0.5]),
    ("+2", [2.0]),
    (" 0 : 1e1 : 2.5 ", [0.0, 2.5, 5.0, 7.5, 10.0]),
    ("0:1:0.3", [0.0, 0.3, 0.6, 0.9, 1.0]),  # lands on its STOP
])
def test_slew_grammar(text: str, expected: list[float]) -> None:
    assert _params("run", ["--slew", text])["slews"].tolist() == expected


def test_default_slew_is_the_papers() -> None:
    """Without --slew the angles are the case's (None here); for the paper's machine on
    level track they are the paper's, bit for bit those the sweep was recorded with
    (test_golden)."""
    from railspectrum.symmetry import default_slew_deg

    assert _params("run", [])["slews"] is None
    slews = np.array(default_slew_deg(load_machine()).slew_deg)
    np.testing.assert_array_equal(slews, np.round(2.0 * np.arange(46), 9))
    assert tuple(float(s) for s in slews) == tuple(float(x) for x in range(0, 91, 2))


def test_defaults_are_the_computing_modules() -> None:
    """Each default is defined once, in the module that computes with it: the options' and
    the functions' defaults are those constants (and the constants say the paper's sweep)."""
    import inspect

    from railspectrum import chart as chart_mod
    from railspectrum import check as check_mod
    from railspectrum import sweep as sweep_mod
    from railspectrum.support import DEFAULT_SUPPORT_MODEL
    from railspectrum.sweep import (
        DEFAULT_PER_CYLINDER,
        DEFAULT_POSITIONS,
        DEFAULT_SLEW_DEG,
        DEFAULT_SLEW_RANGE,
        DEFAULT_SLEW_STEP_DEG,
        SweepSettings,
        per_cylinder,
        slews_of_range,
    )

    assert (DEFAULT_POSITIONS, DEFAULT_PER_CYLINDER) == (5000, 17)
    assert per_cylinder(DEFAULT_POSITIONS) == DEFAULT_PER_CYLINDER
    assert DEFAULT_SLEW_RANGE == "0:90:2"
    assert DEFAULT_SLEW_DEG == tuple(float(x) for x in range(0, 91, 2))
    assert slews_of_range(None, None) == DEFAULT_SLEW_DEG
    settings = SweepSettings()
    assert settings.slew_deg is None and settings.per_cylinder == 17
    assert settings.support == DEFAULT_SUPPORT_MODEL == "no-tension"
    check = inspect.signature(check_mod.check_machine).parameters
    assert check["per_cylinder"].default == DEFAULT_PER_CYLINDER
    assert check["slew_step_deg"].default == DEFAULT_SLEW_STEP_DEG == 2.0
    for name in ("run", "check"):
        assert _params(name, [])["positions"] == DEFAULT_POSITIONS
    for name in ("run", "point", "draw"):
        opts = {o.name: o for o in _command(name).params}
        assert opts["support"].default == DEFAULT_SUPPORT_MODEL
    run_opts = {o.name: o for o in _command("run").params}
    assert run_opts["slews"].default is None  # the circle the case needs
    chart_opts = {o.name: o for o in _command("chart").params}
    assert chart_opts["all_round_step"].default == chart_mod.DEFAULT_ALL_ROUND_STEP_DEG == 2.0
    for fn in (chart_mod.lift_chart, chart_mod.lift_capacity):
        params = inspect.signature(fn).parameters
        assert params["all_round_step_deg"].default == chart_mod.DEFAULT_ALL_ROUND_STEP_DEG
        assert params["samples"].default == chart_mod.DEFAULT_SAMPLES == 256
        assert params["refine_samples"].default == chart_mod.DEFAULT_REFINE_SAMPLES == 25
    assert inspect.signature(chart_mod.curve_chart).parameters["step_mm"].default == \
        chart_mod.DEFAULT_CURVE_STEP_MM == 250.0
    assert default_heights_mm().tolist() == [-3000.0, -1500.0, 0.0, 1500.0, 3000.0, 4500.0,
                                             6000.0]
    assert sweep_mod.DEFAULT_SLEW_STOP_DEG == 90.0


def test_chart_grammar() -> None:
    params = _params("chart", ["--radii", "3e3,4500", "--heights", "-3000:6000:1500"])
    assert params["heights_mm"].tolist() == [-3000.0, -1500.0, 0.0, 1500.0, 3000.0, 4500.0,
                                             6000.0]
    assert isinstance(params["radii"], RangeSpec)
    assert params["radii"].values().tolist() == [3000.0, 4500.0]
    spec = _params("chart", ["--radii", "3000:MAX:1500"])["radii"]
    assert spec.needs_max and spec.values(6902.8).tolist() == [3000.0, 4500.0, 6000.0,
                                                               6902.8]


def test_chart_defaults_come_from_the_chart() -> None:
    """Without --heights and --radii the chart's own defaults apply, and the help says which."""
    params = _params("chart", [])
    assert params["heights_mm"] is None and params["radii"] is None
    help_text = _command("chart").get_help(click.Context(_command("chart")))
    heights = default_heights_mm()
    step = heights[1] - heights[0]
    assert f"[default: {heights[0]:g}:{heights[-1]:g}:{step:g}]" in " ".join(help_text.split())


def test_strokes_are_three_finite_lengths() -> None:
    assert _params("point", ["--slew", "0", "--strokes", "1.2e3, 1500,2e3"])["strokes"] == (
        1200.0, 1500.0, 2000.0)


@pytest.mark.parametrize("text", ["1e400", "0:" + "9" * 400 + ":1", "-1e309,0"])
def test_huge_numbers_are_refused_in_one_line(text: str, run_cli: RunCli) -> None:
    """Numbers beyond a float are not finite: one line, no OverflowError traceback."""
    code, _, err = run_cli(["run", "--slew", text])
    assert code == 2
    assert len(err.splitlines()) == 1
    assert err.startswith(f"railspectrum: error: --slew {text!r}: ")
    assert err.rstrip().endswith("is not a finite number")
    assert "Traceback" not in err and "Overflow" not in err


@pytest.mark.parametrize("payload", ["nan", "-1"])
def test_payload_is_checked_once_before_anything_else(payload: str, run_cli: RunCli,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    """The option type refuses the payload: the machine is not even read."""
    import railspectrum.cli.common as common

    def no_machine(*args: object, **kwargs: object) -> object:
        raise AssertionError("the machine was read before --payload was checked")

    monkeypatch.setattr(common, "load_machine", no_machine)
    for command in (["run"], ["point", "--slew", "0", "--strokes", "1200,1500,2000"]):
        code, _, err = run_cli([*command, "--payload", payload])
        assert code == 2
        assert err.splitlines() == [f"railspectrum: error: --payload: must be a finite number "
                                    f"≥ 0 kg, got {float(payload):g}"]


# --------------------------------------------------------------------------------------
# The working field of `point`


@pytest.mark.parametrize(("options", "note"), [
    (["--min-height", "0"], "below min_height_mm = 0 mm"),
    (["--max-height", "-2000"], "above max_height_mm = -2,000 mm"),
    (["--min-reach", "3000"], "nearer than min_reach_mm = 3,000 mm"),
    (["--max-reach", "2000", "--min-height", "-1000"],
     "farther than max_reach_mm = 2,000 mm and below min_height_mm = -1,000 mm"),
])
def test_point_names_the_working_field_limits_it_violates(options: list[str], note: str,
                                                          run_cli: RunCli) -> None:
    # This pose has its tip at reach 2507 mm, height -1296 mm.
    code, out, err = run_cli(["point", "--slew", "0", "--strokes", "1200,1500,2000", *options])
    assert code == 0, err
    words = " ".join(out.split())  # the table may wrap the row
    assert (f"arm tip reach 2,507 mm, height -1,296 mm (outside the working field: {note}) "
            f"allowable mass, stability") in words


def test_point_inside_the_working_field_says_nothing_of_it(run_cli: RunCli) -> None:
    code, out, _ = run_cli(["point", "--slew", "0", "--strokes", "1200,1500,2000",
                            "--min-height", "-1500", "--max-reach", "3000"])
    assert code == 0
    assert "outside the working field" not in out


# --------------------------------------------------------------------------------------
# How failures end: exit statuses, internal errors, --traceback


def _break_the_sweep(monkeypatch: pytest.MonkeyPatch, exc: BaseException) -> None:
    import railspectrum.run as run_module

    def broken(*args: object, **kwargs: object) -> object:
        raise exc

    monkeypatch.setattr(run_module, "run_sweep", broken)


@pytest.mark.parametrize(("exc", "what"), [
    (ValueError("operands could not be broadcast"), "ValueError: operands could not be broadcast"),
    (RuntimeError("boom\nsecond line"), "RuntimeError: boom second line"),
    (ZeroDivisionError(), "ZeroDivisionError"),
])
def test_internal_error_is_one_line_and_exit_70(exc: BaseException, what: str, tmp_path: Path,
                                                run_cli: RunCli,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    """A defect (even a ValueError) is not reported as bad input, and shows no traceback."""
    _break_the_sweep(monkeypatch, exc)
    code, _, err = run_cli(["run", "--out", str(tmp_path / "o"), "--no-figures"])
    assert code == ExitStatus.INTERNAL == 70
    assert err.splitlines() == [f"railspectrum: internal error, please report: {what} (run "
                                f"again with --traceback for the details)"]
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("how", ["option", "environment"])
def test_traceback_shows_the_traceback(how: str, tmp_path: Path, run_cli: RunCli,
                                       monkeypatch: pytest.MonkeyPatch) -> None:
    _break_the_sweep(monkeypatch, ValueError("operands could not be broadcast"))
    args = ["run", "--out", str(tmp_path / "o"), "--no-figures"]
    if how == "option":
        args.insert(0, "--traceback")
    else:
        monkeypatch.setenv("RAILSPECTRUM_DEBUG", "1")
    code, _, err = run_cli(args)
    assert code == 70
    lines = err.splitlines()
    assert lines[0] == "Traceback (most recent call last):"
    assert "in broken" in err and "ValueError: operands could not be broadcast" in lines
    assert lines[-1] == ("railspectrum: internal error, please report: ValueError: operands "
                         "could not be broadcast")


def test_traceback_keeps_the_exit_status_of_bad_input(run_cli: RunCli) -> None:
    code, _, err = run_cli(["--traceback", "run", "missing.toml"])
    assert code == 2
    assert "Traceback (most recent call last):" in err
    assert err.splitlines()[-1] == ("railspectrum: error: missing.toml: no such file or "
                                    "built-in machine (built-in machines: default-22t)")


def test_unwritable_file_names_it_and_exits_1(tmp_path: Path, run_cli: RunCli,
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    target = tmp_path / "o" / "summary.json"
    _break_the_sweep(monkeypatch, PermissionError(13, "Permission denied", str(target)))
    code, _, err = run_cli(["run", "--out", str(tmp_path / "o"), "--no-figures"])
    assert code == ExitStatus.FAILED == 1
    assert err.splitlines() == [f"railspectrum: error: {target}: Permission denied"]


def test_no_literal_exit_status_in_the_command_line() -> None:
    """Exit statuses are ExitStatus members (railspectrum.errors), not numbers in cli/."""
    import re

    import railspectrum.cli

    folder = Path(railspectrum.cli.__file__).parent
    for path in folder.glob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"\breturn\s+\d+\b|SystemExit\(\d+\)|exit\(\d+\)", text), path


def test_progress_bar_runs_no_thread(tmp_path: Path, run_cli: RunCli,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    """The bar is redrawn from the progress callback: no refresh thread (figures fork).
    The threads of the Parquet writer (positions.parquet) are the only ones, and they end
    with the file, before anything forks."""
    import railspectrum.cli.run as run_command
    import railspectrum.run as run_module

    screen = StringIO()
    monkeypatch.setattr(run_command, "console", Console(file=screen, force_terminal=True,
                                                        width=80))
    monkeypatch.setattr(run_command, "PROGRESS_CONFIGURATIONS", 0)
    before = set(threading.enumerate())
    seen: list[set[threading.Thread]] = []
    real = run_module.run_sweep

    def watched(*args: Any, **kwargs: Any) -> Any:
        report = kwargs["progress"]

        def progress(done: int, total: int) -> None:
            seen.append({t for t in set(threading.enumerate()) - before
                         if not t.name.startswith(("railspectrum-parquet",
                                                   "railspectrum-sha256"))})
            report(done, total)

        kwargs["progress"] = progress
        return real(*args, **kwargs)

    monkeypatch.setattr(run_module, "run_sweep", watched)
    code, _, err = run_cli(["run", "--out", str(tmp_path / "o"), "--slew", "0:90:30",
                            "--positions", "343", "--no-figures"])
    assert code == 0, err
    assert seen and all(not new for new in seen)
    assert set(threading.enumerate()) <= before  # the writer's threads have ended
    assert "sweeping" in screen.getvalue() and "100 %" in screen.getvalue()


def test_no_command_shows_the_help(run_cli: RunCli) -> None:
    code, out, err = run_cli([])
    assert code in (ExitStatus.OK, ExitStatus.BAD_INPUT)  # by click's version
    assert "Commands:" in out + err and "--traceback" in out + err
    assert "railspectrum: error" not in err


def test_the_group_knows_each_command_and_its_help_without_loading_it() -> None:
    """The group loads a command's module only when the command is used (issue 11); the
    short help it keeps for ``railspectrum --help`` is the command's own."""
    from click.utils import make_default_short_help

    from railspectrum.cli.group import COMMANDS

    assert cli.list_commands(click.Context(cli)) == sorted(COMMANDS)
    for name, (_, first_paragraph) in COMMANDS.items():
        cmd = _command(name)
        assert cmd.name == name and not cmd.hidden and not cmd.deprecated
        assert cmd.short_help is None and cmd.help is not None
        assert first_paragraph == " ".join(cmd.help.split("\n\n")[0].split())
        for limit in range(20, 130, 3):
            assert make_default_short_help(first_paragraph, limit) == \
                cmd.get_short_help_str(limit)
    assert cli.get_command(click.Context(cli), "nosuch") is None


def test_group_help_is_the_same_unloaded_and_loaded(tmp_path: Path,
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """``railspectrum --help`` in a fresh process (no command loaded) is the help of the
    group with every command loaded, and loads no command."""
    code = ("import sys\nfrom railspectrum import cli\n"
            "status = cli.main(['--help'])\n"
            "print(sorted(m for m in sys.modules if m.startswith('railspectrum.cli.') and m "
            "!= 'railspectrum.cli.group'), file=sys.stderr)\n"
            "sys.exit(status)\n")
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1] / "src"),
               COLUMNS="80")
    fresh = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, check=True)
    assert fresh.stderr.strip() == "[]"
    monkeypatch.setenv("COLUMNS", "80")
    for name in cli.list_commands(click.Context(cli)):
        _command(name)
    ctx = click.Context(cli, info_name="railspectrum")
    assert fresh.stdout == cli.get_help(ctx) + "\n"


# --------------------------------------------------------------------------------------
# Slew limits (issue 10, point 1)


def test_readme_slew_limit_example_sweeps_the_range(run_cli: RunCli, tmp_path: Path) -> None:
    """README: ``run --no-figures --max-height 4500 --slew-min -30 --slew-max 30``."""
    out = tmp_path / "out"
    code, stdout, err = run_cli(["run", "--out", str(out), "--no-figures", "--positions",
                                 "343", "--max-height", "4500", "--slew-min", "-30",
                                 "--slew-max", "30"])
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    sl = summary["settings"]["slew_deg"]
    assert sl == {"start": -30.0, "stop": 30.0, "step": 2.0, "count": 31,
                  "left_out_by_slew_range": 0, "repeated_directions": 0,
                  "symmetry": "x axis", "covers_circle": True}
    rows = list(csv.DictReader((out / "spectrum.csv").open(encoding="utf-8")))
    assert [float(r["slew_deg"]) for r in rows] == [float(x) for x in range(-30, 31, 2)]
    assert "31 slew angles (-30° to 30° by 2°)" in " ".join(stdout.split())


def test_one_sided_slew_limit_bounds_that_side(run_cli: RunCli, tmp_path: Path) -> None:
    out = tmp_path / "out"
    code, stdout, err = run_cli(["run", "--out", str(out), "--no-figures", "--positions",
                                 "125", "--slew-min", "40"])
    assert code == 0, err
    sl = json.loads((out / "summary.json").read_text(encoding="utf-8"))["settings"]["slew_deg"]
    assert sl == {"start": 40.0, "stop": 358.0, "step": 2.0, "count": 160,
                  "left_out_by_slew_range": 0, "repeated_directions": 0,
                  "symmetry": "none", "covers_circle": True}
    assert "160 slew angles (40° to 358° by 2°)" in " ".join(stdout.split())
    # With --slew, the limit leaves out the angles below it.
    code, stdout, err = run_cli(["run", "--out", str(out), "--no-figures", "--positions",
                                 "125", "--slew", "0:90:10", "--slew-max", "45"])
    assert code == 0, err
    sl = json.loads((out / "summary.json").read_text(encoding="utf-8"))["settings"]["slew_deg"]
    assert sl == {"start": 0.0, "stop": 40.0, "step": 10.0, "count": 5,
                  "left_out_by_slew_range": 5, "repeated_directions": 0,
                  "symmetry": "none", "covers_circle": True}


def test_uneven_evaluated_slews_are_listed(run_cli: RunCli, tmp_path: Path) -> None:
    out = tmp_path / "out"
    code, stdout, err = run_cli(["run", "--out", str(out), "--no-figures", "--positions",
                                 "125", "--slew", "0:360:30", "--slew-min", "-30",
                                 "--slew-max", "30"])
    assert code == 0, err
    sl = json.loads((out / "summary.json").read_text(encoding="utf-8"))["settings"]["slew_deg"]
    # 360° is 0° again: evaluated once.
    assert sl == {"start": 0.0, "stop": 330.0, "step": None, "count": 3,
                  "left_out_by_slew_range": 9, "repeated_directions": 1,
                  "angles": [0.0, 30.0, 330.0], "symmetry": "x axis", "covers_circle": True}
    assert "3 slew angles (0°, 30°, 330°)" in " ".join(stdout.split())


# --------------------------------------------------------------------------------------
# run refuses what check fails, and says how --positions was rounded (issue 10, 3 and 4)


def test_run_refuses_a_machine_that_fails_check(tmp_path: Path, run_cli: RunCli) -> None:
    path = tmp_path / "m.toml"
    path.write_text(DEFAULT_TEXT.replace("bore_mm = 100 ", "bore_mm = 40 ", 1)
                    .replace("rod_mm = 70 ", "rod_mm = 30 ", 1), encoding="utf-8")
    _, _, check_err = run_cli(["check", str(path)])
    out = tmp_path / "out"
    code, _, err = run_cli(["run", str(path), "--out", str(out), "--no-figures",
                                 "--positions", "125"])
    assert code == ExitStatus.FAILED == 1
    # The check's own lines, then where to see them and how to compute anyway.
    assert err == check_err + (f"railspectrum: see `railspectrum check {path}` for the "
                               f"details; --no-check computes anyway, every output marked "
                               f"'(machine failed check)'\n")
    assert err.startswith("railspectrum: check failed: C3 (boom cylinders) cannot hold the "
                          "empty chain in")
    assert not out.exists()


def test_holds_empty_chain_is_the_checks_answer(tmp_path: Path) -> None:
    """``run``'s quick test before it sweeps agrees with the whole check."""
    from railspectrum.check import check_machine, holds_empty_chain

    path = tmp_path / "m.toml"
    path.write_text(DEFAULT_TEXT.replace("bore_mm = 100 ", "bore_mm = 40 ", 1)
                    .replace("rod_mm = 70 ", "rod_mm = 30 ", 1), encoding="utf-8")
    for m in (load_machine(), load_machine(path)):
        expected = all(c.holds_empty_chain for c in check_machine(m).cylinders)
        assert holds_empty_chain(m) is expected
    assert not holds_empty_chain(load_machine(path))


def test_run_says_how_positions_were_rounded(tmp_path: Path, run_cli: RunCli) -> None:
    code, _, err = run_cli(["run", "--out", str(tmp_path / "a"), "--no-figures",
                            "--slew", "0", "--positions", "30"])
    warning = ("railspectrum: warning: the slew angles 0° cover only part of the circle on "
               "this track; the least rating may lie outside (--slew 0:358:2 covers it)\n")
    assert code == 0
    assert err == "--positions 30: 3 strokes per cylinder (27 positions)\n" + warning
    code, _, err = run_cli(["run", "--out", str(tmp_path / "b"), "--no-figures",
                            "--slew", "0", "--positions", "27"])
    assert code == 0 and err == warning


def test_run_refuses_grids_below_three_strokes(tmp_path: Path, run_cli: RunCli) -> None:
    code, _, err = run_cli(["run", "--out", str(tmp_path / "a"), "--no-figures",
                            "--positions", "7"])
    assert code == ExitStatus.BAD_INPUT == 2
    assert err == ("railspectrum: error: --positions 7: 2 strokes per cylinder (8 positions); "
                   "at least 3 per cylinder are needed (--positions 27 or more)\n")
    assert not (tmp_path / "a").exists()


def test_short_help_is_clicks() -> None:
    """The commands not yet imported are listed with their help condensed as click condenses
    a loaded command's (its helper is deprecated: compared while it exists)."""
    import random

    from railspectrum.cli.group import _short_help

    utils = pytest.importorskip("click.utils")
    if not hasattr(utils, "make_default_short_help"):
        pytest.skip("click no longer has make_default_short_help")
    rng = random.Random(1)
    words = "alpha beta. gamma delta epsilon zeta eta theta iota kappa lambda mu".split()
    for _ in range(500):
        text = " ".join(rng.choice(words) for _ in range(rng.randint(0, 20)))
        if rng.random() < 0.3:
            text = "\b " + text
        if rng.random() < 0.3:
            text += "\n\nmore text"
        limit = rng.randint(5, 60)
        assert _short_help(text, limit) == utils.make_default_short_help(text, limit)
