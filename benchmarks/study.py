"""Benchmark of ``railspectrum study``: variants per second, local cluster against a loop.

A grid study of 1,000 variants (``--variants`` for fewer) of the default machine, each a
sweep of 46 slew angles × 13³ = 2,197 positions (about 50–100 ms of one core), is
computed

1. by a plain serial loop: for each variant, build its machine and call ``run_sweep``;
2. by ``run_study`` on a local cluster of ``--workers`` worker processes (default 2);
3. optionally (``--sync``) by ``run_study`` in this process (batches, shared poses).

It prints variants per second, the speed-up of the cluster over the loop, the overhead
share 1 − compute time / worker time (worker time = workers × wall time from the first
batch given out to the last result; the cluster's start-up is printed apart), and each
worker's peak resident memory after its first batch and its last, against the targets:
≥ 1.8× the loop on 2 workers, overhead ≤ 5 %, memory per worker bounded (not growing with
the number of variants). The load average is printed before and after: on a machine that
others use, timings are only as good as the load allows.

Run ``python benchmarks/study.py`` (with ``PYTHONPATH=src`` in a worktree).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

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


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"{one:.2f} / {five:.2f} / {fifteen:.2f} (1 / 5 / 15 min; {os.cpu_count()} cores)"


def main() -> None:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", type=int, default=1000,
                        help="variants (a multiple of 100; default 1000)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--sync", action="store_true", help="also time run_study in-process")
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
    serial_rate = n / serial_s
    print(f"serial loop of run_sweep:  {serial_s:7.1f} s  {serial_rate:6.2f} variants/s  "
          f"({1e3 * serial_s / n:.0f} ms a variant)")

    if args.sync:
        t0 = time.perf_counter()
        run = run_study(study, folder / "sync", scheduler="sync", report=False)
        total = time.perf_counter() - t0
        print(f"run_study in this process: {run.wall_s:7.1f} s  {n / run.wall_s:6.2f} "
              f"variants/s  (with outputs {total:.1f} s)")

    t0 = time.perf_counter()
    run = run_study(study, folder / "local", scheduler="local", workers=args.workers,
                    report=False)
    total = time.perf_counter() - t0
    rate = n / run.wall_s
    speedup = rate / serial_rate
    overhead = run.overhead_share
    with_setup = 1.0 - run.compute_s / (run.workers * (run.wall_s + run.setup_s))
    print(f"local cluster, {run.workers} workers: {run.wall_s:7.1f} s  {rate:6.2f} variants/s  "
          f"({run.batches} batches; start-up {run.setup_s:.1f} s; with start-up and outputs "
          f"{total:.1f} s)")
    print(f"speed-up over the loop:    {speedup:5.2f}×   (target ≥ 1.8× on 2 workers) "
          f"{'ok' if speedup >= 1.8 else 'BELOW TARGET'}")
    print(f"overhead share:            {100 * overhead:5.1f} %  (target ≤ 5 %) "
          f"{'ok' if overhead <= 0.05 else 'ABOVE TARGET'}; with the start-up "
          f"{100 * with_setup:.1f} %")
    compute_rate = n / run.compute_s
    print(f"computing speed in the workers: {compute_rate:6.2f} variants/s per worker "
          f"(the loop: {serial_rate:.2f})")
    rss = np.array(list(run.worker_rss_mb.values()))
    for worker, (first, last) in sorted(run.worker_rss_mb.items()):
        print(f"worker {worker}: peak memory {first:.0f} MB after its first batch, "
              f"{last:.0f} MB after its last")
    growth = float(np.max(rss[:, 1] - rss[:, 0])) if rss.size else float("nan")
    print(f"memory per worker:         ≤ {float(rss.max()):.0f} MB, growth over the study "
          f"{growth:.0f} MB (target: bounded) {'ok' if growth < 100 else 'GROWING'}")
    print(f"load average after:  {_load()}")


if __name__ == "__main__":
    main()
