"""Replay a rated-capacity indicator's log: wheel-load histories, rainflow cycles and
damage-equivalent loads (docs/replay.md).

A log (``LOG.csv``) has one row per record: the time, the load on the hook, the load
point's radius and height, the slew angle, and optionally the duty, the cant, the gradient
and the three strokes. :func:`read_log` reads and checks it; :func:`replay` evaluates every
row with the model:

- rows with the strokes logged are exact: :meth:`railspectrum.engine.Engine.evaluate_rows`
  at that configuration, slew angle and load (the very kernel of
  :func:`railspectrum.engine.evaluate_point`), and the logged radius and height are checked
  against the strokes' own (:data:`POSE_TOLERANCE_MM`);
- rows without them take the configuration the chart rates at that (radius, height)
  (:func:`railspectrum.chart.lift_capacity`, the all-round column: the one with the largest
  rated mass), and the spread of each wheel load over the family of configurations that
  reach the point (``_min``/``_max``), sampled at :data:`FAMILY_SAMPLES` lengths of C3 over
  each feasible interval of the redundancy, both elbow branches, and the chart's own.

Where the track has a structure (the machine file's ``[track]`` or ``--track FILE``),
each row also gets the track's response to its wheel loads
(:func:`railspectrum.sweep.track_columns`: rail bending, rail-seat load and ballast
pressure per rail, as ``positions.parquet`` has them). The rows' load collectives are
counted weighted by their time (:meth:`railspectrum.collectives.CollectiveAccumulator.
add_rows`, ``Replay.collectives``), and :func:`geometric_collectives` gives those of
``run``'s sweep beside them.

:func:`rainflow_cycles` counts a history by ASTM E1049-85 (the ``rainflow`` package) and
:func:`equivalent_range` gives ΔF_eq = (Σ nᵢ·ΔFᵢ^m / N_ref)^(1/m).
"""

from __future__ import annotations

import csv
import gc
import hashlib
import io
import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from datetime import UTC
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from railspectrum.collectives import (
    DEFAULT_CLASS_WIDTH_KN,
    CollectiveAccumulator,
    Collectives,
    CollectiveSettings,
    LogTime,
)
from railspectrum.errors import InputError
from railspectrum.gravity import gravity_vector
from railspectrum.machine import Machine
from railspectrum.support import SupportModel
from railspectrum.track import TrackStructure

