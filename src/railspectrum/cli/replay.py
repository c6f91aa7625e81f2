"""``railspectrum replay``: a rated-capacity indicator's log turned into wheel-load
histories, rainflow cycles and damage-equivalent loads (docs/replay.md).

The folder (default ``railspectrum-replay``) holds ``replay.parquet``, ``rainflow.csv``,
``equivalent_loads.csv``, ``collectives.csv`` (by time), ``summary.json`` (with the
manifest), the figures and ``report.html``, replaced as a whole
(:class:`railspectrum.io.StagedOutput`). ``--track FILE`` puts the machine on that track
structure (as ``run --track``): the track's response per row in replay.parquet and its
items in collectives.csv.
``--example`` writes a synthetic shift log (``synthetic-log.csv``, marked synthetic) and
replays it.
"""

from __future__ import annotations

from pathlib import Path

import click

from railspectrum.cli.common import (
    DUTY_OPT,
    SUPPORT_OPT,
    check_duty,
    load,
    out_option,
    print_table,
    print_text,
)
from railspectrum.cli.params import CLASS_WIDTH_KN, FiniteFloat

__all__ = ["replay"]

#: The folder of ``railspectrum replay`` unless ``--out`` names another.
DEFAULT_REPLAY_FOLDER = "railspectrum-replay"
#: ``--reference-cycles``.
CYCLES = FiniteFloat("a number of cycles > 0", minimum=1.0, metavar="N")


@click.command()
@click.argument("log_file", required=False, metavar="[LOG.csv]")
@click.argument("machine", required=False, metavar="[MACHINE]")
@out_option(DEFAULT_REPLAY_FOLDER, "Output folder of the replay, replaced as a whole.")
@DUTY_OPT
@SUPPORT_OPT
@click.option("--skip-bad-rows", is_flag=True,
              help="Skip the log's malformed rows and count them, instead of stopping at "
                   "the first.")
@click.option("--reference-cycles", type=CYCLES, default=2e6, show_default=True,
              help="N_ref of the damage-equivalent load ranges.")
@click.option("--track", "track_file", type=str, default=None, metavar="FILE",
              help="The track structure (rail, sleepers, bed) from this TOML file's [track] "
                   "table, in place of the machine file's: rail bending, rail-seat load and "
                   "ballast pressure per row.")
@click.option("--class-width", type=CLASS_WIDTH_KN, default=5.0, show_default=True,
              help="Width of the load classes of collectives.csv, kN.")
@click.option("--example", is_flag=True,
              help="Write a synthetic shift log (synthetic-log.csv, marked synthetic) and "
                   "replay it.")
def replay(log_file: str | None, machine: str | None, out_dir: Path, duty: str | None,
           support: str, skip_bad_rows: bool, reference_cycles: float,
           track_file: str | None, class_width: float, example: bool) -> None:
    """Replay a rated-capacity indicator's log: wheel loads, rainflow cycles, equivalent
    loads."""
    import time

    from railspectrum._version import __version__
    from railspectrum.io import REPLAY_FOLDER, StagedOutput, json_text
    from railspectrum.render.replay import SYNTHETIC, write_replay
    from railspectrum.replay import (
        count_items,
        example_log,
        geometric_collectives,
        parse_log,
        read_log,
    )
    from railspectrum.replay import replay as run_replay
    from railspectrum.support import check_support_model

    if example and log_file is not None:
        if machine is not None:
            raise click.UsageError("--example makes its own log: give no LOG.csv")
        log_file, machine = None, log_file  # replay --example [MACHINE]
    if not example and log_file is None:
        raise click.UsageError("give LOG.csv (or --example)")
    m = load(machine, None if track_file is None else {"track_file": track_file})
    check_duty(duty, m)
    model = check_support_model(support, "--support")
    text = None
    if example:
        text = example_log(m)
        log = parse_log(text, "synthetic-log.csv", m, duty=duty, synthetic=True)
    else:
        assert log_file is not None
        log = read_log(log_file, m, duty=duty, skip_bad_rows=skip_bad_rows)
    began = time.monotonic()
    result = run_replay(m, log, model, class_width_kN=class_width)
    cycles = count_items(result, reference_cycles)
    seconds = time.monotonic() - began
    geometric = geometric_collectives(m, duty, model, class_width)
    program = f"railspectrum {__version__}"
    structure = m.track.structure
    settings = {"machine": {"name": m.name, "file": m.source_label, "sha256": m.sha256},
                "support": model, "default_duty": m.duty(duty).name,
                "reference_cycles": reference_cycles, "skip_bad_rows": skip_bad_rows,
                "track": {"file": track_file,
                          "structure": None if structure is None else
                          {"rail": m.track.rail, **structure.to_json_dict()}}}
    with StagedOutput(out_dir, kind=REPLAY_FOLDER, needed_bytes=16 << 20) as stage:
        if text is not None:
            stage.path("synthetic-log.csv").write_text(text, encoding="utf-8")
        doc = write_replay(result, cycles, stage.stage, program, settings,
                           geometric=geometric)
        doc["manifest"] = {"files": stage.manifest()}
        stage.path("summary.json").write_text(json_text(doc), encoding="utf-8")
        written = stage.commit()
    if log.synthetic:
        print_text(SYNTHETIC, style="bold")
    print_text(f"replayed {log.size} rows of {log.source} ({log.skipped} bad rows skipped) "
               f"in {seconds:.1f} s; {doc['flags']['over_rated']} rows over the rated mass "
               f"in {len(doc['overloads'])} overloads", indent=2)
    rows = [[r["item"], f"{r['exponent']}", f"{r['equivalent_range_kN']:.2f}",
             f"{r['largest_kN']:.1f}"] for r in cycles.equivalent_rows]
    print_table(["item", "m", "ΔF_eq kN", "largest kN"], rows)
    files = ", ".join(p.relative_to(out_dir).as_posix() for p in written)
    print_text(f"wrote {out_dir}/: {files}", indent=2)
