"""``railspectrum study``: many machines and conditions, each swept over its working space.

A standalone click command (:data:`study`), registered in the command group by
``railspectrum.cli``. Bad input raises :class:`railspectrum.errors.InputError` or
:class:`~railspectrum.errors.MachineFileError` (one line each, exit 2, by the group's
``main``); an interrupted study ends with exit 130 (143 for SIGTERM) and keeps its finished
variants for ``--resume``; a study that cannot go on exits 1.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path
from typing import Any

import click

from railspectrum.errors import ExitStatus

__all__ = ["study"]


def _console(stderr: bool = False) -> Any:
    from rich.console import Console

    c = Console(stderr=stderr, highlight=False)
    return c if c.is_terminal else Console(stderr=stderr, highlight=False, width=120,
                                           soft_wrap=True)


def _err(message: str) -> None:
    _console(stderr=True).print(f"railspectrum: error: {message}", markup=False,
                                soft_wrap=True)


def _interrupted(exc: Any) -> None:
    """End an interrupted study with its one line: the signal, and what was kept."""
    from railspectrum.process import interrupted_line
    from railspectrum.readable import num

    cause = exc.cause if exc.cause is not None else exc
    status, line = interrupted_line(cause)  # the interrupt is reported here
    if exc.done and exc.parts.is_dir():
        kept = "all" if exc.done == exc.total else num(exc.done)
        line = line.split(";")[0] + (f"; {kept} of {num(exc.total)} variants done, kept in "
                                     f"{exc.parts}: rerun with --resume to continue")
    sys.stderr.write(line + "\n")
    sys.stderr.flush()
    raise SystemExit(status) from None


@click.command()
@click.argument("study_file", metavar="STUDY.toml", type=click.Path(path_type=Path))
@click.option("--out", "out_dir", default="railspectrum-study", show_default=True,
              type=click.Path(file_okay=False, path_type=Path),
              help="Output folder (the parts of an unfinished study go beside it, in "
                   "DIR.parts).")
@click.option("--scheduler", default=None, metavar="sync|local|tcp://HOST:PORT",
              help="Where to compute: sync (this process), local (a local cluster of one "
                   "worker process per core) or a Dask scheduler's address (also from "
                   "DASK_SCHEDULER_ADDRESS). Default: this process for a study of a few "
                   "seconds, else local.")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="Worker processes of the local cluster (default: one per core).")
@click.option("--where", "wheres", multiple=True, metavar="'COLUMN OP NUMBER'",
              help="List the variants that meet this, e.g. 'largest_wheel_load_kN <= 150' "
                   "(OP: <=, <, >=, >, ==, !=; several are ANDed).")
@click.option("--resume", is_flag=True,
              help="Continue an interrupted study: its finished variants are not computed "
                   "again.")
@click.option("--batch-size", type=click.IntRange(min=1), default=None,
              help="Variants per task (default: about a second of work, at least four tasks "
                   "per worker).")
@click.option("--no-report", is_flag=True, help="Skip study.html (its pictures take seconds).")
@click.option("--quiet", is_flag=True, help="Print nothing but errors.")
def study(study_file: Path, out_dir: Path, scheduler: str | None, workers: int | None,
          wheres: tuple[str, ...], resume: bool, batch_size: int | None, no_report: bool,
          quiet: bool) -> None:
    """Run a study: many variants of a machine, each swept over its working space.

    STUDY.toml names the machine, the sweep, the design (grid, lhs or table) and the
    variables (machine-file keys such as "cylinders[1].bore_mm", and conditions such as
    payload_kg). Writes study.parquet (one row per variant), study.nc (an xarray
    dataset) and study.html (sensitivity and the variants meeting --where) into --out.
    """
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from railspectrum.study import StudyFailed, StudyInterrupted, load_study, run_study

    out, err = _console(), _console(stderr=True)
    missing = [m for m in ("dask", "distributed", "xarray", "scipy")
               if importlib.util.find_spec(m) is None]
    if missing:
        _err(f"railspectrum study needs {', '.join(missing)}: pip install "
             f"'railspectrum[study]'")
        raise SystemExit(ExitStatus.FAILED)
    spec = load_study(study_file)
    started = time.perf_counter()
    with Progress(TextColumn("study"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("variants"), TimeElapsedColumn(), TextColumn("ETA"),
                  TimeRemainingColumn(), console=err, transient=True,
                  disable=quiet or not err.is_terminal) as bar:
        task = bar.add_task("study", total=spec.size)

        def progress(done: int, total: int) -> None:
            bar.update(task, completed=done, total=total)

        def on_start(label: str, threads: int, todo: int) -> None:
            if not quiet:
                from railspectrum.readable import num

                of, before = ("", "") if todo == spec.size else \
                    (f" of {num(spec.size)}", f" ({num(spec.size - todo)} finished before)")
                bar.console.print(f"computing {num(todo)}{of} variants {label}{before}",
                                  soft_wrap=True, markup=False)

        def note(line: str) -> None:
            bar.console.print(f"railspectrum: warning: {line}", soft_wrap=True, markup=False)

        try:
            run = run_study(spec, out_dir, scheduler=scheduler, workers=workers, resume=resume,
                            where=wheres, batch=batch_size, report=not no_report, progress=progress,
                            on_start=on_start, note=note)
        except StudyInterrupted as exc:
            bar.stop()
            _interrupted(exc)
        except StudyFailed as exc:
            bar.stop()
            _err(str(exc))
            raise SystemExit(ExitStatus.FAILED) from None
    if quiet:
        return
    from railspectrum.cli.common import print_text
    from railspectrum.readable import num

    def say(text: str, indent: int = 2) -> None:
        print_text(text, indent=indent, out=out)

    total_s = time.perf_counter() - started
    line = f"{spec.machine.name}: {num(spec.size)} variants ({spec.kind}"
    if spec.levels is not None:
        line += " " + " × ".join(num(len(lv)) for lv in spec.levels)
    slews = spec.settings.slew_deg
    angles = "the slew angles each needs" if slews is None else \
        f"{num(len(slews))} slew angles"
    say(line + f"), {angles} × {num(spec.settings.per_cylinder ** 3)} grid positions each",
        indent=0)
    if run.computed:
        rate = run.computed / run.wall_s if run.wall_s > 0 else float("inf")
        share = run.overhead_share
        busy = "" if share != share else f"; {num(100 * (1 - share), 0)} % of worker time " \
            "computing"
        say(f"computed {num(run.computed)} {run.executor} in {num(run.wall_s, 1)} s "
            f"({num(rate, 1)} variants/s{busy})"
            + (f"; {num(run.resumed)} finished before" if run.resumed else ""))
    else:
        say(f"all {num(run.resumed)} variants were finished before")
    if run.invalid:
        say(f"{num(run.invalid)} impossible variants (their reason is in the error column)")
    if run.wheres:
        say(f"{num(int(run.selected.sum()))} of {num(spec.size)} variants meet "
            + " and ".join(str(w) for w in run.wheres))
    names = ", ".join(p.name for p in run.written)
    say(f"wrote {out_dir}/: {names} ({num(total_s, 1)} s in all)")
    sys.stdout.flush()
