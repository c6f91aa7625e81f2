"""Replay speed: a log of a million rows, with the strokes logged and without them.

    PYTHONPATH=src python benchmarks/replay.py [ROWS] [--only strokes|no-strokes] [--keep DIR]

The log (the example's synthetic shift, repeated to ROWS rows, default 1,000,000: about
two months of one-second records of working time) is written as a CSV file once with the
strokes and once without them (the same rows, the columns c3_mm … c5_mm left out), and
``railspectrum replay LOG.csv --out DIR`` is run on each as a fresh process, as a user
runs it: reading the log, evaluating every row, the rainflow count, the collectives, the
geometric spectrum of ``run`` beside them, and every file of the folder. Printed: the wall
and CPU time of each against its target (20 s with the strokes, 60 s without, on the
project's 2-core machine), and the stages' times as the command reports them. ``--keep
DIR`` keeps the logs there (to time them again with another tool).
"""

from __future__ import annotations

import argparse
import csv
import io
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The targets, wall seconds, for a million rows (docs/replay.md "Speed").
TARGETS_S = {"strokes": 20.0, "no-strokes": 60.0}


def write_logs(rows: int, folder: Path) -> dict[str, Path]:
    """The example's shift log of ``rows`` rows, with and without the strokes."""
    import railspectrum as rs
    from railspectrum.replay import example_log

    text = example_log(rs.load_machine(None), hours=rows / 3600.0)
    with_strokes = folder / "log-strokes.csv"
    with_strokes.write_text(text, encoding="utf-8")
    without = folder / "log-no-strokes.csv"
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerows(row[:6] for row in csv.reader(io.StringIO(text)))
    without.write_text(buf.getvalue(), encoding="utf-8")
    return {"strokes": with_strokes, "no-strokes": without}


def time_replay(log: Path, out: Path) -> tuple[float, float, str]:
    """Wall and CPU seconds of ``railspectrum replay LOG --out OUT`` as a fresh process,
    and its first line of output."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "railspectrum", "replay", str(log), "--out",
                           str(out)], capture_output=True, text=True, check=True,
                          env={**os.environ, "PYTHONPATH": os.pathsep.join(
                              [str(Path(__file__).resolve().parents[1] / "src"),
                               os.environ.get("PYTHONPATH", "")])})
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, done.stdout.splitlines()[0].strip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rows", nargs="?", type=float, default=1e6)
    parser.add_argument("--only", choices=sorted(TARGETS_S))
    parser.add_argument("--keep", type=Path)
    args = parser.parse_args()
    rows = int(args.rows)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        logs = write_logs(rows, folder)
        for kind, log in logs.items():
            if args.only and kind != args.only:
                continue
            wall, cpu, said = time_replay(log, Path(tmp) / f"out-{kind}")
            target = TARGETS_S[kind] * rows / 1e6
            verdict = "within" if wall <= target else "OVER"
            print(f"{rows:,} rows, {kind}: {wall:.1f} s wall ({cpu:.1f} s CPU), target "
                  f"{target:.0f} s: {verdict} ({wall / target:.0%} of it); {said}")


if __name__ == "__main__":
    main()
