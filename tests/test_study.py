"""Studies (issue 12): rows equal to each variant swept alone, on every executor; resume;
impossible variants; the study file's errors; the outputs.

Every variant's row is held against ``run_sweep`` on a machine built here, independently
of the study package (a dictionary edited by hand and validated), and read from the
summary key by key. The distributed runs use a real ``dask scheduler`` and two
``dask worker`` processes on 127.0.0.1 (random ports), and a ``LocalCluster``; their
``study.parquet`` must be the same bytes as the in-process run's.
"""

from __future__ import annotations

import ast
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest

import railspectrum
from railspectrum.errors import InputError
from railspectrum.machine import Machine, load_machine, validate_machine
from railspectrum.sweep import SweepSettings, run_sweep, working_positions

pytest.importorskip("distributed")
xr = pytest.importorskip("xarray")

from railspectrum.study import execute as study_execute  # noqa: E402
from railspectrum.study import load_study, parse_where, resolve_variable, run_study  # noqa: E402
from railspectrum.study.parts import parts_folder  # noqa: E402
from railspectrum.study.variables import KeyProblem, machine_keys  # noqa: E402
from railspectrum.study.where import select  # noqa: E402

SRC = Path(railspectrum.__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(SRC)}
ENV.pop("DASK_SCHEDULER_ADDRESS", None)

# --------------------------------------------------------------------------------------
# Independent of the study package: a machine with values set by hand, its summary.

SETTERS: dict[str, Callable[[dict[str, Any], Any], None]] = {
    "platform.mass_kg": lambda r, v: r["platform"].__setitem__("mass_kg", float(v)),
    "track.cant_mm": lambda r, v: r["track"].__setitem__("cant_mm", float(v)),
    "track.gradient_permille": lambda r, v: r["track"].__setitem__("gradient_permille",
                                                                   float(v)),
    "track.half_gauge_mm": lambda r, v: r["track"].__setitem__("half_gauge_mm", float(v)),
    "links[3].length_mm": lambda r, v: r["links"][2].__setitem__("length_mm", float(v)),
    "cylinders[1].bore_mm": lambda r, v: r["cylinders"][0].__setitem__("bore_mm", float(v)),
    "cylinders[2].count": lambda r, v: r["cylinders"][1].__setitem__("count", int(v)),
    "tool.mass_kg": lambda r, v: r["tool"].__setitem__("mass_kg", float(v)),
    "working_field.max_height_mm": lambda r, v: r.setdefault("working_field", {}).__setitem__(
        "max_height_mm", float(v)),
    "working_field.min_reach_mm": lambda r, v: r.setdefault("working_field", {}).__setitem__(
        "min_reach_mm", float(v)),
}
CONDITIONS = ("payload_kg", "support")
SMALL_SWEEP = {"slew": "0:90:45", "positions": 125}


def alone(base: Machine, values: dict[str, Any], slew: tuple[float, ...], n: int
          ) -> dict[str, Any]:
    """The summary of run_sweep on the variant's machine, built here."""
    raw = base.model_dump(exclude_unset=True)
    for key, value in values.items():
        if key not in CONDITIONS:
            SETTERS[key](raw, value)
    machine = validate_machine(raw, base.source_label, base.sha256)
    settings = SweepSettings(slew, n, values.get("support", "no-tension"),
                             None if "payload_kg" not in values else float(values["payload_kg"]))
    return run_sweep(machine, settings, keep_positions=False).summary


def expected(summary: dict[str, Any]) -> dict[str, Any]:
    """The headline columns, read from summary.json's keys."""
    r = summary["results"]
    w = r["largest_wheel_load_kN"]
    out = {
        "largest_wheel_load_kN": w["value"],
        "largest_wheel_load_support": w["support"],
        "largest_wheel_load_slew_deg": w["slew_deg"],
        "smallest_allowable_mass_kg": r["smallest_allowable_mass_kg"]["value"],
        "largest_allowable_mass_kg": r["largest_allowable_mass_kg"]["value"],
        "permitted_share": r["payload"]["permitted_share"] if "payload" in r else None,
        "error": None,
    }
    for name in ("stability", "C3", "C4", "C5"):
        out[f"limited_by_share_{name}"] = r["limited_by_share"][name]
    return out


