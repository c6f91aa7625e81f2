"""A study you can trust: every condition held against the plain sweep, one study per
folder, nothing of the user's deleted, bounded inputs, one-line errors and interrupts.

Each variant a study computes is compared with ``run_sweep`` on that variant's machine and
settings, built here by hand (a dictionary edited and validated, a ``SweepSettings``),
condition by condition and for a key of every machine section. The concurrency and signal
tests run real ``railspectrum study`` processes.
"""

from __future__ import annotations

import errno
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import railspectrum
from railspectrum.machine import Machine, load_machine, validate_machine
from railspectrum.sweep import SweepSettings, run_sweep

pytest.importorskip("distributed")
pytest.importorskip("xarray")

from railspectrum.study import execute as study_execute
from railspectrum.study import load_study, run_study
from railspectrum.study import parts as study_parts
from railspectrum.study.compute import RESULT_COLUMNS, headline
from railspectrum.study.execute import StudyInterrupted
from railspectrum.study.parts import parts_folder
from railspectrum.study.variables import (
    KeyProblem,
    machine_keys,
    resolve_variable,
    variant_inputs,
)

SRC = Path(railspectrum.__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(SRC)}
ENV.pop("DASK_SCHEDULER_ADDRESS", None)
SLEW = (0.0, 45.0, 90.0)
N = 5


