"""Shared fixtures: the default machine, a small sweep, a full run folder, the command line.

Session-scoped where they are read only, so that the expensive ones (a run with every
picture) are made once for the whole suite.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from railspectrum import cli
from railspectrum.machine import Machine, load_machine
from railspectrum.sweep import SweepResult, SweepSettings, run_sweep

#: A small sweep: four slew angles, 7 strokes per cylinder (343 positions).
SMALL = SweepSettings(slew_deg=(0.0, 30.0, 60.0, 90.0), per_cylinder=7)

RunCli = Callable[[list[str]], tuple[int, str, str]]


@pytest.fixture(scope="session")
def default_machine() -> Machine:
    """The built-in default machine (the paper's 22 t example)."""
    return load_machine()


@pytest.fixture(scope="session")
def small_result(default_machine: Machine) -> SweepResult:
    """:data:`SMALL` on the default machine, with the table of every position."""
    return run_sweep(default_machine, SMALL)


@pytest.fixture
def run_cli(capsys: pytest.CaptureFixture[str]) -> RunCli:
    """Run ``railspectrum ARGS`` in-process: ``(exit status, stdout, stderr)``."""

    def run(args: list[str]) -> tuple[int, str, str]:
        code = cli.main(args)
        out, err = capsys.readouterr()
        return code, out, err

    return run


@pytest.fixture
def small_run(run_cli: RunCli) -> Callable[..., str]:
    """``small_run(out, *extra)``: a small ``run --no-figures`` into ``out``; its stdout."""

    def run(out: Path, *extra: str) -> str:
        code, stdout, err = run_cli(["run", "--out", str(out), "--slew", "0:90:30",
                                     "--positions", "343", "--no-figures", *extra])
        assert code == 0, err
        return stdout

    return run
