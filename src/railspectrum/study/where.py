"""Constraints on a study's results: ``--where "largest_wheel_load_kN <= 150"``.

A tiny grammar, read with one regular expression and never evaluated as code::

    COLUMN OP NUMBER        OP: <=  <  >=  >  ==  !=

COLUMN is a numeric column of ``study.parquet`` (a variable or a result). Several
constraints are combined with AND; a variant whose value is null (an impossible variant,
or a result it does not have) meets none.
"""

from __future__ import annotations

import operator
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import pyarrow as pa
from numpy.typing import NDArray

from railspectrum._arrow import float64_values
from railspectrum.errors import InputError

__all__ = ["Where", "parse_where", "select"]

_OPS: dict[str, Callable[[NDArray[np.float64], float], NDArray[np.bool_]]] = {
    "<=": operator.le, "<": operator.lt, ">=": operator.ge, ">": operator.gt,
    "==": operator.eq, "!=": operator.ne,
}
_NUMBER = r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_GRAMMAR = re.compile(rf"\s*([^\s<>=!]+)\s*(<=|>=|==|!=|<|>)\s*({_NUMBER})\s*")


@dataclass(frozen=True)
class Where:
    """One constraint: ``column op value``."""

    column: str
    op: str
    value: float

    def __str__(self) -> str:
        return f"{self.column} {self.op} {self.value:g}"


def parse_where(texts: Iterable[str], columns: Mapping[str, str]) -> tuple[Where, ...]:
    """Read ``--where`` constraints.

    Parameters
    ----------
    texts
        Each ``COLUMN OP NUMBER``.
    columns
        The columns of ``study.parquet``: name → kind (``float``, ``int`` or ``text``).

    Raises
    ------
    InputError
        Naming the constraint: not of the grammar, an unknown column, a text column.
    """
    out = []
    numeric = [c for c, k in columns.items() if k in ("float", "int") and c != "variant"]
    for text in texts:
        match = _GRAMMAR.fullmatch(text)
        if match is None:
            raise InputError(f"--where {text!r}: write COLUMN OP NUMBER, with OP one of "
                             f"<=, <, >=, >, ==, != (for example "
                             f"\"largest_wheel_load_kN <= 150\")")
        column, op, number = match.groups()
        if column not in columns:
            raise InputError(f"--where {text!r}: no column {column!r}; the numeric columns "
                             f"are {', '.join(numeric)}")
        if column not in numeric and column != "variant":
            raise InputError(f"--where {text!r}: {column} is text, not a number")
        out.append(Where(column, op, float(number)))
    return tuple(out)


def select(table: pa.Table, wheres: Iterable[Where]) -> NDArray[np.bool_]:
    """The rows of ``table`` that meet every constraint (nulls meet none)."""
    mask = np.ones(table.num_rows, dtype=bool)
    for w in wheres:
        values = float64_values(table.column(w.column))
        with np.errstate(invalid="ignore"):
            mask &= np.asarray(_OPS[w.op](values, w.value), dtype=bool) & ~np.isnan(values)
    return mask