def write(folder: Path, variables: str, *, name: str = "study.toml",
          sweep: str = 'slew = "0:90:45"\npositions = 125', design: str = 'kind = "grid"'
          ) -> Path:
    path = folder / name
    path.write_text(f'machine = "default-22t"\n[sweep]\n{sweep}\n[design]\n{design}\n'
                    + (f"[variables]\n{variables}" if variables else ""), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def base() -> Machine:
    return load_machine()


# --------------------------------------------------------------------------------------
# Every condition and a key of every section, against the plain sweep


def _set_by_hand(raw: dict[str, Any], key: str, value: Any) -> None:
    """Set ``key`` (``links[3].length_mm``, ``duties[2].stability_factor``) in a machine
    file's dictionary, written here without the study package."""
    parts = key.split(".")
    node: Any = raw
    for k, part in enumerate(parts):
        m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", part)
        assert m is not None
        name, index = m.group(1), m.group(2)
        last = k == len(parts) - 1
        if index is None:
            if last:
                node[name] = value
            else:
                node = node.setdefault(name, {})
        elif last:
            node[name][int(index) - 1] = value
        else:
            node = node[name][int(index) - 1]


CONDITIONS = {"payload_kg": "payload_kg", "support": "support", "duty": "duty"}
CASES = [
    ("payload_kg", [0.0, 1500.0]),
    ("support", ["no-tension", "linear"]),
    ("duty", ["paper", "rail static, axle locked", "rail lift-and-carry, axle free"]),
    ("track.cant_mm", [0.0, 120.0]),
    ("track.gradient_permille", [0.0, 25.0]),
    ("safety.stability_factor", [1.2, 1.6]),
    ("undercarriage.mass_kg", [9000.0, 11000.0]),
    ("platform.mass_kg", [7000.0, 8600.0]),
    ("links[3].length_mm", [2000.0, 2200.0]),
    ("cylinders[1].bore_mm", [100.0, 120.0]),
    ("tool.mass_kg", [150.0, 400.0]),
    ("working_field.max_height_mm", [4000.0, 6000.0]),
    ("duties[2].stability_factor", [1.3, 1.8]),
]


@pytest.mark.parametrize(("key", "levels"), CASES, ids=[c[0] for c in CASES])
def test_each_variable_equals_the_plain_sweep(tmp_path: Path, base: Machine, key: str,
                                              levels: list[Any]) -> None:
    # With the duty varied too, so that every key is held under a duty other than the
    # first (a study that rates every variant with the first duty fails here).
    other = "" if key in ("duty", "duties[2].stability_factor") else \
        '"duty" = ["rail static, axle locked", "rail lift-and-carry, axle free"]\n'
    shown = f'"{key}"' if "." in key or "[" in key else key
    text = ", ".join(f'"{v}"' if isinstance(v, str) else repr(v) for v in levels)
    path = write(tmp_path, f"{shown} = [{text}]\n{other}")
    study = load_study(path)
    run = run_study(study, tmp_path / "out", scheduler="sync", report=False)
    rows = run.table.to_pylist()
    assert len(rows) == len(levels) * (2 if other else 1)
    for row in rows:
        raw = base.model_dump(exclude_unset=True)
        conditions: dict[str, Any] = {}
        for name in (key, "duty"):
            if name not in row:
                continue
            if name in CONDITIONS:
                conditions[name] = row[name]
            else:
                _set_by_hand(raw, name, row[name])
        machine = validate_machine(raw, base.source_label, base.sha256)
        settings = SweepSettings(SLEW, N, conditions.get("support", "no-tension"),
                                 conditions.get("payload_kg"), conditions.get("duty"))
        want = headline(run_sweep(machine, settings, keep_positions=False).summary)
        got = {c: row[c] for c in RESULT_COLUMNS}
        assert got == want, (key, row[key], row.get("duty"))
        assert row["error"] is None


def test_the_duty_changes_the_rating(tmp_path: Path) -> None:
    """The two duties of the issue: the study gives what run_sweep gives for each."""
    path = write(tmp_path, '"duty" = ["rail static, axle locked", '
                           '"rail lift-and-carry, axle free"]\n')
    rows = run_study(load_study(path), tmp_path / "o", scheduler="sync",
                     report=False).table.to_pylist()
    a, b = (r["smallest_allowable_mass_kg"] for r in rows)
    assert a != b


# --------------------------------------------------------------------------------------
# Keys that messages suggest work


def _current(base: Machine, key: str) -> Any:
    """The machine's value of ``key`` (read from its whole dictionary, by hand)."""
    node: Any = base.model_dump()
    for part in key.split("."):
        m = re.fullmatch(r"(\w+)(?:\[(\d+)\])?", part)
        assert m is not None
        node = node[m.group(1)]
        if m.group(2):
            node = node[int(m.group(2)) - 1]
    return node


def test_every_key_of_the_machine_works(base: Machine) -> None:
    raw = base.model_dump(exclude_unset=True)
    settings = SweepSettings(SLEW, N)
    for key in machine_keys(base):
        var = resolve_variable(base, key)
        machine, _ = variant_inputs(base, raw, settings, (var,), (_current(base, key),))
        assert machine.model_dump() == base.model_dump(), key


@pytest.mark.parametrize("bad", ["duty_entries[2].stability_factor", "duties[2].stabilty_factor",
                                 "platform", "duties", "duties[1]", "tool", "platform.com_mm",
                                 "links[2]", "cylinders"])
def test_a_suggested_key_works(base: Machine, bad: str) -> None:
    with pytest.raises(KeyProblem) as info:
        resolve_variable(base, bad)
    message = str(info.value)
    found = re.search(r"did you mean (\S+)\?|, as (\S+)$", message)
    assert found is not None, message
    key = found.group(1) or found.group(2)
    var = resolve_variable(base, key)
    assert var.key == key
    machine, _ = variant_inputs(base, base.model_dump(exclude_unset=True),
                                SweepSettings(SLEW, N), (var,), (_current(base, key),))
    assert machine.model_dump() == base.model_dump()


def test_the_suggested_duty_key_in_a_study(tmp_path: Path, run_cli: Any) -> None:
    path = write(tmp_path, '"duty_entries[2].stability_factor" = [1.3]\n')
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o")])
    assert code == 2
    assert err == (f'railspectrum: error: {path}: variables."duty_entries[2].stability_factor": '
                   f"not a key of the machine file nor a condition (did you mean "
                   f"duties[2].stability_factor?); conditions: payload_kg, support, duty\n")
    path = write(tmp_path, '"duties[2].stability_factor" = [1.3]\n')
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o"), "--quiet"])
    assert code == 0, err
    assert pq.read_table(tmp_path / "o" / "study.parquet").column("error").null_count == 1


# --------------------------------------------------------------------------------------
# The output folder: a study's own, refused otherwise before anything is computed


def _no_compute(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail(*args: Any) -> Any:
        raise AssertionError("computed before the folder was checked")

    monkeypatch.setattr(study_execute, "compute_batch", fail)


def test_a_run_folder_is_refused_before_computing(tmp_path: Path, run_cli: Any,
                                                  small_run: Any,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "F"
    small_run(out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    _no_compute(monkeypatch)
    code, _, err = run_cli(["study", str(write(tmp_path, '"track.cant_mm" = [0, 50]\n')),
                            "--out", str(out), "--scheduler", "sync"])
    assert code == 2
    assert err == (f"railspectrum: error: {out}: is a folder of railspectrum run, not of "
                   f"railspectrum study; give another folder\n")
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before
    assert not parts_folder(out).exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["F", "study.toml"]


def test_a_finished_study_reruns_into_its_folder(tmp_path: Path, run_cli: Any) -> None:
    path = write(tmp_path, '"track.cant_mm" = [0, 50]\n')
    out = tmp_path / "F"
    for _ in range(2):
        code, _, err = run_cli(["study", str(path), "--out", str(out), "--scheduler", "sync",
                                "--no-report", "--quiet"])
        assert code == 0, err
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "study.nc",
                                                     "study.parquet"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["F", "study.toml"]
    # and run refuses it, as it refuses a folder it did not write
    code, _, err = run_cli(["run", "--out", str(out), "--no-figures", "--positions", "125"])
    assert code == 2
    assert err == (f"railspectrum: error: {out}: is a folder of railspectrum study, not of "
                   f"railspectrum run; give another folder\n")


def test_a_user_file_in_the_folder_is_refused(tmp_path: Path, run_cli: Any) -> None:
    path = write(tmp_path, '"track.cant_mm" = [0, 50]\n')
    out = tmp_path / "F"
    assert run_cli(["study", str(path), "--out", str(out), "--quiet", "--no-report"])[0] == 0
    (out / "notes.txt").write_text("mine", encoding="utf-8")
    code, _, err = run_cli(["study", str(path), "--out", str(out), "--quiet"])
    assert code == 2 and "holds notes.txt, which is not a file of the study" in err
    assert (out / "notes.txt").read_text(encoding="utf-8") == "mine"


# --------------------------------------------------------------------------------------
# The parts folder: the study's alone


@pytest.mark.parametrize("resume", [False, True])
def test_user_files_in_the_parts_folder_stay(tmp_path: Path, run_cli: Any,
                                             resume: bool) -> None:
    path = write(tmp_path, '"track.cant_mm" = [0, 50]\n')
    out = tmp_path / "F"
    parts = tmp_path / "F.parts"
    parts.mkdir()
    (parts / "notes.txt").write_text("mine\n", encoding="utf-8")
    code, _, err = run_cli(["study", str(path), "--out", str(out), "--scheduler", "sync",
                            *(["--resume"] if resume else [])])
    assert code == 2
    assert err == (f"railspectrum: error: {parts}: holds notes.txt (not a file a study "
                   f"writes); a study keeps only its parts there and removes nothing else: "
                   f"move it elsewhere or give another --out\n")
    assert sorted(p.name for p in parts.iterdir()) == ["notes.txt"]
    assert (parts / "notes.txt").read_text(encoding="utf-8") == "mine\n"
    assert not out.exists()


def _interrupted_parts(tmp_path: Path, path: Path, batches: int,
                       monkeypatch: pytest.MonkeyPatch) -> Path:
    """Run the study at ``path`` into tmp_path/F until ``batches`` parts are kept, then
    interrupt it; return the parts folder."""
    real = study_execute.compute_batch
    count = [0]

    def stopping(task: Any, variants: list[int], values: list[Any]) -> Any:
        count[0] += 1
        if count[0] > batches:
            raise KeyboardInterrupt
        return real(task, variants, values)

    with monkeypatch.context() as m:
        m.setattr(study_execute, "compute_batch", stopping)
        with pytest.raises(StudyInterrupted) as info:
            run_study(load_study(path), tmp_path / "F", scheduler="sync", batch=2,
                      report=False)
    assert info.value.done == 2 * batches
    return parts_folder(tmp_path / "F")


def test_resume_of_another_study_is_refused(tmp_path: Path, run_cli: Any,
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    x = write(tmp_path, '"track.cant_mm" = [0, 25, 50, 75]\n', name="x.toml")
    y = write(tmp_path, '"track.cant_mm" = [0, 25, 50, 80]\n', name="y.toml")
    parts = _interrupted_parts(tmp_path, x, 1, monkeypatch)
    kept = sorted(p.name for p in parts.iterdir())
    code, _, err = run_cli(["study", str(y), "--out", str(tmp_path / "F"), "--resume",
                            "--scheduler", "sync"])
    assert code == 2
    sha = load_study(x).sha256
    assert err == (f"railspectrum: error: {parts}: holds parts of another study ({x}, sha256 "
                   f"{sha[:12]}…): the study file, its machine or table, or railspectrum "
                   f"changed since; give another --out, or remove the folder to start "
                   f"afresh\n")
    assert sorted(p.name for p in parts.iterdir()) == kept


def test_damaged_parts_are_computed_again(tmp_path: Path, run_cli: Any,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    path = write(tmp_path, '"track.cant_mm" = [0, 25, 50, 75, 100, 125, 150, 175, 200, 225]\n')
    reference = run_study(load_study(path), tmp_path / "ref", scheduler="sync",
                          report=False).table
    parts = _interrupted_parts(tmp_path, path, 4, monkeypatch)
    names = sorted(p.name for p in parts.glob("part-*.parquet"))
    assert len(names) == 4
    first = parts / names[0]
    first.write_bytes(first.read_bytes()[:40])                        # cut short
    (parts / names[1]).write_bytes(b"not parquet at all")             # garbage
    table = pq.read_table(parts / names[2])                           # variants of no study
    ids = pa.array(np.asarray(table.column("variant")) + 100, pa.int64())
    pq.write_table(table.set_column(0, "variant", ids), parts / names[2])
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "F"), "--resume",
                            "--scheduler", "sync", "--no-report", "--quiet"])
    assert code == 0, err
    lines = err.splitlines()
    assert len(lines) == 3 and all(ln.startswith(f"railspectrum: warning: {parts}/part-")
                                   for ln in lines)
    assert lines[0].endswith("; removed, its variants will be computed again")
    assert "(variants outside 0…9)" in lines[2]
    assert pq.read_table(tmp_path / "F" / "study.parquet").equals(reference)
    assert not parts.exists()


def test_a_folder_named_as_a_part_is_refused(tmp_path: Path, run_cli: Any,
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    path = write(tmp_path, '"track.cant_mm" = [0, 25, 50, 75]\n')
    parts = _interrupted_parts(tmp_path, path, 1, monkeypatch)
    (parts / "part-000009.parquet").mkdir()
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "F"), "--resume",
                            "--scheduler", "sync"])
    assert code == 2
    assert err == (f"railspectrum: error: {parts}: holds part-000009.parquet (a folder); a "
                   f"study keeps only its parts there and removes nothing else: move it "
                   f"elsewhere or give another --out\n")


def test_a_full_disk_while_writing_parts_names_the_folder(tmp_path: Path, run_cli: Any,
                                                          monkeypatch: pytest.MonkeyPatch
                                                          ) -> None:
    path = write(tmp_path, '"track.cant_mm" = [0, 50]\n')

    def full(*args: Any, **kwargs: Any) -> None:
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(study_parts.pq, "write_table", full)
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "F"), "--scheduler",
                            "sync", "--batch-size", "2", "--quiet"])
    assert code == 1
    assert re.fullmatch(rf"railspectrum: error: {re.escape(str(tmp_path / 'F.parts'))}: No "
                        r"space left on device for the study's parts \(a part of 2 variants, "
                        r"about [0-9.]+ (?:B|KiB); the parts so far take 0 B\): free some space, "
                        r"then rerun with --resume\n", err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.toml"]


# --------------------------------------------------------------------------------------
# Two studies into one folder (real processes)


def _study(path: Path, out: Path, *args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "railspectrum", "study", str(path),
                             "--out", str(out), "--no-report", "--quiet", *args], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)


