"""Option types of the command line: each option's value is read and checked here, once.

* :class:`RangeType` — ranges in the grammar of :mod:`railspectrum.ranges` (``--slew``,
  ``--heights``, ``--radii``);
* :class:`StrokesType` — three cylinder lengths ``C3,C4,C5`` (``--strokes``; whether they
  lie within the cylinders is checked by the command, which has the machine:
  :func:`railspectrum.cli.common.check_strokes`);
* :class:`FiniteFloat` — a finite number, optionally within bounds (``--payload``, the
  angles, the machine-file overrides such as ``--cant``);
* :class:`ByteSize` — a size in bytes (``--max-memory 4GiB``);
* :class:`OutPath` — an output folder or file (``--out``, ``--draw``): not empty, not a
  dangling symbolic link.

A bad value ends in one line that begins with the option's name
(``--payload: must be a finite number ≥ 0 kg, got -3``, ``--slew '0:90:0': the step must be
positive, got 0``), through :class:`OptionError`: a click usage error, exit status 2.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import click

from railspectrum.errors import InputError
from railspectrum.machine import MAX_MASS_KG
from railspectrum.ranges import RangeSpec, parse_number

if TYPE_CHECKING:  # newer click: ParamType is generic in the type of its value
    _AnyType = click.ParamType[Any]
    _FloatType = click.ParamType[float]
    _IntType = click.ParamType[int]
    _StrokesBase = click.ParamType[tuple[float, float, float]]
else:  # older click (pyproject allows 8.1): not subscriptable at run time
    _AnyType = _FloatType = _IntType = _StrokesBase = click.ParamType

__all__ = [
    "ANGLE_DEG",
    "BYTE_SIZE",
    "CLASS_WIDTH_KN",
    "HEIGHTS_MM",
    "NUMBER",
    "PAYLOAD_KG",
    "RADII_MM",
    "SLEW_RANGE",
    "STROKES_MM",
    "ByteSize",
    "FiniteFloat",
    "OptionError",
    "OutPath",
    "RangeType",
    "StrokesType",
    "option_name",
]


class OptionError(click.BadParameter):
    """A bad option value; the message begins with the option's name and is shown as it is."""

    def format_message(self) -> str:
        """The message, without click's ``Invalid value for …`` (it names the option)."""
        return self.message


def option_name(param: click.Parameter | None) -> str:
    """The name an option is given by on the command line (``--slew``), for messages."""
    if param is None:
        return "value"
    opts = getattr(param, "opts", None) or [param.name or "value"]
    return str(max(opts, key=len))


class RangeType(_AnyType):
    """A range of values in the grammar of :mod:`railspectrum.ranges`.

    Parameters
    ----------
    read
        ``read(text, option)``: the value of the option, from its text and its name (which
        begins the messages); raises :class:`~railspectrum.errors.InputError`.
    """

    name = "range"

    def __init__(self, read: Callable[[str, str], Any]) -> None:
        self.read = read

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> Any:
        """The range's values (or, where they depend on the machine, its spec)."""
        if not isinstance(value, str):
            return value  # already read
        try:
            return self.read(value, option_name(param))
        except InputError as exc:
            raise OptionError(str(exc), ctx=ctx, param=param) from None


class FiniteFloat(_FloatType):
    """A finite number, at least ``minimum`` and at most ``maximum`` where they are given.

    Parameters
    ----------
    what
        What the value must be, for the message: ``--OPTION: must be WHAT, got VALUE``
        (``"a finite number ≥ 0 kg"``).
    minimum, maximum
        Bounds, inclusive (``None``: none).
    metavar
        The value's name in the help (``"KG"``).
    beyond
        What a finite number above ``maximum`` is told (``--OPTION: must be BEYOND, got
        VALUE``); default: ``what``.
    """

    name = "float"

    def __init__(self, what: str = "a finite number", *, minimum: float | None = None,
                 maximum: float | None = None, metavar: str = "FLOAT",
                 beyond: str | None = None) -> None:
        self.what = what
        self.minimum = minimum
        self.maximum = maximum
        self.metavar = metavar
        self.beyond = beyond

    def get_metavar(self, param: click.Parameter, ctx: click.Context | None = None) -> str:
        """The value's name in the help."""
        return self.metavar

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> float:
        """The number, or an :class:`OptionError` naming the option."""
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise OptionError(f"{option_name(param)}: must be {self.what}, got {value!r}",
                              ctx=ctx, param=param) from None
        if not (math.isfinite(number)
                and (self.minimum is None or number >= self.minimum)
                and (self.maximum is None or number <= self.maximum)):
            what = self.what
            if self.beyond and math.isfinite(number) and self.maximum is not None and \
                    number > self.maximum:
                what = self.beyond
            raise OptionError(f"{option_name(param)}: must be {what}, got {number:g}",
                              ctx=ctx, param=param)
        return number


#: Units of :class:`ByteSize`: K, M, G, T, P alone and KiB … PiB are powers of 1024;
#: kB, KB, MB, GB, TB, PB powers of 1000; B bytes.
_SIZE = re.compile(r"^\s*(?P<number>(\d+(\.\d*)?|\.\d+)([eE][+-]?\d+)?)\s*"
                   r"(?P<unit>([kKmMgGtTpP](i?[bB])?)|[bB])?\s*$")


