"""Inputs that cannot hurt (issue 9): size caps before allocation, finite and plausible
numbers, machine files that are files, the Python API's arguments checked by name.

Each finding of the issue has its test here, with the exact message and exit status.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from railspectrum import cli
from railspectrum.cli.common import memory_limit, physical_memory_bytes
from railspectrum.engine import evaluate_point
from railspectrum.errors import ExitStatus, InputError, MachineFileError
from railspectrum.io.files import format_bytes
from railspectrum.machine import load_machine, validate_machine
from railspectrum.sweep import SweepSettings, per_cylinder, run_sweep, sweep_memory_bytes
from railspectrum.tools import CatalogueTool, evaluate_tool, tool_machine

DEFAULT_TEXT = (resources.files("railspectrum.machines") / "default-22t.toml").read_text(
    encoding="utf-8")


def run_cli(capsys: pytest.CaptureFixture[str], args: list[str]) -> tuple[int, str, str]:
    code = cli.main(args)
    out, err = capsys.readouterr()
    return code, out, err


def refused(capsys: pytest.CaptureFixture[str], args: list[str], line: str,
            status: int = ExitStatus.BAD_INPUT) -> None:
    code, _, err = run_cli(capsys, args)
    assert code == status
    assert err.splitlines() == [f"railspectrum: error: {line}"]


def edited(old: str, new: str) -> str:
    assert old in DEFAULT_TEXT, old
    return DEFAULT_TEXT.replace(old, new, 1)


# --------------------------------------------------------------------------------------
# Size caps, before anything is allocated


@pytest.mark.parametrize(("args", "line"), [
    (["run", "--slew", "0", "--positions", "1000000000", "--max-memory", "1GiB"],
     "this sweep (1 slew angle × 1,000,000,000 grid positions, 1,000 strokes per cylinder, with "
     "the pictures) needs about 1.2 TiB of memory, more than the limit of 1.0 GiB "
     "(--max-memory): give fewer --positions or slew angles (--slew), or --no-figures"),
    (["run", "--positions", "1000000", "--no-figures", "--max-memory", "1GiB"],
     "this sweep (46 slew angles × 1,000,000 grid positions, 100 strokes per cylinder) needs "
     "about 1.3 GiB of memory, more than the limit of 1.0 GiB (--max-memory): give fewer "
     "--positions or slew angles (--slew)"),
    (["run", "--slew", "0", "--positions", "99999999999999999999", "--max-memory", "500MB"],
     "this sweep (1 slew angle × 100,000,010,754,112,419,469 grid positions, 4,641,589 strokes per "
     "cylinder, with the pictures) needs about 1.3e+23 B of memory, more than the limit of "
     "477 MiB (--max-memory): give fewer --positions or slew angles (--slew), or "
     "--no-figures"),
    (["run", "--slew", "0", "--positions", "9" * 400, "--max-memory", "4G"],
     "this sweep (1 slew angle × a 401-digit number of grid positions, a 134-digit number of "
     "strokes per cylinder, with the pictures) needs about 10^403 B of memory, more than the "
     "limit of 4.0 GiB (--max-memory): give fewer --positions or slew angles (--slew), or "
     "--no-figures"),
    (["chart", "--heights", "0:9999:1", "--radii", "0:9999:1", "--max-memory", "4GiB"],
     "this chart (10,000 heights × 10,000 radii, and 28 radii for the curves; all round by 2°; "
     "4 duties) needs about 154 TiB of memory, more than the limit of 4.0 GiB (--max-memory): "
     "give fewer --heights or --radii, a larger --all-round-step, or one --duty"),
    (["check", "--positions", "1000000000", "--max-memory", "4GiB"],
     "checking 1,000,000,000 grid positions (1,000 strokes per cylinder) needs about 24.6 TiB of "
     "memory, more than the limit of 4.0 GiB (--max-memory): give fewer --positions"),
], ids=["sweep", "no-figures", "huge-positions", "400-digit-positions", "chart", "check"])
def test_too_large_is_refused_up_front(args: list[str], line: str, tmp_path: Path,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    start = time.monotonic()
    refused(capsys, [*args, *(["--out", str(tmp_path / "o")] if args[0] != "check" else [])],
            line)
    assert time.monotonic() - start < 5.0  # nothing was computed
    assert list(tmp_path.iterdir()) == []


def test_the_default_limit_is_half_the_memory(capsys: pytest.CaptureFixture[str],
                                              tmp_path: Path) -> None:
    total = physical_memory_bytes()
    assert total is not None and total > 0
    limit, text = memory_limit(None)
    assert limit == total // 2
    assert text == (f"the limit of {format_bytes(limit)} (half of the {format_bytes(total)} "
                    f"this computer has; --max-memory changes it)")
    refused(capsys, ["run", "--slew", "0", "--positions", "1000000000", "--out",
                     str(tmp_path / "o")],
            f"this sweep (1 slew angle × 1,000,000,000 grid positions, 1,000 strokes per cylinder, "
            f"with the pictures) needs about 1.2 TiB of memory, more than {text}: give fewer "
            f"--positions or slew angles (--slew), or --no-figures")


@pytest.mark.parametrize("value", ["abc", "0", "-1", "1e400GiB", "4XB", ""])
def test_max_memory_is_a_size(value: str, capsys: pytest.CaptureFixture[str]) -> None:
    refused(capsys, ["run", "--max-memory", value],
            f"--max-memory: must be a size such as 4GiB, 500MB or 2G, got {value!r}")


@pytest.mark.parametrize(("text", "size"), [("4GiB", 4 << 30), ("500MB", 500_000_000),
                                            ("2G", 2 << 30), ("1.5 KiB", 1536),
                                            ("1000000", 1_000_000), ("3t", 3 << 40)])
def test_max_memory_units(text: str, size: int) -> None:
    from railspectrum.cli.params import BYTE_SIZE

    assert BYTE_SIZE.convert(text, None, None) == size


def test_the_estimates_are_upper_bounds_of_the_measured_peaks() -> None:
    """The measured peaks of the README's table (total memory, bytes) lie below them."""
    measured = {(46, 17, False): 266e6, (200, 17, False): 461e6, (46, 40, False): 491e6,
                (1, 100, False): 928e6, (3, 130, False): 2270e6, (46, 17, True): 378e6,
                (1, 100, True): 1463e6}
    for (slews, n, figures), peak in measured.items():
        estimate = sweep_memory_bytes(slews, n, figures=figures)
        assert peak <= estimate <= 1.7 * peak, (slews, n, figures, estimate / peak)