__all__ = [
    "CHART_GRID_MM",
    "EXPONENTS",
    "FAMILY_SAMPLES",
    "ITEMS",
    "POSE_TOLERANCE_MM",
    "REFERENCE_CYCLES",
    "Log",
    "Replay",
    "equivalent_range",
    "example_log",
    "geometric_collectives",
    "log_time",
    "parse_log",
    "rainflow_cycles",
    "read_log",
    "replay",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Columns every log has (``time`` or ``time_s`` besides).
REQUIRED = ("load_kg", "radius_mm", "height_mm", "slew_deg")
#: Columns a log may have.
OPTIONAL = ("duty", "cant_mm", "gradient_permille", "c3_mm", "c4_mm", "c5_mm")
STROKES = ("c3_mm", "c4_mm", "c5_mm")
#: Logged radius and height farther than this from the strokes' own flag the row, mm.
POSE_TOLERANCE_MM = 50.0
#: Lengths of C3 sampled over each feasible interval of the redundancy (ends included).
FAMILY_SAMPLES = 17
#: Wöhler exponents of equivalent_loads.csv.
EXPONENTS = (3, 4, 5)
#: The default reference number of cycles N_ref.
REFERENCE_CYCLES = 2e6
#: The items counted: the four wheels, the two rails, the two axles.
ITEMS = ("O11_kN", "O12_kN", "O13_kN", "O14_kN", "rail_+x_kN", "rail_-x_kN",
         "axle_front_kN", "axle_rear_kN")
#: The side of the grid of load points from which rows without strokes take the chart's
#: configuration and the family's intervals where the log has more distinct points than
#: the grid has nodes around them, mm (docs/replay.md "Speed").
CHART_GRID_MM = 100.0
#: Rows evaluated at once without strokes (each with its whole sampled family).
_FAMILY_ROWS = 4096
#: The largest slope of gradient accepted, ‰.
_MAX_GRADIENT = 500.0


@dataclass(frozen=True)
class Log:
    """A log read and checked (:func:`read_log`). Arrays have one value per kept row."""

    source: str
    rows: NDArray[np.int64]
    """The file's line number of each kept row (the header is line 1)."""
    time_s: FloatArray
    """Seconds from the first row."""
    time_text: list[str] | None
    """The ``time`` column as written (ISO 8601), or ``None`` for ``time_s``."""
    load_kg: FloatArray
    radius_mm: FloatArray
    height_mm: FloatArray
    slew_deg: FloatArray
    duty: list[str]
    cant_mm: FloatArray
    gradient_permille: FloatArray
    strokes_mm: FloatArray
    """Shape ``(3, N)``; NaN where a row has no strokes."""
    skipped: int = 0
    synthetic: bool = False
    columns: tuple[str, ...] = field(default=())
    sha256: str = ""
    """sha256 of the log file's bytes (of the text as UTF-8 for a log not read from a
    file)."""

    @property
    def size(self) -> int:
        return int(self.load_kg.size)

    @property
    def has_strokes(self) -> BoolArray:
        out: BoolArray = np.all(np.isfinite(self.strokes_mm), axis=0)
        return out

    @property
    def dwell_s(self) -> FloatArray:
        """The time each row stands for: to the next row (the last: the previous step)."""
        t = self.time_s
        if t.size < 2:
            return np.ones(t.size)
        d = np.diff(t)
        out: FloatArray = np.append(d, d[-1])
        return out


class _Bad(Exception):
    def __init__(self, column: str, reason: str) -> None:
        super().__init__(column, reason)
        self.column = column
        self.reason = reason


def read_log(path: str | Path, machine: Machine, *, duty: str | None = None,
             skip_bad_rows: bool = False) -> Log:
    """Read ``LOG.csv`` (docs/replay.md "The log").

    Raises
    ------
    InputError
        ``LOG.csv: row N: column: reason`` for the first bad row (unless
        ``skip_bad_rows``), or ``LOG.csv: …`` for a file that is not a log at all.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise InputError(f"{p.name}: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{p.name}: not UTF-8 text") from None
    log = parse_log(text, p.name, machine, duty=duty, skip_bad_rows=skip_bad_rows)
    return replace(log, sha256=hashlib.sha256(data).hexdigest())


def log_time(log: Log) -> LogTime:
    """Where the log's rows stood and for how long: the ``log`` weighting of the
    collectives (:class:`railspectrum.collectives.LogTime`), from the logged slew angle,
    radius and height of each row and its dwell (:attr:`Log.dwell_s`)."""
    return LogTime(log.slew_deg, log.radius_mm, log.height_mm, log.dwell_s, log.source,
                   log.sha256)


def _number(text: str, column: str) -> float:
    t = text.strip()
    if not t:
        raise _Bad(column, "empty")
    try:
        x = float(t)
    except ValueError:
        raise _Bad(column, f"not a number: {t[:40]!r}") from None
    if not math.isfinite(x):
        raise _Bad(column, f"not a finite number: {t[:40]!r}")
    return x


def _iso_seconds(text: str) -> float:
    from datetime import datetime

    t = text.strip()
    if not t:
        raise _Bad("time", "empty")
    try:
        d = datetime.fromisoformat(t.replace("Z", "+00:00"))
    except ValueError:
        raise _Bad("time", f"not an ISO 8601 date and time: {t[:40]!r}") from None
    if d.tzinfo is None:
        d = d.replace(tzinfo=UTC)
    return d.timestamp()


def parse_log(text: str, source: str, machine: Machine, *, duty: str | None = None,
              skip_bad_rows: bool = False, synthetic: bool = False) -> Log:
    """:func:`read_log` of the text of a log (``source`` names it in messages)."""
    reader = csv.reader(io.StringIO(text))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise InputError(f"{source}: empty: give a header line and rows") from None
    except csv.Error as exc:
        raise InputError(f"{source}: row 1: {exc}") from None
    where = {name: k for k, name in enumerate(header)}
    if len(where) != len(header):
        twice = sorted({h for h in header if header.count(h) > 1})
        raise InputError(f"{source}: row 1: {twice[0]}: named twice")
    time_col = "time" if "time" in where else "time_s" if "time_s" in where else None
    if time_col is None:
        raise InputError(f"{source}: row 1: time: missing (give time, ISO 8601, or time_s, "
                         f"seconds)")
    for name in REQUIRED:
        if name not in where:
            raise InputError(f"{source}: row 1: {name}: missing")
    unknown = [h for h in header if h not in (*REQUIRED, *OPTIONAL, "time", "time_s")]
    if unknown:
        raise InputError(f"{source}: row 1: {unknown[0]}: not a column of a log (the columns: "
                         f"time or time_s, {', '.join(REQUIRED)}, and optionally "
                         f"{', '.join(OPTIONAL)})")
    some = [c for c in STROKES if c in where]
    if some and len(some) != 3:
        missing = next(c for c in STROKES if c not in where)
        raise InputError(f"{source}: row 1: {missing}: missing (give all three strokes or "
                         f"none)")
    names = {d.name for d in machine.duties}
    default_duty = machine.duty(duty).name
    with _no_cyclic_gc():  # millions of small lists: nothing cyclic to collect
        fast = _all_good_log(text, source, header, machine, default_duty, synthetic)
        if fast is not None:
            return fast
        return _rows_log(reader, text, source, header, machine, default_duty, names,
                         skip_bad_rows, synthetic)


@contextmanager
def _no_cyclic_gc() -> Iterator[None]:
    """Python's cyclic garbage collector off for a while (reading a log makes millions of
    lists and strings, none in a cycle; the collector would walk them again and again: a
    million rows read in a fifth of the time without it)."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def _rows_log(reader: Any, text: str, source: str, header: list[str], machine: Machine,
              default_duty: str, names: set[str], skip_bad_rows: bool, synthetic: bool
              ) -> Log:
    """:func:`parse_log` row by row: the first bad row said (or skipped and counted)."""
    where = {name: k for k, name in enumerate(header)}
    time_col = "time" if "time" in where else "time_s"
    some = [c for c in STROKES if c in where]
    base_cant, base_grad = machine.track.cant_mm, machine.track.gradient_permille
    cant_base = machine.track.cant_base_mm
    cyls = machine.cylinders
    out: dict[str, list[Any]] = {k: [] for k in ("row", "t", "tt", "load", "r", "h", "s",
                                                  "duty", "cant", "grad", "c")}
    skipped = 0
    last_t = -math.inf
    line = 1
    while True:
        try:
            cells = next(reader)
        except StopIteration:
            break
        except csv.Error as exc:
            line += 1
            if not skip_bad_rows:
                raise InputError(f"{source}: row {line}: {exc}") from None
            skipped += 1
            continue
        line = reader.line_num
        if not cells or all(not c.strip() for c in cells):
            continue
        try:
            if len(cells) != len(header):
                raise _Bad("row", f"{len(cells)} cells, the header has {len(header)}")

            def cell(name: str, cells: list[str] = cells) -> str:
                return cells[where[name]]

            if time_col == "time":
                t = _iso_seconds(cell("time"))
            else:
                t = _number(cell("time_s"), "time_s")
            if not t > last_t:
                raise _Bad(time_col, "not after the previous row's")
            load = _number(cell("load_kg"), "load_kg")
            if load < 0:
                raise _Bad("load_kg", f"negative: {load:g}")
            r = _number(cell("radius_mm"), "radius_mm")
            if r < 0:
                raise _Bad("radius_mm", f"negative: {r:g}")
            h = _number(cell("height_mm"), "height_mm")
            s = _number(cell("slew_deg"), "slew_deg")
            if abs(s) > 3600.0:
                raise _Bad("slew_deg", f"beyond ±3,600°: {s:g}")
            d = default_duty
            if "duty" in where and cell("duty").strip():
                d = cell("duty").strip()
                if d not in names:
                    raise _Bad("duty", f"not a duty of the machine: {d!r} (its duties: "
                                       f"{', '.join(repr(n) for n in sorted(names))})")
            cant = base_cant
            if "cant_mm" in where and cell("cant_mm").strip():
                cant = _number(cell("cant_mm"), "cant_mm")
                if abs(cant) >= cant_base:
                    raise _Bad("cant_mm", f"{cant:g} mm is not below the cant base "
                                          f"{cant_base:g} mm")
            grad = base_grad
            if "gradient_permille" in where and cell("gradient_permille").strip():
                grad = _number(cell("gradient_permille"), "gradient_permille")
                if abs(grad) > _MAX_GRADIENT:
                    raise _Bad("gradient_permille", f"beyond ±{_MAX_GRADIENT:g} ‰: {grad:g}")
            c = [math.nan] * 3
            if some:
                given = [cell(k).strip() for k in STROKES]
                if any(given):
                    for k, name in enumerate(STROKES):
                        c[k] = _number(given[k], name)
                        lo, hi = cyls[k].length_min_mm, cyls[k].length_max_mm
                        if not lo <= c[k] <= hi:
                            raise _Bad(name, f"{c[k]:g} mm is outside the cylinder's range "
                                             f"{lo:g}…{hi:g} mm")
        except _Bad as bad:
            if not skip_bad_rows:
                raise InputError(f"{source}: row {line}: {bad.column}: {bad.reason}") from None
            skipped += 1
            continue
        last_t = t
        out["row"].append(line)
        out["t"].append(t)
        if time_col == "time":
            out["tt"].append(cell("time").strip())
        out["load"].append(load)
        out["r"].append(r)
        out["h"].append(h)
        out["s"].append(s)
        out["duty"].append(d)
        out["cant"].append(cant)
        out["grad"].append(grad)
        out["c"].append(c)
    if not out["row"]:
        raise InputError(f"{source}: no rows to replay"
                         + (f" ({skipped} bad rows skipped)" if skipped else ""))
    times = np.array(out["t"], dtype=float)
    strokes = np.array(out["c"], dtype=float).reshape(-1, 3).T.copy()
    return Log(source, np.array(out["row"], dtype=np.int64), times - times[0],
               out["tt"] if time_col == "time" else None,
               np.array(out["load"], dtype=float), np.array(out["r"], dtype=float),
               np.array(out["h"], dtype=float), np.array(out["s"], dtype=float),
               out["duty"], np.array(out["cant"], dtype=float),
               np.array(out["grad"], dtype=float), strokes, skipped, synthetic,
               tuple(header), hashlib.sha256(text.encode("utf-8")).hexdigest())


