"""Benchmark of ``railspectrum study``: variants per second, and the whole command.

A grid study of 300 variants (``--variants`` for another multiple of 100) of the default
machine — masses, cants, payloads and a bore; each a sweep of 46 slew angles × 13³ =
2,197 positions — is timed

1. computing on a local cluster of ``--workers`` worker processes (default 2):
   ``run_study(scheduler="local")``, variants per second from the first batch given out
   to the last result (the cluster's start is printed apart); target ≥ 250 variants/s;
2. computing in this process (``--scheduler sync``); target ≥ 120 variants/s;
3. as a user waits for it: ``railspectrum study study.toml --out DIR`` as a fresh process
   (the automatic choice of executor; start, compute, write study.html, study.nc and
   study.parquet), ``--repeat`` times alternating with the fixed yardstick
   (``benchmarks/yardstick.py``: a plain numpy sweep of 91 × 41³ in a fresh process); target
   ≤ 2.7× the yardstick (about 3 s on a quiet 2-core machine);

each printed against its target beside the yardstick measured in the same run, with the
overhead share of the cluster (1 − compute time / worker time), each worker's peak
memory after its first batch and its last (bounded: not growing with the variants), and
the load average before and after: on a machine that others use, timings are only as
good as the load allows. ``--serial`` also times the plain loop (each variant's machine
built and ``run_sweep`` on it, nothing shared) for the speed-up.

Run ``python benchmarks/study.py`` (with ``PYTHONPATH=src`` in a worktree).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from yardstick import paired, ratio_line, yardstick_line

from railspectrum.machine import load_machine
from railspectrum.study import load_study, run_study, variant_inputs
from railspectrum.sweep import run_sweep

STUDY = """\
machine = "default-22t"
[sweep]
slew = "0:90:2"
positions = 2197
[design]
kind = "grid"
[variables]
"platform.mass_kg" = {masses}
"track.cant_mm" = [0, 50, 100, 150, 200]
"payload_kg" = [0, 500, 1000, 1500]
"cylinders[1].bore_mm" = [90, 95, 100, 105, 110]
"""

#: Targets: computing on the local cluster, computing in this process (variants/s), the
#: whole command (ratio to the yardstick; seconds on a quiet machine).
LOCAL_RATE, SYNC_RATE, COMMAND_RATIO, COMMAND_S = 250.0, 120.0, 2.7, 3.0


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} / {five:.2f} / {fifteen:.2f} (1 / 5 / 15 min; {os.cpu_count()} cores)"


def _rate_line(name: str, rate: float, target: float, yardstick_s: float) -> str:
    verdict = "meets" if rate >= target else "misses"
    return (f"{name:<44} {rate:7.1f} variants/s  (target ≥ {target:g}: {verdict}; "
            f"yardstick {yardstick_s:.2f} s in this run)")


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=300,
                        help="variants (a multiple of 100; default 300)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=5,
                        help="runs of the whole command (and of the yardstick)")
    parser.add_argument("--serial", action="store_true",
                        help="also time the plain loop of run_sweep (slow)")
    args = parser.parse_args()
    levels = max(1, args.variants // 100)
    masses = [7000 + 100 * k for k in range(levels)]
    folder = Path(tempfile.mkdtemp(prefix="railspectrum-bench-"))
    path = folder / "study.toml"
    path.write_text(STUDY.format(masses=masses), encoding="utf-8")
    study = load_study(path)
    n = study.size
    print(f"study: {n} variants, {len(study.settings.slew_deg)} slew angles × "
          f"{study.settings.per_cylinder ** 3} positions each")
    print(f"load average before: {_load()}")
    # The whole command first, alternating with the yardstick (a fresh process each).
    out = folder / "out"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(Path(__file__).resolve().parents[1] / "src"), os.environ.get("PYTHONPATH", "")]))
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    command = [sys.executable, "-m", "railspectrum", "study", str(path), "--out", str(out),
               "--quiet"]
    times, yards = paired(command, args.repeat, env=env,
                          before=lambda: shutil.rmtree(out, ignore_errors=True))
    print(yardstick_line(yards))
    yard = statistics.median(yards)
    print(ratio_line("whole command (start, compute, write)", times, yards, COMMAND_RATIO,
                     COMMAND_S))

    if args.serial:
        base = load_machine()
        raw = base.model_dump(exclude_unset=True)
        t0 = time.perf_counter()
        for i in range(n):
            machine, settings = variant_inputs(base, raw, study.settings, study.variables,
                                               study.values(i))
            try:
                run_sweep(machine, settings, keep_positions=False)
            except ValueError:
                pass
        serial_s = time.perf_counter() - t0
        print(f"{'plain loop of run_sweep (nothing shared)':<44} {n / serial_s:7.1f} "
              f"variants/s  ({1e3 * serial_s / n:.1f} ms a variant)")

    run = run_study(study, folder / "local", scheduler="local", workers=args.workers,
                    report=False)
    print(_rate_line(f"local cluster of {run.workers}, computing", n / run.wall_s,
                     LOCAL_RATE, yard))
    with_setup = 1.0 - run.compute_s / (run.workers * (run.wall_s + run.setup_s))
    print(f"  {run.batches} batches; the cluster's start {run.setup_s:.2f} s; overhead share "
          f"{100 * run.overhead_share:.1f} % ({100 * with_setup:.1f} % with the start); "
          f"{1e3 * run.compute_s / n:.1f} ms of a worker a variant")
    rss = np.array(list(run.worker_rss_mb.values()))
    growth = float(np.max(rss[:, 1] - rss[:, 0])) if rss.size else float("nan")
    print(f"  memory per worker ≤ {float(rss.max()):.0f} MB, growth over the study "
          f"{growth:.0f} MB ({'bounded' if growth < 100 else 'GROWING'})")

    run = run_study(study, folder / "sync", scheduler="sync", report=False)
    print(_rate_line("in this process (--scheduler sync), computing", n / run.wall_s,
                     SYNC_RATE, yard))

    print(f"load average after:  {_load()}")
    shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