def _wait_parts(folder: Path, count: int, proc: subprocess.Popen[str]) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        if folder.is_dir() and len(list(folder.glob("part-*.parquet"))) >= count:
            return
        if proc.poll() is not None:
            pytest.fail(f"ended before {count} parts: {proc.communicate()}")
        time.sleep(0.01)
    pytest.fail("no parts appeared")


MIXED = ('"platform.mass_kg" = [7000, 7400, 7800, 8200]\n"track.cant_mm" = [0, 50, 100, 150]\n'
         '"payload_kg" = [0, 500, 800, {last}]\n')


@pytest.mark.slow
def test_two_studies_into_one_folder(tmp_path: Path) -> None:
    # A sweep long enough (about 0.1 s a variant) that the first study still runs while
    # the second and the run are refused.
    sweep = 'slew = "0:90:1"\npositions = 27000'
    x = write(tmp_path, MIXED.format(last=1000), name="x.toml", sweep=sweep)
    y = write(tmp_path, MIXED.format(last=1500), name="y.toml", sweep=sweep)
    out = tmp_path / "F"
    first = _study(x, out, "--scheduler", "sync", "--batch-size", "2")
    try:
        _wait_parts(parts_folder(out), 1, first)
        busy = (f"railspectrum: error: {out}: another railspectrum (pid {first.pid}) is "
                f"writing this folder; wait for it to end or stop it\n")
        second = _study(y, out, "--scheduler", "sync", "--batch-size", "2")
        _, err = second.communicate(timeout=60)
        assert second.returncode == 1 and err == busy
        # nor can a run write the folder while the study computes (it would be lost)
        run = subprocess.run([sys.executable, "-m", "railspectrum", "run", "--out", str(out),
                              "--slew", "0:90:45", "--positions", "125", "--no-figures",
                              "--quiet"], env=ENV, capture_output=True, text=True, timeout=60)
        assert run.returncode == 1 and run.stderr == busy
        assert first.poll() is None, "the study ended too soon for this test"
        _, err = first.communicate(timeout=120)
        assert first.returncode == 0, err
    finally:
        for p in (first,):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
    rows = pq.read_table(out / "study.parquet").to_pylist()
    assert sorted({r["payload_kg"] for r in rows}) == [0.0, 500.0, 800.0, 1000.0]
    assert [r["variant"] for r in rows] == list(range(64))