def _all_good_log(text: str, source: str, header: list[str], machine: Machine,
                  default_duty: str, synthetic: bool) -> Log | None:
    """The log of a text all of whose rows are good, read by columns (numpy converts a
    column of numbers at once, as ``float`` converts each), or ``None`` where anything is
    not plain: a quote or a lone carriage return in the text, a row of another width, a
    cell that is not a number, any check of :func:`parse_log`'s that fails. Then
    :func:`parse_log` reads the text row by row, and says (or skips) the first bad row
    itself: this reading only makes a good log faster, with the same values."""
    if "\r" in text.replace("\r\n", ""):
        return None
    where = {name: k for k, name in enumerate(header)}
    body = text.replace("\r\n", "\n")
    if '"' in body:  # quoted cells: csv's reading, where a row is a line
        split = list(csv.reader(io.StringIO(body)))[1:]
        if len(split) != body.count("\n") - (1 if body.endswith("\n") else 0):
            return None  # a cell spans lines
    else:
        split = [ln.split(",") for ln in body.split("\n")[1:]]
    # split[k] is the file's line k + 2
    keep = [k for k, cells in enumerate(split)
            if cells and (cells[0].strip() or any(c.strip() for c in cells))]
    width = len(header)
    rows = [split[k] for k in keep]
    if not rows or any(len(r) != width for r in rows):
        return None
    cols = list(zip(*rows, strict=True))

    def given(name: str) -> tuple[str, ...] | None:
        return cols[where[name]] if name in where else None

    def numbers(cells: tuple[str, ...] | list[str]) -> FloatArray:
        out: FloatArray = np.array(cells, dtype=float)
        if not np.all(np.isfinite(out)):
            raise ValueError("not finite")
        return out

    def optional(name: str, base: float) -> FloatArray:
        cells = given(name)
        if cells is None:
            return np.full(len(rows), base)
        stripped = [c.strip() for c in cells]
        if all(stripped):
            return numbers(stripped)
        return np.array([float(c) if c else base for c in stripped], dtype=float)

    track = machine.track
    try:
        time_text = given("time")
        if time_text is not None:
            times = np.array([_iso_seconds(c) for c in time_text], dtype=float)
        else:
            times = numbers(cols[where["time_s"]])
        load, radius = numbers(cols[where["load_kg"]]), numbers(cols[where["radius_mm"]])
        height, slew = numbers(cols[where["height_mm"]]), numbers(cols[where["slew_deg"]])
        cant = optional("cant_mm", track.cant_mm)
        grad = optional("gradient_permille", track.gradient_permille)
        duty_cells = given("duty")
        duties = [default_duty] * len(rows) if duty_cells is None else \
            [c.strip() or default_duty for c in duty_cells]
        strokes = np.full((3, len(rows)), math.nan)
        if "c3_mm" in where:
            cells3 = [[c.strip() for c in cols[where[k]]] for k in STROKES]
            if all(all(c) for c in cells3):  # every row has its strokes
                strokes = np.stack([numbers(c) for c in cells3])
            else:
                logged = [bool(a or b or c) for a, b, c in zip(*cells3, strict=True)]
                rows_with = np.flatnonzero(logged)
                for k in range(3):
                    strokes[k, rows_with] = numbers([cells3[k][i] for i in rows_with])
    except (ValueError, _Bad):
        return None
    names = {d.name for d in machine.duties}
    if not (np.all(np.diff(times) > 0) and np.all(load >= 0) and np.all(radius >= 0)
            and np.all(np.abs(slew) <= 3600.0) and np.all(np.isfinite(cant))
            and np.all(np.abs(cant) < track.cant_base_mm) and np.all(np.isfinite(grad))
            and np.all(np.abs(grad) <= _MAX_GRADIENT) and set(duties) <= names):
        return None
    for k, cyl in enumerate(machine.cylinders):
        c = strokes[k][np.isfinite(strokes[k])]
        if not np.all((cyl.length_min_mm <= c) & (c <= cyl.length_max_mm)):
            return None
    return Log(source, np.array(keep, dtype=np.int64) + 2, times - times[0],
               [c.strip() for c in time_text] if time_text is not None else None,
               load, radius, height, slew, duties, cant, grad, strokes, 0, synthetic,
               tuple(header), hashlib.sha256(text.encode("utf-8")).hexdigest())