def write_study(folder: Path, variables: str, *, design: str = 'kind = "grid"',
                sweep: dict[str, Any] | None = None, name: str = "study.toml",
                machine: str = "default-22t") -> Path:
    sw = {**SMALL_SWEEP, **(sweep or {})}
    lines = [f'machine = "{machine}"', "[sweep]"]
    lines += [f"{k} = {json.dumps(v)}" for k, v in sw.items()]
    lines += ["[design]", design]
    if variables:
        lines += ["[variables]", variables]
    path = folder / name
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def rows_of(out: Path) -> list[dict[str, Any]]:
    return pq.read_table(out / "study.parquet").to_pylist()


def check_rows_alone(rows: list[dict[str, Any]], keys: list[str], base: Machine,
                     slew: tuple[float, ...], n: int) -> None:
    for row in rows:
        values = {k: row[k] for k in keys}
        want = expected(alone(base, values, slew, n))
        got = {k: row[k] for k in want}
        assert got == want, (row["variant"], values)


@pytest.fixture(scope="module")
def base() -> Machine:
    return load_machine()


# --------------------------------------------------------------------------------------
# Rows equal to run_sweep alone


def test_grid_rows_equal_run_sweep_alone(tmp_path: Path, base: Machine) -> None:
    study_file = write_study(tmp_path, '"platform.mass_kg" = [7000, 8600]\n'
                             '"links[3].length_mm" = [2000, 2200]\n'
                             '"track.cant_mm" = [0, 150]\n'
                             '"payload_kg" = [0, 1000]\n')
    study = load_study(study_file)
    assert study.size == 16
    # Batches of five mix geometries; poses are shared within and across batches.
    run = run_study(study, tmp_path / "out", scheduler="sync", batch=5, report=False)
    assert run.computed == 16 and run.resumed == 0 and run.invalid == 0
    rows = rows_of(tmp_path / "out")
    assert [r["variant"] for r in rows] == list(range(16))
    # Design order: the last variable fastest.
    assert [r["payload_kg"] for r in rows[:4]] == [0.0, 1000.0, 0.0, 1000.0]
    assert [r["track.cant_mm"] for r in rows[:4]] == [0.0, 0.0, 150.0, 150.0]
    assert [r["platform.mass_kg"] for r in rows[::8]] == [7000.0, 8600.0]
    check_rows_alone(rows, ["platform.mass_kg", "links[3].length_mm", "track.cant_mm",
                            "payload_kg"], base, (0.0, 45.0, 90.0), 5)
    assert not parts_folder(tmp_path / "out").exists()
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["manifest.json", "study.nc",
                                                                   "study.parquet"]


def test_lhs_rows_equal_run_sweep_alone(tmp_path: Path, base: Machine) -> None:
    study_file = write_study(tmp_path, '"platform.mass_kg" = [7000, 8600]\n'
                             '"track.gradient_permille" = [-20, 20]\n'
                             '"cylinders[2].count" = [1, 2]\n'
                             '"support" = ["no-tension", "linear"]\n',
                             design='kind = "lhs"\nsamples = 6\nseed = 3')
    study = load_study(study_file)
    run_study(study, tmp_path / "out", scheduler="sync", report=False)
    rows = rows_of(tmp_path / "out")
    assert len(rows) == 6
    # A Latin hypercube: one sample in each sixth of each number range.
    mass = np.array([r["platform.mass_kg"] for r in rows])
    assert sorted(((mass - 7000) / 1600 * 6).astype(int)) == list(range(6))
    assert {r["cylinders[2].count"] for r in rows} == {1, 2}
    assert all(isinstance(r["cylinders[2].count"], int) for r in rows)
    check_rows_alone(rows, ["platform.mass_kg", "track.gradient_permille",
                            "cylinders[2].count", "support"], base, (0.0, 45.0, 90.0), 5)
    # The seed fixes the design; another seed gives another one.
    again = load_study(study_file)
    assert all(np.array_equal(a, b) for a, b in zip(study.columns, again.columns, strict=True))
    other = load_study(write_study(tmp_path, '"platform.mass_kg" = [7000, 8600]',
                                   design='kind = "lhs"\nsamples = 6\nseed = 4',
                                   name="other.toml"))
    assert not np.array_equal(other.columns[0], study.columns[0])