# --------------------------------------------------------------------------------------
# The study file, read as a machine file is


@pytest.mark.parametrize(("text", "reason"), [
    ("x = " + "[" * 3000 + "]" * 3000 + "\n",
     "is nested too deeply (a study file nests tables and lists at most 8 deep)"),
    ("x = " + "{a=" * 3000 + "1" + "}" * 3000 + "\n",
     "is nested too deeply (a study file nests tables and lists at most 8 deep)"),
    ('[design]\nkind = "grid"\n[variables]\nx = ' + "[" * 12 + "1" + "]" * 12 + "\n",
     "variables.x[1][1][1][1][1][1][1]: nested too deeply (a study file nests tables and lists "
     "at most 8 deep)"),
    ("machine = 'default-22t'\n" + ".".join(["a"] * 20_000) + " = 1\n",
     "line 2: a key of more than 32 dotted parts; a study file nests tables at most 8 deep"),
    ('[sweep]\npayload = 1e300\n[design]\nkind = "grid"\n[variables]\n"track.cant_mm" = [0]\n',
     "sweep.payload: must be at most 1,000,000 kg, got 1e+300"),
], ids=["deep-lists", "deep-tables", "nested-value", "long-key", "huge-payload"])
def test_bounded_study_files(tmp_path: Path, run_cli: Any, text: str, reason: str) -> None:
    path = tmp_path / "s.toml"
    path.write_text(text, encoding="utf-8")
    start = time.monotonic()
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o")])
    assert time.monotonic() - start < 5
    assert code == 2
    assert err == f"railspectrum: error: {path}: {reason}\n"