# --------------------------------------------------------------------------------------
# Evaluation


@dataclass(frozen=True)
class Replay:
    """Every row of a log evaluated (:func:`replay`): ``columns`` holds replay.parquet's
    computed columns, one value per row; ``collectives`` the rows' load collectives
    weighted by their time; ``structure`` the track structure whose response is in the
    columns (``None``: no structure, no such columns)."""

    log: Log
    columns: dict[str, NDArray[Any]]
    tool_mass_kg: float
    max_wheel_load_kN: float | None
    collectives: Collectives | None = None
    structure: TrackStructure | None = None

    def item(self, name: str) -> FloatArray:
        out: FloatArray = self.columns[name]
        return out


def _groups(log: Log, select: BoolArray) -> dict[tuple[str, float, float], NDArray[np.intp]]:
    """Row indices of ``select`` grouped by (duty, cant, gradient)."""
    groups: dict[tuple[str, float, float], list[int]] = {}
    for i in np.flatnonzero(select):
        groups.setdefault((log.duty[i], float(log.cant_mm[i]),
                           float(log.gradient_permille[i])), []).append(int(i))
    return {k: np.array(v, dtype=np.intp) for k, v in groups.items()}


def _evaluate(machine: Machine, strokes: FloatArray, slew: FloatArray, load: FloatArray,
              gravity: FloatArray, support: SupportModel, duty: str
              ) -> tuple[FloatArray, FloatArray, Any]:
    """Wheel loads (4, n) N, rated mass (n,) kg and the pose of n paired configurations."""
    from railspectrum.engine import Engine
    from railspectrum.kinematics import arm_pose

    pose = arm_pose(machine, strokes)
    b = Engine(machine, pose, gravity, support, duty).evaluate_rows(slew, load)
    return b.wheel_n[:, 0, :], b.mt_kg[0], pose


def replay(machine: Machine, log: Log, support: SupportModel = "no-tension", *,
           class_width_kN: float = DEFAULT_CLASS_WIDTH_KN,
           chart_grid_mm: float | None = CHART_GRID_MM) -> Replay:
    """Evaluate every row of ``log`` (module docstring).

    Parameters
    ----------
    machine
        The machine, on its track (a track structure adds the track's columns).
    log
        The log (:func:`read_log`).
    support
        The support model of the wheel loads with the axle locked.
    class_width_kN
        The width of the load classes of ``Replay.collectives``, kN (in the unit of each
        track item for those).
    chart_grid_mm
        Rows without strokes: the side of the grid of load points on which the chart's
        configuration and the family's intervals are searched and interpolated, mm
        (:data:`CHART_GRID_MM`; docs/replay.md "Speed"); ``None``: searched at every
        distinct point of the log.
    """
    n = log.size
    tool = machine.tool.mass_kg
    total = log.load_kg + tool
    wheels = np.full((4, n), np.nan)
    lo = np.full((4, n), np.nan)
    hi = np.full((4, n), np.nan)
    rated = np.full(n, np.nan)
    pose_err = np.full(n, np.nan)
    used = np.full((3, n), np.nan)
    exact = log.has_strokes
    base = machine.track.cant_base_mm
    for (duty, cant, grad), idx in _groups(log, exact).items():
        g = gravity_vector(cant, grad, base)
        w, mt, pose = _evaluate(machine, log.strokes_mm[:, idx], log.slew_deg[idx],
                                total[idx], g, support, duty)
        wheels[:, idx] = w
        rated[idx] = mt
        used[:, idx] = log.strokes_mm[:, idx]
        pose_err[idx] = np.hypot(pose.u["load"] - log.radius_mm[idx],
                                 pose.v["load"] - log.height_mm[idx])
    for (duty, cant, grad), idx in _groups(log, ~exact).items():
        g = gravity_vector(cant, grad, base)
        _family_rows(machine, log, idx, total, g, support, duty, wheels, lo, hi, rated, used,
                     chart_grid_mm)
    cols: dict[str, NDArray[Any]] = {}
    names = ("O11", "O12", "O13", "O14")
    for k, name in enumerate(names):
        cols[f"{name}_kN"] = wheels[k] / 1e3
    if not bool(exact.all()):
        for k, name in enumerate(names):
            cols[f"{name}_min_kN"] = lo[k] / 1e3
            cols[f"{name}_max_kN"] = hi[k] / 1e3
    kn = wheels / 1e3
    cols["rail_+x_kN"] = kn[0] + kn[1]
    cols["rail_-x_kN"] = kn[2] + kn[3]
    cols["axle_front_kN"] = kn[0] + kn[2]
    cols["axle_rear_kN"] = kn[1] + kn[3]
    cols["rated_kg"] = rated
    with np.errstate(divide="ignore", invalid="ignore"):
        cols["utilisation"] = np.where(rated > 0, total / rated, np.inf)
    cols["over_rated"] = ~(total <= rated * (1.0 + 1e-12))
    most = machine.track.max_wheel_load_kN
    finite = np.where(np.isfinite(kn), kn, -np.inf)
    cols["over_max_wheel_load"] = (np.max(finite, axis=0) > most * (1 + 1e-12)) \
        if most is not None else np.zeros(n, dtype=bool)
    least = np.full(n, np.nan)
    for d in machine.duties:
        if d.min_wheel_load_kN is not None:
            least[np.array([x == d.name for x in log.duty])] = d.min_wheel_load_kN
    low = np.where(np.isfinite(kn), kn, np.inf)
    cols["under_min_wheel_load"] = np.isfinite(least) & (np.min(low, axis=0) < least)
    cols["strokes_logged"] = exact
    cols["used_c3_mm"], cols["used_c4_mm"], cols["used_c5_mm"] = used
    cols["pose_error_mm"] = pose_err
    cols["pose_mismatch"] = np.isfinite(pose_err) & (pose_err > POSE_TOLERANCE_MM)
    cols["reached"] = np.all(np.isfinite(used), axis=0)
    structure = machine.track.structure
    response = None
    if structure is not None:
        from railspectrum.sweep import rail_responses, track_columns

        response = rail_responses(structure, wheels)
        cols.update(track_columns(structure, wheels, response))
    # The collectives by time: each row at its own configuration, slew angle and load,
    # weighted by its dwell (rows without a static solution or out of reach: not counted).
    acc = CollectiveAccumulator(CollectiveSettings("log", class_width_kN, log=log_time(log)),
                                structure=structure)
    acc.add_rows(wheels, log.dwell_s, response)
    return Replay(log, cols, tool, most, acc.result(), structure)


