"""What the commands share: the consoles, the common arguments and options, the machine,
the memory limit, and how they print.

:func:`load` reads the machine (``MACHINE``) and applies the override options
(:data:`OVERRIDES`: ``--cant``, ``--max-height``, …), so that an impossible value is
reported with its option's name; :func:`check_strokes` checks ``--strokes`` against the
machine's cylinders; :func:`check_memory` refuses, before anything is allocated, work
whose estimated memory exceeds the limit (:func:`memory_limit`: ``--max-memory``, or
:data:`DEFAULT_MEMORY_FRACTION` of the memory this computer, or its container, has).

What the commands print is laid out by :func:`print_text`, :func:`print_items` and
:func:`print_table`: on a terminal, lines are broken to its width between phrases (after
``", "``, ``"; "``, ``": "``), never inside one unless a phrase alone is wider; piped or
redirected, every line and every item stays whole on one line. No line ends in spaces.
Numbers are written by :func:`railspectrum.readable.num` (``13,635 kg``, never ``-0.0``).
"""

from __future__ import annotations

import re
import textwrap
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar, cast

import click

from railspectrum.cli.params import BYTE_SIZE, NUMBER, SLEW_RANGE, OutPath
from railspectrum.errors import CheckFailed, InputError, MachineFileError
from railspectrum.field import DEFAULT_POSITIONS
from railspectrum.io.files import format_bytes
from railspectrum.machine import (
    CYLINDER_NAMES,
    Duty,
    Machine,
    load_machine,
    with_overrides,
    with_track_file,
)
from railspectrum.memory import DEFAULT_MEMORY_FRACTION, memory_limit, physical_memory_bytes
from railspectrum.render.words import factor_words
from railspectrum.support import DEFAULT_SUPPORT_MODEL, SUPPORT_MODELS

if TYPE_CHECKING:
    from rich.console import Console

__all__ = [
    "DEFAULT_MEMORY_FRACTION",
    "DUTY_OPT",
    "MACHINE_ARG",
    "MAX_MEMORY_OPT",
    "OUT_OPT",
    "OVERRIDES",
    "POSITIONS_OPT",
    "QUIET_OPT",
    "SLEW_OPT",
    "SUPPORT_OPT",
    "SVG_OPT",
    "check_duty",
    "check_memory",
    "check_strokes",
    "check_svg",
    "console",
    "duty_words",
    "err_console",
    "load",
    "memory_limit",
    "out_option",
    "overrides_options",
    "physical_memory_bytes",
    "print_items",
    "print_table",
    "print_text",
    "rich_console",
    "say_warnings",
    "unbroken",
    "wrap_phrases",
]

F = TypeVar("F", bound=Callable[..., Any])


def _console(stderr: bool = False) -> Console:
    """A console of standard output (error): rich's own on a terminal; else one that never
    wraps (``soft_wrap``), so that a piped line stays one line."""
    from rich.console import Console

    c = Console(stderr=stderr, highlight=False)
    return c if c.is_terminal else Console(stderr=stderr, highlight=False, width=120,
                                           soft_wrap=True)


class _LazyConsole:
    """A rich console made on first use: importing rich costs a run that prints nothing
    (``--quiet``) tens of milliseconds. Any attribute is the console's."""

    def __init__(self, stderr: bool) -> None:
        self._stderr = stderr
        self._console: Console | None = None

    def real(self) -> Console:
        """The console itself (made now if not yet)."""
        if self._console is None:
            self._console = _console(self._stderr)
        return self._console

    def __getattr__(self, name: str) -> Any:
        return getattr(self.real(), name)


def rich_console(c: Console) -> Console:
    """The rich console behind :data:`console` or :data:`err_console` (for rich objects that
    take one, such as a progress bar), or ``c`` itself if it is one."""
    return c.real() if isinstance(c, _LazyConsole) else c


#: Standard output and standard error (made on first use).
console = cast("Console", _LazyConsole(stderr=False))
err_console = cast("Console", _LazyConsole(stderr=True))