def test_a_long_quoted_key_is_refused_quickly(tmp_path: Path, run_cli: Any) -> None:
    path = write(tmp_path, '"' + ".".join(["a"] * 20_000) + '" = [1]\n')
    start = time.monotonic()
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o")])
    assert time.monotonic() - start < 5
    assert code == 2 and len(err.splitlines()) == 1 and len(err) < 400
    assert err.endswith(": not a key of the machine file nor a condition: a key has at most 32 "
                        "dotted parts and 200 characters\n")


def test_no_memory_estimate_no_study(tmp_path: Path, run_cli: Any,
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr("railspectrum.study.spec.physical_memory_bytes", lambda: 8 << 30)
    path = write(tmp_path, '"track.cant_mm" = [0]\n', sweep="positions = 1000000000000")
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o")])
    assert code == 2
    assert err == (f"railspectrum: error: {path}: sweep.positions: a variant's sweep (180 slew "
                   f"angles × 1,000,000,000,000 grid positions) needs about 1.2 PiB of memory, "
                   f"more than half of the 8.0 GiB this computer has: give fewer positions or "
                   f"slew angles\n")


@pytest.mark.slow
def test_special_files_are_not_read(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    zero = tmp_path / "zero.toml"
    zero.symlink_to("/dev/zero")
    big = tmp_path / "big.toml"
    with big.open("wb") as f:
        f.truncate(60 << 20)
    for path, reason in [
            (fifo, "is a named pipe (FIFO), not a study file (only regular files are read)"),
            (zero, "is a device, not a study file (only regular files are read)"),
            (big, f"is too large for a study file: {60 << 20} bytes, at most 1048576 (1 MiB; "
                  f"a study of a thousand variables has a few kB)")]:
        proc = subprocess.run([sys.executable, "-m", "railspectrum", "study", str(path),
                               "--out", str(tmp_path / "o")], env=ENV, capture_output=True,
                              text=True, timeout=60)
        assert proc.returncode == 2
        assert proc.stderr == f"railspectrum: error: {path}: {reason}\n"


def test_design_tables_that_are_not_files(tmp_path: Path, run_cli: Any) -> None:
    os.mkfifo(tmp_path / "fifo.csv")
    (tmp_path / "dir.csv").mkdir()
    with (tmp_path / "big.csv").open("wb") as f:
        f.truncate(60 << 20)
    for name, reason in [
            ("dir.csv", "is a directory, not a table (CSV) file"),
            ("fifo.csv", "is a named pipe (FIFO), not a table (CSV) file (only regular files "
                         "are read)"),
            ("big.csv", f"is too large for a table (CSV) file: {60 << 20} bytes, at most "
                        f"33554432 (32 MiB; a million variants of a few variables)")]:
        path = write(tmp_path, "", design=f'kind = "table"\ntable = "{name}"')
        code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o")])
        assert code == 2
        assert err == f"railspectrum: error: {path}: design.table: {tmp_path / name}: {reason}\n"


def test_a_byte_order_mark_is_allowed(tmp_path: Path, run_cli: Any) -> None:
    path = write(tmp_path, '"track.cant_mm" = [0, 50]\n')
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o"), "--quiet",
                            "--no-report"])
    assert code == 0, err