def geometric_collectives(machine: Machine, duty: str | None = None,
                          support: SupportModel = "no-tension",
                          class_width_kN: float = DEFAULT_CLASS_WIDTH_KN) -> Collectives:
    """The load collectives of ``run``'s sweep of the machine, beside a replay's: every
    configuration of the working field counted once (weighting ``positions``) at the
    allowable load m_t, at the default positions, over the whole circle by 2° (or the
    working field's slew range): what ``railspectrum run MACHINE --slew 0:358:2 --duty
    DUTY --support SUPPORT --class-width W`` writes as collectives.csv. The whole circle,
    not the angles a symmetry would allow: a log's slew angles are the whole circle, and
    an angle folded by a mirror exchanges the wheels."""
    from railspectrum.sweep import SweepSettings, run_sweep
    from railspectrum.symmetry import default_slew_deg

    slews = default_slew_deg(machine, duty, support, symmetric=False).slew_deg
    result = run_sweep(machine, SweepSettings(slews, support=support, duty=duty),
                       keep_positions=False,
                       collectives=CollectiveSettings("positions", class_width_kN))
    assert result.collectives is not None
    return result.collectives


def _family_rows(machine: Machine, log: Log, idx: NDArray[np.intp], total: FloatArray,
                 gravity: FloatArray, support: SupportModel, duty: str, wheels: FloatArray,
                 lo: FloatArray, hi: FloatArray, rated: FloatArray, used: FloatArray,
                 grid_mm: float | None) -> None:
    """Rows without strokes (one duty and gravity): the chart's configuration and the
    family's spread, into the arrays."""
    keys = np.stack([log.radius_mm[idx], log.height_mm[idx]])
    points, inverse = np.unique(keys, axis=1, return_inverse=True)
    inverse = inverse.reshape(-1)
    chosen, fam, start, count = _point_families(machine, points, gravity, duty, grid_mm)
    have = np.all(np.isfinite(chosen), axis=0)
    # The chart's configuration at each row.
    rows_ok = have[inverse]
    sel = idx[rows_ok]
    if sel.size:
        w, mt, _ = _evaluate(machine, chosen[:, inverse[rows_ok]], log.slew_deg[sel],
                             total[sel], gravity, support, duty)
        wheels[:, sel] = w
        rated[sel] = mt
        used[:, sel] = chosen[:, inverse[rows_ok]]
    # The family at each row, a block of rows at a time.
    for a in range(0, sel.size, _FAMILY_ROWS):
        part = sel[a:a + _FAMILY_ROWS]
        pts = inverse[rows_ok][a:a + _FAMILY_ROWS]
        reps = count[pts]
        row_of = np.repeat(np.arange(part.size), reps)
        offs = np.arange(row_of.size) - np.repeat(np.cumsum(reps) - reps, reps)
        which = start[pts][row_of] + offs
        w, _, _ = _evaluate(machine, fam[:, which], log.slew_deg[part][row_of],
                            total[part][row_of], gravity, support, duty)
        bounds = np.cumsum(reps) - reps
        for k in range(4):
            lo[k, part] = np.fmin.reduceat(w[k], bounds)
            hi[k, part] = np.fmax.reduceat(w[k], bounds)