def duty_words(duty: Duty | Mapping[str, Any]) -> str:
    """A duty's axle and factors in words: ``"axle locked, k_s 1.333, k_h 1.149"``
    (:func:`railspectrum.render.chart.factor_words`); ``duty`` as for that function."""
    axle = duty["axle"] if isinstance(duty, Mapping) else duty.axle
    return f"axle {axle}, {factor_words(duty)}"


#: Where a line may break: after these, before the next phrase.
_PHRASE_END = re.compile(r"(?<=[,;:]) +|  +")
#: A space that :func:`wrap_phrases` never breaks at (printed as a space).
KEEP = "\u00a0"
#: A number and its unit stay on one line.
_NUMBER_UNIT = re.compile(r"(?<=\d) (?=(?:kg|mm|kNm|kN|MPa|m|s)\b|[%‰°])")


def unbroken(text: str) -> str:
    """``text`` never broken across lines by :func:`wrap_phrases` (a machine's name)."""
    return text.replace(" ", KEEP)
#: Narrowest a wrapped column is made, characters (a narrower terminal is let wrap it).
MIN_COLUMN = 24


def wrap_phrases(text: str, width: int | None) -> list[str]:
    """``text`` in lines of at most ``width`` cells, broken between phrases.

    A phrase ends after ``", "``, ``"; "`` or ``": "`` (a thousands comma, ``13,635``, has
    no space after it and is no end). Whole phrases fill each line; a phrase wider than
    ``width`` alone is broken between words. ``width`` None: one line. No line begins or
    ends with a space. A number and its unit (``100.0 %``, ``1,212 kg``) and the text of
    :func:`unbroken` stay together.
    """
    text = _NUMBER_UNIT.sub(KEEP, text.strip())
    return [line.replace(KEEP, " ") for line in _wrap(text, width)]


def _wrap(text: str, width: int | None) -> list[str]:
    from rich.cells import cell_len

    if width is None or cell_len(text) <= width:
        return [text]
    width = max(width, 1)
    lines: list[str] = []
    line = ""
    for phrase in _PHRASE_END.split(text):
        joined = f"{line} {phrase}" if line else phrase
        if cell_len(joined) <= width:
            line = joined
            continue
        if line:
            lines.append(line)
        if cell_len(phrase) <= width:
            line = phrase
        else:
            pieces = textwrap.wrap(phrase, width, break_long_words=False,
                                   break_on_hyphens=False) or [phrase]
            lines.extend(pieces[:-1])
            line = pieces[-1]
    if line:
        lines.append(line)
    return lines


def _width(out: Console) -> int | None:
    """The width to lay out for: the terminal's, or None (no wrapping) when piped."""
    return out.width if out.is_terminal else None


def _emit(out: Console, line: str, style: str | None = None) -> None:
    from rich.text import Text

    out.print(Text(line.rstrip(), style=style or ""), soft_wrap=True, crop=False)


def print_text(text: str, *, indent: int = 0, hang: int = 2, style: str | None = None,
               out: Console | None = None) -> None:
    """Print a line of text, indented by ``indent`` spaces; on a terminal broken to its
    width between phrases (:func:`wrap_phrases`), the lines after the first indented by
    ``hang`` more. ``style``: a rich style (``"bold"``); the text is not markup."""
    out = out or console
    width = _width(out)
    first = True
    for line in wrap_phrases(text, None if width is None else
                             max(width - indent - hang, MIN_COLUMN)):
        _emit(out, " " * (indent if first else indent + hang) + line, style)
        first = False


