"""The benchmarks' fixed yardstick: a plain numpy sweep of 91 × 41³ in a fresh process.

    python benchmarks/yardstick.py          # run the sweep once (what is timed)
    python benchmarks/yardstick.py --time   # time it as a fresh process, best of 3

The targets of the speed benchmarks (``run.py``, ``study.py``) are ratios to this: the
wall time of a fresh Python process that imports numpy and sweeps 91 slew angles × 41³
stroke positions of a three-cylinder arm with the paper's model written plainly (no
chunking, no threads, no set-up shared between the steps): the arm's pose from the
strokes, the first moments of the masses, the stability limit over the four edges of
the support rectangle, the allowable mass and the four wheel loads at it; about 1.1 s on
the project's 2-core machine when quiet. Measured in the same run as the figure it
divides, the machine's noise (other users, the disk, the clock) cancels from the ratio.

It imports nothing of railspectrum, so that the yardstick stays the same while the
package changes.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

__all__ = ["YARDSTICK", "measure", "paired", "ratio_line", "timed", "yardstick_line"]

#: The command line of the yardstick.
YARDSTICK = [sys.executable, str(Path(__file__).resolve())]


def _sweep() -> float:
    import numpy as np

    n, slews = 41, np.radians(np.arange(0.0, 91.0, 1.0))
    c = np.meshgrid(*(np.linspace(lo, hi, n) for lo, hi in
                      ((1800.0, 2900.0), (1600.0, 2400.0), (1400.0, 1900.0))), indexing="ij")
    c3, c4, c5 = (x.ravel() for x in c)
    mass, a1, b1, g = 22000.0, 1260.0, 2900.0, 9.80665
    checksum = 0.0
    for phi in slews:  # one slew angle at a time, every position at once
        # Joint angles from the cylinder lengths (law of cosines), then the chain's points
        # (plainly, for every slew angle: nothing is shared between the steps).
        t3 = np.arccos((900.0**2 + 2200.0**2 - c3**2) / (2 * 900.0 * 2200.0)) - 0.35
        t4 = np.arccos((600.0**2 + 2100.0**2 - c4**2) / (2 * 600.0 * 2100.0)) - 2.4
        t5 = np.arccos((400.0**2 + 1700.0**2 - c5**2) / (2 * 400.0 * 1700.0)) - 1.9
        a3, a4 = t3, t3 + t4
        a5 = a4 + t5
        u4, v4 = 5200.0 * np.cos(a3), 5200.0 * np.sin(a3) + 1600.0
        u5, v5 = u4 + 2600.0 * np.cos(a4), v4 + 2600.0 * np.sin(a4)
        u6, v6 = u5 + 1200.0 * np.cos(a5), v5 + 1200.0 * np.sin(a5)
        mu = (1900.0 * 0.5 * u4 + 800.0 * 0.5 * (u4 + u5) + 300.0 * 0.5 * (u5 + u6)
              + 6500.0 * -900.0)
        mv = (1900.0 * 0.5 * v4 + 800.0 * 0.5 * (v4 + v5) + 300.0 * 0.5 * (v5 + v6)
              + 6500.0 * 1200.0)
        cos, sin = np.cos(phi), np.sin(phi)
        hx, hz = mu * cos - 8000.0 * 300.0, mu * sin
        ux, uz = u6 * cos, u6 * sin
        # Stability (eq. 21 in spirit): the load that brings the resultant to each edge.
        edges = np.stack([(a1 * mass - hx) / (ux - a1), (a1 * mass + hx) / (-ux - a1),
                          (b1 * mass - hz) / (uz - b1), (b1 * mass + hz) / (-uz - b1)])
        edges = np.where(edges > 0.0, edges, np.inf)
        # Hydraulics (eqs. 22, 23 in spirit): each cylinder's lever (law of sines) and the
        # load its force holds about its joint, the chain beyond the joint included.
        hyd = []
        for (a, b, t, off, cl), (du, dv, arm) in zip(
                ((900.0, 2200.0, t3, 0.35, c3), (600.0, 2100.0, t4, 2.4, c4),
                 (400.0, 1700.0, t5, 1.9, c5)),
                ((u6, v6, mu), (u6 - u4, v6 - v4, mu - 1900.0 * 0.5 * u4),
                 (u6 - u5, v6 - v5, 300.0 * 0.5 * (u6 - u5))), strict=True):
            lever = a * b * np.sin(t + off) / cl
            reach = np.hypot(du, dv) * np.abs(np.cos(np.arctan2(dv, du)))
            hyd.append((2.6e5 * lever - np.abs(arm) * g * 1e-3) / (g * reach + 1.0))
        mt = np.minimum(np.min(edges, axis=0) / 1.5, np.min(np.stack(hyd), axis=0) / 1.25)
        w = (mass + mt) * g
        mx = (hx + mt * ux) * g
        mz = (hz + mt * uz) * g
        ex, ez = -mz / w, mx / w
        wheels = np.stack([w / 4 * (1 + sx * ex / a1 + sz * ez / b1)
                           for sx in (1, -1) for sz in (1, -1)])
        checksum += float(np.max(wheels)) + float(np.sum(mv)) * 1e-12
    return checksum


def timed(command: list[str], env: dict[str, str] | None = None,
          cwd: str | Path | None = None) -> float:
    """Wall time of one fresh process of ``command``, s (its output thrown away)."""
    t0 = time.perf_counter()
    subprocess.run(command, env=env, cwd=cwd, check=True, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def measure(repeat: int = 3) -> list[float]:
    """Wall times of ``repeat`` fresh processes of the yardstick, s."""
    return [timed(YARDSTICK) for _ in range(repeat)]


def paired(command: list[str], repeat: int, env: dict[str, str] | None = None,
           cwd: str | Path | None = None, before: Any = None
           ) -> tuple[list[float], list[float]]:
    """``command`` and the yardstick in turn, ``repeat`` times each after one warm-up of
    each (``before()``, if given, runs before each run of the command: a fresh output
    folder): (the command's wall times, the yardstick's), s, pair by pair."""
    runs: tuple[list[float], list[float]] = ([], [])
    for k in range(repeat + 1):
        if before is not None:
            before()
        t = timed(command, env, cwd)
        y = timed(YARDSTICK)
        if k:  # the first pair warms the caches up
            runs[0].append(t)
            runs[1].append(y)
    return runs


def ratio_line(name: str, times: list[float], yardstick: list[float], target_ratio: float,
               target_s: float | None = None) -> str:
    """A benchmark row: the command's median wall time, the median of its ratios to the
    yardstick pair by pair, and the verdict against the target ratio (and, for reference,
    the target in seconds on a quiet machine)."""
    ratios = [t / y for t, y in zip(times, yardstick, strict=True)]
    ratio = statistics.median(ratios)
    verdict = "meets" if ratio <= target_ratio else "misses"
    quiet = f", about {target_s:g} s quiet" if target_s is not None else ""
    return (f"{name:<44} median {statistics.median(times):5.2f} s (best {min(times):5.2f})  "
            f"{ratio:4.2f}× yardstick (from {min(ratios):.2f} to {max(ratios):.2f}; "
            f"target ≤ {target_ratio:g}×{quiet}): {verdict}")


def yardstick_line(yardstick: list[float]) -> str:
    """The yardstick's own row."""
    return (f"{'yardstick (plain numpy sweep, 91 × 41³)':<44} median "
            f"{statistics.median(yardstick):5.2f} s (best {min(yardstick):5.2f})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--time", action="store_true",
                        help="time the yardstick as a fresh process (best and median of 3)")
    args = parser.parse_args()
    if args.time:
        ts = measure()
        print(f"yardstick: best {min(ts):.2f} s, median {statistics.median(ts):.2f} s")
        return
    print(f"{_sweep():.6e}")


if __name__ == "__main__":
    main()