def test_table_rows_equal_run_sweep_alone(tmp_path: Path, base: Machine) -> None:
    (tmp_path / "variants.csv").write_text(
        "tool.mass_kg,working_field.max_height_mm,payload_kg\n"
        "200,4500,0\n400,6000,800\n200,3000,1500\n", encoding="utf-8")
    study_file = write_study(tmp_path, "", design='kind = "table"\ntable = "variants.csv"')
    study = load_study(study_file)
    run_study(study, tmp_path / "out", scheduler="sync", report=False)
    rows = rows_of(tmp_path / "out")
    assert [r["tool.mass_kg"] for r in rows] == [200.0, 400.0, 200.0]
    check_rows_alone(rows, ["tool.mass_kg", "working_field.max_height_mm", "payload_kg"],
                     base, (0.0, 45.0, 90.0), 5)


def test_variables_that_leave_the_geometry_alone_leave_the_poses_alone(base: Machine) -> None:
    """The keys whose variants share poses: changing one changes no pose array."""
    pose0, grid0 = working_positions(base, 5)
    free = [k for k in machine_keys(base) if not resolve_variable(base, k).geometry]
    assert "platform.mass_kg" in free and "cylinders[1].bore_mm" in free
    assert "links[1].length_mm" not in free and "tool.load_offset_mm" not in free
    for key in free:
        var = resolve_variable(base, key)
        raw = base.model_dump(exclude_unset=True)
        from railspectrum.study.variables import set_key

        node: Any = base
        for name, index in var.path:
            node = getattr(node, name) if index is None else getattr(node, name)[index - 1]
        value = node
        if isinstance(value, bool) or not isinstance(value, int | float):
            continue  # names and lists (a duty's name, a sector's angles): not numbers
        changed = (1 if value == -1 else -1) if key.endswith("assembly") else \
            (value + 1 if var.kind == "int" else (value or 100.0) * 1.01)
        set_key(raw, var.path, changed)
        try:
            machine = validate_machine(raw)
        except ValueError:
            continue
        pose, grid = working_positions(machine, 5)
        assert grid == grid0
        for a, b in ((pose.strokes_mm, pose0.strokes_mm), (pose.theta_rad, pose0.theta_rad)):
            assert np.array_equal(a, b), key
        for name in pose0.u:
            assert np.array_equal(pose.u[name], pose0.u[name]), key
            assert np.array_equal(pose.v[name], pose0.v[name]), key


def test_impossible_variants_are_recorded_and_the_rest_run(tmp_path: Path,
                                                          base: Machine) -> None:
    study_file = write_study(tmp_path, '"cylinders[1].bore_mm" = [60, 100]\n'
                             '"working_field.min_reach_mm" = [1500, 99000]\n')
    run = run_study(load_study(study_file), tmp_path / "out", scheduler="sync", report=False)
    rows = rows_of(tmp_path / "out")
    assert run.invalid == 3
    assert rows[0]["error"] == ("cylinders[1].rod_mm: C3: the rod (70 mm) must be thinner "
                                "than the bore (60 mm)")
    assert rows[0]["largest_wheel_load_kN"] is None and rows[0]["limited_by_share_C3"] is None
    assert rows[1]["error"] == rows[0]["error"]
    assert rows[3]["error"].startswith("built-in:default-22t: none of the 125 positions of "
                                       "the stroke grid puts the arm tip inside the working "
                                       "field")
    assert rows[2]["error"] is None
    check_rows_alone(rows[2:3], ["cylinders[1].bore_mm", "working_field.min_reach_mm"], base,
                     (0.0, 45.0, 90.0), 5)


# --------------------------------------------------------------------------------------
# The study file's errors


