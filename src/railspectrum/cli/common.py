"""What the commands share: the consoles, the common arguments and options, the machine,
the memory limit.

:func:`load` reads the machine (``MACHINE``) and applies the override options
(:data:`OVERRIDES`: ``--cant``, ``--max-height``, …), so that an impossible value is
reported with its option's name; :func:`check_strokes` checks ``--strokes`` against the
machine's cylinders; :func:`check_memory` refuses, before anything is allocated, work
whose estimated memory exceeds the limit (:func:`memory_limit`: ``--max-memory``, or
:data:`DEFAULT_MEMORY_FRACTION` of the memory this computer, or its container, has).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar, cast

import click

from railspectrum.cli.params import BYTE_SIZE, NUMBER, SLEW_RANGE, OutPath
from railspectrum.errors import InputError, MachineFileError
from railspectrum.io.files import format_bytes
from railspectrum.machine import CYLINDER_NAMES, Duty, Machine, load_machine, with_overrides
from railspectrum.memory import DEFAULT_MEMORY_FRACTION, memory_limit, physical_memory_bytes
from railspectrum.render.words import factor_words
from railspectrum.support import DEFAULT_SUPPORT_MODEL, SUPPORT_MODELS
from railspectrum.sweep import DEFAULT_POSITIONS, DEFAULT_SLEW_RANGE

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table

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
    "facts_table",
    "load",
    "memory_limit",
    "out_option",
    "overrides_options",
    "physical_memory_bytes",
    "rich_console",
]

F = TypeVar("F", bound=Callable[..., Any])


def _console(stderr: bool = False) -> Console:
    from rich.console import Console

    c = Console(stderr=stderr, highlight=False)
    return c if c.is_terminal else Console(stderr=stderr, highlight=False, width=120)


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

def facts_table() -> Table:
    """The two-column table (what, then its value; no header, no box) in which ``check``,
    ``point`` and ``run`` print what they found: rows added with ``add_row(what, value)``,
    printed with ``console.print``."""
    from rich.table import Table

    return Table(show_header=False, box=None, padding=(0, 2))


def duty_words(duty: Duty | Mapping[str, Any]) -> str:
    """A duty's axle and factors in words: ``"axle locked, k_s 1.333, k_h 1.149"``
    (:func:`railspectrum.render.chart.factor_words`); ``duty`` as for that function."""
    axle = duty["axle"] if isinstance(duty, Mapping) else duty.axle
    return f"axle {axle}, {factor_words(duty)}"


#: Command-line options that override a key of the machine file: option → (key, help).
OVERRIDES: dict[str, tuple[str, str]] = {
    "cant": ("track.cant_mm", "Cant, mm: positive raises the +x rail (O11, O12)."),
    "gradient": ("track.gradient_permille", "Gradient, ‰: positive rises toward +z."),
    "cant_base": ("track.cant_base_mm", "Distance between rail-head centres for the cant, mm."),
    "max_wheel_load": ("track.max_wheel_load_kN", "Flag wheel loads above this, kN."),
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
    return func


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
    values = {OVERRIDES[k][0]: v for k, v in options.items() if k in OVERRIDES}
    try:
        return with_overrides(m, values)
    except MachineFileError as exc:
        by_key = {OVERRIDES[k][0]: _option_name(k) for k, v in options.items()
                  if k in OVERRIDES and v is not None}
        raise MachineFileError(exc.source, tuple(
            (f"{by_key[key]} ({key})" if key in by_key else key, reason)
            for key, reason in exc.problems)) from None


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
    "--slew", "slews", type=SLEW_RANGE, default=DEFAULT_SLEW_RANGE, show_default=True,
    help="Slew angles, degrees: START:STOP:STEP (inclusive), A,B,C or one angle.")
POSITIONS_OPT = click.option(
    "--positions", default=DEFAULT_POSITIONS, show_default=True, type=click.IntRange(min=1),
    help="Arm positions per slew angle: round(N^(1/3)) strokes per cylinder.")
QUIET_OPT = click.option("--quiet", is_flag=True, help="Print nothing but errors.")
SVG_OPT = click.option("--svg", is_flag=True,
                       help="Also write each figure as SVG (figures/NAME.svg) besides its PNG.")


def check_svg(svg: bool, no_figures: bool) -> None:
    """Refuse ``--svg`` with ``--no-figures`` (no figure to write as SVG)."""
    if svg and no_figures:
        raise InputError("--svg: the figures are not written with --no-figures; give one "
                         "of the two")