@pytest.mark.parametrize(("positions", "n"), [(1, 1), (7, 2), (729, 9), (4913, 17),
                                              (5000, 17), (2**53 + 1, 208064),
                                              (99999999999999999999, 4641589)])
def test_positions_of_any_size(positions: int, n: int) -> None:
    assert per_cylinder(positions) == n
    huge = per_cylinder(int("9" * 400))  # no OverflowError: the cube root in integers
    assert (2 * huge - 1) ** 3 <= 8 * int("9" * 400) < (2 * huge + 1) ** 3


@pytest.mark.parametrize(("args", "line"), [
    pytest.param(["run", "--slew", "0:" + "9" * 400 + ":1"],
                 f"--slew '0:{'9' * 400}:1': {'9' * 400} is not a finite number", id="stop"),
    pytest.param(["run", "--slew", "9" * 400],
                 f"--slew '{'9' * 400}': {'9' * 400} is not a finite number", id="angle"),
    (["chart", "--heights", "0:1e400:1"], "--heights '0:1e400:1': 1e400 is not a finite number"),
    (["run", "--payload", "1e300"], "--payload: must be at most 1e+06 kg (1000 t), got 1e+300"),
])
def test_huge_numbers_in_options(args: list[str], line: str,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    refused(capsys, args, line)


def test_a_range_of_too_many_values_is_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    code, _, err = run_cli(capsys, ["chart", "--radii", "0:max:1e-300"])
    assert code == 2
    # The cap, not the ~300 digits of the count (issue 9).
    assert err.splitlines() == ["railspectrum: error: --radii '0:max:1e-300' has too many "
                                "values (more than 10000)"]


def test_a_payload_permitted_nowhere_says_so(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = run_cli(capsys, ["run", "--out", str(tmp_path / "o"), "--slew", "0",
                                      "--positions", "125", "--no-figures", "--payload",
                                      "900000"])
    assert code == 0, err
    assert "largest wheel load none: the payload 900,000 kg is permitted nowhere in the " \
        "working space" in " ".join(out.split())


# --------------------------------------------------------------------------------------
# Machine files: regular files of bounded size, bounded nesting, at most 20 problems


def test_a_fifo_is_refused_without_blocking(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    fifo = tmp_path / "m.toml"
    os.mkfifo(fifo)
    refused(capsys, ["check", str(fifo)], f"{fifo}: is a named pipe (FIFO), not a machine "
                                          f"file (only regular files are read)")


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero")
def test_a_device_is_refused_without_reading(capsys: pytest.CaptureFixture[str]) -> None:
    refused(capsys, ["check", "/dev/zero"], "/dev/zero: is a device, not a machine file (only "
                                            "regular files are read)")


def test_a_large_file_is_refused(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "m.toml"
    path.write_text(DEFAULT_TEXT + "".join(f"k{i} = {i}\n" for i in range(200_000)),
                    encoding="utf-8")
    size = path.stat().st_size
    refused(capsys, ["check", str(path)], f"{path}: is too large for a machine file: {size} "
                                          f"bytes, at most 1048576 (1 MiB; the default "
                                          f"machine's file has 6 kB)")


def test_at_most_twenty_problems_are_listed(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "m.toml"
    path.write_text(DEFAULT_TEXT + "".join(f"k{i} = {i}\n" for i in range(30)),
                    encoding="utf-8")
    code, _, err = run_cli(capsys, ["check", str(path)])
    assert code == 2
    lines = err.splitlines()
    assert len(lines) == 21
    assert lines[0] == (f"railspectrum: error: {path}: working_field.k0: unknown key (a typo? "
                        f"railspectrum keys lists the keys)")
    assert lines[-1] == f"railspectrum: error: {path}: and 10 more problems"


@pytest.mark.parametrize(("text", "line"), [
    ("name = " + "[" * 100_000 + "]" * 100_000 + "\n",
     "is nested too deeply (a machine file nests tables and lists at most 8 deep)"),
    ("name." + ".".join(["a"] * 100_000) + " = 1\n",
     "line 1: a key of more than 32 dotted parts; a machine file nests tables at most 8 deep"),
    ("[" + ".".join(["a"] * 100_000) + "]\n",
     "line 1: a key of more than 32 dotted parts; a machine file nests tables at most 8 deep"),
    ("name = " + "{a = " * 10 + "1" + "}" * 10 + "\n",
     "name.a.a.a.a.a.a.a.a: nested too deeply (a machine file nests tables and lists at most "
     "8 deep)"),
], ids=["arrays", "dotted-key", "table-header", "inline-tables"])
def test_deep_nesting_is_refused_at_once(text: str, line: str, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "m.toml"
    path.write_text(text, encoding="utf-8")
    start = time.monotonic()
    refused(capsys, ["check", str(path)], f"{path}: {line}")
    assert time.monotonic() - start < 5.0


def test_a_byte_order_mark_is_accepted(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    path.write_bytes(b"\xef\xbb\xbf" + DEFAULT_TEXT.encode("utf-8"))
    m = load_machine(path)
    assert m.model_dump() == load_machine().model_dump()
    assert m.sha256 != load_machine().sha256  # of the file's own bytes


# --------------------------------------------------------------------------------------
# Plausible values


@pytest.mark.parametrize(("old", "new", "line"), [
    ("length_mm = 1630", "length_mm = 1e300",
     "links[1].length_mm: 1e+300 mm is outside the plausible range 1…100,000 mm"),
    ("length_mm = 1630", "length_mm = 1e-300",
     "links[1].length_mm: 1e-300 mm is outside the plausible range 1…100,000 mm"),
    ("mass_kg = 9000", "mass_kg = 1e300",
     "undercarriage.mass_kg: 1e+300 kg is outside the plausible range 0…1,000,000 kg"),
    ("count = 2", "count = 99999999999999999999",
     "cylinders[1].count: 99999999999999999999 cylinders is outside the plausible range "
     "1…16 cylinders"),
    pytest.param("count = 2", "count = " + "9" * 400,
                 "cylinders[1].count: 999999… (400 digits) cylinders is outside the plausible "
                 "range 1…16 cylinders", id="400-digit-count"),
    ("bore_mm = 100", "bore_mm = 1e300",
     "cylinders[1].bore_mm: 1e+300 mm is outside the plausible range 1…2,000 mm"),
    ("supply_pressure_mpa = 33", "supply_pressure_mpa = 1e300",
     "cylinders[1].supply_pressure_mpa: 1e+300 MPa is outside the plausible range 0…10,000 "
     "MPa"),
    ("rod_pin_mm = [950, -150]", "rod_pin_mm = [0.5, 0]",
     "cylinders[1].rod_pin_mm: C3: the pin lies within 1 mm of the joint axis, so the "
     "cylinder has no lever arm"),
    ("com_mm = [0, 600, 0]", "com_mm = [0, 6e9, 0]",
     "undercarriage.com_mm[2]: 6,000,000,000 mm is outside the plausible range "
     "-100,000…100,000 mm"),
    ('name = "hook"', 'name = "hook\\u0007"',
     "tool.name: holds a control character (U+0007, character 5); a name is one line of "
     "printable text"),
    ('name = "upper boom"', 'name = "upper\\tboom"',
     "links[2].name: holds a control character (U+0009, character 6); a name is one line of "
     "printable text"),
    ('name = "rail static, axle locked"', 'name = "rail\\u2028static"',
     "duties[2].name: holds a control character (U+2028, character 5); a name is one line of "
     "printable text"),
    ('name = "arm"', 'name = "' + "a" * 2000 + '"',
     "links[3].name: a name of 2,000 characters; at most 200"),
])
def test_implausible_values_are_named(old: str, new: str, line: str, tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "m.toml"
    path.write_text(edited(old, new), encoding="utf-8")
    refused(capsys, ["run", str(path), "--out", str(tmp_path / "o")], f"{path}: {line}")


@pytest.mark.parametrize(("option", "value", "line"), [
    ("--max-height", "1e300", "--max-height (working_field.max_height_mm): 1e+300 mm is "
                              "outside the plausible range -100,000…100,000 mm"),
    ("--max-wheel-load", "1e300", "--max-wheel-load (track.max_wheel_load_kN): 1e+300 kN is "
                                  "outside the plausible range 0…100,000 kN"),
])
def test_implausible_options_are_named(option: str, value: str, line: str,
                                       capsys: pytest.CaptureFixture[str]) -> None:
    refused(capsys, ["check", option, value],
            f"built-in:default-22t (with command-line options): {line}")


def test_a_machine_that_weighs_nothing(tmp_path: Path) -> None:
    raw = tomllib.loads(DEFAULT_TEXT)
    for section in ("undercarriage", "platform", "tool"):
        raw[section]["mass_kg"] = 0.0
    for part in (*raw["links"], *raw["cylinders"]):
        part["mass_kg"] = 0.0
    with pytest.raises(MachineFileError) as info:
        validate_machine(raw, "m.toml")
    assert info.value.lines() == ["m.toml: undercarriage.mass_kg: the machine's masses add up "
                                  "to 0 kg; a machine that weighs nothing cannot stand on the "
                                  "rails"]


def test_values_in_messages_are_short() -> None:
    raw = tomllib.loads(DEFAULT_TEXT)
    raw["name"] = ["x" * 10_000, "y"]
    raw["tool"]["name"] = "z" * 10_000
    raw["tool"]["mass_kg"] = "w" * 10_000
    with pytest.raises(MachineFileError) as info:
        validate_machine(raw, "m.toml")
    assert info.value.lines() == [
        "m.toml: name: must be text, got a list of 2 values",
        f"m.toml: tool.mass_kg: must be a number, got '{'w' * 58}…"]


# --------------------------------------------------------------------------------------
# The Python API checks its arguments, by name


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"slew_deg": "0:90:2"}, "SweepSettings: slew_deg must be a sequence of angles in degrees "
                             "(text is read by railspectrum.sweep.parse_slew), got '0:90:2'"),
    ({"slew_deg": (0.0, math.nan, 90.0)}, "SweepSettings: slew_deg must be a finite angle in "
                                          "degrees, got nan"),
    ({"slew_deg": (0.0, "45", 90.0)}, "SweepSettings: slew_deg must be a finite angle in "
                                      "degrees, got '45'"),
    ({"slew_deg": (0, math.inf)}, "SweepSettings: slew_deg must be a finite angle in degrees, "
                                  "got inf"),
    ({"slew_deg": ()}, "SweepSettings: slew_deg: at least one slew angle is needed"),
    ({"per_cylinder": 2.5}, "SweepSettings: per_cylinder must be a whole number ≥ 1, got 2.5"),
    ({"per_cylinder": math.nan}, "SweepSettings: per_cylinder must be a whole number ≥ 1, got "
                                 "nan"),
    ({"per_cylinder": "17"}, "SweepSettings: per_cylinder must be a whole number ≥ 1, got '17'"),
    ({"per_cylinder": True}, "SweepSettings: per_cylinder must be a whole number ≥ 1, got True"),
    ({"per_cylinder": 0}, "SweepSettings: per_cylinder must be a whole number ≥ 1, got 0"),
    ({"support": "elastic"}, "SweepSettings: support must be one of no-tension, linear, got "
                             "'elastic'"),
    ({"payload_kg": -1.0}, "SweepSettings: payload_kg must be a finite number from 0 to "
                           "1e+06 kg, got -1"),
    ({"payload_kg": math.nan}, "SweepSettings: payload_kg must be a finite number from 0 to "
                               "1e+06 kg, got nan"),
    ({"payload_kg": "heavy"}, "SweepSettings: payload_kg must be a finite number from 0 to "
                              "1e+06 kg, got 'heavy'"),
])
def test_sweep_settings_name_the_argument(kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(InputError) as info:
        SweepSettings(**kwargs)
    assert str(info.value) == message


def test_sweep_settings_keep_floats() -> None:
    s = SweepSettings(slew_deg=[0, np.float32(45.0), 90], per_cylinder=np.int64(5))
    assert s.slew_deg == (0.0, 45.0, 90.0) and type(s.per_cylinder) is int


def _half_gauge(value: float) -> Any:
    """The default machine copied to another half gauge without validation."""
    m = load_machine()
    return m.model_copy(update={"track": m.track.model_copy(update={"half_gauge_mm": value})})


NEGATIVE_GAUGE = ("machine is not a valid machine: track.half_gauge_mm: must be > 0, got -500")


@pytest.mark.parametrize(("call", "message"), [
    (lambda m: evaluate_point(m, "45", (1200.0, 1500.0, 2000.0)),
     "slew_deg: must be a finite angle in degrees, got '45'"),
    (lambda m: evaluate_point(m, None, (1200.0, 1500.0, 2000.0)),
     "slew_deg: must be a finite angle in degrees, got None"),
    (lambda m: evaluate_point(m, 45.0, ("a", 1500.0, 2000.0)),
     "strokes_mm: give three lengths (C3, C4, C5) in mm, got ('a', 1500.0, 2000.0)"),
    (lambda m: evaluate_point(m, 45.0, (1200.0, 1500.0, 2000.0), payload_kg="500"),
     "payload_kg: must be a finite number ≥ 0 kg, got '500'"),
    (lambda m: evaluate_point(_half_gauge(-500.0), 45.0, (1200.0, 1500.0, 2000.0)),
     f"evaluate_point: {NEGATIVE_GAUGE}"),
    (lambda m: run_sweep(_half_gauge(-500.0), SweepSettings((0.0,), 3)),
     f"run_sweep: {NEGATIVE_GAUGE}"),
    (lambda m: load_machine("a\x00b"),
     "load_machine: machine must be a path or the name of a built-in machine, got 'a\\x00b', "
     "which holds a NUL character (no file name can)"),
    (lambda m: evaluate_tool(m, "hook"),
     "evaluate_tool: tool must be a CatalogueTool (a catalogue's tools[k], "
     "railspectrum.tools.load_catalogue), got str"),
    (lambda m: evaluate_tool(m, CatalogueTool(name="g", mass_kg=1.0, load_offset_mm=0.0,
                                              rated_payload_kg=1.0), "fast"),
     "evaluate_tool: settings must be a SweepSettings or None, got str"),
    (lambda m: tool_machine(m, CatalogueTool(name="g", mass_kg=1.0, load_offset_mm=0.0,
                                             rated_payload_kg=1.0).model_copy(
                                                 update={"mass_kg": -5.0})),
     "tool_machine: tool: tools[1].mass_kg: must be ≥ 0, got -5"),
])
def test_the_python_api_names_the_bad_argument(call: Any, message: str) -> None:
    """A misuse of a public function is an InputError naming the argument, never a bare
    TypeError or ValueError; a machine or tool copied past validation is validated where it
    is used."""
    with pytest.raises(InputError) as info:
        call(load_machine())
    assert str(info.value) == message


def test_run_sweep_wants_a_machine() -> None:
    with pytest.raises(InputError) as info:
        run_sweep(None)  # type: ignore[arg-type]
    assert str(info.value) == ("run_sweep: machine must be a Machine (from "
                               "railspectrum.load_machine), got NoneType")
    with pytest.raises(InputError) as info:
        run_sweep(load_machine(), {"per_cylinder": 5})  # type: ignore[arg-type]
    assert str(info.value) == "run_sweep: settings must be a SweepSettings, got dict"


def test_evaluate_point_wants_a_machine() -> None:
    with pytest.raises(InputError) as info:
        evaluate_point(None, 0.0, [1200, 1500, 2000])  # type: ignore[arg-type]
    assert str(info.value) == ("evaluate_point: machine must be a Machine (from "
                               "railspectrum.load_machine), got NoneType")


def test_load_machine_wants_a_path_or_a_name() -> None:
    with pytest.raises(InputError) as info:
        load_machine(123)  # type: ignore[arg-type]
    assert str(info.value) == ("load_machine: machine must be a path or the name of a built-in "
                               "machine, got int")


# --------------------------------------------------------------------------------------
# No RuntimeWarning: the whole suite runs with them as errors (pyproject.toml)


def test_runtime_warnings_are_errors_in_the_tests() -> None:
    with pytest.raises(RuntimeWarning):
        np.log(np.zeros(1))


def _python(code: str) -> subprocess.CompletedProcess[str]:
    """``python -c CODE`` with this railspectrum first on the path: its output, as text."""
    env = {**os.environ, "PYTHONPATH": str(Path(cli.__file__).parent.parent.parent)}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                          text=True, check=False, timeout=60)


def test_a_lost_interrupt_is_raised_again() -> None:
    """An interrupt Python cannot raise where it arrives (a weak-reference callback) is not
    printed as "Exception ignored", but raised again a moment later."""
    code = (
        "import os, signal, sys, time, weakref\n"
        "from railspectrum import process as signals\n"
        "signals.install()\n"
        "class A: pass\n"
        "a = A()\n"
        "r = weakref.ref(a, lambda ref: os.kill(os.getpid(), signal.SIGTERM))\n"
        "try:\n"
        "    del a\n"
        "    for _ in range(100000):\n"
        "        time.sleep(0.001)\n"
        "    print('lost')\n"
        "except signals.Interrupted as exc:\n"
        "    print('raised', exc.signum)\n")
    proc = _python(code)
    assert (proc.stdout, proc.stderr) == (f"raised {int(signal.SIGTERM)}\n", "")


_HELD_WHILE_ANOTHER_THREAD_TAKES_IT = """
import os, signal, sys, threading, time
from railspectrum import process as signals
from railspectrum.process import signals_held
signals.install()
signal.signal(signal.SIGALRM, signals._again)  # as after a lost interrupt
# A thread that does not block the signals (numpy's BLAS, Arrow's pool and jemalloc start
# such threads): while this thread holds them, the system delivers them to it.
threading.Thread(target=time.sleep, args=(30,), daemon=True).start()
try:
    with signals_held():
        os.kill(os.getpid(), signal.{sig})
        deadline = time.monotonic() + 0.3
        while time.monotonic() < deadline:  # bytecode: where a handler would run
            pass
        print("held to the end of the block")
    print("lost")
except signals.Interrupted as exc:
    print("raised", exc.signum)
"""


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM", "SIGALRM"])
def test_held_signals_wait_for_the_block_whichever_thread_takes_them(sig: str) -> None:
    """A process-directed signal goes to any thread that does not block it, and Python
    then runs its handler in the main thread, held or not: ``signals_held`` defers the
    handler itself to the end of the block (the swap of a run's folder is never cut in
    two), where the interrupt is raised. SIGALRM is the command line's retry of a lost
    interrupt (installed as after a lost one; nothing was received, so it raises nothing)."""
    code = _HELD_WHILE_ANOTHER_THREAD_TAKES_IT.replace("{sig}", sig)
    proc = _python(code)
    raised = "lost\n" if sig == "SIGALRM" else f"raised {int(getattr(signal, sig))}\n"
    assert (proc.stdout, proc.stderr) == ("held to the end of the block\n" + raised, "")


def test_a_child_forked_while_held_has_the_handlers_of_before() -> None:
    """A worker forked inside ``signals_held`` (the figure workers, the lift charts' child)
    gets the Python handlers of before the block, not the block's note-taker: a forked
    worker that gets SIGTERM must end (the command line's handler), not note it."""
    code = (
        "import os, signal, sys\n"
        "from railspectrum.process import signals_held\n"
        "def mine(signum, frame): pass\n"
        "signal.signal(signal.SIGTERM, mine)\n"
        "with signals_held():\n"
        "    inside = signal.getsignal(signal.SIGTERM) is not mine\n"
        "    pid = os.fork()\n"
        "    if pid == 0:\n"
        "        os._exit(0 if signal.getsignal(signal.SIGTERM) is mine else 3)\n"
        "    _, status = os.waitpid(pid, 0)\n"
        "after = signal.getsignal(signal.SIGTERM) is mine\n"
        "print(inside, os.waitstatus_to_exitcode(status), after)\n")
    proc = _python(code)
    assert (proc.stdout, proc.stderr) == ("True 0 True\n", "")


def test_after_an_interrupt_the_debris_is_not_reported() -> None:
    """An object whose construction an interrupt cut short fails in its finalizer (seen:
    pyparsing's ``Forward.__del__``, Ctrl-C while Fig. 8 built its mathtext parser): once
    a signal was received that is not reported ("Exception ignored in …" and a traceback
    on a Ctrl-C). Before any signal it is, as Python does."""
    code = (
        "import gc, os, signal, sys\n"
        "from railspectrum import process as signals\n"
        "signals.install()\n"
        "class Before:\n"
        "    def __del__(self):\n"
        "        self.expr\n"
        "class After(Before): pass\n"
        "Before()\n"
        "gc.collect()\n"
        "try:\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    signal.pause()\n"
        "except signals.Interrupted:\n"
        "    pass\n"
        "After()\n"
        "gc.collect()\n"
        "print('done')\n")
    proc = _python(code)
    assert proc.stdout == "done\n"
    # One report: Before's, from before the signal (After's finalizer is Before's too).
    assert proc.stderr.count("Exception ignored") == 1 and "Before.__del__" in proc.stderr


def test_held_signals_under_a_stream_of_them() -> None:
    """Holds entered and left while SIGTERMs keep coming (another process sends 300, 2 ms
    apart, and a thread of this one can take them): after every hold the handler is this
    process's own again, none is lost for good (each is handled, or merged with the next as
    the system merges a pending signal), and nothing of the holds is left over."""
    code = (
        "import os, signal, subprocess, sys, threading, time\n"
        "from railspectrum import process\n"
        "got = []\n"
        "def mine(signum, frame): got.append(signum)\n"
        "signal.signal(signal.SIGTERM, mine)\n"
        "threading.Thread(target=time.sleep, args=(60,), daemon=True).start()\n"
        "sender = subprocess.Popen([sys.executable, '-c', 'import os, signal, time\\n'\n"
        "    f'for _ in range(300):\\n    os.kill({os.getpid()}, signal.SIGTERM); '\n"
        "    'time.sleep(0.002)'])\n"
        "holds = 0\n"
        "while sender.poll() is None:\n"
        "    with process.signals_held():\n"
        "        sum(range(200))\n"
        "    holds += 1\n"
        "    assert signal.getsignal(signal.SIGTERM) is mine\n"
        "time.sleep(0.2)\n"
        "state = process.STATE\n"
        "print(holds > 0, 0 < len(got) <= 300, state.held_handlers, state.held_received,\n"
        "      state.held_depth)\n")
    proc = _python(code)
    assert (proc.stdout, proc.stderr) == ("True True {} [] 0\n", "")