def _point_families(machine: Machine, points: FloatArray, gravity: FloatArray, duty: str,
                    grid_mm: float | None
                    ) -> tuple[FloatArray, FloatArray, NDArray[np.intp], NDArray[np.intp]]:
    """The chart's configuration at each load point (3, P) (NaN: out of reach) and its
    family: the configurations ``fam`` (3, M), those of point p at ``start[p]`` …
    ``start[p] + count[p]``, the chart's own among them.

    Exact (:func:`_exact_families`) where ``grid_mm`` is ``None`` or the grid would need
    as many chart searches as the points themselves; else interpolated on the grid
    (:func:`_grid_families`) where that is bounded, exact elsewhere.
    """
    if grid_mm is None:
        return _exact_families(machine, points, gravity, duty)
    corners = _corners(points, grid_mm)
    nodes, node_of = np.unique(corners[0].reshape(2, -1), axis=1, return_inverse=True)
    if nodes.shape[1] >= points.shape[1]:
        return _exact_families(machine, points, gravity, duty)
    chosen, fam, start, count, regular = _grid_families(
        machine, points, corners, nodes, node_of.reshape(corners[1].shape), gravity, duty,
        grid_mm)
    rest = np.flatnonzero(~regular)
    if rest.size:
        c2, f2, s2, n2 = _exact_families(machine, points[:, rest], gravity, duty)
        chosen[:, rest] = c2
        start[rest] = s2 + fam.shape[1]
        count[rest] = n2
        fam = np.concatenate([fam, f2], axis=1)
    return chosen, fam, start, count


def _exact_families(machine: Machine, points: FloatArray, gravity: FloatArray, duty: str
                    ) -> tuple[FloatArray, FloatArray, NDArray[np.intp], NDArray[np.intp]]:
    """:func:`_point_families` searched at each point: the chart's search
    (:func:`railspectrum.chart.lift_capacity`, all round) and FAMILY_SAMPLES lengths of C3
    over each feasible interval of the redundancy, per branch."""
    from railspectrum.chart import ALL_ROUND, ChartGeometry, feasible_intervals, lift_capacity

    cap = lift_capacity(machine, points[0], points[1], gravity=gravity, duty=duty)
    mode = next(k for k, m in enumerate(cap.modes) if m.name == ALL_ROUND)
    chosen = cap.strokes_mm[:, mode, :].copy()  # (3, P)
    geo = ChartGeometry.of(machine)
    tip_u = points[0].astype(float).copy()
    tip_v = points[1] + machine.tool.load_offset_mm
    iv = feasible_intervals(geo, tip_u, tip_v, 256)
    frac = np.linspace(0.0, 1.0, FAMILY_SAMPLES)
    ts = iv.lo[:, None] + (iv.hi - iv.lo)[:, None] * frac[None, :]
    ok, strokes, _ = geo.feasible(ts, tip_u[iv.cell][:, None], tip_v[iv.cell][:, None],
                                  iv.branch[:, None])
    cell = np.broadcast_to(iv.cell[:, None], ts.shape)[ok]
    return (chosen, *_gathered(chosen, cell, strokes[:, ok]))


def _gathered(chosen: FloatArray, cell: NDArray[np.intp], fam: FloatArray
              ) -> tuple[FloatArray, NDArray[np.intp], NDArray[np.intp]]:
    """The family's configurations ``fam`` of the points ``cell`` with each point's chosen
    one added, ordered by point: (fam, start, count)."""
    have = np.all(np.isfinite(chosen), axis=0)
    cell = np.concatenate([cell, np.flatnonzero(have)])
    fam = np.concatenate([fam, chosen[:, have]], axis=1)
    order = np.argsort(cell, kind="stable")
    cell, fam = cell[order], fam[:, order]
    n = chosen.shape[1]
    start = np.searchsorted(cell, np.arange(n))
    count = np.searchsorted(cell, np.arange(n), side="right") - start
    return fam, start.astype(np.intp), count.astype(np.intp)


def _corners(points: FloatArray, grid_mm: float) -> tuple[FloatArray, FloatArray]:
    """The four grid nodes around each load point, (2, 4, P) mm, and their bilinear
    weights (4, P): the nodes at (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1) of the cell
    the point lies in, nodes at multiples of ``grid_mm``."""
    cell = np.floor(points / grid_mm)
    f = points / grid_mm - cell
    di = np.array([0.0, 1.0, 0.0, 1.0])[:, None]
    dj = np.array([0.0, 0.0, 1.0, 1.0])[:, None]
    nodes = np.stack([(cell[0] + di) * grid_mm, (cell[1] + dj) * grid_mm])
    wu = np.where(di == 1.0, f[0], 1.0 - f[0])
    wv = np.where(dj == 1.0, f[1], 1.0 - f[1])
    return nodes, wu * wv


