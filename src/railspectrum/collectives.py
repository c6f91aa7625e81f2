"""Load collectives of the track: how the wheel, rail and axle loads are distributed.

Beyond the paper (docs/model.md "Load collectives of the track"). A structural or
fatigue analysis of rails, sleepers and ballast needs the distribution of the loads over
the working space, not only their extremes (``spectrum.csv``). For each **item**

* the wheels ``O11`` … ``O14`` (compressive wheel loads, eqs. 26–29 or the no-tension model);
* the rails: ``rail +x`` = O11 + O12 (the two wheels on x = +a1), ``rail -x`` = O13 + O14;
* the axles: ``axle front`` = O11 + O13 (z = +b1), ``axle rear`` = O12 + O14 (z = −b1)

the weighted share of the configurations of the sweep whose load lies in each **load
class** [k·w, (k + 1)·w) of width w kN, k = ⌊F / w⌋ (the class index is an integer, so
every class edge is an exact multiple of w), and the **exceedance share**: the share at or
above each class's lower bound. From the same weights, the **damage-equivalent load** for
Wöhler exponents m: F_eq(m) = (Σ w·F^m / Σ w)^(1/m).

Weighting (:data:`WEIGHTINGS`) of the configurations (slew angle, position):

* ``positions`` — every configuration counts once, as the paper's sweep samples them;
* ``area`` — the reached area of the (X6, Y6) field counts uniformly at each slew angle:
  the tip points are binned on the cells of the figures' fields
  (:func:`railspectrum.field.cell_grid`, its default cell), each reached cell has weight 1
  at each slew angle, divided equally over the configurations whose tip lies in it;
* ``table`` — a duty cycle (:class:`WeightTable`): each row's weight (its share of the
  working time) is divided equally over the configurations of the sweep whose slew angle
  lies in its sector and whose tip height Y6 lies in its band;
* ``log`` — a rated-capacity indicator's log (:class:`LogTime`, docs/replay.md): each
  row's time (its dwell, s) goes to the sweep's slew angle nearest its own (within half
  the sweep's step) and is divided equally over the configurations at that angle whose
  load point lies in the row's cell of the (radius, height) field (the cells of the
  ``area`` weighting, over the load points): the ``area`` weighting with the time the log
  spent in each cell in place of 1.

**Rows of a log.** :meth:`CollectiveAccumulator.add_rows` counts loads that come one per
weighted row (``railspectrum replay``: each row of a log at its own configuration, slew
angle and load, weighted by its dwell in seconds) through the same class sums as a
sweep's blocks: one implementation of the shares, the exceedance and F_eq, whatever the
weights.

**What is counted.** The weights belong to the working space; a configuration is counted
where its load is permitted (always at the allowable load m_t; with a payload, where tool
plus payload ≤ m_t) and all four wheel loads are finite (NaN: no static solution, the
empty machine tips). Shares and F_eq are over the counted weight (so they sum to 1 where
anything is counted); :attr:`Collectives.counted_share` is the counted part of the weight.
Negative wheel loads (tension, ``--support linear``) keep their negative classes in the
histogram; in F_eq a load below 0 counts as 0 (a lifted wheel puts no load on the rail).

:class:`CollectiveAccumulator` is fed the blocks of the streamed sweep
(:func:`railspectrum.sweep.run_sweep`) and keeps only per-class sums: its memory does not
grow with the sweep.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from railspectrum.errors import InputError
from railspectrum.field import cell_grid
from railspectrum.kinematics import ArmPose
from railspectrum.support import WHEELS
from railspectrum.track import TrackStructure, rail_response

__all__ = [
    "COLLECTIVES_COLUMNS",
    "DEFAULT_CLASS_WIDTH_KN",
    "EQUIVALENT_COLUMNS",
    "EXPONENTS",
    "ITEMS",
    "ITEM_WHEELS",
    "MAX_CLASS_WIDTH_KN",
    "MAX_TABLE_ROWS",
    "MIN_CLASS_WIDTH_KN",
    "TABLE_COLUMNS",
    "TRACK_ITEMS",
    "WEIGHTINGS",
    "CollectiveAccumulator",
    "CollectiveSettings",
    "Collectives",
    "ItemCollective",
    "LogTime",
    "WeightTable",
    "area_weights",
    "equivalent_load",
    "item_loads_kN",
    "load_weight_table",
    "parse_weight_table",
]

FloatArray = NDArray[np.float64]
Weighting = Literal["positions", "area", "table", "log"]

#: The weightings of the configurations.
WEIGHTINGS: tuple[Weighting, ...] = ("positions", "area", "table", "log")
#: The items counted, in the order of the tables.
ITEMS = ("O11", "O12", "O13", "O14", "rail +x", "rail -x", "axle front", "axle rear")
#: The wheels (indices into :data:`railspectrum.support.WHEELS`) whose loads make each item.
ITEM_WHEELS: dict[str, tuple[int, ...]] = {
    **{w: (k,) for k, w in enumerate(WHEELS)},
    "rail +x": (WHEELS.index("O11"), WHEELS.index("O12")),     # x = +a1
    "rail -x": (WHEELS.index("O13"), WHEELS.index("O14")),     # x = −a1
    "axle front": (WHEELS.index("O11"), WHEELS.index("O13")),  # z = +b1
    "axle rear": (WHEELS.index("O12"), WHEELS.index("O14")),   # z = −b1
}
#: The items of the track's response (a track structure, docs/model.md "The track"), after
#: :data:`ITEMS`: per rail the bending stress (the larger of foot and head), the rail-seat
#: load and the ballast pressure, each in the unit its name ends with — their classes and
#: F_eq in that unit, not in kN (the class width is the same number, in that unit).
TRACK_ITEMS: dict[str, tuple[str, tuple[str, ...]]] = {
    f"rail {side} {what} ({unit})": (rail, quantities)
    for side, rail in (("+x", "plus_x"), ("-x", "minus_x"))
    for what, unit, quantities in (("stress", "MPa", ("stress_foot_MPa", "stress_head_MPa")),
                                   ("seat load", "kN", ("seat_load_kN",)),
                                   ("ballast pressure", "kPa", ("ballast_pressure_kPa",)))}
_RAIL_WHEELS = {"plus_x": (WHEELS.index("O11"), WHEELS.index("O12")),
                "minus_x": (WHEELS.index("O13"), WHEELS.index("O14"))}
#: Columns of ``collectives.csv`` and of ``equivalent_loads.csv``.
COLLECTIVES_COLUMNS = ("item", "class_low_kN", "class_high_kN", "share", "exceedance_share")
EQUIVALENT_COLUMNS = ("item", "exponent", "equivalent_load_kN")
#: Wöhler exponents of ``equivalent_loads.csv``.
EXPONENTS = (3, 4, 5)
#: Default width of a load class, kN.
DEFAULT_CLASS_WIDTH_KN = 5.0
#: Plausible widths of a load class, kN.
MIN_CLASS_WIDTH_KN = 0.01
MAX_CLASS_WIDTH_KN = 1000.0
#: Columns of a weight table (``--collectives-table``), in any order.
TABLE_COLUMNS = ("slew_from_deg", "slew_to_deg", "height_from_mm", "height_to_mm", "weight")
#: The most rows of a weight table, and the largest such file, bytes.
MAX_TABLE_ROWS = 1000
MAX_TABLE_BYTES = 64 << 10
#: Configurations counted at once by :meth:`CollectiveAccumulator.add`.
_CHUNK = 1 << 16
#: Slew angles are compared with a sector's ends to this tolerance, degrees (the sweep
#: rounds its angles to 9 decimals).
_SLEW_TOLERANCE_DEG = 1e-9
#: Plausible ends of a sector, degrees, and of a band, mm.
_MAX_ABS_SLEW_DEG = 720.0
_MAX_ABS_HEIGHT_MM = 100_000.0


# --------------------------------------------------------------------------------------
# The weight table (a duty cycle)


@dataclass(frozen=True)
class WeightTable:
    """User weights by slew sector and tip-height band (``table`` weighting).

    Each row is a rectangle of slew angles φ2 (``slew_from_deg`` … ``slew_to_deg``, ends
    included, compared as numbers: a sweep of −30°…30° needs sectors in those numbers) and
    arm-tip heights Y6 above the support plane (``height_from_mm`` … ``height_to_mm``, ends
    included) with a ``weight`` ≥ 0: its share of the working time (relative; the weights
    need not sum to 1). Rows may share an edge but not overlap; a configuration on a
    shared edge belongs to the earlier row. Configurations in no row have weight 0.

    Attributes
    ----------
    slew_from_deg, slew_to_deg, height_from_mm, height_to_mm, weight
        One value per row, in the file's order.
    source
        The file's name as given (for messages and ``summary.json``).
    sha256
        sha256 of the file's bytes ("" for a table not read from a file).
    """

    slew_from_deg: tuple[float, ...]
    slew_to_deg: tuple[float, ...]
    height_from_mm: tuple[float, ...]
    height_to_mm: tuple[float, ...]
    weight: tuple[float, ...]
    source: str = "<memory>"
    sha256: str = ""

    @property
    def rows(self) -> int:
        """The number of rows."""
        return len(self.weight)


def load_weight_table(path: str | Path) -> WeightTable:
    """Read a weight table from a CSV file (:func:`parse_weight_table`).

    Only a regular file of at most 64 KiB is read.

    Raises
    ------
    InputError
        ``FILE: REASON`` for a file that cannot be read or whose content is not a table.
    """
    name = str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{name}: no such file (the weight table of "
                         f"--collectives-weighting table)") from None
    except OSError as exc:
        raise InputError(f"{name}: cannot be read: {exc.strerror}") from None
    if stat.S_ISDIR(st.st_mode):
        raise InputError(f"{name}: is a directory, not a weight table")
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{name}: is not a regular file (only regular files are read)")
    if st.st_size > MAX_TABLE_BYTES:
        raise InputError(f"{name}: is too large for a weight table: {st.st_size} bytes, at "
                         f"most {MAX_TABLE_BYTES} (64 KiB)")
    try:
        data = Path(path).read_bytes()[: MAX_TABLE_BYTES + 1]
    except OSError as exc:
        raise InputError(f"{name}: cannot be read: {exc.strerror}") from None
    if len(data) > MAX_TABLE_BYTES:
        raise InputError(f"{name}: is too large for a weight table: more than "
                         f"{MAX_TABLE_BYTES} bytes (64 KiB)")
    return parse_weight_table(data, name)


def parse_weight_table(data: bytes | str, source: str = "<memory>") -> WeightTable:
    """A weight table from CSV text.

    The first line that is not empty and not a comment (``#`` …) is the header: exactly
    the names of :data:`TABLE_COLUMNS`, in any order. Every other such line is a row of
    five numbers: slew sector, degrees (``slew_from_deg`` < ``slew_to_deg``, both within
    ±720°); tip-height band, mm (``height_from_mm`` < ``height_to_mm``, within ±100 m);
    ``weight`` ≥ 0. At most :data:`MAX_TABLE_ROWS` rows, at least one of positive weight,
    no two overlapping (sharing an edge is allowed).

    Raises
    ------
    InputError
        One line, ``SOURCE: line N: COLUMN: REASON`` (or ``SOURCE: REASON``).
    """
    if isinstance(data, bytes):
        try:
            text = data.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise InputError(f"{source}: is not UTF-8 text (byte {exc.start})") from None
        digest = hashlib.sha256(data).hexdigest()
    else:
        text, digest = data, hashlib.sha256(data.encode("utf-8")).hexdigest()
    reader = csv.reader(io.StringIO(text))
    header: list[str] | None = None
    rows: list[tuple[int, list[float]]] = []
    try:
        for fields in reader:
            line = reader.line_num
            if not fields or all(not f.strip() for f in fields) or fields[0].lstrip(
                    ).startswith("#"):
                continue
            names = [f.strip() for f in fields]
            if header is None:
                if sorted(names) != sorted(TABLE_COLUMNS):
                    raise InputError(f"{source}: line {line}: the header must name the columns "
                                     f"{', '.join(TABLE_COLUMNS)} (in any order), got "
                                     f"{', '.join(names)}")
                header = names
                continue
            if len(names) != len(header):
                raise InputError(f"{source}: line {line}: expected {len(header)} values, got "
                                 f"{len(names)}")
            if len(rows) == MAX_TABLE_ROWS:
                raise InputError(f"{source}: more than {MAX_TABLE_ROWS} rows")
            values = dict(zip(header, names, strict=True))
            rows.append((line, [_table_number(values[c], c, source, line)
                                for c in TABLE_COLUMNS]))
    except csv.Error as exc:
        raise InputError(f"{source}: line {reader.line_num}: not CSV: {exc}") from None
    if header is None:
        raise InputError(f"{source}: no header (the columns {', '.join(TABLE_COLUMNS)})")
    if not rows:
        raise InputError(f"{source}: no rows after the header")
    for line, (s0, s1, h0, h1, w) in rows:
        if not s0 < s1:
            raise InputError(f"{source}: line {line}: slew_to_deg ({s1:g}) must be greater "
                             f"than slew_from_deg ({s0:g})")
        if not h0 < h1:
            raise InputError(f"{source}: line {line}: height_to_mm ({h1:g}) must be greater "
                             f"than height_from_mm ({h0:g})")
        if w < 0:
            raise InputError(f"{source}: line {line}: weight must be ≥ 0, got {w:g}")
    if not any(r[1][4] > 0 for r in rows):
        raise InputError(f"{source}: every weight is 0; at least one must be positive")
    a = np.array([r[1] for r in rows], dtype=float)
    overlap = ((np.maximum(a[:, None, 0], a[None, :, 0]) < np.minimum(a[:, None, 1],
                                                                      a[None, :, 1]))
               & (np.maximum(a[:, None, 2], a[None, :, 2]) < np.minimum(a[:, None, 3],
                                                                        a[None, :, 3])))
    overlap &= np.triu(np.ones(overlap.shape, dtype=bool), 1)
    if overlap.any():
        i, j = (int(x) for x in np.argwhere(overlap)[0])
        (li, ri), (lj, rj) = rows[i], rows[j]
        raise InputError(f"{source}: lines {li} and {lj} overlap (slew {ri[0]:g}…{ri[1]:g}° "
                         f"and {rj[0]:g}…{rj[1]:g}°, heights {ri[2]:g}…{ri[3]:g} mm and "
                         f"{rj[2]:g}…{rj[3]:g} mm); rows may share an edge, not overlap")
    cols = [tuple(float(r[1][k]) for r in rows) for k in range(len(TABLE_COLUMNS))]
    return WeightTable(cols[0], cols[1], cols[2], cols[3], cols[4], source=source,
                       sha256=digest)


def _table_number(text: str, column: str, source: str, line: int) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"{source}: line {line}: {column}: not a number: {text!r}") from None
    if not math.isfinite(value):
        raise InputError(f"{source}: line {line}: {column}: must be finite, got {text}")
    bound = (_MAX_ABS_SLEW_DEG if column.startswith("slew") else _MAX_ABS_HEIGHT_MM
             if column.startswith("height") else math.inf)
    if abs(value) > bound:
        unit = "°" if column.startswith("slew") else " mm"
        raise InputError(f"{source}: line {line}: {column}: {value:g}{unit} is outside the "
                         f"plausible range ±{bound:g}{unit}")
    return value


# --------------------------------------------------------------------------------------
# The time of a log


@dataclass(frozen=True)
class LogTime:
    """Where a log's rows stood and for how long (``log`` weighting, docs/replay.md).

    Attributes
    ----------
    slew_deg
        φ2 of each row, degrees (any turn: compared modulo 360°).
    radius_mm, height_mm
        The load point of each row: its radius from the slew axis and its height above
        the support plane, mm (as the chart's).
    dwell_s
        The time each row stands for, s (:attr:`railspectrum.replay.Log.dwell_s`).
    source
        The log's name (for messages and ``summary.json``).
    sha256
        sha256 of the log file's bytes ("" for a log not read from a file).
    """

    slew_deg: FloatArray
    radius_mm: FloatArray
    height_mm: FloatArray
    dwell_s: FloatArray
    source: str = "<memory>"
    sha256: str = ""

    @property
    def rows(self) -> int:
        """The number of rows."""
        return int(self.dwell_s.size)


# --------------------------------------------------------------------------------------
# Settings


@dataclass(frozen=True)
class CollectiveSettings:
    """How the load collectives are counted.

    Attributes
    ----------
    weighting
        One of :data:`WEIGHTINGS`.
    class_width_kN
        Width of a load class, kN (from :data:`MIN_CLASS_WIDTH_KN` to
        :data:`MAX_CLASS_WIDTH_KN`).
    table
        The weight table, for ``weighting="table"`` (and only then).
    log
        The log's rows, for ``weighting="log"`` (and only then).
    exponents
        Wöhler exponents of the equivalent loads (whole numbers ≥ 1).

    Raises
    ------
    InputError
        Naming the argument, for anything else.
    """

    weighting: Weighting = "positions"
    class_width_kN: float = DEFAULT_CLASS_WIDTH_KN
    table: WeightTable | None = None
    exponents: tuple[int, ...] = EXPONENTS
    log: LogTime | None = None

    def __post_init__(self) -> None:
        if self.weighting not in WEIGHTINGS:
            raise InputError(f"CollectiveSettings: weighting must be one of "
                             f"{', '.join(WEIGHTINGS)}, got {self.weighting!r}")
        width = self.class_width_kN
        if isinstance(width, bool) or not isinstance(width, int | float | np.integer |
                                                     np.floating) or not (
                MIN_CLASS_WIDTH_KN <= float(width) <= MAX_CLASS_WIDTH_KN):
            raise InputError(f"CollectiveSettings: class_width_kN must be a number from "
                             f"{MIN_CLASS_WIDTH_KN:g} to {MAX_CLASS_WIDTH_KN:g} kN, got "
                             f"{width!r}")
        object.__setattr__(self, "class_width_kN", float(width))
        # The weightings that need their data: the data with, and only with, them.
        for name, what, value, kind, made_by in (
                ("table", "a weight table", self.table, WeightTable,
                 "railspectrum.collectives.load_weight_table"),
                ("log", "a log", self.log, LogTime, "railspectrum.replay.log_time")):
            if (self.weighting == name) != (value is not None):
                raise InputError(f"CollectiveSettings: {what} is given with, and only with, "
                                 f"weighting='{name}'")
            if value is not None and not isinstance(value, kind):
                raise InputError(f"CollectiveSettings: {name} must be a {kind.__name__} "
                                 f"({made_by})")
        exps = tuple(self.exponents)
        if not exps or any(isinstance(m, bool) or not isinstance(m, int | np.integer) or m < 1
                           for m in exps):
            raise InputError(f"CollectiveSettings: exponents must be whole numbers ≥ 1, got "
                             f"{self.exponents!r}")
        object.__setattr__(self, "exponents", tuple(int(m) for m in exps))

    def summary(self) -> dict[str, Any]:
        """``settings.collectives`` of ``summary.json`` (without the cell size)."""
        table = None if self.table is None else {
            "file": self.table.source, "sha256": self.table.sha256, "rows": self.table.rows}
        out: dict[str, Any] = {"weighting": self.weighting,
                               "class_width_kN": self.class_width_kN,
                               "wohler_exponents": list(self.exponents), "table": table}
        if self.log is not None:  # only then: the other weightings' keys are as before
            out["log"] = {"file": self.log.source, "sha256": self.log.sha256,
                          "rows": self.log.rows}
        return out


# --------------------------------------------------------------------------------------
# Loads and weights


def item_loads_kN(wheel_n: ArrayLike, item: str, out: FloatArray | None = None) -> FloatArray:
    """The load of an item (:data:`ITEMS`), kN, from the wheel loads O11…O14 in N.

    Parameters
    ----------
    wheel_n
        Compressive wheel loads, N, first axis the four wheels of
        :data:`railspectrum.support.WHEELS`.
    item
        A wheel, a rail (the sum of its two wheels) or an axle (likewise).
    out
        Where to write the loads (shape of one wheel's loads), returned; default new.
    """
    wheels = np.asarray(wheel_n, dtype=float)
    ks = ITEM_WHEELS[item]
    if len(ks) == 1:
        load: FloatArray = np.divide(wheels[ks[0]], 1e3, out=out)  # as the F1i_kN columns
        return load
    total: FloatArray = np.add(wheels[ks[0]], wheels[ks[1]], out=out)
    total /= 1e3
    return total


def area_weights(x6_mm: ArrayLike, y6_mm: ArrayLike, cell_mm: float | None = None
                 ) -> tuple[FloatArray, float]:
    """Per-position weights of the ``area`` weighting, and the cell size, mm.

    The tip points are binned on :func:`railspectrum.field.cell_grid` (default cell: the
    figures' fields); each position's weight is 1 / (the number of positions in its cell),
    so that every reached cell weighs 1.
    """
    grid = cell_grid(np.asarray(x6_mm, dtype=float), np.asarray(y6_mm, dtype=float), cell_mm)
    flat = grid.iy * grid.shape[1] + grid.ix
    counts = np.bincount(flat, minlength=grid.shape[0] * grid.shape[1])
    weights: FloatArray = 1.0 / counts[flat]
    return weights, grid.cell_mm


def equivalent_load(loads_kN: ArrayLike, weights: ArrayLike, exponent: float) -> float:
    """The damage-equivalent load F_eq(m) = (Σ w·F^m / Σ w)^(1/m), kN.

    Loads below 0 count as 0. NaN where the weights sum to 0.
    """
    f = np.maximum(np.asarray(loads_kN, dtype=float), 0.0)
    w = np.asarray(weights, dtype=float)
    total = float(np.sum(w))
    if not total > 0:
        return math.nan
    return float((np.sum(w * f**exponent) / total) ** (1.0 / exponent))


class _TableWeights:
    """Weights of the ``table`` weighting per configuration (see :class:`WeightTable`).

    Each row's weight is divided over the configurations of the whole sweep (its slew
    angles × the working field's positions) that it holds; a configuration belongs to the
    first row holding it.

    The weights are relative: they are scaled by the power of two that brings the largest
    row weight into [0.5, 1) (:attr:`scale`), so that no sum of them overflows and none
    underflows where the table's weights are all huge (1e308) or all tiny (1e-300). A power
    of two scales exactly: the shares and F_eq are those of the weights as given.
    """

    def __init__(self, table: WeightTable, slews_deg: FloatArray, height_mm: FloatArray
                 ) -> None:
        self.table = table
        self.order = np.argsort(height_mm, kind="stable")
        sorted_h = height_mm[self.order]
        self.start = np.searchsorted(sorted_h, np.asarray(table.height_from_mm), "left")
        self.stop = np.searchsorted(sorted_h, np.asarray(table.height_to_mm), "right")
        self.size = height_mm.size
        counts = np.zeros(table.rows, dtype=np.int64)
        for slew in slews_deg:
            rows = self._rows(float(slew))
            if rows:
                counts += np.bincount(self._row_of(rows) + 1, minlength=table.rows + 1)[1:]
        self.counts = counts
        w = np.asarray(table.weight, dtype=float)
        #: The factor of the table's weights (a power of two).
        self.scale = math.ldexp(1.0, -math.frexp(float(w.max()))[1]) if w.max() > 0 else 1.0
        w = w * self.scale  # exact: a power of two
        self.per_configuration = np.where(counts > 0, w / np.maximum(counts, 1), 0.0)

    def _rows(self, slew: float) -> tuple[int, ...]:
        t = self.table
        return tuple(r for r in range(t.rows)
                     if t.slew_from_deg[r] - _SLEW_TOLERANCE_DEG <= slew
                     <= t.slew_to_deg[r] + _SLEW_TOLERANCE_DEG)

    def _row_of(self, rows: tuple[int, ...]) -> NDArray[np.intp]:
        """The row of each position (−1: none), for a slew angle in the sectors ``rows``."""
        in_order = np.full(self.size, -1, dtype=np.intp)
        for r in reversed(rows):  # the earlier row wins on a shared edge
            in_order[self.start[r]:self.stop[r]] = r
        out = np.empty(self.size, dtype=np.intp)
        out[self.order] = in_order
        return out

    def weights(self, slews_deg: FloatArray, positions: slice) -> FloatArray:
        """Weights of the configurations (slew angles × the positions ``positions``),
        shape ``(S, n)``."""
        out = np.zeros((slews_deg.size, len(range(self.size)[positions])))
        per = np.concatenate([self.per_configuration, [0.0]])  # index −1: no row
        for i, slew in enumerate(slews_deg):
            rows = self._rows(float(slew))
            if rows:
                out[i] = per[self._row_of(rows)[positions]]
        return out


class _LogWeights:
    """Weights of the ``log`` weighting per configuration (see :class:`LogTime`).

    Each row goes to the sweep's slew angle nearest its own on the circle, where that is
    within half the sweep's step (the least spacing of its angles; one angle: within
    :data:`_LOG_SLEW_TOLERANCE_DEG`), and to the cell of the load-point field it lies in
    (:func:`railspectrum.field.cell_grid` over the sweep's load points, its default cell:
    the ``area`` weighting's). T(s, c), the time of the rows at angle s in cell c, is
    divided equally over the positions in c: w(s, p) = T(s, c(p)) / n(c(p)), s. A row at
    no angle of the sweep, or in a cell no position reaches, is not counted (:attr:`lost`).
    """

    def __init__(self, log: LogTime, slews_deg: FloatArray, radius_mm: FloatArray,
                 height_mm: FloatArray) -> None:
        self.slews = np.asarray(slews_deg, dtype=float)
        grid = cell_grid(radius_mm, height_mm)
        self.cell_mm = grid.cell_mm
        columns = grid.shape[1]
        self.cell = grid.iy * columns + grid.ix  # of each position
        n_cells = grid.shape[0] * grid.shape[1]
        self.count = np.bincount(self.cell, minlength=n_cells)
        angle = _nearest_angle(self.slews, np.asarray(log.slew_deg, dtype=float))
        ix = np.floor((log.radius_mm - grid.x_edges[0]) / grid.cell_mm)
        iy = np.floor((log.height_mm - grid.y_edges[0]) / grid.cell_mm)
        inside = (ix >= 0) & (ix < columns) & (iy >= 0) & (iy < grid.shape[0])
        flat = np.where(inside, iy * columns + ix, 0).astype(np.intp)
        placed = inside & (angle >= 0) & (self.count[flat] > 0)
        dwell = np.asarray(log.dwell_s, dtype=float)
        self.time = np.bincount(angle[placed] * n_cells + flat[placed],
                                weights=dwell[placed],
                                minlength=self.slews.size * n_cells
                                ).reshape(self.slews.size, n_cells)
        #: The rows not counted, and their time, s.
        self.lost = (int(np.count_nonzero(~placed)), float(np.sum(dwell[~placed])))
        self.index = {float(a): k for k, a in enumerate(self.slews)}

    def weights(self, slews_deg: FloatArray, positions: slice) -> FloatArray:
        """Weights of the configurations (slew angles × the positions ``positions``), s,
        shape ``(S, n)``."""
        cell = self.cell[positions]
        per = self.time[[self.index[float(a)] for a in slews_deg]][:, cell]
        out: FloatArray = per / self.count[cell]
        return out


#: The sweep's angle a log's row goes to lies within this of the row's own where the sweep
#: has one slew angle, degrees (half the default step, 2°).
_LOG_SLEW_TOLERANCE_DEG = 1.0


def _nearest_angle(angles: FloatArray, slew_deg: FloatArray) -> NDArray[np.intp]:
    """The index of the angle of ``angles`` nearest each of ``slew_deg`` on the circle,
    −1 where that is farther than half their least spacing (one angle:
    :data:`_LOG_SLEW_TOLERANCE_DEG`); ties go to the earlier angle."""
    ring = np.mod(angles, 360.0)
    order = np.argsort(ring, kind="stable")
    sorted_ring = ring[order]
    gaps = np.diff(np.concatenate([sorted_ring, sorted_ring[:1] + 360.0]))
    gaps = gaps[gaps > _SLEW_TOLERANCE_DEG]
    half = 0.5 * float(gaps.min()) if angles.size > 1 and gaps.size else \
        _LOG_SLEW_TOLERANCE_DEG
    x = np.mod(slew_deg, 360.0)
    # Circular distance to every angle, in chunks of rows (angles are at most a few hundred).
    out = np.full(x.size, -1, dtype=np.intp)
    step = max(1, (1 << 20) // max(angles.size, 1))
    for a in range(0, x.size, step):
        d = np.abs(x[a:a + step, None] - ring[None, :])
        d = np.minimum(d, 360.0 - d)
        k = np.argmin(d, axis=1)
        near = d[np.arange(k.size), k] <= half + _SLEW_TOLERANCE_DEG
        out[a:a + step] = np.where(near, k, -1)
    return out


# --------------------------------------------------------------------------------------
# Results


@dataclass(frozen=True)
class ItemCollective:
    """The load collective of one item.

    Attributes
    ----------
    item
        One of :data:`ITEMS`.
    class_low_kN, class_high_kN
        Each class's bounds, kN: k·w and (k + 1)·w, every class from the lowest to the
        highest occupied one (empty classes between them included, with share 0).
    share
        Weighted share of the counted configurations in each class (sums to 1).
    exceedance_share
        Share at or above each class's lower bound (1 for the lowest class, non-increasing).
    equivalent_load_kN
        F_eq(m) for each Wöhler exponent m, kN (NaN where nothing is counted).
    smallest_kN, largest_kN
        The least and greatest counted load, kN (NaN where nothing is counted).
    """

    item: str
    class_low_kN: FloatArray
    class_high_kN: FloatArray
    share: FloatArray
    exceedance_share: FloatArray
    equivalent_load_kN: dict[int, float]
    smallest_kN: float
    largest_kN: float


@dataclass(frozen=True)
class Collectives:
    """The load collectives of a sweep (:class:`CollectiveAccumulator`).

    Attributes
    ----------
    settings
        How they were counted.
    items
        One per :data:`ITEMS`, in that order.
    configurations
        Configurations of the sweep.
    counted_configurations
        Configurations counted: the load permitted, every wheel load finite and the weight
        positive (a configuration outside every row of a weight table has weight 0).
    counted_share
        The counted configurations' part of the weight of all configurations.
    cell_mm
        Side of the cells of the ``area`` weighting, mm (``None`` for the others).
    table_rows_without_configurations
        For ``table``: the rows (counted from 1) that hold no configuration of the sweep
        (their weight is lost); empty otherwise.
    log_without_configurations
        For ``log`` over a sweep: the rows of the log at no configuration of the sweep
        and their time, s (:class:`_LogWeights`); ``None`` otherwise.
    """

    settings: CollectiveSettings
    items: tuple[ItemCollective, ...]
    configurations: int
    counted_configurations: int
    counted_share: float
    cell_mm: float | None = None
    table_rows_without_configurations: tuple[int, ...] = ()
    log_without_configurations: tuple[int, float] | None = None

    def item(self, name: str) -> ItemCollective:
        """The collective of one item, by name."""
        return next(c for c in self.items if c.item == name)

    def table_rows(self) -> list[dict[str, Any]]:
        """The rows of ``collectives.csv``: ``item``, ``class_low_kN``, ``class_high_kN``,
        ``share``, ``exceedance_share``, items in :data:`ITEMS` order, classes rising."""
        return [{"item": c.item, "class_low_kN": float(lo), "class_high_kN": float(hi),
                 "share": float(s), "exceedance_share": float(e)}
                for c in self.items
                for lo, hi, s, e in zip(c.class_low_kN, c.class_high_kN, c.share,
                                        c.exceedance_share, strict=True)]

    def equivalent_rows(self) -> list[dict[str, Any]]:
        """The rows of ``equivalent_loads.csv``: ``item``, ``exponent``,
        ``equivalent_load_kN`` (NaN, written empty, where nothing is counted)."""
        return [{"item": c.item, "exponent": m, "equivalent_load_kN": c.equivalent_load_kN[m]}
                for c in self.items for m in self.settings.exponents]

    def summary_settings(self) -> dict[str, Any]:
        """``settings.collectives`` of ``summary.json``."""
        return {**self.settings.summary(), "area_cell_mm": self.cell_mm}

    def summary_results(self) -> dict[str, Any]:
        """``results.collectives`` of ``summary.json``."""
        out: dict[str, Any] = {
            "counted_configurations": self.counted_configurations,
            "counted_share": self.counted_share,
            "table_rows_without_configurations": list(self.table_rows_without_configurations),
            "equivalent_load_kN": {c.item: {f"m{m}": _num(c.equivalent_load_kN[m])
                                            for m in self.settings.exponents}
                                   for c in self.items},
        }
        if self.log_without_configurations is not None:  # only then: as before otherwise
            rows, time_s = self.log_without_configurations
            out["log_rows_without_configurations"] = rows
            out["log_time_without_configurations_s"] = time_s
        return out


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


# --------------------------------------------------------------------------------------
# The accumulator


@dataclass
class _ItemSums:
    """Per-class weight sums of one item, kept densely from class index ``low``."""

    low: int = 0
    weights: FloatArray = field(default_factory=lambda: np.zeros(0))
    powers: FloatArray = field(default_factory=lambda: np.zeros(0))
    smallest: float = math.inf
    largest: float = -math.inf

    def add(self, loads: FloatArray, width_kN: float, w: FloatArray | None,
            exponents: tuple[int, ...], scratch: _Scratch) -> None:
        """Count loads ``loads`` (kN, finite, 1-D) in classes ``floor(load / width_kN)``
        with weights ``w`` (``None``: every weight is 1, as for the ``positions``
        weighting); the temporaries are ``scratch``'s buffers.

        The least and greatest class come from the least and greatest load (division by
        a positive width and ``floor`` never reverse an order, so ``floor(min / width)``
        is the least class exactly), and where every load is positive F = max(load, 0)
        is the load itself: the same sums as forming them from every class and every F,
        in fewer passes over the loads.
        """
        if loads.size == 0:
            return
        smallest, largest = float(loads.min()), float(loads.max())
        lo, hi = math.floor(smallest / width_kN), math.floor(largest / width_kN)
        n = loads.size
        quotient = np.divide(loads, width_kN, out=scratch.get("quotient", n))
        np.floor(quotient, out=quotient)
        classes = scratch.get("classes", n, np.int64)
        np.copyto(classes, quotient, casting="unsafe")  # astype(np.int64)'s cast
        classes -= lo
        if self.weights.size == 0:
            self.low, self.weights = lo, np.zeros(hi - lo + 1)
        elif lo < self.low or hi >= self.low + self.weights.size:
            new_low = min(lo, self.low)
            grown = np.zeros(max(hi, self.low + self.weights.size - 1) - new_low + 1)
            grown[self.low - new_low:self.low - new_low + self.weights.size] = self.weights
            self.low, self.weights = new_low, grown
        counts = np.bincount(classes, weights=w, minlength=hi - lo + 1)
        self.weights[lo - self.low:hi - self.low + 1] += counts
        f = loads if smallest > 0.0 else np.maximum(loads, 0.0, out=scratch.get("F", n))
        powers = _powers(f, exponents, scratch)
        sums = np.array([float(np.sum(powers[m])) if w is None else float(np.dot(w, powers[m]))
                         for m in exponents])
        self.powers = sums if self.powers.size == 0 else self.powers + sums
        self.smallest = min(self.smallest, smallest)
        self.largest = max(self.largest, largest)


class _Scratch:
    """Buffers reused from one chunk to the next, by name (a new array for each
    temporary of each chunk costs more than the arithmetic: the memory is fresh each time,
    about 6× the time of the multiplications themselves)."""

    def __init__(self) -> None:
        self._buffers: dict[str, NDArray[Any]] = {}

    def get(self, name: str, n: int, dtype: type[np.generic] = np.float64) -> NDArray[Any]:
        """A 1-D buffer of ``n`` values of ``dtype`` (its contents undefined)."""
        buf = self._buffers.get(name)
        if buf is None or buf.size < n or buf.dtype != dtype:
            buf = self._buffers[name] = np.empty(max(n, _CHUNK), dtype=dtype)
        return buf[:n]


def _powers(f: FloatArray, exponents: tuple[int, ...], scratch: _Scratch | None = None
            ) -> dict[int, FloatArray]:
    """F^m for each whole m ≥ 1 of ``exponents``, by multiplications (F², F³ = F²·F,
    F⁴ = F²·F², F⁵ = F⁴·F, …: an even power squares its half, an odd one multiplies the
    power below by F), much cheaper than ``f**m`` through the library's ``pow``; equal to
    it to a few units in the last place. With ``scratch`` (1-D ``f``) the powers are
    written into its buffers (valid until the next call)."""
    cache: dict[int, FloatArray] = {1: f}

    def power(m: int) -> FloatArray:
        if m not in cache:
            out = None if scratch is None else scratch.get(f"F^{m}", f.size)
            if m % 2 == 0:
                half = power(m // 2)
                cache[m] = np.multiply(half, half, out=out)
            else:
                cache[m] = np.multiply(power(m - 1), f, out=out)
        return cache[m]

    return {m: power(m) for m in exponents}


def _extent(slews_deg: FloatArray, values_mm: ArrayLike, what: str) -> str:
    """The sweep's slew angles and a coordinate's span, for a message: ``slew angles 0 to
    90°, tip heights -3383 to 7385 mm``."""
    v = np.asarray(values_mm, dtype=float)
    span = f"{what} {v.min():.0f} to {v.max():.0f} mm" if v.size else "no positions"
    return f"slew angles {slews_deg.min():g} to {slews_deg.max():g}°, {span}"


class CollectiveAccumulator:
    """Load collectives of a sweep, fed block by block (:meth:`add`), or of a log's rows,
    fed with their weights (:meth:`add_rows`).

    Parameters
    ----------
    settings
        Weighting and class width.
    pose
        The arm poses of the working field (the sweep's positions; ``engine.pose``);
        ``None`` for an accumulator fed only by :meth:`add_rows`.
    slews_deg
        Every slew angle of the sweep, degrees (the ``table`` weighting divides each row's
        weight over all of the sweep's configurations in it); ``None`` with ``pose``.
    structure
        The track structure whose response is counted too (:data:`TRACK_ITEMS`).

    Raises
    ------
    InputError
        For ``table``, if no configuration of the sweep lies in a row of positive weight;
        for ``log``, if no row of the log lies at a configuration of the sweep.
    """

    def __init__(self, settings: CollectiveSettings, pose: ArmPose | None = None,
                 slews_deg: ArrayLike | None = None,
                 structure: TrackStructure | None = None) -> None:
        self.settings = settings
        #: The track structure whose response is counted too (:data:`TRACK_ITEMS`).
        self.structure = structure
        self.items = ITEMS if structure is None else (*ITEMS, *TRACK_ITEMS)
        self._position_weights: FloatArray | None = None
        self._table: _TableWeights | None = None
        self._log: _LogWeights | None = None
        self.cell_mm: float | None = None
        self._empty_rows: tuple[int, ...] = ()
        self._sums = {item: _ItemSums() for item in self.items}
        self._scratch = _Scratch()
        self.configurations = 0
        self.counted = 0
        self._weight_all = 0.0
        self._weight_counted = 0.0
        #: Whether the accumulator weighs a sweep's configurations (:meth:`add`).
        self.sweeps = pose is not None
        if pose is None:
            return
        slews = np.asarray(slews_deg, dtype=float)
        if settings.weighting == "log":
            assert settings.log is not None
            log = settings.log
            self._log = _LogWeights(log, slews, np.asarray(pose.u["load"], dtype=float),
                                    np.asarray(pose.v["load"], dtype=float))
            self.cell_mm = self._log.cell_mm
            if not (self._log.time > 0).any():
                extent = _extent(slews, pose.u["load"], "load-point radii")
                raise InputError(f"{log.source}: no row of the log lies at a configuration "
                                 f"of the sweep ({extent}): the log is of other slew angles "
                                 f"or load points")
        elif settings.weighting == "area":
            self._position_weights, self.cell_mm = area_weights(pose.u["O6"], pose.v["O6"])
        elif settings.weighting == "table":
            assert settings.table is not None
            table = settings.table
            self._table = _TableWeights(table, slews, np.asarray(pose.v["O6"], dtype=float))
            if not (self._table.per_configuration > 0).any():
                extent = _extent(slews, pose.v["O6"], "tip heights")
                raise InputError(f"{table.source}: no configuration of the sweep lies in a row "
                                 f"of positive weight ({extent})")
            self._empty_rows = tuple(int(r) + 1 for r in np.flatnonzero(self._table.counts == 0))

    def weights(self, slews_deg: ArrayLike, positions: int) -> FloatArray:
        """The weight of each configuration of a block, shape ``(S, P)`` (relative: those
        of a weight table scaled by a power of two, :class:`_TableWeights`)."""
        slews = np.atleast_1d(np.asarray(slews_deg, dtype=float))
        return self._weights(slews, slice(0, positions))

    def _weights(self, slews: FloatArray, positions: slice) -> FloatArray:
        n = positions.stop - positions.start
        if self._table is not None:
            return self._table.weights(slews, positions)
        if self._log is not None:
            return self._log.weights(slews, positions)
        if self._position_weights is not None:
            return np.broadcast_to(self._position_weights[positions], (slews.size, n))
        return np.ones((slews.size, n))

    def add(self, slews_deg: ArrayLike, wheel_n: ArrayLike, permitted: ArrayLike | None,
            response: dict[str, dict[str, FloatArray]] | None = None) -> None:
        """Count a block of the sweep.

        Parameters
        ----------
        slews_deg
            The block's slew angles, degrees, shape ``(S,)``.
        wheel_n
            Compressive wheel loads O11…O14, N, shape ``(4, S, P)`` (``Block.wheel_n``).
        permitted
            Where the load is permitted, shape ``(S, P)`` (``Block.permitted``); ``None``:
            everywhere (a sweep at the allowable load m_t itself).
        response
            The track's response of the block per rail (``"plus_x"``, ``"minus_x"``) and
            quantity (:func:`railspectrum.track.rail_response` of its wheels), if formed;
            else formed here where the accumulator has a track structure.
        """
        if not self.sweeps:
            raise ValueError("this accumulator was made without the sweep's positions: "
                             "feed it with add_rows")
        wheels = np.asarray(wheel_n, dtype=float)
        allowed = None if permitted is None else np.asarray(permitted, dtype=bool)
        slews = np.atleast_1d(np.asarray(slews_deg, dtype=float))
        s, p = wheels.shape[1:]
        # In chunks of about _CHUNK configurations (whole slew angles, or parts of one), so
        # that the temporaries stay small beside the block.
        per = max(1, _CHUNK // max(p, 1))
        for i in range(0, s, per):
            rows = slice(i, min(s, i + per))
            for j in range(0, p, _CHUNK):
                cols = slice(j, min(p, j + _CHUNK))
                part = None if response is None else {
                    rail: {q: v[rows, cols] for q, v in values.items()}
                    for rail, values in response.items()}
                self._add(slews[rows], wheels[:, rows, cols],
                          None if allowed is None else allowed[rows, cols], cols, part)

    def add_rows(self, wheel_n: ArrayLike, weights: ArrayLike,
                 response: dict[str, dict[str, FloatArray]] | None = None) -> None:
        """Count rows, each with its own weight (a log's rows weighted by their dwell, s).

        The same class sums as :meth:`add`: a row of weight 2 counts as two rows of weight
        1, and rows of weight 1 count as the configurations of the ``positions``
        weighting. A row is counted where its four wheel loads are finite and its weight
        is positive; every row happened, so none is left out for its load.

        Parameters
        ----------
        wheel_n
            Compressive wheel loads O11…O14, N, shape ``(4, N)``.
        weights
            The weight of each row, shape ``(N,)``, finite and ≥ 0 (seconds for a log).
        response
            The track's response per rail and quantity to these wheel loads
            (``railspectrum.sweep.rail_responses``), if formed; else formed here where the
            accumulator has a track structure.
        """
        wheels = np.asarray(wheel_n, dtype=float)
        w = np.asarray(weights, dtype=float).reshape(-1)
        if wheels.ndim != 2 or wheels.shape != (4, w.size):
            raise ValueError(f"add_rows: wheel_n must have the shape (4, {w.size}) of the "
                             f"weights, got {wheels.shape}")
        if not np.all(np.isfinite(w) & (w >= 0.0)):
            raise ValueError("add_rows: every weight must be finite and ≥ 0")
        for a in range(0, w.size, _CHUNK):
            rows = slice(a, min(w.size, a + _CHUNK))
            part = None if response is None else {
                rail: {q: v[rows] for q, v in values.items()}
                for rail, values in response.items()}
            wheels_part = wheels[:, rows]
            counted = np.isfinite(wheels_part).all(axis=0) & (w[rows] > 0)
            self._weight_all += float(np.sum(w[rows]))
            self._count(wheels_part, counted, w[rows][counted], part)

    def _add(self, slews: FloatArray, wheels: FloatArray,
             permitted: NDArray[np.bool_] | None, positions: slice,
             response: dict[str, dict[str, FloatArray]] | None = None) -> None:
        counted: NDArray[np.bool_] = np.asarray(np.isfinite(wheels).all(axis=0))
        if permitted is not None:
            counted &= permitted
        wc: FloatArray | None
        if self._table is None and self._position_weights is None and self._log is None:
            # ``positions``: every weight is 1, the weight sums are counts (exact).
            wc = None
            self._weight_all += float(counted.size)
        else:
            w = self._weights(slews, positions)
            counted &= w > 0
            self._weight_all += float(np.sum(w))
            wc = w[counted]
        self._count(wheels, counted, wc, response)

    def _count(self, wheels: FloatArray, counted: NDArray[np.bool_], wc: FloatArray | None,
               response: dict[str, dict[str, FloatArray]] | None) -> None:
        """Count the loads of ``wheels`` (4, …) where ``counted`` (the shape of one wheel's
        loads), with the weights ``wc`` of the counted ones (``None``: each 1)."""
        n_counted = int(counted.sum())
        self._weight_counted += float(n_counted) if wc is None else float(np.sum(wc))
        self.configurations += counted.size
        self.counted += n_counted
        width = self.settings.class_width_kN
        every = n_counted == counted.size  # then loads[counted] is loads itself
        scratch = self._scratch
        for item in ITEMS:
            loads = item_loads_kN(wheels, item,
                                  out=scratch.get("loads", counted.size).reshape(counted.shape))
            self._sums[item].add(loads.ravel() if every else loads[counted], width, wc,
                                 self.settings.exponents, scratch)
        if self.structure is None:
            return
        if response is None:  # else formed by the sweep for the block, once
            response = {rail: rail_response(wheels[i], wheels[j], self.structure)
                        for rail, (i, j) in _RAIL_WHEELS.items()}
        for item, (rail, quantities) in TRACK_ITEMS.items():
            values = response[rail][quantities[0]]
            for q in quantities[1:]:
                values = np.fmax(values, response[rail][q])
            self._sums[item].add(values.ravel() if every else values[counted], width, wc,
                                 self.settings.exponents, scratch)

    def result(self) -> Collectives:
        """The collectives of everything added so far."""
        width = self.settings.class_width_kN
        items = []
        for item in self.items:
            sums = self._sums[item]
            k = sums.low + np.arange(sums.weights.size)
            # From the top down: the exceedance of the lowest class is the total itself.
            above = np.cumsum(sums.weights[::-1])[::-1]
            total = float(above[0]) if above.size else 0.0
            if total > 0:
                share, exceed = sums.weights / total, above / total
            else:
                k, share, exceed = k[:0], sums.weights[:0], above[:0]
            eq = {m: (float((sums.powers[i] / total) ** (1.0 / m)) if total > 0 else math.nan)
                  for i, m in enumerate(self.settings.exponents)}
            items.append(ItemCollective(
                item, np.asarray(k * width, dtype=np.float64),
                np.asarray((k + 1) * width, dtype=np.float64), share, exceed, eq,
                sums.smallest if total > 0 else math.nan,
                sums.largest if total > 0 else math.nan))
        return Collectives(
            self.settings, tuple(items), self.configurations, self.counted,
            self._weight_counted / self._weight_all if self._weight_all > 0 else 0.0,
            self.cell_mm, self._empty_rows,
            None if self._log is None else self._log.lost)

