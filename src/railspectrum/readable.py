"""Numbers as people read them: the one style of every human-readable output.

The terminal, ``report.html``, the lift chart (its PNG and its HTML table), the figures
and the drawing write numbers with :func:`num`:

* **thousands separated by a comma**, ``13,635 kg``, ``4,913 positions`` (the style of
  the README and ``docs/``, and of the report's drawing before; the decimal mark is the
  point, so the comma cannot be read as one);
* **never a negative zero**: a value that rounds to zero is written ``0`` or ``0.0``,
  whatever its sign (``-0.0°`` was printed for a joint angle of −1e-15°).

Machine-readable outputs (CSV, JSON, Parquet) are a contract and are not written with it:
:func:`railspectrum.io.format_number` writes their numbers, without separators.
"""

from __future__ import annotations

import math

__all__ = ["NOT_A_NUMBER", "num", "signless_zero"]

#: How :func:`num` writes NaN (a value that does not exist).
NOT_A_NUMBER = "—"


def signless_zero(text: str) -> str:
    """``text``, a formatted number, without the minus of a negative zero.

    ``"-0"``, ``"-0.0"``, ``"-0.00e+00"`` become ``"0"``, ``"0.0"``, ``"0.00e+00"``; any
    other text is returned as it is.
    """
    if text.startswith("-"):
        mantissa = text[1:].split("e")[0].split("E")[0]
        if mantissa and not any(ch in "123456789" for ch in mantissa):
            return text[1:]
    return text


def num(x: float, decimals: int | None = None, *, sign: bool = False) -> str:
    """A number for a person to read: thousands separated by a comma, no negative zero.

    Parameters
    ----------
    x
        The number (int or float, any unit).
    decimals
        Digits after the decimal point (``num(13635.4)`` → ``"13,635"`` for ``0``,
        ``num(-0.04, 1)`` → ``"0.0"``); ``None``: as few as show the value, up to six
        significant digits (as Python's ``g``, but integers and values below 10¹⁵ never in exponent
        form):
        ``num(2400.0)`` → ``"2,400"``, ``num(1.333)`` → ``"1.333"``.
    sign
        Write ``+`` before positive values (``"+4.5"``; zero has no sign).

    Returns
    -------
    str
        The text; ``"—"`` (:data:`NOT_A_NUMBER`) for NaN, ``"∞"`` / ``"-∞"`` for infinities.
    """
    if isinstance(x, bool):
        x = int(x)
    if isinstance(x, float) and not math.isfinite(x):
        if math.isnan(x):
            return NOT_A_NUMBER
        return "∞" if x > 0 else "-∞"
    if decimals is not None:
        text = f"{x:,.{decimals}f}"
    elif isinstance(x, int) or (float(x).is_integer() and abs(x) < 1e15):
        text = f"{int(x):,}"
    else:
        text = f"{x:,.6g}"
        if "e+" in text and abs(x) < 1e15:  # 1234567.5: six significant digits, fixed
            text = f"{x:,.0f}"
    text = signless_zero(text)
    if sign and not text.startswith("-") and any(ch in "123456789" for ch in text):
        text = "+" + text
    return text