@pytest.mark.parametrize(("body", "lines"), [
    ('machin = "x"\n[design]\nkind = "grid"\n[variables]\n"platform.mass_kg" = [1]\n',
     ['machin: unknown key (a study file has machine, [sweep], [design] and [variables])']),
    ('[design]\nkind = "sobol"\n',
     ['design.kind: must be "grid" (full factorial), "lhs" (Latin hypercube) or "table", '
      "got 'sobol'"]),
    ('[design]\nkind = "lhs"\n[variables]\n"platform.mass_kg" = [7000, 8600]\n',
     ['design.samples: required for kind = "lhs" (the number of variants)']),
    ('[design]\nkind = "table"\ntable = "missing.csv"\n',
     ["design.table: no such file: {dir}/missing.csv"]),
    ('[design]\nkind = "grid"\n[variables]\n"platform.mas_kg" = [7000]\n',
     ['variables."platform.mas_kg": not a key of the machine file nor a condition (did you '
      "mean platform.mass_kg?); conditions: payload_kg, support, duty"]),
    ('[design]\nkind = "grid"\n[variables]\n"cylinders[4].bore_mm" = [90]\n'
     '"platform.com_mm" = [1]\n"duty" = ["dig"]\n',
     ['variables."cylinders[4].bore_mm": cylinders has 3 entries: count them from 1 to 3',
      'variables."platform.com_mm": platform.com_mm is a list: name one of its entries, as '
      "platform.com_mm[1]",
      "variables.duty: 'dig' is not one of paper, rail static, axle locked, rail "
      "lift-and-carry, axle free, carry in wind, braking"]),
    ('[sweep]\npositions = 0\n[design]\nkind = "grid"\nsamples = 3\n[variables]\n'
     '"track.cant_mm" = [0, 0]\n"support" = ["rigid"]\n',
     ["sweep.positions: must be a whole number ≥ 1, got 0",
      'design.samples: only for kind = "lhs", not "grid"']),
    ('[design]\nkind = "grid"\n[variables]\n"track.cant_mm" = [0, 0]\n'
     '"support" = ["rigid"]\n"payload_kg" = [-5]\n"cylinders[1].count" = [1.5]\n',
     ["variables.\"track.cant_mm\": the value 0 appears twice",
      "variables.support: 'rigid' is not one of no-tension, linear",
      "variables.payload_kg: a payload must be a finite number ≥ 0 kg, got -5",
      'variables."cylinders[1].count": must be a whole number, got 1.5']),
    ('[design]\nkind = "lhs"\nsamples = 4\n[variables]\n"track.cant_mm" = [0, 50, 100]\n',
     ['variables."track.cant_mm": must be a range [low, high] for a Latin hypercube, got '
      "[0, 50, 100]"]),
])
def test_study_file_errors(tmp_path: Path, run_cli: Any, body: str, lines: list[str]) -> None:
    path = tmp_path / "s.toml"
    path.write_text(body, encoding="utf-8")
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "out")])
    assert code == 2, err
    want = [f"railspectrum: error: {path}: " + ln.format(dir=tmp_path) for ln in lines]
    assert err.splitlines() == want
    assert "Traceback" not in err and not (tmp_path / "out").exists()


def test_table_file_errors(tmp_path: Path, run_cli: Any) -> None:
    csv = tmp_path / "v.csv"
    csv.write_text("tool.mass_kg,tool.mas\n200,x\n", encoding="utf-8")
    path = write_study(tmp_path, "", design='kind = "table"\ntable = "v.csv"')
    code, _, err = run_cli(["study", str(path)])
    assert code == 2
    assert err.splitlines() == [
        f"railspectrum: error: {csv}: tool.mas: not a key of the machine file nor a condition "
        f"(did you mean tool.mass_kg?); conditions: payload_kg, support, duty"]
    csv.write_text("tool.mass_kg,payload_kg\n200,x\n,5\n", encoding="utf-8")
    code, _, err = run_cli(["study", str(path)])
    assert err.splitlines() == [
        f"railspectrum: error: {csv}: line 2, payload_kg: must be a number, got 'x'",
        f"railspectrum: error: {csv}: line 3, tool.mass_kg: empty cell"]