def test_many_unknown_variables_give_twenty_lines(tmp_path: Path, run_cli: Any) -> None:
    path = write(tmp_path, "".join(f'"v{i}" = [1]\n' for i in range(1000)))
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o")])
    assert code == 2
    lines = err.splitlines()
    assert len(lines) == 21
    assert lines[0] == (f"railspectrum: error: {path}: variables.v0: not a key of the machine "
                        f"file nor a condition; conditions: payload_kg, support, duty")
    assert lines[-1] == f"railspectrum: error: {path}: and 980 more problems"


# --------------------------------------------------------------------------------------
# The scheduler's address


@pytest.mark.parametrize("address", ["tcp://::::", "tcp://127.0.0.1", "tcp:///path",
                                     "tcp://127.0.0.1:0", "tcp://127.0.0.1:99999"])
def test_malformed_scheduler_addresses(tmp_path: Path, run_cli: Any, address: str) -> None:
    path = write(tmp_path, '"track.cant_mm" = [0, 50]\n')
    start = time.monotonic()
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o"), "--scheduler",
                            address])
    assert time.monotonic() - start < 5
    assert code == 2
    assert err == (f"railspectrum: error: --scheduler {address!r}: not the address of a Dask "
                   f"scheduler: give tcp://HOST:PORT (a host name or address, [IPv6] in "
                   f"brackets, and a port from 1 to 65535)\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.toml"]