def print_items(rows: Sequence[tuple[str, str] | tuple[str, str, str | None]], *,
                indent: int = 2, out: Console | None = None) -> None:
    """Print ``key  value`` items, the values aligned after the widest key.

    On a terminal each value is broken to the terminal's width between phrases
    (:func:`wrap_phrases`), its further lines aligned under it; piped, each item is one
    line. A third element of a row is a rich style for its value (``"red"``).
    """
    from rich.cells import cell_len
    from rich.text import Text

    out = out or console
    if not rows:
        return
    width = _width(out)
    keys = [cell_len(r[0]) for r in rows]
    # On a narrow terminal a key wider than a third of it has a line of its own.
    cap = max(keys) if width is None else max(12, width // 3)
    key_w = max([k for k in keys if k <= cap] or [cap])
    room = None if width is None else max(width - indent - key_w - 2, MIN_COLUMN)
    for row in rows:
        key, value = row[0], row[1]
        style = row[2] if len(row) > 2 else None
        lines = wrap_phrases(value, room)
        if cell_len(key) > key_w:
            _emit(out, " " * indent + key)
            key = ""
        for k, line in enumerate(lines):
            head = " " * indent + (key + " " * (key_w - cell_len(key)) if k == 0
                                   else " " * key_w) + "  "
            text = Text(head)
            text.append(line, style=style or "")
            text.rstrip()
            out.print(text, soft_wrap=True, crop=False)


def print_table(header: Sequence[str], rows: Sequence[Sequence[str]], *, indent: int = 1,
                out: Console | None = None) -> None:
    """Print a table: the first column left-aligned, the others right-aligned, two spaces
    apart, no line ending in spaces."""
    from rich.cells import cell_len

    out = out or console
    table = [list(header), *[list(r) for r in rows]]
    widths = [max(cell_len(r[c]) for r in table) for c in range(len(header))]
    for r in table:
        cells = [r[0] + " " * (widths[0] - cell_len(r[0]))]
        cells += [" " * (widths[c] - cell_len(r[c])) + r[c] for c in range(1, len(r))]
        _emit(out, " " * indent + "  ".join(cells))

#: Command-line options that override a key of the machine file: option → (key, help).
OVERRIDES: dict[str, tuple[str, str]] = {
    "cant": ("track.cant_mm", "Cant, mm: positive raises the +x rail (O11, O12)."),
    "gradient": ("track.gradient_permille", "Gradient, ‰: positive rises toward +z."),
    "cant_base": ("track.cant_base_mm", "Distance between rail-head centres for the cant, mm."),
    "max_wheel_load": ("track.max_wheel_load_kN", "Flag wheel loads above this, kN."),
    "max_rail_stress": ("track.max_rail_stress_MPa",
                        "Rate for rail bending stresses up to this, MPa (needs a track "
                        "structure: [track] rail, … or --track)."),
    "max_rail_seat_load": ("track.max_rail_seat_load_kN",
                           "Rate for rail-seat loads up to this, kN (needs a track "
                           "structure)."),
    "max_ballast_pressure": ("track.max_ballast_pressure_kPa",
                             "Rate for ballast pressures up to this, kPa (needs a track "
                             "structure)."),
    "hoist_factor": ("duties.hoist_factor", "Load case of every duty: the hoisting factor "
                     "φ_h on the load's weight (≥ 1)."),
    "wind_speed": ("duties.wind_speed_m_s", "Load case of every duty: in-service wind speed, "
                   "m/s (on the wind areas of the machine file and on the load)."),
    "wind_direction": ("duties.wind_direction_deg", "Load case: the direction the wind blows "
                       "toward, degrees from +x toward +z (default: the worst per limit)."),
    "slew_speed": ("duties.slew_speed_rpm", "Load case: slew speed, rpm (centrifugal forces)."),
    "slew_acceleration": ("duties.slew_acceleration_deg_s2", "Load case: slew acceleration, "
                          "°/s² (tangential forces, the worse sense)."),
    "travel_deceleration": ("duties.travel_deceleration_m_s2", "Load case: braking along the "
                            "track, m/s² (toward the worse end)."),
    "min_reach": ("working_field.min_reach_mm", "Leave out tip reach below this, mm."),
    "max_reach": ("working_field.max_reach_mm", "Leave out tip reach above this, mm."),
    "min_height": ("working_field.min_height_mm", "Leave out tip height below this, mm."),
    "max_height": ("working_field.max_height_mm", "Leave out tip height above this, mm."),
    "slew_min": ("working_field.slew_min_deg", "Smallest slew angle allowed, degrees."),
    "slew_max": ("working_field.slew_max_deg", "Largest slew angle allowed, degrees."),
}


def _option_name(param: str) -> str:
    return "--" + param.replace("_", "-")


def overrides_options(func: F) -> F:
    """Add the machine-file override options (:data:`OVERRIDES`) to a command."""
    for param, (_, text) in reversed(list(OVERRIDES.items())):
        func = click.option(_option_name(param), param, type=NUMBER, default=None,
                            help=text)(func)
    return click.option(
        "--track", "track_file", type=str, default=None, metavar="FILE",
        help="The track structure (rail, sleepers, bed) from this TOML file's [track] "
             "table, in place of the machine file's: the rail's bending, rail-seat load and "
             "ballast pressure.")(func)


def load(machine: str | None, options: dict[str, Any] | None = None) -> Machine:
    """Read the machine and apply the override options; bad values name the option.

    Raises
    ------
    MachineFileError
        For a machine file that cannot be used, or an override the machine cannot take
        (its key then reads ``--cant (track.cant_mm)``).
    """
    m = load_machine(machine)
    if not options:
        return m
    if options.get("track_file") is not None:
        m = with_track_file(m, options["track_file"])
    values = {OVERRIDES[k][0]: v for k, v in options.items() if k in OVERRIDES}
    try:
        return with_overrides(m, values)
    except MachineFileError as exc:
        by_key = {OVERRIDES[k][0]: _option_name(k) for k, v in options.items()
                  if k in OVERRIDES and v is not None}
        problems: list[tuple[str, str]] = []
        for key, reason in exc.problems:
            # A duty's key is set in every duty: one line for the option, not one per duty.
            duty_key = re.sub(r"^duties\[\d+\]\.", "duties.", key)
            if duty_key != key and duty_key in by_key:
                key = duty_key
            item = (f"{by_key[key]} ({key})" if key in by_key else key, reason)
            if item not in problems:
                problems.append(item)
        raise MachineFileError(exc.source, tuple(problems)) from None


def check_strokes(strokes: tuple[float, float, float], machine: Machine
                  ) -> tuple[float, float, float]:
    """``--strokes`` (read by :class:`~railspectrum.cli.params.StrokesType`) against the
    machine's cylinders: each length within its ``length_min_mm``…``length_max_mm``.

    Raises
    ------
    InputError
        Naming the first cylinder whose length is outside its range.
    """
    for k, (value, cyl) in enumerate(zip(strokes, machine.cylinders, strict=True)):
        if not (cyl.length_min_mm <= value <= cyl.length_max_mm):
            raise InputError(f"--strokes: {CYLINDER_NAMES[k]} length {value:g} mm is outside "
                             f"its range {cyl.length_min_mm:g}…{cyl.length_max_mm:g} mm "
                             f"({machine.source_label})")
    return strokes


def check_memory(needed: int, max_memory: int | None, what: str, shrink: str) -> None:
    """Refuse, before anything is allocated, work that needs more memory than the limit.

    Parameters
    ----------
    needed
        The estimate, bytes (any size).
    max_memory
        ``--max-memory``, bytes, or ``None`` (:func:`memory_limit`).
    what
        What needs it, for the message (``"this sweep (46 slew angles × 4913 grid
        positions)"``).
    shrink
        How to need less (``"give fewer --positions or slew angles"``).

    Raises
    ------
    InputError
        ``WHAT needs about X of memory, more than the limit of Y (…): SHRINK``.
    """
    limit, text = memory_limit(max_memory)
    if limit is not None and needed > limit:
        raise InputError(f"{what} needs about {format_bytes(needed)} of memory, more than "
                         f"{text}: {shrink}")


def out_option(default: str, help_text: str = "Output folder, replaced as a whole."
               ) -> Callable[[F], F]:
    """The ``--out`` option of a command whose output is a folder (default ``default``)."""
    return click.option("--out", "out_dir", default=default, show_default=True,
                        type=OutPath(file_okay=False, path_type=Path), help=help_text)


def check_duty(name: str | None, machine: Machine) -> str | None:
    """``--duty`` against the machine's duties; ``None`` (the default duty) passes.

    Raises
    ------
    InputError
        ``--duty: …``, listing the machine's duties, for a name that is not one of them.
    """
    try:
        machine.duty(name)
    except InputError as exc:
        raise InputError(f"--duty: {exc}") from None
    return name


MACHINE_ARG = click.argument("machine", required=False, metavar="[MACHINE]")
OUT_OPT = out_option("railspectrum-out")
MAX_MEMORY_OPT = click.option(
    "--max-memory", type=BYTE_SIZE, default=None,
    help="Refuse work estimated to need more memory than this (4GiB, 500MB, 2G). "
         "[default: half of this computer's memory]")
SUPPORT_OPT = click.option(
    "--support", type=click.Choice(SUPPORT_MODELS), default=DEFAULT_SUPPORT_MODEL,
    show_default=True,
    help="Wheel-load model: no-tension (a lifted wheel carries nothing) or linear "
         "(eqs. 26-29 as printed, negative = lift-off).")
DUTY_OPT = click.option(
    "--duty", default=None, metavar="NAME",
    help="The duty to rate for (a [[duties]] name of the machine file; `railspectrum check` "
         "lists them).  [default: the machine's first]")
SLEW_OPT = click.option(
    "--slew", "slews", type=SLEW_RANGE, default=None,
    help="Slew angles, degrees: START:STOP:STEP (inclusive), A,B,C or one angle.  "
         "[default: the whole circle by 2° — 0:90:2 where machine, track and duty are "
         "symmetric about both track axes, 0:180:2 or 90:270:2 with one symmetry, 0:358:2 "
         "with none; the working field's slew range where it has one]")
POSITIONS_OPT = click.option(
    "--positions", default=DEFAULT_POSITIONS, show_default=True, type=click.IntRange(min=1),
    help="Arm positions per slew angle: round(N^(1/3)) strokes per cylinder.")
QUIET_OPT = click.option("--quiet", is_flag=True, help="Print nothing but errors.")
SVG_OPT = click.option("--svg", is_flag=True,
                       help="Also write each figure as SVG (figures/NAME.svg) besides its PNG.")


NO_CHECK_OPT = click.option(
    "--no-check", is_flag=True,
    help="Compute a machine that fails `railspectrum check` anyway; every output then names "
         "it '(machine failed check)'.")

#: What the outputs of a machine computed with ``--no-check`` call it, after its file.
FAILED_CHECK_MARK = "(machine failed check)"


def checked(m: Machine, no_check: bool, machine_arg: str | None) -> Machine:
    """The gate of the commands that compute: a machine that fails ``railspectrum check``
    is refused (exit 1: the check's problems, then where to see them), or with
    ``no_check`` computed with its label marked :data:`FAILED_CHECK_MARK` (so every stamp,
    summary and report names it so) after one warning line.

    The problems are the check's own (:func:`railspectrum.check.check_machine` with
    ``details=False``: the same problems, found with less work).

    Raises
    ------
    railspectrum.errors.CheckFailed
        For a machine that fails the check, without ``no_check``.
    """
    from railspectrum.check import gate_problems

    problems = gate_problems(m)
    if not problems:
        return m
    if not no_check:
        target = "" if machine_arg is None else f" {machine_arg}"
        raise CheckFailed(m.source_label, problems,
                          hint=f"see `railspectrum check{target}` for the details; "
                               f"--no-check computes anyway, every output marked "
                               f"{FAILED_CHECK_MARK!r}")
    say_warnings([f"{m.source_label} fails the machine check ({problems[0]}); computed "
                  f"anyway (--no-check), every output marked {FAILED_CHECK_MARK!r}"])
    return m.model_copy(update={"source_label": f"{m.source_label} {FAILED_CHECK_MARK}"})


def say_warnings(warnings: Any) -> None:
    """Each warning of an output (``results.warnings`` of summary.json) as one line on
    standard error: ``railspectrum: warning: …``."""
    for text in warnings:
        err_console.print(f"railspectrum: warning: {text}", soft_wrap=True, markup=False,
                          highlight=False)


def check_svg(svg: bool, no_figures: bool) -> None:
    """Refuse ``--svg`` with ``--no-figures`` (no figure to write as SVG)."""
    if svg and no_figures:
        raise InputError("--svg: the figures are not written with --no-figures; give one "
                         "of the two")
