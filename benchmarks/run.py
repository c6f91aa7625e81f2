"""Benchmark of the whole command line, as a user waits for it, against the yardstick.

    python benchmarks/run.py [--repeat 5] [--baseline REV] [--only KEY ...]

Times, as fresh processes, each alternating with the fixed yardstick
(``benchmarks/yardstick.py``: a plain numpy sweep of 91 × 41³ in a fresh process, about
1.1 s on a quiet 2-core machine), so that the machine's noise cancels from the ratio:

* ``default``: the default run with every picture (target ≤ 2.2× the yardstick);
* ``no-figures``: ``run --no-figures`` (target ≤ 0.4×);
* ``fine``: the fine sweep ``run --no-figures --slew 0:90:1 --positions 68921`` (≤ 1.8×);
* ``point``: ``point --slew 30 --strokes 1200,1500,2000`` (target ≤ 0.27×);

and prints each row against its target: the median wall time, the median of the ratios
to the yardstick pair by pair (and their range), and the median CPU time of the process
and its workers (user + system: a loaded machine inflates it less than the wall time).
With ``--baseline REV`` the same runs are timed for the package as it was at git revision
``REV`` (its ``src`` exported into a temporary folder, ``benchmarks/baseline.py``, and put
first on ``PYTHONPATH``), alternating with the current tree, so that both are measured
under the same load. Read the load average it prints. Each tree's byte code is compiled
first, and the runs may cache it, as an installed package does.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from baseline import baseline_src
from yardstick import YARDSTICK

ROOT = Path(__file__).resolve().parents[1]

#: key → (what is timed, the command's arguments after ``railspectrum``, whether it writes
#: a run folder, the target ratio to the yardstick, about that many seconds quiet).
RUNS = {
    "default": ("default run, every picture", ["run"], True, 2.2, 2.5),
    "no-figures": ("run --no-figures", ["run", "--no-figures"], True, 0.4, 0.45),
    "fine": ("fine sweep, --no-figures",
             ["run", "--no-figures", "--slew", "0:90:1", "--positions", "68921"], True,
             1.8, 2.0),
    "point": ("point", ["point", "--slew", "30", "--strokes", "1200,1500,2000"], False,
              0.27, 0.3),
}


def _time_once(command: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """(wall, CPU) seconds of one fresh process; CPU is the process's and its workers'
    (user + system)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(command, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _environment(src: Path) -> dict[str, str]:
    """The environment of a timed run: ``src`` first on the path, and byte-code caching
    on, as an installed package has it (``pip install`` compiles it)."""
    env = dict(os.environ, PYTHONPATH=str(src))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    return env


def _warm_up(src: Path) -> None:
    """Compile the package's byte code once (``compileall``), as an installation does."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(src)], env=_environment(src),
                   check=True, capture_output=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--baseline", default=None, help="git revision to compare with")
    parser.add_argument("--only", action="append", choices=list(RUNS), default=None,
                        help="time only this (repeatable; default all four)")
    args = parser.parse_args()
    trees = {"now": ROOT / "src"}
    with tempfile.TemporaryDirectory(prefix="railspectrum-bench-") as tmp:
        if args.baseline:
            trees = {f"at {args.baseline}": baseline_src(args.baseline, Path(tmp)), **trees}
        for src in trees.values():
            _warm_up(src)
        print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
              f"{args.repeat} runs each, alternating with the yardstick")
        for key, (name, words, writes, target, quiet) in RUNS.items():
            if args.only and key not in args.only:
                continue
            runs: dict[str, list[tuple[float, float, float]]] = {k: [] for k in trees}
            for k in range(args.repeat + 1):  # the first round warms the caches up
                for label, src in trees.items():
                    with tempfile.TemporaryDirectory() as out:
                        command = [sys.executable, "-m", "railspectrum", *words]
                        if writes:
                            command += ["--quiet", "--out", str(Path(out) / "o")]
                        wall, cpu = _time_once(command, _environment(src))
                    yard, _ = _time_once(YARDSTICK)
                    if k:
                        runs[label].append((wall, cpu, yard))
            for label, ts in runs.items():
                walls = [w for w, _, _ in ts]
                ratios = [w / y for w, _, y in ts]
                ratio = statistics.median(ratios)
                verdict = "meets" if ratio <= target else "misses"
                print(f"{name:<28} {label:<14} median {statistics.median(walls):5.2f} s  "
                      f"CPU {statistics.median(c for _, c, _ in ts):5.2f} s  "
                      f"yardstick {statistics.median(y for _, _, y in ts):5.2f} s  "
                      f"{ratio:4.2f}× ({min(ratios):.2f}–{max(ratios):.2f}; target ≤ "
                      f"{target:g}×, about {quiet:g} s quiet): {verdict}", flush=True)
        print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