def test_a_silent_scheduler(tmp_path: Path, run_cli: Any,
                            monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(study_execute, "CONNECT_TIMEOUT_S", 1)
    path = write(tmp_path, '"track.cant_mm" = [0, 50]\n')
    with socket.socket() as listener:  # accepts connections (the backlog), never speaks
        listener.bind(("127.0.0.1", 0))
        listener.listen(4)
        address = f"tcp://127.0.0.1:{listener.getsockname()[1]}"
        start = time.monotonic()
        code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o"),
                                "--scheduler", address])
        assert time.monotonic() - start < 10
    assert code == 2
    assert err == (f"railspectrum: error: --scheduler {address}: no Dask scheduler answered "
                   f"within 1 s\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.toml"]


# --------------------------------------------------------------------------------------
# Interrupts: one line, the right signal, what was kept; no scratch space left


MEDIUM = ('"platform.mass_kg" = [7000, 7400, 7800, 8200, 8600, 9000]\n'
          '"track.cant_mm" = [0, 50, 100, 150]\n"payload_kg" = [0, 1000]\n')


def _interrupt(tmp_path: Path, sig: signal.Signals, *args: str) -> None:
    path = write(tmp_path, MEDIUM, sweep='slew = "0:90:2"\npositions = 343')
    out = tmp_path / "F"
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    proc = subprocess.Popen([sys.executable, "-m", "railspectrum", "study", str(path),
                             "--out", str(out), "--no-report", "--quiet", "--batch-size", "2",
                             *args], env={**ENV, "TMPDIR": str(scratch)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    parts = parts_folder(out)
    try:
        _wait_parts(parts, 2, proc)
        os.killpg(proc.pid, sig)  # as a terminal does: the whole process group
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert proc.returncode == 128 + sig, err
    done = sum(pq.read_table(p).num_rows for p in parts.glob("part-*.parquet"))
    assert done >= 4
    assert err == (f"railspectrum: error: interrupted ({sig.name}); {done} of 48 variants "
                   f"done, kept in {parts}: rerun with --resume to continue\n")
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["F.parts", "study.toml", "tmp"]
    assert list(scratch.iterdir()) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=["SIGINT", "SIGTERM", "SIGHUP"])
def test_an_interrupt_in_this_process(tmp_path: Path, sig: signal.Signals) -> None:
    _interrupt(tmp_path, sig, "--scheduler", "sync")


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupt_of_a_local_cluster(tmp_path: Path, sig: signal.Signals) -> None:
    _interrupt(tmp_path, sig, "--scheduler", "local", "--workers", "2")


@pytest.mark.slow
def test_a_local_cluster_leaves_no_scratch_space(tmp_path: Path) -> None:
    path = write(tmp_path, '"track.cant_mm" = [0, 25, 50, 75]\n')
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    proc = subprocess.run([sys.executable, "-m", "railspectrum", "study", str(path), "--out",
                           str(tmp_path / "F"), "--no-report", "--quiet", "--scheduler",
                           "local", "--workers", "1"], env={**ENV, "TMPDIR": str(scratch)},
                          capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    assert list(scratch.iterdir()) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["F", "study.toml", "tmp"]


def test_a_local_cluster_no_larger_than_the_memory(tmp_path: Path, run_cli: Any,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    from railspectrum.memory import format_bytes
    from railspectrum.sweep import sweep_memory_bytes

    each = sweep_memory_bytes(3, 5)
    monkeypatch.setattr(study_execute, "physical_memory_bytes", lambda: 3 * each)
    path = write(tmp_path, '"track.cant_mm" = [0, 50]\n')
    code, _, err = run_cli(["study", str(path), "--out", str(tmp_path / "o"), "--scheduler",
                            "local", "--workers", "2"])
    assert code == 2
    assert err == (f"railspectrum: error: --workers 2: each worker needs about "
                   f"{format_bytes(each)} for a variant's sweep, and half of the "
                   f"{format_bytes(3 * each)} this computer has holds 1: give --workers 1 or "
                   f"fewer\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["study.toml"]