def _grid_families(machine: Machine, points: FloatArray,
                   corners: tuple[FloatArray, FloatArray], nodes: FloatArray,
                   node_of: NDArray[np.intp], gravity: FloatArray, duty: str, grid_mm: float
                   ) -> tuple[FloatArray, FloatArray, NDArray[np.intp], NDArray[np.intp],
                              BoolArray]:
    """:func:`_point_families` from the chart's search at the grid's nodes.

    A point is *regular* where the nodes of its cell that carry weight (all four inside a
    cell, two on an edge, one on a node) are reached, rate by the same limits (the same
    ``binding``) on the same elbow branch, and have the same feasible intervals (count and
    branches). There the chart's C3 length is interpolated bilinearly between them, and so
    are the ends of each feasible interval; the strokes then follow from the point itself
    (:meth:`railspectrum.chart.ChartGeometry.solve`): every configuration puts the load
    exactly at the point, and is kept only where it is feasible there. Elsewhere (and
    where the interpolated choice is not feasible) the point is not regular and is searched
    exactly by the caller.
    """
    from railspectrum.chart import ALL_ROUND, ChartGeometry, feasible_intervals, lift_capacity

    _, weights = corners
    n_points = points.shape[1]
    cap = lift_capacity(machine, nodes[0], nodes[1], gravity=gravity, duty=duty)
    mode = next(k for k, m in enumerate(cap.modes) if m.name == ALL_ROUND)
    node_strokes = cap.strokes_mm[:, mode, :]
    geo = ChartGeometry.of(machine)
    offset = machine.tool.load_offset_mm
    node_u, node_v = nodes[0].astype(float), nodes[1] + offset
    reached = np.all(np.isfinite(node_strokes), axis=0)
    # The branch of the chart's configuration: the one whose solution is its strokes.
    node_branch = np.zeros(nodes.shape[1])
    t_node = np.where(reached, node_strokes[0], 0.0)
    for side in (1.0, -1.0):
        s, _ = geo.solve(t_node, node_u, node_v, np.full(nodes.shape[1], side))
        near = reached & (np.max(np.abs(s - np.where(reached, node_strokes, 0.0)), axis=0)
                          <= 1e-6) & (node_branch == 0.0)
        node_branch[near] = side
    # The nodes' feasible intervals, by node and branch: at most two a branch are kept
    # (more: not regular).
    iv = feasible_intervals(geo, node_u, node_v, 256)
    order = np.lexsort((iv.lo, -iv.branch, iv.cell))
    iv_cell, iv_branch = iv.cell[order], iv.branch[order]
    iv_lo, iv_hi = iv.lo[order], iv.hi[order]
    slots = 4
    first = np.searchsorted(iv_cell, np.arange(nodes.shape[1]))
    n_iv = np.searchsorted(iv_cell, np.arange(nodes.shape[1]), side="right") - first
    rank = np.arange(iv_cell.size) - first[iv_cell]
    keep = rank < slots
    lo_tab = np.full((slots, nodes.shape[1]), np.nan)
    hi_tab = np.full((slots, nodes.shape[1]), np.nan)
    br_tab = np.zeros((slots, nodes.shape[1]))
    lo_tab[rank[keep], iv_cell[keep]] = iv_lo[keep]
    hi_tab[rank[keep], iv_cell[keep]] = iv_hi[keep]
    br_tab[rank[keep], iv_cell[keep]] = iv_branch[keep]
    # Regular points: every weighted node alike.
    weighted = weights > 0.0  # (4, P)
    lead = node_of[np.argmax(weighted, axis=0), np.arange(n_points)]  # a weighted node
    regular = np.ones(n_points, dtype=bool)
    for c in range(4):
        k = node_of[c]
        same = (reached[k] & (node_branch[k] != 0.0) & (node_branch[k] == node_branch[lead])
                & (n_iv[k] == n_iv[lead])
                & (n_iv[k] <= slots) & np.all(br_tab[:, k] == br_tab[:, lead], axis=0))
        regular &= ~weighted[c] | same

    def blend(values: FloatArray) -> FloatArray:
        """Σ w·value over the weighted nodes of each point (a node's own value on it)."""
        out: FloatArray = np.zeros(n_points)
        for c in range(4):
            v = values[..., node_of[c]]
            out = out + np.where(weighted[c], weights[c] * np.where(weighted[c], v, 0.0), 0.0)
        return out

    tip_u = points[0].astype(float).copy()
    tip_v = points[1] + offset
    branch = node_branch[lead]
    t = blend(np.where(reached, node_strokes[0], 0.0))
    ok, chosen, _ = geo.feasible(t, tip_u, tip_v, branch)
    regular &= ok
    chosen = np.where(regular, chosen, np.nan)
    frac = np.linspace(0.0, 1.0, FAMILY_SAMPLES)
    cells: list[NDArray[np.intp]] = []
    members: list[FloatArray] = []
    for k in range(slots):
        has = regular & (k < n_iv[lead])
        if not has.any():
            continue
        p = np.flatnonzero(has)
        a = blend(np.where(np.isfinite(lo_tab[k]), lo_tab[k], 0.0))[p]
        b = blend(np.where(np.isfinite(hi_tab[k]), hi_tab[k], 0.0))[p]
        ts = a[:, None] + (b - a)[:, None] * frac[None, :]
        fine, strokes, _ = geo.feasible(ts, tip_u[p][:, None], tip_v[p][:, None],
                                        br_tab[k, lead[p]][:, None])
        cells.append(np.broadcast_to(p[:, None], ts.shape)[fine])
        members.append(strokes[:, fine])
    cell = np.concatenate(cells) if cells else np.zeros(0, dtype=np.intp)
    fam = np.concatenate(members, axis=1) if members else np.zeros((3, 0))
    fam, start, count = _gathered(chosen, cell, fam)
    return chosen, fam, start, count, regular


# --------------------------------------------------------------------------------------
# Cycles


def _turning_points(series: FloatArray) -> FloatArray:
    """The series without its NaN, repeated values and points inside a monotonic run (the
    reversals a rainflow count depends on, and the ends)."""
    x = series[np.isfinite(series)]
    if x.size < 3:
        return x
    keep = np.ones(x.size, dtype=bool)
    keep[1:] = x[1:] != x[:-1]
    x = x[keep]
    if x.size < 3:
        return x
    d = np.diff(x)
    turn = np.ones(x.size, dtype=bool)
    turn[1:-1] = np.sign(d[1:]) != np.sign(d[:-1])
    out: FloatArray = x[turn]
    return out


