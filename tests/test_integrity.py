"""An output folder you can trust (issue 9): replaced as a whole, one run at a time, signals.

At every moment — an error, an interrupt, a kill — the output folder holds either the
complete previous output or the complete new one, compared here as whole trees (every name
and every byte). The commit is broken at each of its file-system steps in turn, by an
exception and by the death of the process; real runs are sent SIGTERM and SIGKILL at
random moments; two runs into one folder meet.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

import railspectrum
from railspectrum import cli
from railspectrum.io import files
from railspectrum.io.files import RUN_FOLDER, StagedOutput, file_sha256

SRC = str(Path(railspectrum.__file__).parent.parent)
ENV = {**os.environ, "PYTHONPATH": SRC + os.pathsep + os.environ.get("PYTHONPATH", "")}
#: A tiny run: what the pictures would add does not matter here.
TINY = ["--slew", "0:90:45", "--positions", "125", "--no-figures", "--quiet"]

Tree = dict[str, bytes | None]


def tree(folder: Path) -> Tree:
    """Every entry of a folder: files with their bytes, folders as ``None``."""
    out: Tree = {}
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder).as_posix()
        out[rel] = None if p.is_dir() and not p.is_symlink() else p.read_bytes()
    return out


def beside(out: Path) -> list[str]:
    """What railspectrum has left beside ``out`` (staging folders, lock)."""
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}."))


def run_cli(capsys: pytest.CaptureFixture[str], args: list[str]) -> tuple[int, str, str]:
    code = cli.main(args)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Tree]:
    """Two different tiny runs (``old``: on cant, ``new``: level), as trees."""
    root = tmp_path_factory.mktemp("runs")
    assert cli.main(["run", "--out", str(root / "old"), *TINY, "--cant", "50"]) == 0
    assert cli.main(["run", "--out", str(root / "new"), *TINY]) == 0
    return {"old": tree(root / "old"), "new": tree(root / "new")}


def put(folder: Path, content: Tree) -> None:
    """Make ``folder`` hold exactly ``content``."""
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    for rel, data in sorted(content.items()):
        if data is None:
            (folder / rel).mkdir(parents=True, exist_ok=True)
        else:
            (folder / rel).parent.mkdir(parents=True, exist_ok=True)
            (folder / rel).write_bytes(data)


# --------------------------------------------------------------------------------------
# The folder is replaced as a whole, and carries a manifest


def test_a_run_replaces_the_folder_and_lists_its_files(tmp_path: Path, runs: dict[str, Tree],
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    out = tmp_path / "out"
    put(out, runs["old"])
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 0, err
    assert tree(out) == runs["new"]
    assert beside(out) == []
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    listed = summary["manifest"]["files"]
    assert sorted(listed) == ["collectives.csv", "equivalent_loads.csv", "positions.parquet",
                              "spectrum.csv"]
    assert all(file_sha256(out / name) == sha for name, sha in listed.items())


def test_no_file_of_an_older_run_survives(tmp_path: Path, runs: dict[str, Tree],
                                          capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's stale files: a full run (pictures and all), then one without pictures on
    cant. (The manifest of a real full run is fixed by tests/data/golden-sha256.json.)"""
    import hashlib

    old = dict(runs["old"])
    pictures: Tree = {"report.html": b"old", "explorer.html": b"old", "chart.csv": b"old\n",
                      "figures/fig3a.png": b"old", "figures/fig7b.svg": b"old"}
    summary = json.loads(old["summary.json"] or b"")
    summary["manifest"]["files"].update(
        {name: hashlib.sha256(data or b"").hexdigest() for name, data in pictures.items()})
    old.update(pictures, figures=None, **{"summary.json": json.dumps(summary).encode()})
    out = tmp_path / "out"
    put(out, old)
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY, "--cant", "150"])
    assert code == 0, err
    assert sorted(tree(out)) == ["collectives.csv", "equivalent_loads.csv",
                                 "positions.parquet", "spectrum.csv", "summary.json"]