class ByteSize(_IntType):
    """A size in bytes: ``4GiB``, ``500MB``, ``2G``, ``1.5T``, ``1000000`` (bytes).

    ``K``, ``M``, ``G``, ``T``, ``P`` alone and ``KiB`` … ``PiB`` are powers of 1024;
    ``kB``, ``MB``, ``GB``, ``TB``, ``PB`` powers of 1000. At least one byte.
    """

    name = "size"

    def get_metavar(self, param: click.Parameter, ctx: click.Context | None = None) -> str:
        """``SIZE`` in the help."""
        return "SIZE"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> int:
        """The size, bytes."""
        if isinstance(value, int):
            return value
        match = _SIZE.match(str(value))
        number = float(match["number"]) if match else math.nan
        unit = (match["unit"] or "B") if match else "B"
        if unit[0] in "bB":
            factor = 1
        else:
            power = "KMGTP".index(unit[0].upper()) + 1
            factor = 1000**power if unit[1:].upper() == "B" else 1024**power
        size = number * factor
        if not (math.isfinite(size) and 1 <= size < 2**63):
            raise OptionError(f"{option_name(param)}: must be a size such as 4GiB, 500MB or "
                              f"2G, got {str(value)[:40]!r}", ctx=ctx, param=param)
        return int(size)


class OutPath(click.Path):
    """An output folder or file: as :class:`click.Path`, and refused when empty (it would
    name the current folder) or a dangling symbolic link."""

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> Any:
        """The path, checked."""
        if isinstance(value, str | os.PathLike):
            text = os.fspath(value)
            if str(text) == "":
                raise OptionError(f"{option_name(param)}: give a name (an empty one names no "
                                  f"{'folder' if not self.file_okay else 'file'})",
                                  ctx=ctx, param=param)
            if os.path.islink(text) and not os.path.exists(text):
                raise OptionError(f"{option_name(param)} {str(text)!r}: is a symbolic link to "
                                  f"{os.readlink(text)!r}, which does not exist",
                                  ctx=ctx, param=param)
        return super().convert(value, param, ctx)


class StrokesType(_StrokesBase):
    """Three cylinder lengths ``C3,C4,C5``, mm (finite numbers in any float form)."""

    name = "strokes"

    def get_metavar(self, param: click.Parameter, ctx: click.Context | None = None) -> str:
        """``C3,C4,C5`` in the help."""
        return "C3,C4,C5"

    def convert(self, value: Any, param: click.Parameter | None,
                ctx: click.Context | None) -> tuple[float, float, float]:
        """The three lengths, mm."""
        if isinstance(value, tuple):
            return value  # already read
        text = str(value)
        subject = f"{option_name(param)} {text!r}"
        try:
            values = [parse_number(part, subject) for part in text.split(",")]
        except InputError as exc:
            raise OptionError(str(exc), ctx=ctx, param=param) from None
        numbers = [v for v in values if v is not None]
        if len(numbers) != len(values):
            raise OptionError(f"{subject}: give three lengths in mm, C3,C4,C5 (for example "
                              f"1200,1500,2000)", ctx=ctx, param=param)
        if len(numbers) != 3:
            raise OptionError(f"{subject}: give three lengths in mm, C3,C4,C5, got "
                              f"{len(numbers)}", ctx=ctx, param=param)
        return numbers[0], numbers[1], numbers[2]


# The grammars live with what they read (the sweep's, the chart's), imported when an option
# is read: a command that takes none of them (point, check) loads neither module.


def _slews(text: str, option: str) -> Any:
    from railspectrum.sweep import parse_slew

    return parse_slew(text, what=option)


def _heights(text: str, option: str) -> Any:
    from railspectrum.chart import parse_range_mm

    return parse_range_mm(text, what=option)


def _radii(text: str, option: str) -> RangeSpec:
    from railspectrum.chart import range_mm

    return range_mm(text, what=option, allow_max=True)


#: ``--slew`` of ``run``: slew angles, degrees (:func:`railspectrum.sweep.parse_slew`).
SLEW_RANGE = RangeType(_slews)
#: ``--heights``: load-point heights, mm (:func:`railspectrum.chart.parse_range_mm`).
HEIGHTS_MM = RangeType(_heights)
#: ``--radii``: load-point radii, mm; its stop may be ``max`` (the greatest reach), so the
#: value is a :class:`~railspectrum.ranges.RangeSpec` whose values the command takes.
RADII_MM = RangeType(_radii)
#: ``--strokes``.
STROKES_MM = StrokesType()
#: A slew angle, degrees.
ANGLE_DEG = FiniteFloat("a finite angle in degrees within ±3,600°", minimum=-3600.0,
                        maximum=3600.0, metavar="DEGREES")
#: ``--payload``: a mass, kg (at most :data:`railspectrum.machine.MAX_MASS_KG`).
PAYLOAD_KG = FiniteFloat("a finite number ≥ 0 kg", minimum=0.0, maximum=MAX_MASS_KG,
                         metavar="KG", beyond=f"at most {MAX_MASS_KG:g} kg (1000 t)")
#: ``--class-width``: the width of a load class of the collectives, kN.
CLASS_WIDTH_KN = FiniteFloat("a number from 0.01 to 1000 kN", minimum=0.01, maximum=1000.0,
                             metavar="KN")
#: ``--max-memory``: bytes.
BYTE_SIZE = ByteSize()
#: The machine-file overrides (``--cant``, ``--max-height``, …).
NUMBER = FiniteFloat()
