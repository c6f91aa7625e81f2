"""Option types of the command line: each option's value is read and checked here, once.

* :class:`RangeType` — ranges in the grammar of :mod:`railspectrum.ranges` (``--slew``,
  ``--heights``, ``--radii``);
* :class:`StrokesType` — three cylinder lengths ``C3,C4,C5`` (``--strokes``; whether they
  lie within the cylinders is checked by the command, which has the machine:
  :func:`railspectrum.cli.common.check_strokes`);
* :class:`FiniteFloat` — a finite number, optionally within bounds (``--payload``, the
  angles, the machine-file overrides such as ``--cant``).

A bad value ends in one line that begins with the option's name
(``--payload: must be a finite number ≥ 0 kg, got -3``, ``--slew '0:90:0': the step must be
positive, got 0``), through :class:`OptionError`: a click usage error, exit status 2.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import click

from railspectrum.chart import parse_range_mm, range_mm
from railspectrum.errors import InputError
from railspectrum.ranges import parse_number
from railspectrum.sweep import parse_slew

if TYPE_CHECKING:  # newer click: ParamType is generic in the type of its value
    _AnyType = click.ParamType[Any]
    _FloatType = click.ParamType[float]
    _StrokesBase = click.ParamType[tuple[float, float, float]]
else:  # older click (pyproject allows 8.1): not subscriptable at run time
    _AnyType = _FloatType = _StrokesBase = click.ParamType

__all__ = [
    "ANGLE_DEG",
    "HEIGHTS_MM",
    "NUMBER",
    "PAYLOAD_KG",
    "RADII_MM",
    "SLEW_RANGE",
    "STROKES_MM",
    "FiniteFloat",
    "OptionError",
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
    """

    name = "float"

    def __init__(self, what: str = "a finite number", *, minimum: float | None = None,
                 maximum: float | None = None, metavar: str = "FLOAT") -> None:
        self.what = what
        self.minimum = minimum
        self.maximum = maximum
        self.metavar = metavar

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
            raise OptionError(f"{option_name(param)}: must be {self.what}, got {number:g}",
                              ctx=ctx, param=param)
        return number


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


#: ``--slew`` of ``run``: slew angles, degrees (:func:`railspectrum.sweep.parse_slew`).
SLEW_RANGE = RangeType(lambda text, option: parse_slew(text, what=option))
#: ``--heights``: load-point heights, mm (:func:`railspectrum.chart.parse_range_mm`).
HEIGHTS_MM = RangeType(lambda text, option: parse_range_mm(text, what=option))
#: ``--radii``: load-point radii, mm; its stop may be ``max`` (the greatest reach), so the
#: value is a :class:`~railspectrum.ranges.RangeSpec` whose values the command takes.
RADII_MM = RangeType(lambda text, option: range_mm(text, what=option, allow_max=True))
#: ``--strokes``.
STROKES_MM = StrokesType()
#: A slew angle, degrees.
ANGLE_DEG = FiniteFloat("a finite angle in degrees", metavar="DEGREES")
#: ``--payload``: a mass, kg.
PAYLOAD_KG = FiniteFloat("a finite number ≥ 0 kg", minimum=0.0, metavar="KG")
#: The machine-file overrides (``--cant``, ``--max-height``, …).
NUMBER = FiniteFloat()
