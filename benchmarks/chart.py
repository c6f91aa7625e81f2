"""Time the rated lift-capacity chart of the default machine; print the figures.

Run: ``python benchmarks/chart.py``. Not a test: the timings depend on the computer.
"""

from __future__ import annotations

import statistics
import tempfile
import time
from collections.abc import Callable
from typing import Any

from railspectrum import load_machine
from railspectrum.chart import curve_chart, greatest_reach_mm, lift_chart
from railspectrum.render.chart import write_chart


def best_of(fn: Callable[[], Any], repeat: int = 5) -> tuple[float, float, Any]:
    """Smallest and median wall time of ``repeat`` calls, s, and the last result."""
    times = []
    out = None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - start)
    return min(times), statistics.median(times), out


def main() -> None:
    machine = load_machine()
    lo, med, reach = best_of(lambda: greatest_reach_mm(machine))
    print(f"greatest reach {reach:.1f} mm: {lo * 1e3:.1f} ms (median {med * 1e3:.1f} ms)")
    lo, med, chart = best_of(lambda: lift_chart(machine))
    cells = chart.mass_kg.size
    print(f"default chart, {chart.heights_mm.size} heights x {chart.radii_mm.size} radii x "
          f"{len(chart.modes)} slew columns ({cells} cells, all round over "
          f"{chart.modes[2].slew_deg.size} angles): {lo * 1e3:.0f} ms "
          f"(median {med * 1e3:.0f} ms)")
    lo, med, curves = best_of(lambda: curve_chart(chart), repeat=3)
    print(f"curves every 250 mm ({curves.mass_kg.size} cells): {lo * 1e3:.0f} ms "
          f"(median {med * 1e3:.0f} ms)")
    with tempfile.TemporaryDirectory() as tmp:
        lo, med, _ = best_of(lambda: write_chart(chart, tmp, curves=curves), repeat=3)
    print(f"write chart.csv + chart.png: {lo * 1e3:.0f} ms (median {med * 1e3:.0f} ms)")


if __name__ == "__main__":
    main()