def rainflow_cycles(series: Sequence[float] | FloatArray
                    ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The ASTM E1049-85 rainflow count of a history: (ranges, means, counts), counts 1
    for a full cycle and 0.5 for a half (the ``rainflow`` package's
    :func:`rainflow.extract_cycles`, on the history's reversals)."""
    import rainflow

    x = _turning_points(np.asarray(series, dtype=float))
    if x.size < 2:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    cyc = list(rainflow.extract_cycles(x.tolist()))
    if not cyc:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    arr = np.array([(c[0], c[1], c[2]) for c in cyc], dtype=float)
    return arr[:, 0].copy(), arr[:, 1].copy(), arr[:, 2].copy()


def equivalent_range(ranges: FloatArray, counts: FloatArray, exponent: float,
                     reference_cycles: float = REFERENCE_CYCLES) -> float:
    """ΔF_eq = (Σ nᵢ·ΔFᵢ^m / N_ref)^(1/m): the range that, repeated N_ref times, does the
    damage of the counted cycles by Miner's rule on a Wöhler line of slope m."""
    if not reference_cycles > 0:
        raise InputError(f"reference_cycles: must be > 0, got {reference_cycles:g}")
    s = float(np.sum(counts * np.asarray(ranges, dtype=float) ** exponent))
    return float((s / reference_cycles) ** (1.0 / exponent))


@dataclass(frozen=True)
class Cycles:
    """The rainflow count and the equivalent loads of every item."""

    rainflow_rows: list[dict[str, Any]]
    equivalent_rows: list[dict[str, Any]]
    total_cycles: dict[str, float]


def count_items(result: Replay, reference_cycles: float = REFERENCE_CYCLES) -> Cycles:
    """rainflow.csv's and equivalent_loads.csv's rows of a replay."""
    rf_rows: list[dict[str, Any]] = []
    eq_rows: list[dict[str, Any]] = []
    totals: dict[str, float] = {}
    dwell = result.log.dwell_s
    for item in ITEMS:
        series = result.item(item)
        rng, mean, cnt = rainflow_cycles(series)
        totals[item] = float(cnt.sum())
        if rng.size:
            key = np.stack([np.round(rng, 3), np.round(mean, 3)])
            uniq, inv = np.unique(key, axis=1, return_inverse=True)
            sums = np.bincount(inv.reshape(-1), weights=cnt)
            for j in np.lexsort((uniq[1], -uniq[0])):
                rf_rows.append({"item": item, "range_kN": float(uniq[0, j]),
                                "mean_kN": float(uniq[1, j]), "count": float(sums[j])})
        fin = np.isfinite(series)
        mean_load = float(np.sum(series[fin] * dwell[fin]) / np.sum(dwell[fin])) \
            if fin.any() else math.nan
        largest = float(np.max(series[fin])) if fin.any() else math.nan
        for m in EXPONENTS:
            eq_rows.append({"item": item, "exponent": m, "reference_cycles": reference_cycles,
                            "equivalent_range_kN": equivalent_range(rng, cnt, m,
                                                                    reference_cycles),
                            "mean_kN": mean_load, "largest_kN": largest})
    return Cycles(rf_rows, eq_rows, totals)


# --------------------------------------------------------------------------------------
# The example


def example_log(machine: Machine, hours: float = 2.0, seed: int = 25) -> str:
    """A synthetic shift log (one row a second), made by railspectrum, not logged by a
    machine: the command writes it as ``synthetic-log.csv`` and marks the summary, the
    report and the figures synthetic.

    The shift repeats a work cycle: pick a rail panel or a sleeper bundle at the side,
    slew and place it at the end, return empty; now and then travel with the load in the
    lift-and-carry duty (if the machine has it), and idle periods between. The strokes
    are logged, the radius and height are the strokes' own.
    """
    from railspectrum.kinematics import arm_pose

    rng = np.random.default_rng(seed)
    cyl = machine.cylinders
    duties = [d.name for d in machine.duties]
    carry = next((d for d in duties if "carry" in d), duties[0])
    static = next((d for d in duties if "static" in d), duties[0])
    n = int(hours * 3600)
    c = np.empty((3, n))
    slew = np.empty(n)
    load = np.empty(n)
    duty: list[str] = []

    def stroke(share: float, k: int) -> float:
        return cyl[k].length_min_mm + share * (cyl[k].length_max_mm - cyl[k].length_min_mm)

    from railspectrum.field import field_mask

    pool = np.stack([[stroke(x, k) for x in rng.uniform(0.05, 0.95, 4000)] for k in range(3)])
    pool = pool[:, field_mask(machine, arm_pose(machine, pool))]
    if pool.shape[1] == 0:
        raise InputError(f"{machine.source_label}: no pose of the arm is in its working field")

    def anywhere() -> FloatArray:
        out: FloatArray = pool[:, int(rng.integers(pool.shape[1]))]
        return out

    i = 0
    pose_now = anywhere()
    slew_now = 0.0
    while i < n:
        kind = rng.choice(["panel", "sleepers", "travel", "idle"], p=[0.45, 0.3, 0.1, 0.15])
        if kind == "idle":
            steps = [(pose_now, slew_now, 0.0, int(rng.integers(60, 300)), static)]
        else:
            mass = {"panel": rng.uniform(1200, 2200), "sleepers": rng.uniform(600, 1400),
                    "travel": rng.uniform(400, 900)}[str(kind)]
            pick = anywhere()
            place = anywhere()
            s_pick = float(rng.uniform(-30, 30))
            s_place = float(rng.uniform(60, 120)) if kind != "travel" else s_pick
            d = carry if kind == "travel" else static
            steps = [(pick, s_pick, 0.0, int(rng.integers(15, 30)), d),
                     (pick, s_pick, mass, int(rng.integers(5, 15)), d),
                     (place, s_place, mass, int(rng.integers(20, 60 if kind != "travel"
                                                          else 240)), d),
                     (place, s_place, 0.0, int(rng.integers(5, 15)), d)]
        for target, s_target, m, steps_n, d in steps:
            steps_n = max(1, min(steps_n, n - i))
            f = (np.arange(1, steps_n + 1) / steps_n)
            f = 0.5 - 0.5 * np.cos(np.pi * f)
            c[:, i:i + steps_n] = pose_now[:, None] + (target - pose_now)[:, None] * f
            slew[i:i + steps_n] = slew_now + (s_target - slew_now) * f
            load[i:i + steps_n] = m
            duty.extend([d] * steps_n)
            i += steps_n
            pose_now, slew_now = target, s_target
            if i >= n:
                break
    pose = arm_pose(machine, c)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["time_s", "load_kg", "radius_mm", "height_mm", "slew_deg", "duty",
                "c3_mm", "c4_mm", "c5_mm"])
    radius, height = pose.u["load"], pose.v["load"]
    for k in range(n):
        w.writerow([k, f"{load[k]:.0f}", f"{radius[k]:.0f}", f"{height[k]:.0f}",
                    f"{slew[k]:.1f}", duty[k], f"{c[0, k]:.1f}", f"{c[1, k]:.1f}",
                    f"{c[2, k]:.1f}"])
    return buf.getvalue()
