"""No option is accepted and then ignored: every option of every command changes some output
(its standard output, its standard error, its exit status or a byte of a file it writes),
or is refused.

:data:`CASES` holds, per command, a small invocation and, per option, what to add to it;
the test first holds :data:`CASES` against the commands themselves, so that a new option
without a case fails here.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import click
import pytest

from railspectrum.cli import cli

pytestmark = pytest.mark.slow

FREE = "rail lift-and-carry, axle free"
SMALL_RUN = ["--no-figures", "--positions", "27", "--slew", "0:90:45"]
TRACK = {"--cant": ["--cant", "150"], "--gradient": ["--gradient", "10"],
         "--cant-base": ["--cant-base", "1435", "--cant", "150"],
         "--max-wheel-load": ["--max-wheel-load", "100"], "--min-reach": ["--min-reach", "3000"],
         "--max-reach": ["--max-reach", "4000"], "--min-height": ["--min-height", "1000"],
         "--max-height": ["--max-height", "1000"], "--slew-min": ["--slew-min", "10"],
         "--slew-max": ["--slew-max", "20"], "--track": ["--track", "TRACKFILE"],
         "--max-rail-stress": ["--max-rail-stress", "60"],
         "--max-rail-seat-load": ["--max-rail-seat-load", "25"],
         "--max-ballast-pressure": ["--max-ballast-pressure", "100"],
         "--hoist-factor": ["--hoist-factor", "1.2"], "--wind-speed": ["--wind-speed", "20"],
         "--wind-direction": ["--wind-direction", "90", "--wind-speed", "20"],
         "--slew-speed": ["--slew-speed", "5"],
         "--slew-acceleration": ["--slew-acceleration", "30"],
         "--travel-deceleration": ["--travel-deceleration", "1"]}

#: command → (base arguments, {option: the arguments that add it}); ``OUT`` is replaced by
#: the output path of the run, ``CAT`` by a tool catalogue, ``TABLE`` by a weight table,
#: ``STUDY`` by a study file, ``CHART`` by a published lift chart.
CASES: dict[str, tuple[list[str], dict[str, list[str]]]] = {
    "run": (["--out", "OUT", *SMALL_RUN], {
        "machine": ["PAPER"], "--out": ["--out", "OUT2"], "--slew": ["--slew", "0:90:30"],
        "--positions": ["--positions", "64"], "--support": ["--support", "linear"],
        "--duty": ["--duty", FREE],
        "--payload": ["--payload", "500"], **TRACK,
        "--no-figures": ["NO-BASE-NO-FIGURES"], "--no-positions": ["--no-positions"],
        "--svg": ["--svg", "REMOVE:--no-figures"], "--field-slew": ["--field-slew", "30",
                                                                     "REMOVE:--no-figures"],
        "--tools": ["--tools", "CAT"], "--class-width": ["--class-width", "20"],
        "--collectives-weighting": ["--collectives-weighting", "area"],
        "--collectives-table": ["--collectives-table", "TABLE"],
        "--collectives-log": ["--collectives-log", "LOG"],
        "--no-check": ["--no-check", "MACHINE:TONNES"], "--quiet": ["--quiet"],
        "--max-memory": ["--max-memory", "1MB"]}),
    "chart": (["--out", "OUT", "--radii", "3000,4500", "--heights", "0,1500"], {
        "machine": ["PAPER"], "--out": ["--out", "OUT2"], "--heights": ["--heights", "0"],
        "--radii": ["--radii", "3000"], "--all-round-step": ["--all-round-step", "30"],
        "--sector": ["--sector", "front:80:100"], "--duty": ["--duty", "paper"], **TRACK,
        "--no-check": ["--no-check", "MACHINE:TONNES"], "--max-memory": ["--max-memory", "1MB"]}),
    "check": ([], {
        "machine": ["PAPER"], "--positions": ["--positions", "27"],
        "--draw": ["--draw", "OUT.png"], **TRACK, "--max-memory": ["--max-memory", "1MB"]}),
    "draw": (["--slew", "30", "--strokes", "1200,1500,2000", "--out", "OUT.png"], {
        "machine": ["PAPER"], "--slew": ["--slew", "60"],
        "--strokes": ["--strokes", "1300,1500,2000"], "--out": ["--out", "OUT.svg"],
        "--support": ["--support", "linear"], "--duty": ["--duty", FREE],
        **{**TRACK, "--slew-min": ["--slew-min", "50"]}}),
    "point": (["--slew", "38", "--strokes", "1200,1500,2000", "--json"], {
        "machine": ["PAPER"], "--slew": ["--slew", "60"],
        "--strokes": ["--strokes", "1300,1500,2000"], "--json": ["REMOVE:--json"],
        "--support": ["--support", "linear"], "--duty": ["--duty", FREE],
        "--payload": ["--payload", "500"],
        **{**TRACK, "--max-reach": ["--max-reach", "2000"],
           "--max-height": ["--max-height", "-2000"], "--slew-min": ["--slew-min", "50"]}}),
    "tools": (["CAT", "--out", "OUT", "--no-figures", "--positions", "27", "--slew", "0:90:45"], {
        "catalogue": ["REPLACE:CAT:CAT2"], "machine": ["REPLACE:CAT:CAT PAPER"],
        "--out": ["--out", "OUT2"], "--example": ["--example"], "--slew": ["--slew", "0:90:30"],
        "--positions": ["--positions", "64"], "--support": ["--support", "linear"],
        "--duty": ["--duty", FREE], **TRACK,
        "--no-figures": ["REMOVE:--no-figures"], "--svg": ["--svg", "REMOVE:--no-figures"],
        "--no-check": ["--no-check", "MACHINE:TONNES"], "--quiet": ["--quiet"],
        "--max-memory": ["--max-memory", "1MB"]}),
    "calibrate": (["default-22t", "CHART", "--free", "platform.com_mm[1]:-1200:-600",
                   "--starts", "0", "--out", "OUT"], {
        "machine": ["REPLACE:default-22t:PAPER"], "chart_file": ["REPLACE:CHART:CHART2"],
        "--free": ["--free", "tool.mass_kg:100:300"], "--out": ["--out", "OUT2"],
        "--rated": ["--rated", "total"], "--duty": ["--duty", FREE],
        "--starts": ["REPLACE:0:1"], "--round": ["--round", "100"],
        "--example": ["--example"]}),
    "replay": (["LOG", "--out", "OUT"], {
        "log_file": ["REPLACE:LOG:LOG2"], "machine": ["REPLACE:LOG:LOG PAPER"],
        "--out": ["--out", "OUT2"], "--duty": ["--duty", FREE],
        "--support": ["--support", "linear"],
        "--skip-bad-rows": ["REPLACE:LOG:BADLOG", "--skip-bad-rows"],
        "--reference-cycles": ["--reference-cycles", "1000"],
        "--track": ["--track", "TRACKFILE"], "--class-width": ["--class-width", "20"],
        "--example": ["REMOVE:LOG", "--example"]}),
    "machines": ([], {"--export": ["--export", "default-22t", "OUT.toml"],
                      "--force": ["--force"]}),
    "keys": ([], {}),
    "study": (["STUDY", "--out", "OUT", "--scheduler", "sync"], {
        "study_file": ["REPLACE:STUDY:STUDY2"], "--out": ["--out", "OUT2"],
        "--scheduler": ["REPLACE:sync:tcp://127.0.0.1"], "--workers": ["--workers", "100000"],
        "--where": ["--where", "largest_wheel_load_kN <= 150"], "--resume": ["--resume"],
        "--batch-size": ["--batch-size", "0"], "--no-report": ["--no-report"],
        "--quiet": ["--quiet"]}),
}


def _options(name: str) -> list[str]:
    command = cli.get_command(click.Context(cli), name)
    assert command is not None
    return [p.opts[0] if p.opts and p.opts[0].startswith("-") else p.name  # type: ignore[misc]
            for p in command.params]


def test_every_option_has_a_case() -> None:
    names = cli.list_commands(click.Context(cli))
    assert sorted(CASES) == sorted(names)
    for name in names:
        assert sorted(CASES[name][1]) == sorted(_options(name)), name


def _files(tmp: Path) -> dict[str, str]:
    return {p.relative_to(tmp).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(tmp.rglob("*")) if p.is_file() and "inputs" not in p.parts}


def _inputs(tmp: Path, run_cli: Any) -> dict[str, str]:
    import re
    from importlib import resources

    folder = tmp / "inputs"
    folder.mkdir()
    cat = folder / "tools.toml"
    assert run_cli(["tools", "--example", "--out", str(cat)])[0] == 0
    cat2 = folder / "tools2.toml"
    cat2.write_text(cat.read_text(encoding="utf-8").replace("rated_payload_kg = ",
                                                            "rated_payload_kg = 1", 1),
                    encoding="utf-8")
    table = folder / "weights.csv"
    table.write_text("slew_from_deg,slew_to_deg,height_from_mm,height_to_mm,weight\n"
                     "0,45,-5000,10000,3\n45,90,-5000,10000,1\n", encoding="utf-8")
    text = (resources.files("railspectrum.machines") / "default-22t.toml").read_text(
        encoding="utf-8")
    text = re.sub(r"(\[undercarriage\][^\[]*?mass_kg = )9000", r"\g<1>9", text, flags=re.S)
    text = re.sub(r"(\[platform\][^\[]*?mass_kg = )7800", r"\g<1>7.8", text, flags=re.S)
    tonnes = folder / "tonnes.toml"
    tonnes.write_text(text, encoding="utf-8")
    study = folder / "study.toml"
    study.write_text('machine = "default-22t"\n[sweep]\nslew = "0:90:45"\npositions = 27\n'
                     '[design]\nkind = "grid"\n[variables]\n"track.cant_mm" = [0, 150]\n',
                     encoding="utf-8")
    study2 = folder / "study2.toml"
    study2.write_text(study.read_text(encoding="utf-8").replace("[0, 150]", "[0, 100]"),
                      encoding="utf-8")
    other = folder / "other.toml"  # another machine: the counterweight 200 kg heavier
    other.write_text(text.replace("mass_kg = 7.8", "mass_kg = 8000", 1).replace(
        "mass_kg = 9 ", "mass_kg = 9000 ", 1), encoding="utf-8")
    chart = folder / "chart.csv"  # a published chart: two cells over the side
    chart.write_text("sector,height_mm,radius_mm,rated_kg\nover the side,0,3000,4160\n"
                     "over the side,0,4500,2300\n", encoding="utf-8")
    chart2 = folder / "chart2.csv"
    chart2.write_text(chart.read_text(encoding="utf-8").replace("2300", "2200"),
                      encoding="utf-8")
    track = folder / "track.toml"  # another track: 49E1 on wider-spaced sleepers
    track.write_text('[track]\nrail = "49E1"\nsleeper_spacing_mm = 650\n'
                     'track_modulus_N_mm2 = 20\nsleeper_bearing_mm = [250, 900]\n',
                     encoding="utf-8")
    log = folder / "log.csv"  # a log with the strokes, three rows
    log.write_text("time_s,load_kg,radius_mm,height_mm,slew_deg,c3_mm,c4_mm,c5_mm\n"
                   "0,500,4000,0,0,1200,1500,2000\n1,1500,4000,0,30,1250,1500,2000\n"
                   "2,0,4000,0,60,1300,1550,2100\n3,800,4000,0,90,1200,1500,2000\n",
                   encoding="utf-8")
    log2 = folder / "log2.csv"
    log2.write_text(log.read_text(encoding="utf-8").replace(",1500,4000", ",1600,4000"),
                    encoding="utf-8")
    bad = folder / "bad.csv"
    bad.write_text(log.read_text(encoding="utf-8") + "4,x,4000,0,0,1200,1500,2000\n",
                   encoding="utf-8")
    return {"LOG": str(log), "LOG2": str(log2), "BADLOG": str(bad), "TRACKFILE": str(track),
            "CHART": str(chart), "CHART2": str(chart2),
            "PAPER": str(other), "CAT": str(cat), "CAT2": str(cat2), "TABLE": str(table),
            "TONNES": str(tonnes), "STUDY": str(study), "STUDY2": str(study2)}


#: Every command with the machine-file options gets one of them at its default value in
#: both invocations, so that the label of a machine changed on the command line ("(with
#: command-line options)") is in both and only what the option does tells them apart.
LABEL_ONLY = ["--cant-base", "1500"]


def _args(command: str, base: list[str], extra: list[str], tmp: Path,
          inputs: dict[str, str]) -> list[str]:
    args = list(base)
    if "--cant-base" in CASES[command][1]:
        args = [*args, *LABEL_ONLY]
    machine: str | None = None
    added: list[str] = []
    for item in extra:
        if item.startswith("REMOVE:"):
            args.remove(item.split(":", 1)[1])
        elif item.startswith("REPLACE:"):
            _, old, new = item.split(":", 2)
            at = args.index(old)
            args[at:at + 1] = new.split(" ")
        elif item.startswith("MACHINE:"):
            machine = item.split(":", 1)[1]
        elif item == "NO-BASE-NO-FIGURES":
            continue
        else:
            added.append(item)
    if machine is not None:
        args = ([machine] if command != "tools" else [args[0], machine]) + \
            (args if command != "tools" else args[1:])
    full = [command, *args, *added]

    def swap(a: str) -> str:
        for key, value in inputs.items():
            if a == key:
                return value
        if a.startswith("OUT"):
            return str(tmp / "out" / a)
        return a
    return [swap(a) for a in full]


def _outcome(run_cli: Any, args: list[str], tmp: Path) -> tuple[Any, ...]:
    out = tmp / "out"
    if out.exists():
        import shutil

        shutil.rmtree(out)
    out.mkdir()
    code, stdout, err = run_cli(args)
    text = stdout.replace(str(tmp), "TMP")
    return code, text, err.replace(str(tmp), "TMP"), _files(out)


@pytest.mark.parametrize("command", sorted(CASES))
def test_every_option_changes_an_output_or_is_refused(command: str, tmp_path: Path,
                                                      run_cli: Any) -> None:
    inputs = _inputs(tmp_path, run_cli)
    base, cases = CASES[command]
    ignored = []
    for option, extra in cases.items():
        if all(e.startswith("REMOVE:") for e in extra) and extra:  # the base holds it
            before = _outcome(run_cli, _args(command, base, extra, tmp_path, inputs), tmp_path)
            after = _outcome(run_cli, _args(command, base, [], tmp_path, inputs), tmp_path)
        elif extra == ["NO-BASE-NO-FIGURES"]:  # the base holds it: against the base without it
            before = _outcome(run_cli, _args(command, [a for a in base if a != "--no-figures"],
                                             [], tmp_path, inputs), tmp_path)
            after = _outcome(run_cli, _args(command, base, [], tmp_path, inputs), tmp_path)
        else:
            # The same invocation with and without the option itself (what the case
            # removes, replaces or which machine it uses, in both).
            setup = [e for e in extra if e.startswith(("REMOVE:", "MACHINE:"))]
            before = _outcome(run_cli, _args(command, base, setup, tmp_path, inputs),
                              tmp_path)
            after = _outcome(run_cli, _args(command, base, extra, tmp_path, inputs), tmp_path)
        if after == before:
            ignored.append(option)
    assert ignored == [], f"{command}: accepted and ignored: {ignored}"
