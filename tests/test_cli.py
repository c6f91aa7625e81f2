"""The command line: outputs as docs/interfaces.md specifies, and one clear line for bad input."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from railspectrum import cli
from railspectrum.engine import evaluate_point
from railspectrum.machine import load_machine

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


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli.main(args)
    out, err = capsys.readouterr()
    return code, out, err


def small_run(out: Path, capsys: pytest.CaptureFixture[str], *extra: str) -> str:
    code, stdout, err = run_cli(["run", "--out", str(out), "--slew", "0:90:30",
                                 "--positions", "343", "--no-figures", *extra], capsys)
    assert code == 0, err
    return stdout


def test_run_writes_the_three_files(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    stdout = small_run(out, capsys)
    assert sorted(p.name for p in out.iterdir()) == ["positions.parquet", "spectrum.csv",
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


def test_same_inputs_same_bytes(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Every file of a full run, figures and report included, byte for byte."""
    for name in ("a", "b"):
        code, _, err = run_cli(["run", "--out", str(tmp_path / name), "--slew", "0:90:45",
                                "--positions", "125"], capsys)
        assert code == 0, err
    files = sorted(p.relative_to(tmp_path / "a") for p in (tmp_path / "a").rglob("*"))
    assert {"spectrum.csv", "positions.parquet", "summary.json", "report.html",
            "explorer.html", "chart.csv", "figures/fig7b.svg"} <= {
        f.as_posix() for f in files}
    assert files == sorted(p.relative_to(tmp_path / "b") for p in (tmp_path / "b").rglob("*"))
    for f in files:
        if (tmp_path / "a" / f).is_file():
            assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes(), f


def test_positions_option_and_working_field(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["run", "--out", str(tmp_path), "--slew", "38", "--positions", "729",
                            "--no-figures"], capsys)
    assert code == 0, err
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    assert summary["settings"]["strokes_per_cylinder"] == 9
    assert summary["settings"]["grid_positions"] == 729
    table = pq.read_table(tmp_path / "positions.parquet")
    assert table["x6_mm"].to_numpy().min() >= 1500.0  # min_reach_mm of the default machine
    assert set(np.unique(table["c3_mm"].to_numpy())) == set(np.linspace(930, 1535, 9))