def test_missing_study_file_and_bad_options(tmp_path: Path, run_cli: Any) -> None:
    code, _, err = run_cli(["study", str(tmp_path / "none.toml")])
    assert code == 2 and err == f"railspectrum: error: {tmp_path / 'none.toml'}: no such file\n"
    path = write_study(tmp_path, '"track.cant_mm" = [0]')
    code, _, err = run_cli(["study", str(path), "--where", "largest_wheel_load_kN < 1e3 kN"])
    assert code == 2 and err.startswith(
        "railspectrum: error: --where 'largest_wheel_load_kN < 1e3 kN': write COLUMN OP NUMBER")
    code, _, err = run_cli(["study", str(path), "--where", "wheel <= 150"])
    assert code == 2 and err.startswith("railspectrum: error: --where 'wheel <= 150': no "
                                        "column 'wheel'; the numeric columns are track.cant_mm, "
                                        "largest_wheel_load_kN,")
    code, _, err = run_cli(["study", str(path), "--scheduler", "127.0.0.1:1"])
    assert code == 2 and err.startswith("railspectrum: error: --scheduler '127.0.0.1:1': give "
                                        "sync, local or the address")
    assert not (tmp_path / "railspectrum-study.parts").exists()


def test_where_grammar() -> None:
    import pyarrow as pa

    kinds = {"a": "float", "b": "int", "s": "text"}
    ws = parse_where(["a <= 2", " b>-1e1", "a!=1.5"], kinds)
    assert [str(w) for w in ws] == ["a <= 2", "b > -10", "a != 1.5"]
    table = pa.table({"a": [1.0, 2.0, None, 1.5, 3.0], "b": [0, None, 1, 2, 3]})
    assert select(table, ws).tolist() == [True, False, False, False, False]
    for bad in ("a <= x", "a = 2", "__import__('os') < 1", "a <= 2; b > 1"):
        with pytest.raises(InputError):
            parse_where([bad], kinds)
    with pytest.raises(InputError, match="s is text, not a number"):
        parse_where(["s == 1"], kinds)


def test_variable_keys(base: Machine) -> None:
    v = resolve_variable(base, "cylinders[1].bore_mm")
    assert (v.kind, v.path, v.geometry) == ("float", (("cylinders", 1), ("bore_mm", None)),
                                            False)
    assert resolve_variable(base, "platform.com_mm[1]").geometry
    assert resolve_variable(base, "cylinders[3].assembly").kind == "int"
    assert resolve_variable(base, "track.max_wheel_load_kN").kind == "float"  # not in file
    assert resolve_variable(base, "support").choices == ("no-tension", "linear")
    with pytest.raises(KeyProblem, match=r"platform is a table: name one of its keys, as "
                                         r"platform.mass_kg"):
        resolve_variable(base, "platform")
    with pytest.raises(KeyProblem, match="not a key"):
        resolve_variable(base, "sha256")


# --------------------------------------------------------------------------------------
# Outputs


def test_outputs_netcdf_and_report(tmp_path: Path, run_cli: Any) -> None:
    path = write_study(tmp_path, '"platform.mass_kg" = [7000, 8600]\n'
                       '"cylinders[1].bore_mm" = [60, 100, 110]\n'
                       '"support" = ["no-tension", "linear"]\n')
    code, out, err = run_cli(["study", str(path), "--out", str(tmp_path / "out"),
                              "--where", "largest_wheel_load_kN <= 150",
                              "--where", "smallest_allowable_mass_kg > 0"])
    assert code == 0, err
    assert "12 variants (grid 2 × 3 × 2)" in out and "4 impossible variants" in out
    table = pq.read_table(tmp_path / "out" / "study.parquet")
    assert table.column_names[:4] == ["variant", "platform.mass_kg", "cylinders[1].bore_mm",
                                      "support"]
    ds = xr.open_dataset(tmp_path / "out" / "study.nc", engine="scipy").load()
    assert ds["largest_wheel_load_kN"].dims == ("platform.mass_kg", "cylinders[1].bore_mm",
                                                "support")
    assert ds["cylinders[1].bore_mm"].values.tolist() == [60.0, 100.0, 110.0]
    assert ds["support"].values.tolist() == ["no-tension", "linear"]
    flat = ds["largest_wheel_load_kN"].values.ravel()
    col = table.column("largest_wheel_load_kN").to_numpy(zero_copy_only=False)
    assert np.array_equal(flat, col, equal_nan=True)
    assert ds["variant"].values.ravel().tolist() == list(range(12))
    page = (tmp_path / "out" / "study.html").read_text(encoding="utf-8")
    assert page.count("data:image/png;base64,") == 4  # tornado + main effects, two results
    assert "<script" not in page and "http://" not in page and "https://" not in page
    meeting = int(select(table, parse_where(["largest_wheel_load_kN <= 150",
                                             "smallest_allowable_mass_kg > 0"],
                                            {c: "float" for c in table.column_names})).sum())
    assert f"{meeting} of 12 variants meet" in page and f"{meeting} of 12 variants meet" in out
    assert "the rod (70 mm) must be thinner than the bore (60 mm)" in page


