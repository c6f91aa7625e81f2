"""Benchmark of the sweep engine: configurations per second and peak memory.

    python benchmarks/sweep.py [--quick]

Times the vectorised engine (:class:`railspectrum.engine.Engine`) on

* the paper's sweep: 46 slew angles (0°…90° by 2°) × 4,913 positions (17³);
* a fine sweep: 91 slew angles (0°…90° by 1°) × 68,921 positions (41³), streamed by
  blocks of slew angles;

and the tests' independent scalar implementation (``tests/reference.py``) on a random
sample of the same configurations, and prints configurations per second, the peak memory
of each run (tracemalloc: numpy's allocations included) and the ratio of the two speeds.
The engine evaluates chunks of positions in :data:`railspectrum.engine.THREADS` threads;
the fine sweep is also timed in one thread. Targets on the project's 2-core machine
(issue 11): 25 million configurations per second for the engine on the fine sweep, the
fine sweep under 2 GB. Time is wall-clock time: run it on a quiet machine.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

import railspectrum.engine as engine_module
from railspectrum import load_machine
from railspectrum.engine import Engine
from railspectrum.kinematics import arm_pose
from railspectrum.sweep import SweepSettings, iter_blocks, run_sweep, stroke_grid

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


MACHINE = load_machine()


def _sweep(n: int, slews: np.ndarray) -> float:
    pose = arm_pose(MACHINE, stroke_grid(MACHINE, n))  # the slew-independent part, once
    engine = Engine(MACHINE, pose)
    checksum = 0.0
    for block in iter_blocks(engine, slews):  # streamed: one block of slew angles at a time
        checksum += float(block.wheel_n[0, 0, 0])
    return checksum


def _engine_run(n: int, slews: np.ndarray, repeat: int) -> tuple[float, float, int]:
    """Best wall time (s) of the engine over ``repeat`` runs, peak MB, configurations."""
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        _sweep(n, slews)
        best = min(best, time.perf_counter() - t0)
    tracemalloc.start()  # a separate run: tracemalloc slows allocation down
    _sweep(n, slews)
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    return best, peak, slews.size * n**3


def _reference_rate(sample: int, seed: int = 1) -> float | None:
    try:
        import reference  # type: ignore[import-not-found]
    except ImportError:
        return None
    machine = load_machine()
    rng = np.random.default_rng(seed)
    lo = np.array([c.length_min_mm for c in machine.cylinders])
    hi = np.array([c.length_max_mm for c in machine.cylinders])
    strokes = lo + (hi - lo) * rng.random((sample, 3))
    slews = rng.uniform(0.0, 90.0, sample)
    evaluate = getattr(reference, "evaluate", None)
    if evaluate is None:
        return None
    t0 = time.perf_counter()
    for s, c in zip(slews, strokes, strict=True):
        evaluate(machine, float(s), c)
    return sample / (time.perf_counter() - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one repeat, smaller sample")
    args = parser.parse_args()
    repeat = 1 if args.quick else 5
    _sweep(5, np.arange(0.0, 10.0))  # warm up

    rows = []
    paper = _engine_run(17, np.arange(0.0, 90.0 + 1e-9, 2.0), repeat)
    rows.append(("paper sweep 46 × 17³", *paper))
    fine = _engine_run(41, np.arange(0.0, 90.0 + 1e-9, 1.0), repeat)
    rows.append(("fine sweep 91 × 41³", *fine))
    threads = engine_module.THREADS
    if threads > 1:
        engine_module.THREADS = 1
        try:
            single = _engine_run(41, np.arange(0.0, 90.0 + 1e-9, 1.0), repeat)
        finally:
            engine_module.THREADS = threads
        rows.append(("  the same, 1 thread", *single))

    print(f"engine threads: {threads}")
    print(f"{'engine':<24}{'configs':>12}{'time s':>10}{'Mconfig/s':>12}{'peak MB':>10}")
    for name, t, peak, n in rows:
        print(f"{name:<24}{n:>12,}{t:>10.3f}{n / t / 1e6:>12.2f}{peak:>10.1f}")

    # The whole run with outputs kept in memory, for the default sweep (tables included).
    t0 = time.perf_counter()
    run_sweep(load_machine(), SweepSettings(), keep_positions=True)
    print(f"run_sweep (paper sweep, with the positions table): "
          f"{time.perf_counter() - t0:.3f} s")

    sample = 300 if args.quick else 2000
    ref = _reference_rate(sample)
    engine_rate = max(n / t for _, t, _, n in rows)
    if ref is None:
        print("reference implementation (tests/reference.py) not found: ratio not measured")
    else:
        print(f"scalar reference (tests/reference.py): {ref:,.0f} configurations/s on "
              f"{sample} random configurations")
        print(f"engine / reference speed ratio: {engine_rate / ref:,.0f}")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process peak resident memory: {rss:.0f} MB")


if __name__ == "__main__":
    main()