def test_linear_support_keeps_lift_off(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    small_run(tmp_path / "nt", capsys)
    small_run(tmp_path / "lin", capsys, "--support", "linear")
    nt = pq.read_table(tmp_path / "nt" / "positions.parquet")
    lin = pq.read_table(tmp_path / "lin" / "positions.parquet")
    f_nt = np.stack([nt[f"F1{k}_kN"].to_numpy() for k in range(1, 5)])
    f_lin = np.stack([lin[f"F1{k}_kN"].to_numpy() for k in range(1, 5)])
    assert f_lin.min() < 0 <= f_nt.min()  # the default machine lifts a wheel somewhere
    agree = (f_lin >= 0).all(axis=0)
    np.testing.assert_allclose(f_nt[:, agree], f_lin[:, agree], rtol=1e-12)
    np.testing.assert_allclose(f_nt.sum(axis=0), f_lin.sum(axis=0), rtol=1e-12)


def test_point_json_matches_the_api(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(["point", "--slew", "38", "--strokes", "1200,1500,2000", "--json"],
                             capsys)
    assert code == 0, err
    doc = json.loads(out)
    for key in ("slew_deg", "strokes_mm", "joint_angles_deg", "tip_mm", "allowable_mass_kg",
                "limited_by", "payload_kg", "reduced_force_kN", "reduced_moment_kNm",
                "wheel_loads_kN", "support_model"):
        assert key in doc
    assert set(doc["allowable_mass_kg"]) == {"stability", "C3", "C4", "C5", "total"}
    assert set(doc["wheel_loads_kN"]) == {"O11", "O12", "O13", "O14"}
    ref = evaluate_point(load_machine(), 38.0, [1200, 1500, 2000])
    assert doc["allowable_mass_kg"]["total"] == ref.mt_kg
    assert doc["payload_kg"] == pytest.approx(ref.mt_kg - 200.0)
    assert sum(doc["wheel_loads_kN"].values()) == pytest.approx(-doc["reduced_force_kN"][1])
    assert all(-180 < a <= 180 for a in doc["joint_angles_deg"])


def test_point_table(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(["point", "--slew", "0", "--strokes", "930,1163,1662"], capsys)
    assert code == 0
    assert "allowable total mass m_t" in out and "kN (compressive)" in out


def test_check_passes_the_default(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(["check"], capsys)
    assert code == 0
    assert "20745 kg without tool" in out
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
                                                tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "m.toml"
    text = DEFAULT_TEXT.replace(old, new, 1).replace("rod_mm = 70 ", "rod_mm = 30 ", 1)
    path.write_text(text, encoding="utf-8")
    code, _, err = run_cli(["check", str(path)], capsys)
    assert code == 1
    assert err.startswith(message)


def test_machines_lists_builtins(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(["machines"], capsys)
    assert code == 0 and out.startswith("default-22t (default)")


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["run", "--slew", "0:90"], "railspectrum: error: --slew: slew range '0:90' must be "
         "START:STOP:STEP (inclusive), A,B,C or one value, in degrees (for example 0:90:2)"),
        (["run", "--slew", "0:90:0"], "railspectrum: error: --slew: slew range '0:90:0': the "
         "step must be positive, got 0"),
        (["run", "--slew", "90:0:2"], "railspectrum: error: --slew: slew range '90:0:2': the "
         "stop (0) is below the start (90)"),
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
         "--slew: must be a finite angle in degrees, got nan"),
        (["run", "--payload", "inf"], "railspectrum: error: --payload: must be a finite "
         "number ≥ 0 kg, got inf"),
        (["run", "--field-slew", "nan"], "railspectrum: error: --field-slew: must be a finite "
         "angle in degrees, got nan"),
        (["run", "--cant", "nan"], "railspectrum: error: built-in:default-22t (with "
         "command-line options): --cant (track.cant_mm): must be a finite number"),
        (["draw", "--strokes", "1,2,3"], "railspectrum: error: --strokes: C3 length 1 mm is "
         "outside its range 930…1535 mm (built-in:default-22t)"),
    ],
)
def test_bad_input_is_one_line(args: list[str], expected: str, tmp_path: Path,
                               capsys: pytest.CaptureFixture[str],
                               monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    code, _, err = run_cli(args, capsys)
    assert code == 2
    assert err.splitlines() == [expected] or (
        expected.endswith("'--bogus'.") and err.startswith(expected[:-1]))
    assert len(err.splitlines()) == 1
    assert not (tmp_path / "railspectrum-out").exists()


def test_interrupted_run_leaves_nothing(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                        monkeypatch: pytest.MonkeyPatch) -> None:
    """A run stopped half-way (Ctrl-C) leaves the output folder as it was."""
    import railspectrum.run as outputs

    out = tmp_path / "out"
    small_run(out, capsys)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    real = outputs.run_sweep

    def interrupted(*args: object, **kwargs: object) -> object:
        def stop(done: int, total: int) -> None:
            raise KeyboardInterrupt

        kwargs["progress"] = stop
        return real(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(outputs, "run_sweep", interrupted)
    code, _, err = run_cli(["run", "--out", str(out), "--slew", "0:90:2", "--positions", "343"],
                           capsys)  # with figures: nothing of them may appear either
    assert code == 130
    assert err.strip() == "railspectrum: error: interrupted; nothing was written"
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_unwritable_output_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    code, _, err = run_cli(["run", "--out", str(blocker), "--slew", "0"], capsys)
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


def test_chart_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(["chart", "--out", str(tmp_path), "--heights", "0",
                              "--radii", "3000,4500", "--all-round-step", "10"], capsys)
    assert code == 0, err
    assert "over the side (φ2 = 0°)" in out and "* = limited by the hydraulics" in out
    with (tmp_path / "chart.csv").open(encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    assert [(r["slew"], float(r["radius_mm"])) for r in rows] == [
        ("0", 3000.0), ("0", 4500.0), ("90", 3000.0), ("90", 4500.0),
        ("all round", 3000.0), ("all round", 4500.0)]
    for r in rows:
        assert float(r["payload_kg"]) == pytest.approx(float(r["mass_kg"]) - 200.0)
        # The printed table shows the same payloads.
        assert f"{float(r['payload_kg']):.0f}" in out
    assert (tmp_path / "chart.png").stat().st_size > 10_000


def test_chart_bad_range(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(["chart", "--out", str(tmp_path / "o"), "--radii", "6000:3000:500"],
                           capsys)
    assert code == 2
    assert err.splitlines() == ["railspectrum: error: --radii '6000:3000:500': the stop (3000) "
                                "is below the start (6000)"]
    assert not (tmp_path / "o").exists()