@pytest.mark.slow
def test_study_imports_stay_in_their_layer() -> None:
    """study uses compute, io and render (never cli); nothing else imports dask & co."""
    package = Path(railspectrum.__file__).parent
    heavy = ("dask", "distributed", "xarray")
    for path in package.rglob("*.py"):
        rel = path.relative_to(package).as_posix()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        names = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        names |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and
                  n.module}
        tops = {n.split(".")[0] for n in names}
        if rel.startswith("study/"):
            assert not any(n.startswith("railspectrum.cli") for n in names), rel
            assert not any(n.startswith("railspectrum.run") for n in names), rel
        elif not rel.startswith("cli/"):
            assert not tops & set(heavy), rel
            assert not any(n.startswith("railspectrum.study") for n in names), rel
    code = ("import sys, railspectrum, railspectrum.cli, railspectrum.study; "
            "print([m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed', "
            "'xarray')])")
    out = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "[]"


# --------------------------------------------------------------------------------------
# Executors and resume: the same bytes everywhere


MEDIUM = ('"platform.mass_kg" = [7000, 7800, 8600]\n"track.cant_mm" = [0, 150]\n'
          '"links[3].length_mm" = [2000, 2200]\n"payload_kg" = [0, 500, 1000, 1500]\n')
MEDIUM_SWEEP = {"slew": "0:90:5", "positions": 1000}


@pytest.fixture(scope="module")
def medium(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, bytes]:
    """A 48-variant study (about 15 ms a variant) and its study.parquet computed here."""
    folder = tmp_path_factory.mktemp("medium")
    path = write_study(folder, MEDIUM, sweep=MEDIUM_SWEEP)
    run_study(load_study(path), folder / "reference", scheduler="sync", report=False)
    return path, (folder / "reference" / "study.parquet").read_bytes()


