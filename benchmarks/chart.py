"""Time the rated lift-capacity chart of the default machine; print the figures.

    python benchmarks/chart.py [--repeat 5] [--baseline REV]

Prints, best and median of ``--repeat``: the greatest reach, ``lift_chart`` of each duty
of the default machine (wall and CPU time; the CPU time is less inflated by a loaded
machine), the capacity curves and writing ``chart.csv`` + PNG, then ``railspectrum chart``
(every duty, its PNGs and curves) as a fresh process. With ``--baseline REV`` the same
figures are measured for the package as it was at git revision ``REV`` (its ``src``
exported into a temporary folder, ``benchmarks/baseline.py``), alternating with the current
tree, so that both see the same load. Not a test: the timings depend on the computer.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from baseline import baseline_src

ROOT = Path(__file__).resolve().parents[1]


def best_of(fn: Callable[[], Any], repeat: int = 5) -> tuple[float, float, float, Any]:
    """Smallest and median wall time and smallest CPU time of ``repeat`` calls, s, and the
    last result."""
    walls, cpus = [], []
    out = None
    for _ in range(repeat):
        start, cpu = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    return min(walls), statistics.median(walls), min(cpus), out


def measure(repeat: int) -> dict[str, tuple[float, float, float]]:
    """The in-process figures of the package on ``sys.path``: name → (best, median, CPU)."""
    import railspectrum.chart as chart_module
    from railspectrum import load_machine
    from railspectrum.chart import curve_chart, greatest_reach_mm, lift_chart
    from railspectrum.render.chart import write_chart

    def forget() -> None:
        """Drop the remembered greatest reach (where the package has it): every chart pays
        for its default radii, as each of a run's figure workers does."""
        getattr(chart_module, "_REACH_CACHE", {}).clear()

    machine = load_machine()
    out: dict[str, tuple[float, float, float]] = {}
    lo, med, cpu, _ = best_of(lambda: (forget(), greatest_reach_mm(machine)), repeat)
    out["greatest reach"] = (lo, med, cpu)
    lift_chart(machine)  # imports and first calls out of the figures
    for duty in machine.duties:
        lo, med, cpu, chart = best_of(lambda d=duty: (forget(), lift_chart(machine, duty=d))[1],
                                      repeat)
        out[f"lift_chart, duty {duty.name!r} ({chart.mass_kg.size} cells)"] = (lo, med, cpu)
    lo, med, cpu, curves = best_of(lambda: curve_chart(chart), max(1, repeat // 2))
    out[f"curves every 250 mm ({curves.mass_kg.size} cells)"] = (lo, med, cpu)
    with tempfile.TemporaryDirectory() as tmp:
        lo, med, cpu, _ = best_of(lambda: write_chart(chart, tmp, curves=curves),
                                  max(1, repeat // 2))
    out["write chart.csv + chart.png"] = (lo, med, cpu)
    return out


def _cli_once(src: Path) -> tuple[float, float]:
    """Wall and CPU time (s, children included) of one ``railspectrum chart``."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    with tempfile.TemporaryDirectory() as tmp:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run([sys.executable, "-m", "railspectrum", "chart", "--out",
                        str(Path(tmp) / "chart")], check=True, env=env, cwd=ROOT,
                       capture_output=True)
        wall = time.perf_counter() - start
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def _inner(src: Path, repeat: int) -> dict[str, tuple[float, float, float]]:
    """:func:`measure` for the package in ``src``, in a fresh process."""
    env = {**os.environ, "PYTHONPATH": str(src)}
    done = subprocess.run([sys.executable, __file__, "--inner", "--repeat", str(repeat)],
                          check=True, env=env, cwd=ROOT, capture_output=True, text=True)
    figures: dict[str, tuple[float, float, float]] = json.loads(done.stdout)
    return figures


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--baseline", default=None, help="git revision to compare with")
    parser.add_argument("--inner", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.inner:
        print(json.dumps(measure(args.repeat)))
        return
    trees = {"now": ROOT / "src"}
    with tempfile.TemporaryDirectory(prefix="railspectrum-bench-") as tmp:
        if args.baseline:
            trees = {f"at {args.baseline}": baseline_src(args.baseline, Path(tmp)), **trees}
        print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; best of "
              f"{args.repeat}")
        figures = {label: _inner(src, args.repeat) for label, src in trees.items()}
        for name in figures["now"]:
            for label, fig in figures.items():
                if name in fig:
                    lo, med, cpu = fig[name]
                    print(f"{name:<58} {label:<10} best {lo * 1e3:7.1f} ms  median "
                          f"{med * 1e3:7.1f} ms  CPU {cpu * 1e3:7.1f} ms")
        runs: dict[str, list[tuple[float, float]]] = {k: [] for k in trees}
        for _ in range(args.repeat):
            for label, src in trees.items():
                runs[label].append(_cli_once(src))
        for label, ts in runs.items():
            walls = [w for w, _ in ts]
            print(f"{'railspectrum chart (process, every duty)':<58} {label:<10} best "
                  f"{min(walls):7.2f} s   median {statistics.median(walls):7.2f} s   CPU "
                  f"{statistics.median(c for _, c in ts):6.2f} s")
        print(f"load average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