def test_a_folder_that_is_not_a_run_folder_is_refused(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    out = tmp_path / "mine"
    put(out, {"notes.txt": b"mine", "data": None, "data/x.csv": b"1,2\n"})
    before = tree(out)
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 2
    assert err.splitlines() == [
        f"railspectrum: error: {out}: is not empty and is not a folder of railspectrum run "
        f"(it has no summary.json of one); railspectrum replaces its output folder as a "
        f"whole, so give a new or empty folder"]
    assert tree(out) == before and beside(out) == []


@pytest.mark.parametrize(("extra", "named"), [
    ({"figures": None, "figures/my-sketch.png": b"mine"}, "figures/"),
    ({"notes.txt": b"mine"}, "notes.txt"),
    ({"spectrum.csv.bak": b"mine"}, "spectrum.csv.bak"),
])
def test_a_users_file_in_a_run_folder_is_never_deleted(extra: Tree, named: str,
                                                       tmp_path: Path, runs: dict[str, Tree],
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    out = tmp_path / "out"
    put(out, {**runs["old"], **extra})
    before = tree(out)
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 2
    assert err.splitlines() == [
        f"railspectrum: error: {out}: holds {named}, which is not a file of the run written "
        f"there; railspectrum replaces the folder as a whole and will not delete it: move it "
        f"elsewhere or give another folder"]
    assert tree(out) == before and beside(out) == []


LEGACY: Tree = {
    "summary.json": b'{"machine": {}, "settings": {}, "results": {}}\n',
    "spectrum.csv": b"old\n", "positions.parquet": b"old", "chart.csv": b"old\n",
    "chart.png": b"old", "report.html": b"old", "explorer.html": b"old",
    "figures": None, "figures/fig3a.png": b"old", "figures/fig7b.svg": b"old",
    # what the previous version's interrupted runs left inside its folder
    ".railspectrum-ab12cd34": None, ".railspectrum-ab12cd34/positions.parquet": b"half",
    ".spectrum.csv.ab12_d34.part": b"half",
}


def test_a_users_file_among_the_figures_is_named(tmp_path: Path, runs: dict[str, Tree],
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    import hashlib

    content = dict(runs["old"])
    summary = json.loads(content["summary.json"] or b"")
    summary["manifest"]["files"]["figures/fig3a.png"] = hashlib.sha256(b"fig").hexdigest()
    content.update({"figures": None, "figures/fig3a.png": b"fig",
                    "figures/my-sketch.png": b"mine",
                    "summary.json": json.dumps(summary).encode()})
    out = tmp_path / "out"
    put(out, content)
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 2
    assert err.splitlines() == [
        f"railspectrum: error: {out}: holds figures/my-sketch.png, which is not a file of the "
        f"run written there; railspectrum replaces the folder as a whole and will not delete "
        f"it: move it elsewhere or give another folder"]
    assert tree(out) == content


def test_a_folder_of_the_previous_version_is_replaced(tmp_path: Path, runs: dict[str, Tree],
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    out = tmp_path / "out"
    put(out, LEGACY)
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 0, err
    assert tree(out) == runs["new"]


@pytest.mark.parametrize(("extra", "named"), [
    ({"figures/notes.txt": b"mine"}, "figures/notes.txt"),
    ({"figures": b"a file where the folder was"}, "figures"),
    ({"spectrum.csv": None}, "spectrum.csv/"),
])
def test_the_previous_versions_folder_with_anything_else_is_refused(
        extra: Tree, named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    content = {k: v for k, v in LEGACY.items() if not k.startswith(tuple(extra))}
    put(out, {**content, **extra})
    before = tree(out)
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 2
    assert err.splitlines() == [
        f"railspectrum: error: {out}: holds {named}, which is not a file of the run written "
        f"there; railspectrum replaces the folder as a whole and will not delete it: move it "
        f"elsewhere or give another folder"]
    assert tree(out) == before


def test_missing_parents_are_made_and_removed_again_on_failure(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    import railspectrum.run as run_module

    out = tmp_path / "a" / "b" / "out"

    def broken(*args: object, **kwargs: object) -> object:
        raise OSError(errno.EIO, "Input/output error")

    with monkeypatch.context() as mp:
        mp.setattr(run_module, "run_sweep", broken)
        code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 1 and err.splitlines() == ["railspectrum: error: Input/output error"]
    assert list(tmp_path.iterdir()) == []  # neither the folder nor its parents
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 0, err
    assert sorted(tree(out)) == ["collectives.csv", "equivalent_loads.csv",
                                 "positions.parquet", "spectrum.csv", "summary.json"]


def test_a_link_to_a_folder_writes_the_folder(tmp_path: Path, runs: dict[str, Tree],
                                              capsys: pytest.CaptureFixture[str]) -> None:
    real = tmp_path / "real"
    put(real, runs["old"])
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    code, _, err = run_cli(capsys, ["run", "--out", str(link), *TINY])
    assert code == 0, err
    assert link.is_symlink() and tree(real) == runs["new"]


@pytest.mark.parametrize(("make", "message"), [
    (lambda t: os.symlink("nowhere", t / "out"),
     "--out '{out}': is a symbolic link to 'nowhere', which does not exist"),
    (lambda t: None, None),
])
def test_out_must_name_a_folder(make: Callable[[Path], Any], message: str | None,
                                tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    make(tmp_path)
    out = tmp_path / "out"
    if message is None:  # an empty name, which would name the current folder
        code, _, err = run_cli(capsys, ["run", "--out", "", *TINY])
        assert code == 2
        assert err.splitlines() == ["railspectrum: error: --out: give a name (an empty one "
                                    "names no folder)"]
        assert list(tmp_path.iterdir()) == []
        return
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 2
    assert err.splitlines() == ["railspectrum: error: " + message.format(out=out)]


def test_the_current_folder_is_not_replaced(tmp_path: Path, runs: dict[str, Tree],
                                            capsys: pytest.CaptureFixture[str],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    put(out, runs["old"])
    monkeypatch.chdir(out)
    code, _, err = run_cli(capsys, ["run", "--out", ".", *TINY])
    assert code == 2
    assert err.splitlines() == ["railspectrum: error: .: is the current folder or contains "
                                "it; railspectrum replaces its output folder as a whole, so "
                                "run it from outside or give another folder"]
    assert tree(out) == runs["old"]


# --------------------------------------------------------------------------------------
# railspectrum chart: its own folder


CHART = ["chart", "--heights", "0", "--radii", "3000", "--all-round-step", "45",
         "--duty", "paper"]  # the default duty's chart.png only


def test_chart_writes_its_own_folder(tmp_path: Path, runs: dict[str, Tree],
                                     capsys: pytest.CaptureFixture[str],
                                     monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    folder = tmp_path / "railspectrum-chart"
    # An older chart of this folder, with a file the new one does not have: replaced whole.
    put(folder, {"chart.csv": b"old", "chart.png": b"old", "curves.csv": b"old",
                 "manifest.json": b'{"kind": "chart", "manifest": {"files": {"chart.csv": "",'
                                  b' "chart.png": "", "curves.csv": ""}}}'})
    code, out_text, err = run_cli(capsys, CHART)
    assert code == 0, err
    assert sorted(tree(folder)) == ["chart.csv", "chart.png", "manifest.json"]
    doc = json.loads((folder / "manifest.json").read_text(encoding="utf-8"))
    assert doc["kind"] == "chart"
    assert doc["manifest"]["files"] == {name: file_sha256(folder / name)
                                        for name in ("chart.csv", "chart.png")}
    assert "wrote railspectrum-chart/: chart.csv, chart.png, manifest.json" in out_text
    assert not (tmp_path / "railspectrum-out").exists() and beside(folder) == []
    # A run folder and a chart folder are not each other's.
    run_out = tmp_path / "run"
    put(run_out, runs["old"])
    code, _, err = run_cli(capsys, [*CHART, "--out", str(run_out)])
    assert code == 2 and err.splitlines() == [
        f"railspectrum: error: {run_out}: is a folder of railspectrum run, not of "
        f"railspectrum chart; give another folder"]
    code, _, err = run_cli(capsys, ["run", "--out", str(folder), *TINY])
    assert code == 2 and err.splitlines() == [
        f"railspectrum: error: {folder}: is a folder of railspectrum chart, not of "
        f"railspectrum run; give another folder"]


def test_draw_writes_one_file_in_one_step(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "m.png"
    target.write_bytes(b"old")
    code, _, err = run_cli(capsys, ["draw", "--out", str(target)])
    assert code == 0, err
    assert target.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.png"]


# --------------------------------------------------------------------------------------
# Messages name the user's paths


def _stage_of(out: Path) -> Path:
    (root,) = out.parent.glob(f".{out.name}.railspectrum-new-*")
    return root / "tree"


def test_a_write_error_names_the_users_file(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str],
                                            monkeypatch: pytest.MonkeyPatch) -> None:
    import railspectrum.run as run_module

    out = tmp_path / "out"

    def read_only(table: object) -> str:
        temp = _stage_of(out) / ".spectrum.csv.lvtog6e4.part"
        raise OSError(errno.EROFS, "Read-only file system", str(temp))

    monkeypatch.setattr(run_module, "spectrum_csv_text", read_only)
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 1
    assert err.splitlines() == [f"railspectrum: error: {out}/spectrum.csv: Read-only file "
                                f"system"]
    assert not out.exists() and beside(out) == []


def test_a_full_disk_names_the_folder_and_the_space_needed(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    """As pyarrow says it: no errno, no file name."""
    from railspectrum.io import tables

    out = tmp_path / "out"

    def full(self: object, table: object) -> None:
        raise OSError("Error writing bytes to file. Detail: [errno 28] No space left on device")

    monkeypatch.setattr(tables.write_parquet_stream, "write", full)
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert code == 1
    (line,) = err.splitlines()
    assert re.fullmatch(rf"railspectrum: error: {re.escape(str(out))}: No space left on "
                        rf"device; the run needs about 1\.1 MiB, [0-9.]+ [KMGTP]iB free there",
                        line), line
    assert not out.exists() and beside(out) == []


@pytest.mark.slow
def test_a_real_full_disk(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """On a file system of 256 KiB (a tmpfs, where this may mount one)."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs",
                                            str(disk)], capture_output=True,
                                           check=False).returncode != 0:
        pytest.skip("cannot mount a small file system here")
    try:
        out = disk / "out"
        code, _, err = run_cli(capsys, ["run", "--out", str(out), "--slew", "0:90:2",
                                        "--no-figures"])
        assert code == 1
        (line,) = err.splitlines()
        assert re.fullmatch(rf"railspectrum: error: {re.escape(str(out))}: No space left on "
                            rf"device; the run needs about [0-9.]+ MiB, [0-9.]+ KiB free there",
                            line), line
        assert list(disk.iterdir()) == []
    finally:
        subprocess.run(["umount", str(disk)], check=False)


# --------------------------------------------------------------------------------------
# Faults at every step of the commit


#: The file-system calls of the commit (and of the cleanup after it) that may fail.
OS_CALLS = ("open", "fsync", "chmod", "rename", "replace", "rmdir", "unlink", "mkdir",
            "scandir", "stat", "lstat")


class Faults:
    """Make the k-th file-system call from the start of the commit fail (``raise``) or
    end the process on the spot (``exit``, in a forked child)."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch, k: int, how: str) -> None:
        self.k, self.how, self.calls = k, how, 0
        self.fired = False
        self._mp = pytest.MonkeyPatch()
        real_commit, real_exit = StagedOutput.commit, StagedOutput.__exit__

        def commit(stage: StagedOutput) -> list[Path]:
            self._arm()
            return real_commit(stage)

        def exit_(stage: StagedOutput, *exc: Any) -> None:
            try:
                real_exit(stage, *exc)
            finally:
                self._mp.undo()

        monkeypatch.setattr(StagedOutput, "commit", commit)
        monkeypatch.setattr(StagedOutput, "__exit__", exit_)

    def _wrap(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        def step(*args: Any, **kwargs: Any) -> Any:
            self.calls += 1
            if self.calls == self.k:
                self.fired = True
                if self.how == "exit":
                    os._exit(0)
                raise OSError(errno.EIO, "injected fault", str(args[0]) if args else None)
            return fn(*args, **kwargs)
        return step

    def _arm(self) -> None:
        for name in OS_CALLS:
            self._mp.setattr(os, name, self._wrap(getattr(os, name)))
        self._mp.setattr(shutil, "rmtree", self._wrap(shutil.rmtree))
        self._mp.setattr(files, "exchange", self._wrap(files.exchange))


def _stage_new(out: Path, new: Tree) -> None:
    """What a run does: stage the new files, then commit."""
    with StagedOutput(out, kind=RUN_FOLDER) as stage:
        for rel, data in new.items():
            if data is None:
                stage.path(rel).mkdir(exist_ok=True)
            else:
                stage.path(rel).write_bytes(data)
        stage.commit()


@pytest.fixture(params=["exchange", "rename aside"])
def swap(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> Iterator[str]:
    if request.param == "rename aside":  # a system or file system without the exchange
        monkeypatch.setattr(files, "_libc_renameat2", lambda: None)
    yield request.param


def test_an_error_at_any_step_of_the_commit_leaves_old_or_new(
        swap: str, tmp_path: Path, runs: dict[str, Tree],
        monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    seen = {"old": 0, "new": 0}
    for k in range(1, 500):
        put(out, runs["old"])
        with monkeypatch.context() as mp:
            faults = Faults(mp, k, "raise")
            try:
                _stage_new(out, runs["new"])
            except OSError as exc:
                assert faults.fired and "injected fault" in str(exc)
        state = tree(out)
        assert state in (runs["old"], runs["new"]), f"a mix after a fault at step {k}"
        seen["new" if state == runs["new"] else "old"] += 1
        if not faults.fired:
            break
        # What a failed cleanup left beside the folder, the next run removes.
        with StagedOutput(out):
            pass
        assert tree(out) == state and beside(out) == []
    else:
        pytest.fail("the commit never completed")
    assert seen["old"] > 5 and seen["new"] >= 1, seen


@pytest.mark.slow
def test_a_kill_at_any_step_of_the_commit_leaves_old_or_new(
        swap: str, tmp_path: Path, runs: dict[str, Tree],
        monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    for k in range(1, 500):
        put(out, runs["old"])
        pid = os.fork()
        if pid == 0:  # the child: commit, and die at step k
            try:
                with monkeypatch.context() as mp:
                    Faults(mp, k, "exit")
                    _stage_new(out, runs["new"])
            finally:
                os._exit(3)  # the commit completed without reaching step k
        _, status = os.waitpid(pid, 0)
        completed = os.waitstatus_to_exitcode(status) == 3
        if swap == "exchange":
            assert tree(out) in (runs["old"], runs["new"]), f"a mix after a kill at step {k}"
        # The next run repairs (rename aside) and removes what the killed one left.
        with StagedOutput(out):
            pass
        assert tree(out) in (runs["old"], runs["new"]), f"a mix after a kill at step {k}"
        assert beside(out) == []
        if completed:
            assert tree(out) == runs["new"]
            break
    else:
        pytest.fail("the commit never completed")


def test_leftovers_of_a_killed_run_are_removed_and_others_kept(
        tmp_path: Path, runs: dict[str, Tree], capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    put(out, runs["old"])
    ours = tmp_path / ".out.railspectrum-new-k1ll3d00"
    put(ours, {"tree": None, "tree/spectrum.csv": b"half"})
    (ours / files.MARKER_NAME).write_text(files._MARKER_TEXT + "\n", encoding="utf-8")
    empty = tmp_path / ".out.railspectrum-new-3mpty000"  # killed before its marker
    empty.mkdir()
    lookalike = tmp_path / ".out.railspectrum-new-notours0"  # no marker: not ours
    put(lookalike, {"x": b"someone's"})
    stale_lock = tmp_path / ".out.railspectrum-lock"
    stale_lock.write_text("999999\n", encoding="ascii")
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    assert (code, err) == (0, "")
    assert tree(out) == runs["new"]
    assert beside(out) == [lookalike.name]


def test_every_staged_file_is_durable_before_the_swap(tmp_path: Path, runs: dict[str, Tree],
                                                    monkeypatch: pytest.MonkeyPatch) -> None:
    """The commit makes each staged file durable (``fsync``) before the exchange puts the
    folder in place: a power cut after the swap never finds a file of the new folder
    empty."""
    out = tmp_path / "out"
    put(out, runs["old"])
    synced: set[tuple[int, int]] = set()
    at_swap: list[set[tuple[int, int]]] = []
    real_fsync, real_exchange = os.fsync, files.exchange

    def fsync(fd: Any) -> None:
        st = os.fstat(fd)
        synced.add((st.st_dev, st.st_ino))
        real_fsync(fd)

    def exchange(a: str | Path, b: str | Path) -> None:
        at_swap.append(set(synced))
        real_exchange(a, b)

    with StagedOutput(out, kind=RUN_FOLDER) as stage:
        for rel, data in runs["new"].items():
            if data is None:
                stage.path(rel).mkdir(exist_ok=True)
            else:
                stage.path(rel).write_bytes(data)
        staged = {rel: os.stat(stage.stage / rel) for rel in stage.files()}
        monkeypatch.setattr(os, "fsync", fsync)
        monkeypatch.setattr(files, "exchange", exchange)
        stage.commit()
    assert tree(out) == runs["new"] and len(at_swap) == 1
    assert staged and {rel for rel, st in staged.items()
                       if (st.st_dev, st.st_ino) not in at_swap[0]} == set()


def test_a_file_put_into_the_folder_during_the_run_refuses_the_commit(
        tmp_path: Path, runs: dict[str, Tree]) -> None:
    """A file the user puts into the output folder while the run computes is found just
    before the swap: the commit is refused naming it, and the file and the old output stay
    as they were."""
    out = tmp_path / "out"
    put(out, runs["old"])
    with pytest.raises(files.OutputRefused) as refused:
        with StagedOutput(out, kind=RUN_FOLDER) as stage:
            for rel, data in runs["new"].items():
                if data is None:
                    stage.path(rel).mkdir(exist_ok=True)
                else:
                    stage.path(rel).write_bytes(data)
            (out / "notes.txt").write_text("mine\n", encoding="utf-8")
            stage.commit()
    assert str(refused.value) == (
        f"{out}: holds notes.txt, which is not a file of the run written there; railspectrum "
        f"replaces the folder as a whole and will not delete it: move it elsewhere or give "
        f"another folder")
    assert (out / "notes.txt").read_text(encoding="utf-8") == "mine\n"
    assert tree(out) == {**runs["old"], "notes.txt": b"mine\n"}
    assert beside(out) == []


#: Run the command line, sending this process the signal SIGNAL as the old folder's
#: removal starts, just after the swap.
SIGNAL_AT_REMOVAL = """
import os, shutil, signal, sys
import railspectrum.process as p
real = shutil.rmtree
sent = []
def rmtree(*args, **kwargs):
    if p.committed_outputs() and not sent:
        sent.append(True)
        os.kill(os.getpid(), getattr(signal, os.environ["SIGNAL"]))
    return real(*args, **kwargs)
shutil.rmtree = rmtree
from railspectrum import cli
sys.exit(cli.main(sys.argv[1:]))
"""


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=lambda s: s.name)
def test_a_signal_at_the_swap_leaves_nothing_beside_the_folder(
        signum: signal.Signals, tmp_path: Path, runs: dict[str, Tree]) -> None:
    """A signal while the previous output is removed, just after the swap: the removal is
    finished before the command ends on the signal's line; nothing is left beside."""
    out = tmp_path / "out"
    put(out, runs["old"])
    hook = tmp_path / "hook.py"
    hook.write_text(SIGNAL_AT_REMOVAL, encoding="utf-8")
    proc = subprocess.run([sys.executable, str(hook), "run", "--out", str(out), *TINY],
                          env={**ENV, "SIGNAL": signum.name}, capture_output=True, text=True,
                          timeout=120)
    assert (proc.returncode, proc.stderr) == (
        128 + signum, f"railspectrum: error: interrupted ({signum.name}); after writing {out} "
                      f"in full\n")
    assert tree(out) == runs["new"]
    assert beside(out) == [], "the previous output was left beside the folder"


def test_a_previous_output_that_cannot_be_removed_is_said(
        tmp_path: Path, runs: dict[str, Tree], capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "out"
    put(out, runs["old"])
    monkeypatch.setattr(files, "_remove_tree", lambda path: None)  # removal fails
    code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
    [left] = [p for p in tmp_path.iterdir() if p.name.startswith(".out.railspectrum-new-")]
    assert (code, err) == (0, f"railspectrum: warning: {out}: the previous output could not "
                              f"all be removed; what is left of it is in {left} (the next run "
                              f"into {out} removes it, or remove it yourself)\n")
    assert tree(out) == runs["new"]
    monkeypatch.undo()
    assert run_cli(capsys, ["run", "--out", str(out), *TINY])[:3:2] == (0, "")
    assert beside(out) == []


@contextlib.contextmanager
def _as_another_user() -> Iterator[None]:
    """The block runs as a user who is not root (nobody), if the tests run as root: root may
    write any folder, whatever its mode."""
    if os.geteuid() != 0:
        yield
        return
    os.setegid(65534)
    os.seteuid(65534)
    try:
        yield
    finally:
        os.seteuid(0)
        os.setegid(0)


@pytest.fixture
def open_dir() -> Iterator[Path]:
    """A folder anyone may write (for :func:`_as_another_user`)."""
    base = Path(tempfile.mkdtemp(prefix="railspectrum-test-"))
    base.chmod(0o777)
    try:
        yield base
    finally:
        for top, dirs, _ in os.walk(base):
            for d in dirs:
                os.chmod(os.path.join(top, d), 0o755)
        shutil.rmtree(base)


@pytest.mark.parametrize("read_only", ["", "figures"])
def test_a_read_only_folder_is_refused_before_computing(read_only: str,
                                                       open_dir: Path) -> None:
    """A folder (or a folder in it) its user may not write cannot be replaced, nor its files
    removed: it is refused as the run starts, and nothing is left beside it."""
    out = open_dir / "out"
    content: Tree = {  # a run folder of the previous version, with its figures
        "summary.json": json.dumps({"machine": {}, "settings": {}, "results": {}}).encode(),
        "spectrum.csv": b"x", "figures": None, "figures/fig1.png": b"png"}
    with _as_another_user():
        put(out, content)
        (out / read_only).chmod(0o555)
        with pytest.raises(files.OutputRefused) as refused:
            StagedOutput(out, kind=RUN_FOLDER)
        assert tree(out) == content and beside(out) == []
    what = "is read-only" if not read_only else "holds figures/, which is read-only"
    assert str(refused.value) == (f"{out}: {what}, so railspectrum cannot replace it as a "
                                  f"whole; make it writable (chmod -R u+w) or give another "
                                  f"folder")


def test_a_staging_with_read_only_folders_is_removed(open_dir: Path) -> None:
    """What a run stages is removed whatever mode its folders were given."""
    out = open_dir / "out"
    with _as_another_user():
        with StagedOutput(out, kind=RUN_FOLDER) as stage:
            stage.path("figures/fig1.png").write_bytes(b"png")
            (stage.stage / "figures").chmod(0o555)
            stage.stage.chmod(0o555)
        assert sorted(p.name for p in open_dir.iterdir()) == []


@pytest.mark.skipif(shutil.which("unshare") is None or shutil.which("mount") is None,
                    reason="needs unshare and mount")
def test_a_bind_mounted_folder_is_refused_before_computing(tmp_path: Path) -> None:
    """A folder that is a bind mount of another (same device as its parent) is a mount
    point all the same: refused at once in one line, not after the whole run."""
    source, out = tmp_path / "source", tmp_path / "out"
    source.mkdir()
    out.mkdir()
    probe = subprocess.run(["unshare", "-rm", "mount", "--bind", str(source), str(out)],
                           capture_output=True)
    if probe.returncode != 0:
        pytest.skip("no mount namespace here")
    script = (f'mount --bind "$1" "$2" && exec "$3" -m railspectrum run --out "$2" '
              f'{" ".join(TINY)}')
    proc = subprocess.run(["unshare", "-rm", "sh", "-c", script, "sh", str(source), str(out),
                           sys.executable], env=ENV, capture_output=True, text=True,
                          timeout=120)
    assert (proc.returncode, proc.stderr) == (
        2, f"railspectrum: error: {out}: is a mount point, which cannot be replaced as a "
           f"whole; give a folder inside it\n")
    assert list(source.iterdir()) == [] and beside(out) == []


# --------------------------------------------------------------------------------------
# One run at a time


def _lock_holder(lock: Path, timeout: float = 60.0) -> str:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if lock.exists() and lock.read_text(encoding="ascii").strip():
            return lock.read_text(encoding="ascii").strip()
        time.sleep(0.01)
    raise AssertionError("the first run never took the lock")


@pytest.mark.slow
def test_a_second_run_into_the_same_folder_refuses(tmp_path: Path, runs: dict[str, Tree],
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    put(out, runs["old"])
    first = subprocess.Popen([sys.executable, "-m", "railspectrum", "run", "--out", str(out),
                              "--slew", "0:90:0.1", "--positions", "4913", "--no-figures",
                              "--quiet"], env=ENV, stderr=subprocess.PIPE, text=True)
    try:
        assert _lock_holder(tmp_path / ".out.railspectrum-lock") == str(first.pid)
        code, _, err = run_cli(capsys, ["run", "--out", str(out), *TINY])
        assert code == 1
        assert err.splitlines() == [f"railspectrum: error: {out}: another railspectrum (pid "
                                    f"{first.pid}) is writing this folder; wait for it to end "
                                    f"or stop it"]
        first.send_signal(signal.SIGTERM)
        _, first_err = first.communicate(timeout=60)
    finally:
        first.kill()
    assert first.returncode == 143
    assert first_err.splitlines() == ["railspectrum: error: interrupted (SIGTERM); nothing was "
                                      "written"]
    assert tree(out) == runs["old"] and beside(out) == []


# --------------------------------------------------------------------------------------
# Signals at random moments of real runs


def _catches_sigterm(pid: int) -> bool:
    """Whether process ``pid`` has its handler for SIGTERM (Linux: /proc/PID/status)."""
    try:
        with open(f"/proc/{pid}/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("SigCgt:"):
                    return bool(int(line.split()[1], 16) >> (signal.SIGTERM - 1) & 1)
    except OSError:
        pass
    return False


INTERRUPTED = re.compile(r"railspectrum: error: interrupted \(SIGTERM\); (nothing was written"
                         r"|after writing .+ in full)")


def _signal_at(trials: list[tuple[Path, signal.Signals, float]], args: list[str]
               ) -> list[tuple[Path, signal.Signals, subprocess.Popen[str]]]:
    """Start a run per trial, all at once; send each its signal ``delay`` seconds after its
    signal handling is in place (SIGTERM) or after its start (SIGKILL)."""
    started = []
    for out, how, delay in trials:
        proc = subprocess.Popen([*args, "--out", str(out)], env=ENV, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
        started.append((out, how, proc, delay, time.monotonic()))
    pending = list(started)
    ready: dict[int, float] = {}
    while pending:
        for trial in list(pending):
            out, how, proc, delay, start = trial
            if how == signal.SIGTERM and proc.pid not in ready and proc.poll() is None:
                if not _catches_sigterm(proc.pid):
                    continue
                ready[proc.pid] = time.monotonic()
            if proc.poll() is not None or time.monotonic() - ready.get(proc.pid, start) >= delay:
                if proc.poll() is None:
                    proc.send_signal(how)
                pending.remove(trial)
        time.sleep(0.001)
    return [(out, how, proc) for out, how, proc, _, _ in started]


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
def test_sigterm_and_sigkill_at_random_moments(tmp_path: Path, runs: dict[str, Tree]) -> None:
    """Ten runs, in pairs (a SIGTERM and a SIGKILL), each signalled at a random moment: half
    anywhere in the run, half near its end (the commit)."""
    args = [sys.executable, "-m", "railspectrum", "run", *TINY]
    timed = [(tmp_path / f"timed{i}", signal.SIGTERM, 1e9) for i in range(2)]
    for out, _, _ in timed:
        put(out, runs["old"])
    start = time.monotonic()
    for _, _, proc in _signal_at(timed, args):
        assert proc.wait(timeout=120) == 0
    duration = time.monotonic() - start  # of a pair of runs at once
    rng = random.Random(9)
    outcomes = []
    for pair in range(5):
        trials = []
        for how in (signal.SIGTERM, signal.SIGKILL):
            out = tmp_path / f"{how.name}{pair}"
            put(out, runs["old"])
            share = rng.uniform(0.0, 1.0) if pair % 2 else rng.uniform(0.75, 1.05)
            trials.append((out, how, share * duration))
        for out, how, proc in _signal_at(trials, args):
            _, err = proc.communicate(timeout=120)
            state = tree(out)
            assert state in (runs["old"], runs["new"]), f"{out.name}: a mix after {how.name}"
            assert "Traceback" not in err
            if how == signal.SIGTERM:
                assert proc.returncode in (143, 0), err
                if proc.returncode == 143:
                    assert len(err.splitlines()) == 1 and INTERRUPTED.fullmatch(err.strip()), \
                        err
                else:
                    assert err == "" and state == runs["new"]
            else:
                assert proc.returncode in (-signal.SIGKILL, 0)
                # The next run succeeds, and leaves nothing beside the folder.
                assert cli.main(["run", "--out", str(out), *TINY]) == 0
                assert tree(out) == runs["new"]
            assert beside(out) == [], f"{out.name}: leftovers after {how.name}"
            outcomes.append((how.name, proc.returncode, state == runs["new"]))

    assert any(not new for *_, new in outcomes), outcomes  # some were cut short


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
def test_sigterm_while_the_figures_render_is_one_line(tmp_path: Path,
                                                      runs: dict[str, Tree]) -> None:
    """The figure workers end quietly with the main process: no line of theirs."""
    out = tmp_path / "out"
    put(out, runs["old"])
    proc = subprocess.Popen([sys.executable, "-m", "railspectrum", "run", "--out", str(out),
                             "--slew", "0:90:45", "--positions", "125", "--quiet"], env=ENV,
                            stderr=subprocess.PIPE, text=True)
    end = time.monotonic() + 120
    while proc.poll() is None and time.monotonic() < end:
        if list(tmp_path.glob(".out.railspectrum-new-*/tree/figures/*")):
            break
        time.sleep(0.005)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143
    assert err.splitlines() == ["railspectrum: error: interrupted (SIGTERM); nothing was "
                                "written"]
    assert tree(out) == runs["old"] and beside(out) == []


def test_an_interrupt_during_the_imports_is_one_line(tmp_path: Path) -> None:
    """SIGTERM while click is being imported (the command line's heavy imports)."""
    code = (
        "import os, signal, sys\n"
        "class Finder:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'click':\n"
        "            os.kill(os.getpid(), signal.SIGTERM)\n"
        "        return None\n"
        "sys.meta_path.insert(0, Finder())\n"
        "from railspectrum.cli import main\n"
        "sys.exit(main())\n")
    proc = subprocess.run([sys.executable, "-c", code, "run", "--out", str(tmp_path / "o")],
                          env=ENV, capture_output=True, text=True, check=False)
    assert proc.returncode == 143
    assert proc.stderr.splitlines() == ["railspectrum: error: interrupted (SIGTERM); nothing "
                                        "was written"]
    assert list(tmp_path.iterdir()) == []


def test_the_command_line_starts_light() -> None:
    """Importing railspectrum (and its command line) loads none of the heavy libraries."""
    code = ("import sys, railspectrum, railspectrum.cli\n"
            "print(sorted(m for m in ('numpy', 'pyarrow', 'click', 'pydantic', 'matplotlib') "
            "if m in sys.modules))")
    proc = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True,
                          text=True, check=True)
    assert proc.stdout.strip() == "[]"


def test_signal_handlers_are_given_back(capsys: pytest.CaptureFixture[str]) -> None:
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    assert cli.main(["machines"]) == 0
    assert {s: signal.getsignal(s) for s in before} == before


# --------------------------------------------------------------------------------------
# An interrupt in the program's first moments, before main() installs its handling


#: Installed as ``sitecustomize`` in the child (after the interpreter's own start-up): a
#: finder that, from the first import lookup after ``railspectrum.process`` (the package's
#: first line) on, sends the signal at the KILL_AT-th lookup; with KILL_AT = 0 it writes the
#: names looked up (to LOOKUPS) instead.
_KILLER = '''
import os, signal, sys

class _Killer:
    def __init__(self):
        self.at = int(os.environ["KILL_AT"])
        self.signum = int(os.environ["KILL_SIGNAL"])
        self.names = None  # counting starts after railspectrum.process

    def find_spec(self, name, path=None, target=None):
        if self.names is None:
            if name == "railspectrum.process":
                self.names = []
            return None
        self.names.append(name)
        if len(self.names) == self.at:
            os.kill(os.getpid(), self.signum)
        return None

_killer = _Killer()
sys.meta_path.insert(0, _killer)
if _killer.at == 0:
    import atexit

    def _write():
        with open(os.environ["LOOKUPS"], "w") as f:
            f.write("\\n".join(_killer.names or []))

    atexit.register(_write)
'''

#: The console script that pip and setuptools write for ``railspectrum.cli:main``.
_CONSOLE_SCRIPT = '''import re
import sys
from railspectrum.cli import main
if __name__ == "__main__":
    sys.argv[0] = re.sub(r"(-script\\.pyw|\\.exe)?$", "", sys.argv[0])
    sys.exit(main())
'''


def _entry(kind: str, tmp_path: Path) -> list[str]:
    if kind == "python -m railspectrum":
        return [sys.executable, "-m", "railspectrum"]
    script = tmp_path / "bin" / "railspectrum"
    script.parent.mkdir(exist_ok=True)
    script.write_text(_CONSOLE_SCRIPT, encoding="utf-8")
    return [sys.executable, str(script)]


def _run_killed(cmd: list[str], hook: Path, at: int, signum: int,
                lookups: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = {**ENV, "PYTHONPATH": str(hook) + os.pathsep + ENV["PYTHONPATH"],
           "KILL_AT": str(at), "KILL_SIGNAL": str(int(signum)),
           "LOOKUPS": str(lookups or hook / "lookups.txt")}
    return subprocess.run([*cmd, "machines"], env=env, capture_output=True, text=True,
                          check=False, timeout=120)


@pytest.mark.slow
@pytest.mark.parametrize("entry", ["python -m railspectrum", "console script railspectrum"])
def test_an_interrupt_in_the_first_moments_is_one_line(entry: str, tmp_path: Path) -> None:
    """SIGINT (and SIGTERM) at each of the first imports from railspectrum's first line on,
    and at moments spread over the imports before the command ends: never a traceback,
    the one line, 128 + the signal (issue 9). The moments before main() installs its
    handlers are guarded by railspectrum.process.guard, the others by process.install."""
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_KILLER, encoding="utf-8")
    cmd = _entry(entry, tmp_path)
    counted = _run_killed(cmd, hook, 0, signal.SIGINT)
    assert counted.returncode == 0, counted.stderr
    names = (hook / "lookups.txt").read_text(encoding="utf-8").split("\n")
    assert names[0] in ("railspectrum._version", "typing")  # the package's next import
    assert "railspectrum.cli" in names and "click" in names
    installed = names.index("click")  # main() has installed process.install's handlers by then
    moments = sorted({*range(1, 9), *range(9, installed + 2, 3),
                      *(round(len(names) * f) for f in (0.1, 0.2, 0.3, 0.5))})
    for at in moments:
        for signum in (signal.SIGINT, signal.SIGTERM) if at <= installed + 1 else \
                (signal.SIGINT,):
            proc = _run_killed(cmd, hook, at, signum)
            name = signal.Signals(signum).name
            where = f"{entry}, {name} at lookup {at} ({names[at - 1]})"
            assert "Traceback" not in proc.stderr, where
            assert proc.stderr.splitlines() == [f"railspectrum: error: interrupted ({name}); "
                                                f"nothing was written"], where
            assert proc.returncode == 128 + signum, where


def test_a_library_keeps_its_signals() -> None:
    """railspectrum imported by another program (not run as railspectrum) leaves its signal
    handlers alone: the start-up guard is the program's only."""
    code = ("import signal, railspectrum, railspectrum.cli\n"
            "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler,\n"
            "      signal.getsignal(signal.SIGTERM) == signal.SIG_DFL)")
    proc = subprocess.run([sys.executable, "-c", code], env=ENV, capture_output=True,
                          text=True, check=True)
    assert proc.stdout.split() == ["True", "True"]


@pytest.mark.parametrize(("argv", "orig_argv", "main_file", "expected"), [
    (["-m", "run"], ["python", "-m", "railspectrum", "run"], None, True),
    (["-m", "run", "-m", "x"], ["python", "-X", "dev", "-m", "railspectrum", "run", "-m", "x"],
     None, True),
    (["-m"], ["python", "-mrailspectrum"], None, True),
    (["-m", "x"], ["python", "-m", "other", "x"], None, False),
    (["-m", "railspectrum"], ["python", "-m", "other", "railspectrum"], None, False),
    (["/usr/bin/railspectrum", "run"], ["python", "/usr/bin/railspectrum", "run"],
     "/usr/bin/railspectrum", True),
    (["/usr/bin/pytest", "-q"], ["python", "/usr/bin/pytest", "-q"], "/usr/bin/pytest", False),
    (["-c"], ["python", "-c", "import railspectrum"], None, False),
    (["/x/railspectrum"], ["python", "/x/railspectrum"], "/x/other.py", False),
])
def test_the_program_is_recognised(argv: list[str], orig_argv: list[str],
                                   main_file: str | None, expected: bool,
                                   monkeypatch: pytest.MonkeyPatch) -> None:
    import types

    from railspectrum import process

    main = types.ModuleType("__main__")
    if main_file is not None:
        main.__file__ = main_file
    monkeypatch.setattr(sys, "argv", argv)
    monkeypatch.setattr(sys, "orig_argv", orig_argv)
    monkeypatch.setitem(sys.modules, "__main__", main)
    assert process.started_as_program() is expected


def _catches(pid: int, sig: signal.Signals) -> bool:
    """Whether process ``pid`` has a handler for ``sig`` (Linux: /proc/PID/status)."""
    try:
        text = Path(f"/proc/{pid}/status").read_text(encoding="ascii")
    except OSError:
        return False
    caught = next(int(line.split()[1], 16) for line in text.splitlines()
                  if line.startswith("SigCgt:"))
    return bool(caught >> (sig - 1) & 1)


@pytest.mark.slow
def test_an_ignored_hangup_stays_ignored(tmp_path: Path) -> None:
    """``nohup railspectrum run``: SIGHUP is ignored by the caller, so a hangup during the
    run changes nothing; the run ends as ever (exit 0, its folder complete)."""
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "railspectrum", "run", "--out", str(out), "--slew", "0:90:1",
         "--positions", "4913", "--no-figures", "--quiet"], env=ENV,
        stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGHUP, signal.SIG_IGN))
    try:
        # The lock is taken inside the command, after cli.main has installed its handlers.
        assert _lock_holder(tmp_path / ".out.railspectrum-lock") == str(proc.pid)
        assert _catches(proc.pid, signal.SIGTERM) and not _catches(proc.pid, signal.SIGHUP)
        proc.send_signal(signal.SIGHUP)
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert (proc.returncode, err) == (0, "")
    assert (out / "summary.json").is_file()