def _study_process(study_file: Path, out: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "railspectrum", "study", str(study_file),
                             "--out", str(out), "--no-report", *args], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_for_parts(folder: Path, count: int, proc: subprocess.Popen[str],
                    timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if folder.is_dir() and len(list(folder.glob("part-*.parquet"))) >= count:
            return
        if proc.poll() is not None:
            pytest.fail(f"the study ended before {count} parts were written: "
                        f"{proc.communicate()}")
        time.sleep(0.01)
    pytest.fail("no parts appeared")


@pytest.mark.slow
def test_resume_after_sigterm_and_sigkill(tmp_path: Path, medium: tuple[Path, bytes],
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    study_file, reference = medium
    out = tmp_path / "out"
    parts = parts_folder(out)
    proc = _study_process(study_file, out, "--scheduler", "sync", "--batch-size", "2")
    try:
        _wait_for_parts(parts, 2, proc)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 143, err
    assert re.fullmatch(rf"computing 48 variants in this process\n"
                        rf"railspectrum: error: interrupted \(SIGTERM\); [0-9]+ of 48 variants "
                        rf"done, kept in {re.escape(str(parts))}: rerun with --resume to "
                        rf"continue\n", err), err
    assert not out.exists()
    # Without --resume the parts are not silently thrown away.
    with pytest.raises(InputError, match="add --resume to continue it"):
        run_study(load_study(study_file), out, scheduler="sync")
    # Resumed, then killed hard.
    proc = _study_process(study_file, out, "--scheduler", "sync", "--batch-size", "2",
                          "--resume")
    try:
        before = len(list(parts.glob("part-*.parquet")))
        _wait_for_parts(parts, before + 2, proc)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert not out.exists()
    finished = {p: (p.stat().st_ino, p.stat().st_mtime_ns) for p in parts.glob("part-*")}
    done = set(np.concatenate([pq.read_table(p).column("variant").to_numpy()
                               for p in finished]).tolist())
    assert 4 <= len(done) < 48
    computed: list[int] = []
    real = study_execute.compute_batch

    def counting(task: Any, variants: list[int], values: list[Any]) -> Any:
        computed.extend(variants)
        return real(task, variants, values)

    monkeypatch.setattr(study_execute, "compute_batch", counting)
    seen: list[bool] = []

    def progress(_done: int, _total: int) -> None:  # finished parts stay as they were
        seen.append(all((p.stat().st_ino, p.stat().st_mtime_ns) == v
                        for p, v in finished.items()))

    run = run_study(load_study(study_file), out, scheduler="sync", resume=True, report=False,
                    progress=progress)
    assert run.resumed == len(done) and run.computed == 48 - len(done)
    assert sorted(computed) == sorted(set(range(48)) - done)
    assert seen and all(seen)
    assert (out / "study.parquet").read_bytes() == reference
    assert not parts.exists()


@pytest.mark.slow
def test_local_cluster_gives_the_same_bytes(tmp_path: Path, medium: tuple[Path, bytes]
                                            ) -> None:
    study_file, reference = medium
    run = run_study(load_study(study_file), tmp_path / "out", scheduler="local", workers=2,
                    batch=3, report=False)
    assert run.workers == 2 and run.batches == 16 and len(run.workers_seen) == 2
    assert (tmp_path / "out" / "study.parquet").read_bytes() == reference


@pytest.fixture
def dask_cluster(tmp_path: Path) -> Iterator[tuple[str, list[subprocess.Popen[str]]]]:
    """``dask scheduler`` and two ``dask worker`` (one thread each) on 127.0.0.1."""
    dask = shutil.which("dask")
    cmd = [dask] if dask else [sys.executable, "-m", "dask"]
    sched_file = tmp_path / "scheduler.json"
    procs: list[subprocess.Popen[str]] = []
    logs = []
    try:
        procs.append(subprocess.Popen(
            [*cmd, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(sched_file)], env=ENV, stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL, text=True, start_new_session=True))
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text():
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.05)
        time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for k in range(2):
            log = (tmp_path / f"worker{k}.log").open("w")
            logs.append(log)
            procs.append(subprocess.Popen(
                [*cmd, "worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                 "--no-dashboard", "--no-nanny"], env=ENV, stdout=log, stderr=log,
                text=True, start_new_session=True))
        while sum("Registered to" in (tmp_path / f"worker{k}.log").read_text()
                  for k in range(2)) < 2:
            assert time.monotonic() < deadline, "the workers did not join"
            time.sleep(0.05)
        yield address, procs
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.kill()
            p.wait()
        for log in logs:
            log.close()


@pytest.mark.slow
def test_dask_scheduler_and_workers(tmp_path: Path, medium: tuple[Path, bytes],
                                    dask_cluster: tuple[str, list[subprocess.Popen[str]]],
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """Through --scheduler, with one worker killed mid-study: same bytes; and through
    DASK_SCHEDULER_ADDRESS."""
    study_file, reference = medium
    address, procs = dask_cluster
    out = tmp_path / "out"
    proc = _study_process(study_file, out, "--scheduler", address, "--batch-size", "2")
    try:
        _wait_for_parts(parts_folder(out), 2, proc)
        assert not (out / "study.parquet").exists()
        procs[1].kill()  # a worker lost mid-study: its batch goes to the other
        stdout, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 0, err
    assert f"computed 48 on the Dask cluster at {address}" in stdout
    assert (out / "study.parquet").read_bytes() == reference
    small = load_study(write_study(tmp_path, '"platform.mass_kg" = [7000, 8600]\n'
                                   '"payload_kg" = [0, 1000]\n', name="small.toml"))
    here = run_study(small, tmp_path / "here", scheduler="sync", report=False)
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", address)
    there = run_study(small, tmp_path / "there", report=False)
    assert here.executor == "in this process"
    assert there.executor == f"on the Dask cluster at {address}" and there.workers == 1
    assert (tmp_path / "there" / "study.parquet").read_bytes() == \
        (tmp_path / "here" / "study.parquet").read_bytes()
