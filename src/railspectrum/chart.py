"""The rated lift-capacity chart (ISO 10567): allowable load by load-point height and radius.

Every excavator's manual carries this table: rows of load-point height, columns of radius
from the slew axis, for the boom over the side, over the end and all round, and rail
machines' charts add named slew sectors ("±10° over the oscillating end"). Each cell of
:func:`lift_chart` is the largest allowable load at that point **over every arm
configuration that puts the load point exactly there**.

The allowable load of one configuration is the engine's m_t for the chart's **duty**
(:class:`railspectrum.engine.Engine`, :class:`railspectrum.machine.Duty`): the least of
the tipping load over k_s, the load that fully unloads one wheel over k_1 (where the duty
gives k_1), the load at which a wheel keeps only the duty's ``min_wheel_load_kN`` (where
it gives one) and the hydraulic limits with k_h, on four wheels with the oscillating axle
locked or on three points with it free. The duty ``"paper"`` of a machine file without
``[[duties]]`` is eq. (25), m_t = min(m_ts, m_t3, m_t4, m_t5) with the ``[safety]``
factors (ISO 10567 rates lift capacity at most 75 % of the tipping load and 87 % of the
hydraulic capacity: k_s = 1/0.75, k_h = 1/0.87). m_t is the total mass at the load point,
tool included; the payload is m_t minus the tool's mass m6. :func:`lift_chart` makes the
chart of one duty; a chart per duty is one call per duty (``railspectrum chart`` makes
them all).

Where the point is
------------------
The load point hangs ``tool.load_offset_mm`` below the arm tip O6 (eq. 10 with
φ6 = −90°). The chart's *radius* R is its horizontal distance from the slew axis, its
*height* H is above the support plane (the plane of the wheel–rail contacts, the top of
the rails), so a cell (R, H) puts the arm tip at (u, v) = (R, H + offset) in the boom
plane (:mod:`railspectrum.kinematics`).

The slew sectors
----------------
The chart's columns are slew sectors (:func:`chart_sectors`). A sector's capacity is the
smallest m_t over its slew angles, **the arm holding its configuration while the load
slews** through the sector; the cell is the best configuration's: max over configurations
of min over φ2, and ``governing_slew_deg`` says where the minimum is. The three default
sectors come first:

``"0"``, over the side
    φ2 = 0°, the boom across the track over the rail at x = +a1.
``"90"``, over the end
    φ2 = 90°, the boom along the track.
``"all round"``
    The whole slew circle, 0° to 360° by ``all_round_step_deg`` (0° and 90° always
    included); never above the over-side or over-end cell.

Then any others (:class:`SectorSpec`: a duty's ``sectors``, ``railspectrum chart --sector
NAME:FROM:TO``): FROM to TO by the same step, TO and every multiple of 90° inside
included (:func:`sector_angles`); their ``slew`` value is ``"FROM:TO"``.

If the machine file limits the slew (``working_field.slew_min_deg``/``slew_max_deg``),
"all round" and the other sectors cover the angles of theirs that the range allows (ends
included), and the 0° and 90° columns are empty unless that angle (or the same direction
±360°) is allowed. No symmetry is assumed: a canted track or an off-axis undercarriage is
handled by the engine as it is.

The redundancy
--------------
Three cylinders place the load point in two coordinates, so each cell is a
one-parameter family of configurations. The parameter is the stroke c3 of the boom
cylinders C3 (θ3 follows from it, monotonically): for each c3 the elbow O4 is fixed and
the two-link chain O4 → O5 → O6 has two solutions (the two elbow branches), from which θ4
and θ5 and their strokes follow (:func:`railspectrum.kinematics.cylinder_length`). A
solution is feasible when both strokes are inside their cylinders' ranges (on the
assembled side of the cylinder triangle) and the pose is inside the working field
(:func:`railspectrum.field.field_mask`). The feasible set along c3 can be several disjoint
intervals, down to single points at the edge of the workspace, so the search

1. samples c3 densely over its stroke (``samples`` values per branch) and finds the
   intervals where the branch is feasible; intervals that fall between two samples are
   found by minimising the constraint violation between them, and every interval's ends
   are located by bisection;
2. samples m_t over every interval (``refine_samples`` points, both ends included) and
   refines the best local maxima (interior maxima and interval ends alike) by
   golden-section search on their brackets.

The searches of all cells and slew columns run together, each a lane of one vectorised
search doing the steps it would do alone: one bisection for the ends of every interval,
one golden-section search for the maxima of every column, and at each step one
:class:`railspectrum.engine.Engine` over the configurations of the columns at all their
slew angles at once (or one for the over-side and over-end columns and one for the
wider ones, where that is less work). The default chart (7 heights × 3 radii × 3
columns, all round by 2°) takes about 0.15 s of CPU (``benchmarks/chart.py``).

What governs
------------
``limit`` names the limit that sets the value (:data:`railspectrum.engine.LIMITS`):
``"stability"`` (tipping), ``"wheel-lift"``, ``"min-wheel-load"``, or a cylinder ``"C3"``,
``"C4"``, ``"C5"`` (a manual's asterisk: the hydraulics, not the support, set the
value). The best configuration often sits where two limits cross — along the redundancy
the stability limit falls while a cylinder's rises — so both bind there; limits within
:data:`TIE_RTOL` of the value all appear in ``binding`` (``"stability+C3"``) and ``limit``
is the earlier of them in :data:`railspectrum.engine.LIMITS` (stability first, as the
engine breaks ties), so such a cell carries no asterisk.

Cells the arm cannot reach (or that lie outside the working field or the allowed slew)
are empty: ``mass_kg``, ``payload_kg``, ``limit`` and the rest are null.

``chart.csv`` (:func:`railspectrum.render.chart.write_chart`) is the long form, one row per
(sector, height, radius), heights then radii ascending, columns :data:`CHART_COLUMNS`
(a chart per duty: the duties' rows one after the other):

``slew``
    ``"0"``, ``"90"`` or ``"all round"`` for the default sectors, ``"FROM:TO"`` (degrees)
    for the others.
``height_mm``, ``radius_mm``
    The load point, mm.
``mass_kg``, ``payload_kg``
    The allowable total mass at the load point (tool included) and the payload
    (``mass_kg`` minus the tool), kg.
``limit``, ``binding``
    What governs, as above.
``governing_slew_deg``
    The slew angle where the value holds: 0, 90, or the sector's worst angle.
``c3_mm``, ``c4_mm``, ``c5_mm``
    The cylinder lengths of the best configuration.
``duty``
    The name of the duty the chart rates by (``"paper"`` for a machine file without
    duties).
``sector``
    The sector's name: ``"over the side"``, ``"over the end"``, ``"all round"``, or the
    name given.
``cant_mm``, ``gradient_permille``
    The track the chart is for (the machine's ``[track]``), mm and ‰; empty for a chart
    computed with a gravity vector given directly.
``permitted``
    False where the rated total mass is below the tool's own mass (:data:`NOT_PERMITTED`:
    ``payload_kg`` is empty there, never negative), true where it holds the tool, empty
    where the cell is.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import ArrayLike, NDArray

from railspectrum._arrow import float64_array, string_array
from railspectrum.engine import LIMITS, TRACK_LIMITS, Engine
from railspectrum.errors import InputError
from railspectrum.field import field_mask, slew_mask, stroke_grid
from railspectrum.kinematics import (
    ArmPose,
    arm_pose,
    cylinder_length,
    joint_angle,
    wrap_angle,
)
from railspectrum.machine import CYLINDER_NAMES, Cylinder, Duty, Machine
from railspectrum.ranges import RangeSpec, parse_number, parse_range
from railspectrum.support import SupportModel

__all__ = [
    "ALL_ROUND",
    "CHART_COLUMNS",
    "CHART_SUPPORT",
    "CYLINDER_CODES",
    "DEFAULT_ALL_ROUND_STEP_DEG",
    "DEFAULT_CURVE_STEP_MM",
    "DEFAULT_HEIGHTS_START_MM",
    "DEFAULT_HEIGHTS_STEP_MM",
    "DEFAULT_HEIGHTS_STOP_MM",
    "DEFAULT_RADII_START_MM",
    "DEFAULT_RADII_STEP_MM",
    "DEFAULT_REFINE_SAMPLES",
    "DEFAULT_SAMPLES",
    "DEFAULT_SECTOR_NAMES",
    "MAX_CHART_CELLS",
    "MAX_RANGE_VALUES",
    "NOT_PERMITTED",
    "RANGE_DECIMALS",
    "TIE_RTOL",
    "ChartMode",
    "ChartSector",
    "LiftCapacity",
    "LiftChart",
    "SectorSpec",
    "all_round_count",
    "binding_names",
    "chart_memory_bytes",
    "chart_modes",
    "chart_sectors",
    "curve_chart",
    "default_heights_mm",
    "default_radii_mm",
    "duty_sectors",
    "greatest_reach_mm",
    "lift_capacity",
    "lift_chart",
    "parse_range_mm",
    "parse_sector",
    "payload_of",
    "range_mm",
    "sector_angles",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

#: The ``slew`` value of the all-round column.
ALL_ROUND = "all round"

#: Columns of ``chart.csv`` and of :attr:`LiftChart.table`, in order.
CHART_COLUMNS = (
    "slew", "height_mm", "radius_mm", "mass_kg", "payload_kg", "limit", "binding",
    "governing_slew_deg", "c3_mm", "c4_mm", "c5_mm", "duty", "sector", "cant_mm",
    "gradient_permille", "permitted",
)
#: What a chart cell, a tool or a point says where the rated total mass is below the tool's
#: own mass: no payload is permitted there (never a negative rating).
NOT_PERMITTED = "not permitted: the tool alone exceeds the rating"

#: The support model the chart's engine rates with (it enters a duty's minimum wheel load
#: with the axle locked; with it free the three-point support needs none).
CHART_SUPPORT: SupportModel = "no-tension"

#: Codes (into :data:`railspectrum.engine.LIMITS`) of the cylinders: the chart's asterisk.
CYLINDER_CODES = tuple(LIMITS.index(name) for name in CYLINDER_NAMES)

#: Constraint violation (mm) still counted as feasible: configurations at the very edge of
#: the workspace (a stroke at its end, the arm stretched straight) are single points of the
#: redundancy, found only to rounding. Their strokes are clipped into range.
FEASIBILITY_TOL_MM = 1e-6

#: Relative tolerance within which two limits count as equal at a chart cell. The best
#: configuration often lies where two limits cross (stability falls and a cylinder's limit
#: rises along the redundancy), so both bind there; such a cell is marked by the earlier
#: name of :data:`railspectrum.engine.LIMITS` (stability: no asterisk, as the engine's
#: ties), and ``binding`` names them all.
TIE_RTOL = 1e-4

#: Step of the slew angles of the all-round column and of the other sectors, degrees
#: (``--all-round-step``'s default).
DEFAULT_ALL_ROUND_STEP_DEG = 2.0
#: Values of the C3 stroke sampled per elbow branch to find a cell's feasible intervals
#: of the redundancy (a count).
DEFAULT_SAMPLES = 256
#: Points sampled on each feasible interval before the golden-section refinement (a count).
DEFAULT_REFINE_SAMPLES = 25
#: Step of the radii of the capacity curves (:func:`curve_chart`, those of chart.png), mm.
DEFAULT_CURVE_STEP_MM = 250.0
#: Stroke values per cylinder of the grid :func:`greatest_reach_mm` starts from.
_REACH_GRID = 25
#: Steps of :func:`greatest_reach_mm`'s pattern search evaluated at once (the step and the
#: halvings that follow it if nothing better is found).
_REACH_LOOKAHEAD = 4

_INVPHI = (math.sqrt(5.0) - 1.0) / 2.0
_GOLDEN_STEPS = 40
_BISECT_STEPS = 44
_TOP_CANDIDATES = 3


# --------------------------------------------------------------------------------------
# Ranges


#: Lengths of a range (heights, radii) are rounded to this many decimals (of a mm).
RANGE_DECIMALS = 6
#: The most values a range of lengths may have.
MAX_RANGE_VALUES = 10_000


def range_mm(text: str, *, what: str | None = "range", allow_max: bool = False) -> RangeSpec:
    """Read a range of lengths (:mod:`railspectrum.ranges`), mm.

    ``START:STOP:STEP`` (inclusive), ``A,B,C`` or one value; at most
    :data:`MAX_RANGE_VALUES` values, those of ``START:STOP:STEP`` rounded to
    :data:`RANGE_DECIMALS` decimals. With ``allow_max`` the stop may be ``max``, whose value
    :meth:`~railspectrum.ranges.RangeSpec.values` is then given. ``what`` begins the
    messages (``"--radii"``).

    Raises
    ------
    InputError
        With a one-line reason, for anything else.
    """
    return parse_range(text, what=what, unit="mm", example="3000:6000:1500 or 3000,4500,6000",
                       decimals=RANGE_DECIMALS, max_count=MAX_RANGE_VALUES, allow_max=allow_max)


def parse_range_mm(text: str, *, what: str | None = "range",
                   max_mm: float | None = None) -> FloatArray:
    """Lengths from ``"START:STOP:STEP"`` (inclusive), ``"A,B,C"`` or one value, mm.

    The grammar of :mod:`railspectrum.ranges` (:func:`range_mm`).

    Parameters
    ----------
    text
        The range. ``STOP`` may be ``max`` when ``max_mm`` is given (for example
        ``3000:max:1500`` for radii up to the greatest reach).
    what
        What the values are (``"radii"``, ``"--heights"``), for messages.
    max_mm
        The value ``max`` stands for, mm.

    Returns
    -------
    numpy.ndarray
        The values, mm, increasing.

    Raises
    ------
    InputError
        With a one-line reason, for anything else.
    """
    return range_mm(text, what=what, allow_max=max_mm is not None).values(max_mm)


# --------------------------------------------------------------------------------------
# Size: the memory a chart needs (measured; README, "Size limits")

#: The most cells (heights × radii) a chart may have: about an hour of computing.
MAX_CHART_CELLS = 1_000_000
#: The interpreter with numpy, pyarrow and matplotlib, bytes.
CHART_BASE_BYTES = 160 << 20
#: Per cell: the feasibility search over the redundancy (``samples`` per elbow branch).
CELL_BYTES = 160 << 10
#: Per cell and slew angle of its columns: the engine's block over the all-round angles.
CELL_SLEW_BYTES = 1400


def all_round_count(all_round_step_deg: float) -> int:
    """The most slew angles of the all-round column at this step (0° and 90° included)."""
    return math.floor(360.0 / all_round_step_deg + 1e-9) + 3


def chart_memory_bytes(cells: int, all_round_step_deg: float = DEFAULT_ALL_ROUND_STEP_DEG) -> int:
    """An upper estimate of the peak memory of :func:`lift_chart`, bytes (exact integers).

    Every cell is computed at once: the search for the feasible configurations and the
    engine over the slew angles of the columns (:func:`all_round_count`, plus 0° and 90°).
    Measured on the default machine with the default ``samples``, the estimate is 1.0–1.5
    times the measured peak.

    Parameters
    ----------
    cells
        Heights × radii.
    all_round_step_deg
        Step of the all-round column, degrees.
    """
    slews = all_round_count(all_round_step_deg) + 2
    return CHART_BASE_BYTES + int(cells) * (CELL_BYTES + CELL_SLEW_BYTES * slews)


def _axis(values: ArrayLike, what: str, *, nonnegative: bool) -> FloatArray:
    a = np.asarray(values, dtype=float)
    if a.ndim != 1 or a.size == 0:
        raise InputError(f"{what}: give at least one value, as a 1-D sequence (mm)")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{what}: every value must be a finite number of mm")
    if nonnegative and np.any(a < 0):
        raise InputError(f"{what}: a radius is a distance from the slew axis and cannot be "
                         f"negative (got {float(a.min()):g} mm)")
    s = np.sort(a)
    if np.any(np.diff(s) == 0):
        raise InputError(f"{what}: a value is given twice")
    return s


# --------------------------------------------------------------------------------------
# Geometry of the redundancy


@dataclass(frozen=True)
class _Cyl:
    """Constants of one cylinder triangle for the stroke and its feasibility."""

    cylinder: Cylinder
    offset: float  # α − β: ψ = θ + α − β
    c0: float  # |ra − rb|: the length at ψ = 0 (dead centre, folded)
    cmin: float
    cmax: float

    @classmethod
    def of(cls, cyl: Cylinder) -> _Cyl:
        ra = math.hypot(*cyl.rod_pin_mm)
        rb = math.hypot(*cyl.base_pin_mm)
        alpha = math.atan2(cyl.rod_pin_mm[1], cyl.rod_pin_mm[0])
        beta = math.atan2(cyl.base_pin_mm[1], cyl.base_pin_mm[0])
        return cls(cyl, alpha - beta, abs(ra - rb), cyl.length_min_mm, cyl.length_max_mm)

    def stroke(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Length (mm) at joint angle θ and how far outside the stroke it is (mm, ≤ 0 inside).

        The cylinder law gives the same length for ψ and −ψ; only the side named by
        ``assembly`` is the machine. On the other side the violation continues through
        the dead centre (ψ = 0), so it stays continuous and positive there.
        """
        psi = self.cylinder.assembly * wrap_angle(theta + self.offset)
        c = cylinder_length(self.cylinder, theta)
        c_eff = np.where(psi >= 0, c, 2.0 * self.c0 - c)
        violation: FloatArray = np.maximum(self.cmin - c_eff, c_eff - self.cmax)
        return c, violation


@dataclass(frozen=True)
class ChartGeometry:
    """The arm's geometry for the inverse kinematics of a load point (module docstring,
    "The redundancy"): the boom foot, the link lengths and the cylinders, for solving the
    configurations that put the load point at a cell, along the boom stroke c3."""

    machine: Machine
    o3: tuple[float, float]
    s3: float
    s4: float
    s5: float
    c3: Cylinder
    c4: _Cyl
    c5: _Cyl

    @classmethod
    def of(cls, machine: Machine) -> ChartGeometry:
        s1y = machine.undercarriage.slew_joint_mm[1]
        s2 = machine.platform.boom_joint_mm
        links, cyls = machine.links, machine.cylinders
        return cls(machine, (s2[0], s1y + s2[1]), links[0].length_mm, links[1].length_mm,
                   links[2].length_mm, cyls[0], _Cyl.of(cyls[1]), _Cyl.of(cyls[2]))

    @property
    def t_range(self) -> tuple[float, float]:
        return self.c3.length_min_mm, self.c3.length_max_mm

    def _chain(self, t: FloatArray, tip_u: FloatArray, tip_v: FloatArray, branch: FloatArray
               ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The lengths of C4 and C5 (unclipped) and the largest constraint violation, mm."""
        th3 = joint_angle(self.c3, t)
        o4u = self.o3[0] + self.s3 * np.cos(th3)
        o4v = self.o3[1] + self.s3 * np.sin(th3)
        du, dv = tip_u - o4u, tip_v - o4v
        d = np.hypot(du, dv)
        near, far = abs(self.s4 - self.s5), self.s4 + self.s5
        violation = np.maximum(near - d, d - far)
        dc = np.clip(d, max(near, 1e-9), far)
        cos_b = np.clip((self.s4**2 + dc**2 - self.s5**2) / (2.0 * self.s4 * dc), -1.0, 1.0)
        phi4 = np.arctan2(dv, du) + branch * np.arccos(cos_b)
        o5u = o4u + self.s4 * np.cos(phi4)
        o5v = o4v + self.s4 * np.sin(phi4)
        phi5 = np.arctan2(tip_v - o5v, tip_u - o5u)
        c4, v4 = self.c4.stroke(wrap_angle(phi4 - th3))
        c5, v5 = self.c5.stroke(wrap_angle(phi5 - phi4))
        violation = np.maximum(violation, np.maximum(v4, v5))
        return c4, c5, violation

    def violation(self, t: FloatArray, tip_u: FloatArray, tip_v: FloatArray,
                  branch: FloatArray) -> FloatArray:
        """The largest constraint violation of :meth:`solve` alone, mm (≤ 0: feasible).

        All arguments broadcast; the result has their shape.
        """
        violation = self._chain(t, tip_u, tip_v, branch)[2]
        shape = np.broadcast_shapes(np.shape(t), np.shape(tip_u), np.shape(tip_v),
                                    np.shape(branch))
        return violation if violation.shape == shape else np.broadcast_to(violation, shape)

    def solve(self, t: FloatArray, tip_u: FloatArray, tip_v: FloatArray,
              branch: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Strokes putting the arm tip at (tip_u, tip_v) with C3 at length t, and the violation.

        All arguments broadcast. Returns the strokes, shape ``(3, ...)`` (clipped into their
        ranges), and the largest constraint violation, mm (≤ 0: feasible).
        """
        c4, c5, violation = self._chain(t, tip_u, tip_v, branch)
        shape = np.broadcast(t, tip_u, tip_v, branch).shape
        strokes = np.stack([
            np.broadcast_to(t, shape).astype(float),
            np.broadcast_to(np.clip(c4, self.c4.cmin, self.c4.cmax), shape),
            np.broadcast_to(np.clip(c5, self.c5.cmin, self.c5.cmax), shape),
        ])
        return strokes, np.broadcast_to(violation, shape)

    def inside(self, tip_u: FloatArray, tip_v: FloatArray) -> BoolArray:
        """True where an arm tip at (tip_u, tip_v) is inside the working field.

        :func:`railspectrum.field.field_mask`, which judges the arm tip O6, of a pose with
        its tip at the target itself, so that a cell on a limit of the field (a radius
        equal to ``min_reach_mm``, say) is not cut into pieces by rounding. It depends on
        the target alone, not on the configuration reaching it: the searches form it once
        per target. The arguments broadcast.
        """
        tu, tv = np.broadcast_arrays(np.asarray(tip_u, dtype=float),
                                     np.asarray(tip_v, dtype=float))
        shape = tu.shape
        tu, tv = tu.ravel(), tv.ravel()
        offset = self.machine.tool.load_offset_mm
        tip = ArmPose(np.empty((3, tu.size)), np.empty((3, tu.size)), np.empty((3, tu.size)),
                      {"O6": tu, "load": tu}, {"O6": tv, "load": tv - offset})
        out: BoolArray = field_mask(self.machine, tip).reshape(shape)
        return out

    def feasible_only(self, t: FloatArray, tip_u: FloatArray, tip_v: FloatArray,
                      branch: FloatArray, inside: BoolArray) -> BoolArray:
        """:meth:`feasible`'s first result alone, ``inside`` given (:meth:`inside`)."""
        ok: BoolArray = (self.violation(t, tip_u, tip_v, branch) <= FEASIBILITY_TOL_MM) & inside
        return ok

    def feasible(self, t: FloatArray, tip_u: FloatArray, tip_v: FloatArray,
                 branch: FloatArray, inside: BoolArray | None = None
                 ) -> tuple[BoolArray, FloatArray, FloatArray]:
        """Feasibility (strokes and working field), strokes and violation of configurations.

        ``inside``: :meth:`inside` of the targets if already known (it broadcasts with the
        other arguments).
        """
        strokes, violation = self.solve(t, tip_u, tip_v, branch)
        if inside is None:
            inside = self.inside(tip_u, tip_v)
        return (violation <= FEASIBILITY_TOL_MM) & inside, strokes, violation


def _golden_max(fun: Callable[[FloatArray], FloatArray], a: FloatArray, b: FloatArray,
                steps: int = _GOLDEN_STEPS) -> tuple[FloatArray, FloatArray]:
    """Vectorised golden-section search for the maximum of ``fun`` on each [a, b].

    Returns the best point seen and its value (−inf where every probe failed). Not-a-number
    values count as −inf.
    """
    a = a.astype(float).copy()
    b = b.astype(float).copy()

    def f(x: FloatArray) -> FloatArray:
        y = fun(x)
        return np.where(np.isnan(y), -np.inf, y)

    c = b - _INVPHI * (b - a)
    d = a + _INVPHI * (b - a)
    fc, fd = f(c), f(d)
    best_x = np.where(fc >= fd, c, d)
    best_f = np.maximum(fc, fd)
    for _ in range(steps):
        left = fc > fd  # the maximum is in [a, d]
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        new = np.where(left, b - _INVPHI * (b - a), a + _INVPHI * (b - a))
        fn = f(new)
        d, fd, c, fc = (np.where(left, c, new), np.where(left, fc, fn),
                        np.where(left, new, d), np.where(left, fn, fd))
        better = fn > best_f
        best_x = np.where(better, new, best_x)
        best_f = np.where(better, fn, best_f)
    return best_x, best_f


def _bisect(pred: Callable[[FloatArray], BoolArray], good: FloatArray, bad: FloatArray,
            steps: int = _BISECT_STEPS) -> FloatArray:
    """Vectorised bisection: the point nearest ``bad`` still known to satisfy ``pred``."""
    good = good.astype(float).copy()
    bad = bad.astype(float).copy()
    for _ in range(steps):
        mid = 0.5 * (good + bad)
        ok = pred(mid)
        good = np.where(ok, mid, good)
        bad = np.where(ok, bad, mid)
    return good


@dataclass(frozen=True)
class Intervals:
    """Feasible intervals [lo, hi] of the redundancy, each of a cell and an elbow branch."""

    cell: IntArray
    branch: FloatArray
    lo: FloatArray
    hi: FloatArray


def feasible_intervals(geo: ChartGeometry, tip_u: FloatArray, tip_v: FloatArray,
                        samples: int) -> Intervals:
    """Find every interval of c3 (per cell and branch) where the configuration is feasible.

    The ends of every interval (runs of feasible samples, and the intervals narrower than
    the sample spacing found between them) are located by one bisection over all of them
    at once, each end a lane doing the steps it would do alone.
    """
    n_cells = tip_u.size
    t_lo, t_hi = geo.t_range
    ts = np.linspace(t_lo, t_hi, samples)
    # rows: (cell, branch) pairs, branch +1 then −1 for each cell
    cell = np.repeat(np.arange(n_cells), 2)
    branch = np.tile(np.array([1.0, -1.0]), n_cells)
    tu, tv = tip_u[cell][:, None], tip_v[cell][:, None]
    inside = geo.inside(tip_u[cell], tip_v[cell])  # per row: the target's alone
    br = branch[:, None]
    ok, _, viol = geo.feasible(ts[None, :], tu, tv, br, inside[:, None])

    # Runs of feasible samples.
    prev = np.concatenate([np.zeros((ok.shape[0], 1), bool), ok[:, :-1]], axis=1)
    nxt = np.concatenate([ok[:, 1:], np.zeros((ok.shape[0], 1), bool)], axis=1)
    r_start, j_start = np.nonzero(ok & ~prev)
    r_end, j_end = np.nonzero(ok & ~nxt)
    lo = ts[j_start].copy()
    hi = ts[j_end].copy()
    inner_lo = j_start > 0
    inner_hi = j_end < samples - 1
    # The bisections' lanes: (rows, known good, known bad), in the order they are put back.
    rows_b = [r_start[inner_lo], r_end[inner_hi]]
    good_b = [ts[j_start[inner_lo]], ts[j_end[inner_hi]]]
    bad_b = [ts[j_start[inner_lo] - 1], ts[j_end[inner_hi] + 1]]

    # Intervals narrower than the sample spacing: local minima of the violation between
    # infeasible samples, close enough to zero to dip below it.
    spacing = (t_hi - t_lo) / max(samples - 1, 1)
    v = np.where(ok, -np.inf, viol)
    v_prev = np.concatenate([np.full((v.shape[0], 1), np.inf), v[:, :-1]], axis=1)
    v_next = np.concatenate([v[:, 1:], np.full((v.shape[0], 1), np.inf)], axis=1)
    dip = ~ok & (viol <= v_prev) & (viol <= v_next) & (viol < 20.0 * spacing + 1.0)
    r_dip, j_dip = np.nonzero(dip)
    rows_dip = r_dip[:0]
    if r_dip.size:
        a = ts[np.maximum(j_dip - 1, 0)]
        b = ts[np.minimum(j_dip + 1, samples - 1)]
        tu_d, tv_d, br_d = tip_u[cell[r_dip]], tip_v[cell[r_dip]], branch[r_dip]

        def neg_violation(t: FloatArray) -> FloatArray:
            return -geo.violation(t, tu_d, tv_d, br_d)

        x, _ = _golden_max(neg_violation, a, b, steps=70)
        found = geo.feasible_only(x, tu_d, tv_d, br_d, inside[r_dip])
        if found.any():
            rows_dip = r_dip[found]
            seed = x[found]
            rows_b += [rows_dip, rows_dip]
            good_b += [seed, seed]
            bad_b += [a[found], b[found]]
    rows = np.concatenate(rows_b)
    ends: list[FloatArray] = [lo[:0]] * 4
    if rows.size:
        tu_b, tv_b, br_b, in_b = tip_u[cell[rows]], tip_v[cell[rows]], branch[rows], inside[rows]

        def pred(t: FloatArray) -> BoolArray:
            return geo.feasible_only(t, tu_b, tv_b, br_b, in_b)

        ends = np.split(_bisect(pred, np.concatenate(good_b), np.concatenate(bad_b)),
                        np.cumsum([r.size for r in rows_b])[:-1])
        lo[inner_lo] = ends[0]
        hi[inner_hi] = ends[1]
    rows_cat = np.concatenate([r_start, rows_dip])
    lo_cat = np.concatenate([lo, ends[2]]) if rows_dip.size else lo
    hi_cat = np.concatenate([hi, ends[3]]) if rows_dip.size else hi
    return Intervals(cell[rows_cat], branch[rows_cat], lo_cat, hi_cat)


# --------------------------------------------------------------------------------------
# Slew sectors


#: Names of the default sectors, in order: over the side (φ2 = 0°), over the end (90°) and
#: all round.
DEFAULT_SECTOR_NAMES = ("over the side", "over the end", ALL_ROUND)


@dataclass(frozen=True)
class SectorSpec:
    """A slew sector asked for: a name and the slew angles it spans, degrees.

    Parameters
    ----------
    name
        The sector's name (``"over the front end"``), not empty.
    from_deg, to_deg
        The sector's first and last slew angle φ2, degrees (from +x toward +z),
        ``from_deg < to_deg ≤ from_deg + 360``; any angle (−10 to 10 is ±10° about the
        side).

    Raises
    ------
    InputError
        For an empty name, a non-finite angle, ``from_deg ≥ to_deg`` or a span above 360°.
    """

    name: str
    from_deg: float
    to_deg: float

    def __post_init__(self) -> None:
        if not self.name.strip():
            raise InputError("a sector needs a name (NAME:FROM:TO, for example "
                             "'over the front end:80:100')")
        if not (math.isfinite(self.from_deg) and math.isfinite(self.to_deg)):
            raise InputError(f"sector {self.name!r}: its angles must be finite numbers of "
                             f"degrees, got {self.from_deg:g} and {self.to_deg:g}")
        if self.from_deg >= self.to_deg:
            raise InputError(f"sector {self.name!r}: FROM must be below TO, got "
                             f"{self.from_deg:g}° to {self.to_deg:g}°")
        if self.to_deg - self.from_deg > 360.0:
            raise InputError(f"sector {self.name!r}: spans at most 360°, got "
                             f"{self.from_deg:g}° to {self.to_deg:g}°")

    @property
    def key(self) -> str:
        """The ``slew`` value of the sector in ``chart.csv``: ``"FROM:TO"`` (``"80:100"``)."""
        return f"{self.from_deg:g}:{self.to_deg:g}"


def parse_sector(text: str, what: str = "--sector") -> SectorSpec:
    """A sector from ``"NAME:FROM:TO"`` (degrees; the name may contain colons).

    Raises
    ------
    InputError
        With one line beginning with ``what``, for a malformed text or a bad sector
        (:class:`SectorSpec`).
    """
    parts = text.rsplit(":", 2)
    subject = f"{what} {text!r}"
    example = "for example 'over the front end:80:100'"
    if len(parts) != 3:
        raise InputError(f"{subject}: give NAME:FROM:TO in degrees, {example}")
    name, a, b = (x.strip() for x in parts)
    lo, hi = parse_number(a, subject), parse_number(b, subject)
    if lo is None or hi is None:
        raise InputError(f"{subject}: FROM and TO must be numbers of degrees, {example}")
    try:
        return SectorSpec(name, lo, hi)
    except InputError as exc:
        raise InputError(f"{what} {text!r}: {exc}") from None


@dataclass(frozen=True)
class ChartSector:
    """One slew sector of the chart: a column of the rated table.

    A sector's capacity is the smallest m_t over its slew angles with the arm holding its
    configuration while the load slews (module docstring).

    Attributes
    ----------
    key
        The ``slew`` value in the table: ``"0"``, ``"90"``, ``"all round"`` for the
        default sectors, ``"FROM:TO"`` for the others.
    name
        The sector's name (the ``sector`` column): ``"over the side"``, ``"over the
        end"``, ``"all round"``, or the name given.
    slew_deg
        The slew angles φ2 it covers, degrees (empty where the machine's slew range
        allows none).
    span_deg
        ``(FROM, TO)`` of a sector given by its angles, degrees; None for the default ones.
    """

    key: str
    name: str
    slew_deg: FloatArray
    span_deg: tuple[float, float] | None = None
    least_of: tuple[int, ...] = ()
    """For "over the side" and "over the end" where the two sides (ends) differ: the
    indices of the one-direction sectors it is the smaller of, cell by cell (its
    ``slew_deg`` are theirs; it is not searched itself)."""

    @property
    def title(self) -> str:
        """The sector's heading: its name."""
        return self.name


#: The old name of :class:`ChartSector` (the chart's three "modes").
ChartMode = ChartSector


def _check_step(all_round_step_deg: float) -> None:
    if not (math.isfinite(all_round_step_deg) and 0 < all_round_step_deg <= 90):
        raise InputError(f"the all-round slew step must be more than 0° and at most 90°, "
                         f"got {all_round_step_deg:g}°")


#: The one-direction sectors of a chart whose two sides (or ends) differ: name, ``slew``
#: key and angle, degrees.
SIDE_SECTORS = (("over the +x side", "0", 0.0), ("over the -x side", "180", 180.0))
END_SECTORS = (("over the front end (+z)", "90", 90.0), ("over the rear end (-z)", "270", 270.0))


def sides_alike(machine: Machine, duty: Duty | str | None = None,
                gravity: ArrayLike | None = None) -> tuple[bool, bool]:
    """Whether the two sides (φ2 = 0°, 180°) and the two ends (90°, 270°) rate alike.

    By the mirrors of :mod:`railspectrum.symmetry`, proven on the engine: the sides are
    alike under the mirror x → −x (no cant, undercarriage and slew axis on the track's
    centre line), the ends under z → −z (no gradient, undercarriage centred along the
    track, the axle locked). The working field's slew range plays no part here: each
    direction of the chart is rated where the range allows it.
    """
    from railspectrum.symmetry import slew_symmetry

    symmetry = slew_symmetry(machine, duty, CHART_SUPPORT, gravity=gravity,
                             slew_range=False)
    return symmetry in ("both axes", "z axis"), symmetry in ("both axes", "x axis")


def chart_modes(machine: Machine, all_round_step_deg: float = DEFAULT_ALL_ROUND_STEP_DEG,
                duty: Duty | str | None = None, gravity: ArrayLike | None = None
                ) -> tuple[ChartSector, ...]:
    """The default sectors of the chart for ``machine`` (module docstring).

    Over the side, over the end and all round; where the two sides (or ends) do not rate
    alike (:func:`sides_alike`: cant, a gradient, a free axle, an off-centre undercarriage)
    also over each side (``"over the +x side"`` at 0°, ``"over the -x side"`` at 180°) and
    each end (``"over the front end (+z)"`` at 90°, ``"over the rear end (-z)"`` at
    270°), and "over the side" ("over the end") is then the smaller of its two, cell by
    cell, never the better one. :func:`chart_sectors` adds others.

    Parameters
    ----------
    machine
        The machine; its ``working_field.slew_min_deg``/``slew_max_deg`` limit the angles.
    all_round_step_deg
        Step of the all-round slew angles, degrees (0 < step ≤ 90).
    duty
        The duty (its axle), or its name; default the machine's first.
    gravity
        Gravity in the machine frame, m/s², where the chart is given one; default the
        machine's track.

    Raises
    ------
    InputError
        If the step is not in (0°, 90°].
    """
    _check_step(all_round_step_deg)
    wf = machine.working_field
    lo, hi = wf.slew_min_deg, wf.slew_max_deg
    if lo is not None:
        start = lo
        stop = hi if hi is not None else lo + 360.0
    elif hi is not None:
        start, stop = hi - 360.0, hi
    else:
        start, stop = 0.0, 360.0
    closed = stop - start < 360.0
    stop = min(stop, start + 360.0)

    def allowed(angle: float) -> float | None:
        for a in (angle, angle - 360.0, angle + 360.0):
            if bool(slew_mask(machine, np.array([a]))[0]):
                return a
        return None

    count = math.floor((stop - start) / all_round_step_deg + 1e-9) + 1
    ring: FloatArray = start + all_round_step_deg * np.arange(count, dtype=float)
    if not closed:
        ring = ring[ring < stop - 1e-9]
    elif ring[-1] < stop - 1e-9:
        ring = np.append(ring, stop)
    sides_same, ends_same = sides_alike(machine, duty, gravity)
    empty = np.zeros(0)

    def first_allowed(*angles: float) -> float | None:
        return next((a for a in map(allowed, angles) if a is not None), None)

    def one(angle: float | None) -> FloatArray:
        return np.array([angle]) if angle is not None else empty

    # Alike: one direction stands for both (the first the slew range allows).
    side = first_allowed(0.0, 180.0) if sides_same else None
    end = first_allowed(90.0, 270.0) if ends_same else None
    pairs = [] if sides_same else [(n, k, allowed(a)) for n, k, a in SIDE_SECTORS]
    pairs += [] if ends_same else [(n, k, allowed(a)) for n, k, a in END_SECTORS]
    extra = [a for a in (side, end, *(a for _, _, a in pairs)) if a is not None]
    ring = np.unique(np.round(np.concatenate([ring, np.array(extra, dtype=float)]), 9))
    ring = ring[slew_mask(machine, ring)]
    out = []
    if sides_same:
        out.append(ChartSector(_key(side, "0"), DEFAULT_SECTOR_NAMES[0], one(side)))
    else:
        both = [a for _, _, a in pairs[:2] if a is not None]
        out.append(ChartSector("0,180", DEFAULT_SECTOR_NAMES[0], np.array(both), None,
                               (3, 4)))
    if ends_same:
        out.append(ChartSector(_key(end, "90"), DEFAULT_SECTOR_NAMES[1], one(end)))
    else:
        both = [a for _, _, a in pairs[-2:] if a is not None]
        first = 3 if sides_same else 5
        out.append(ChartSector("90,270", DEFAULT_SECTOR_NAMES[1], np.array(both), None,
                               (first, first + 1)))
    out.append(ChartSector(ALL_ROUND, DEFAULT_SECTOR_NAMES[2], ring))
    out += [ChartSector(k, n, one(a)) for n, k, a in pairs]
    return tuple(out)


def _key(angle: float | None, default: str) -> str:
    """The ``slew`` key of a one-direction sector: its angle (``"0"``, ``"180"``)."""
    return default if angle is None or angle in (0.0, 90.0) else f"{angle:g}"


def sector_angles(machine: Machine, spec: SectorSpec,
                  all_round_step_deg: float = DEFAULT_ALL_ROUND_STEP_DEG) -> FloatArray:
    """The slew angles of a sector, degrees.

    FROM to TO by ``all_round_step_deg``, TO included, and every multiple of 90° inside
    (so that a sector is never above the over-side or over-end value it contains); only
    the angles the machine's slew range allows (:func:`railspectrum.field.slew_mask`).
    """
    _check_step(all_round_step_deg)
    a, b = spec.from_deg, spec.to_deg
    count = math.floor((b - a) / all_round_step_deg + 1e-9) + 1
    angles = a + all_round_step_deg * np.arange(count, dtype=float)
    quarters = 90.0 * np.arange(math.ceil(a / 90.0 - 1e-9), math.floor(b / 90.0 + 1e-9) + 1)
    angles = np.unique(np.round(np.concatenate([angles, [b], quarters]), 9))
    out: FloatArray = angles[slew_mask(machine, angles)]
    return out


def chart_sectors(machine: Machine, all_round_step_deg: float = DEFAULT_ALL_ROUND_STEP_DEG,
                  extra: Sequence[SectorSpec] = (), duty: Duty | str | None = None,
                  gravity: ArrayLike | None = None) -> tuple[ChartSector, ...]:
    """The chart's sectors: the three defaults (:func:`chart_modes`), then ``extra``.

    Parameters
    ----------
    machine
        The machine; its slew range limits the angles.
    all_round_step_deg
        Step of the slew angles of the all-round and the extra sectors, degrees.
    extra
        Further sectors (a duty's ``sectors``, ``railspectrum chart --sector``), in order;
        one given twice with the same angles counts once.
    duty, gravity
        As for :func:`chart_modes` (whether the sides and ends rate alike).

    Raises
    ------
    InputError
        If the step is not in (0°, 90°], or two sectors have the same name (a default's
        included) but different angles.
    """
    out = list(chart_modes(machine, all_round_step_deg, duty, gravity))
    seen: dict[str, tuple[float, float] | None] = {s.name: None for s in out}
    for spec in extra:
        span = (float(spec.from_deg), float(spec.to_deg))
        if spec.name in seen:
            if seen[spec.name] == span:
                continue
            raise InputError(f"sector {spec.name!r} is given twice, with different angles"
                             if seen[spec.name] is not None else
                             f"sector {spec.name!r}: the name of a default sector; choose "
                             f"another")
        seen[spec.name] = span
        out.append(ChartSector(spec.key, spec.name,
                               sector_angles(machine, spec, all_round_step_deg), span))
    return tuple(out)


def duty_sectors(duty: Duty) -> list[SectorSpec]:
    """A duty's own sectors (``[[duties]] sectors``) as :class:`SectorSpec`."""
    return [SectorSpec(s.name, float(s.slew_deg[0]), float(s.slew_deg[1])) for s in duty.sectors]


# --------------------------------------------------------------------------------------
# The chart


@dataclass(frozen=True)
class LiftChart:
    """A rated lift-capacity chart (:func:`lift_chart`).

    Arrays are indexed ``[sector, height, radius]`` (sectors in the order of ``modes``).

    Attributes
    ----------
    machine
        The machine.
    heights_mm, radii_mm
        The load-point heights above the support plane and radii from the slew axis, mm,
        ascending.
    modes
        The slew sectors (:func:`chart_sectors`): the three defaults, then the others.
    mass_kg
        Allowable total mass at the load point m_t (eq. 25, tool included), kg; NaN where
        empty (unreachable, outside the working field or the allowed slew).
    payload_kg
        ``mass_kg`` minus the tool's mass, kg.
    limit
        Index into :data:`railspectrum.engine.LIMITS` of what governs (``"stability"``,
        ``"C3"``…``"C5"``), −1 where empty. Where several limits are equal (within
        :data:`TIE_RTOL`) the earlier name: stability before the cylinders.
    binding
        Bit mask of every limit equal to the value (bit k for ``LIMITS[k]``;
        :func:`binding_names`), 0 where empty.
    governing_slew_deg
        The slew angle where the value holds (the sector's angle, or its minimum),
        degrees; NaN where empty.
    strokes_mm
        Cylinder lengths c3, c4, c5 of the best configuration, mm, shape
        ``(3, sectors, heights, radii)``; NaN where empty.
    table
        The long form (:data:`CHART_COLUMNS`), one row per (sector, height, radius),
        heights then radii ascending; nulls where empty.
    settings
        What the chart was computed with (``gravity_m_s2``, ``all_round_step_deg``,
        ``samples``, ``refine_samples``, ``sectors``: the sectors given beyond the
        defaults and the duty's, as ``[name, from_deg, to_deg]``; ``support``:
        :data:`CHART_SUPPORT`).
    duty
        The duty the chart rates by (:class:`railspectrum.machine.Duty`): its factors,
        its axle and its sectors.
    """

    machine: Machine
    heights_mm: FloatArray
    radii_mm: FloatArray
    modes: tuple[ChartSector, ...]
    mass_kg: FloatArray
    payload_kg: FloatArray
    limit: NDArray[np.int8]
    binding: NDArray[np.int16]
    governing_slew_deg: FloatArray
    strokes_mm: FloatArray
    table: pa.Table
    settings: dict[str, Any]
    duty: Duty

    @property
    def sectors(self) -> tuple[ChartSector, ...]:
        """The slew sectors (the same as ``modes``)."""
        return self.modes

    @property
    def hydraulic(self) -> BoolArray:
        """True where a cylinder (C3, C4 or C5) governs rather than stability (the asterisk)."""
        out: BoolArray = np.isin(self.limit, CYLINDER_CODES)
        return out

    @property
    def tool_mass_kg(self) -> float:
        """The tool's mass m6, kg (``mass_kg − payload_kg`` where permitted)."""
        return float(self.machine.tool.mass_kg)

    @property
    def permitted(self) -> BoolArray:
        """True where a cell is reached and its rating holds at least the tool; False where
        empty or :data:`NOT_PERMITTED` (``payload_kg`` is NaN there)."""
        out: BoolArray = (self.limit >= 0) & np.isfinite(self.payload_kg)
        return out

    @property
    def track(self) -> tuple[float | None, float | None]:
        """The cant (mm) and gradient (‰) the chart was computed on.

        The machine's ``[track]`` values; ``(None, None)`` for a chart computed with a
        gravity vector given directly (``gravity``).
        """
        if self.settings.get("gravity_m_s2") is not None:
            return None, None
        t = self.machine.track
        return float(t.cant_mm), float(t.gradient_permille)

    @property
    def reached_heights(self) -> BoolArray:
        """True for each height with at least one reached cell (in any sector).

        The rendered tables leave the other rows out (the 6 m row of the default heights);
        ``chart.csv`` keeps them, empty.
        """
        out: BoolArray = np.any(self.limit >= 0, axis=(0, 2))
        return out

    def cell(self, mode: str, height_mm: float, radius_mm: float) -> dict[str, Any]:
        """One cell as a dictionary (``mass_kg`` etc. ``None`` where empty).

        Parameters
        ----------
        mode
            The sector: its ``slew`` key (``"0"``, ``"90"``, ``"all round"``,
            ``"80:100"``) or its name.
        height_mm, radius_mm
            The load point, mm.

        Raises
        ------
        KeyError
            If the sector, height or radius is not in the chart.
        """
        names = [m.name for m in self.modes]
        keys = [m.key for m in self.modes]
        if mode in names:
            i = names.index(mode)
        elif mode in keys:
            i = keys.index(mode)
        else:
            raise KeyError(f"no slew column {mode!r}; the chart has {', '.join(keys)}")
        hs = np.nonzero(np.isclose(self.heights_mm, height_mm, rtol=0, atol=1e-6))[0]
        rs = np.nonzero(np.isclose(self.radii_mm, radius_mm, rtol=0, atol=1e-6))[0]
        if hs.size == 0 or rs.size == 0:
            raise KeyError(f"no cell at height {height_mm:g} mm, radius {radius_mm:g} mm")
        h, r = int(hs[0]), int(rs[0])
        code = int(self.limit[i, h, r])

        def num(x: float) -> float | None:
            return float(x) if math.isfinite(x) else None

        return {
            "slew": keys[i], "sector": names[i], "duty": self.duty.name,
            "height_mm": float(self.heights_mm[h]),
            "radius_mm": float(self.radii_mm[r]),
            "mass_kg": num(self.mass_kg[i, h, r]), "payload_kg": num(self.payload_kg[i, h, r]),
            "limit": LIMITS[code] if code >= 0 else None,
            "binding": binding_names(int(self.binding[i, h, r])) if code >= 0 else None,
            "governing_slew_deg": num(self.governing_slew_deg[i, h, r]),
            "strokes_mm": None if code < 0 else [float(x) for x in self.strokes_mm[:, i, h, r]],
        }


def _tip_pose(machine: Machine, strokes_mm: FloatArray) -> ArmPose:
    """The arm tip O6 and the load point of :func:`railspectrum.kinematics.arm_pose`, alone.

    The same operations on the same arrays as ``arm_pose`` for these points (eqs. 4, 5, 8,
    10), so the same bits; the other points are left out (``u`` and ``v`` hold ``"O6"``
    and ``"load"`` only). ``strokes_mm``: shape ``(3, P)``.
    """
    c = np.asarray(strokes_mm, dtype=float)
    theta = np.stack([joint_angle(cyl, c[k]) for k, cyl in enumerate(machine.cylinders)])
    phi = np.cumsum(theta, axis=0)
    zeros = np.zeros(c.shape[1])
    s1y = machine.undercarriage.slew_joint_mm[1]
    s2 = machine.platform.boom_joint_mm
    cos = np.cos(phi)
    sin = np.sin(phi)
    ou, ov = zeros + s2[0], zeros + (s1y + s2[1])  # O3
    for k, link in enumerate(machine.links):  # O4, O5, O6 (eq. 8)
        ou = ou + cos[k] * link.length_mm
        ov = ov + sin[k] * link.length_mm
    return ArmPose(c, theta, phi, {"O6": ou, "load": ou.copy()},
                   {"O6": ov, "load": ov - machine.tool.load_offset_mm})


#: The last machines' greatest reach: (machine, mm), by the machine's identity (a machine
#: is frozen; the entry holds it, so its id is not reused while cached). Module-level: the
#: callers that ask (the chart's default radii, its curves, ``railspectrum chart``) share
#: no object but the machine, and a model is not hashable, so no functools cache.
_REACH_CACHE: dict[int, tuple[Machine, float]] = {}
_REACH_CACHE_SIZE = 8


def greatest_reach_mm(machine: Machine) -> float:
    """The greatest radius of the load point over the strokes and the working field, mm.

    A dense stroke grid, then a pattern search (box-constrained, vectorised) from its best
    pose, to about a micrometre. Remembered for the last few machines (the chart's default
    radii, its curves and ``railspectrum chart`` each ask).
    """
    cached = _REACH_CACHE.get(id(machine))
    if cached is not None and cached[0] is machine:
        return cached[1]
    reach = _greatest_reach_mm(machine)
    if len(_REACH_CACHE) >= _REACH_CACHE_SIZE:
        _REACH_CACHE.clear()
    _REACH_CACHE[id(machine)] = (machine, reach)
    return reach


def _greatest_reach_mm(machine: Machine) -> float:
    lo = np.array([c.length_min_mm for c in machine.cylinders])
    hi = np.array([c.length_max_mm for c in machine.cylinders])

    def reach(strokes: FloatArray) -> FloatArray:
        pose = _tip_pose(machine, strokes)
        out: FloatArray = np.where(field_mask(machine, pose), pose.u["load"], -np.inf)
        return out

    grid = stroke_grid(machine, _REACH_GRID)
    r = reach(grid)
    if not np.isfinite(r).any():
        raise InputError(f"{machine.source_label}: no stroke combination puts the arm tip "
                         f"inside the working field")
    best = grid[:, int(np.argmax(r))]
    best_r = float(np.max(r))
    step = (hi - lo) / float(_REACH_GRID - 1)
    moves = np.stack(np.meshgrid(*[np.array([-1.0, 0.0, 1.0])] * 3, indexing="ij")).reshape(3, -1)
    n = moves.shape[1]
    done = 0  # steps of the pattern search taken, at most 200
    while done < 200:
        # This step's candidates and those of the next halvings (the steps taken if this
        # one finds nothing better), evaluated at once; each step then as alone.
        steps = [step]
        for _ in range(_REACH_LOOKAHEAD - 1):
            steps.append(steps[-1] / 2.0)
        cands = [np.clip(best[:, None] + moves * s[:, None], lo[:, None], hi[:, None])
                 for s in steps]
        rcs = reach(np.concatenate(cands, axis=1))
        for j, cand in enumerate(cands):
            done += 1
            rc = rcs[j * n:(j + 1) * n]
            k = int(np.argmax(rc))
            if rc[k] > best_r:
                best, best_r = cand[:, k], float(rc[k])
                break  # the later candidates were about the old best
            step = steps[j] / 2.0
            if float(step.max()) < 1e-7 or done == 200:
                return best_r
    return best_r


#: Load-point heights of the default chart: from this start to this stop (included) by
#: this step, mm above the support plane (−3 m to 6 m by 1.5 m).
DEFAULT_HEIGHTS_START_MM = -3000.0
DEFAULT_HEIGHTS_STOP_MM = 6000.0
DEFAULT_HEIGHTS_STEP_MM = 1500.0


def default_heights_mm() -> FloatArray:
    """Load-point heights of the default chart (:data:`DEFAULT_HEIGHTS_START_MM` to
    :data:`DEFAULT_HEIGHTS_STOP_MM` by :data:`DEFAULT_HEIGHTS_STEP_MM`: −3000 mm to
    6000 mm by 1500 mm)."""
    return np.arange(DEFAULT_HEIGHTS_START_MM, DEFAULT_HEIGHTS_STOP_MM + 1.0,
                     DEFAULT_HEIGHTS_STEP_MM)


#: First radius of the default chart, mm.
DEFAULT_RADII_START_MM = 3000.0
#: Step of the radii of the default chart, mm.
DEFAULT_RADII_STEP_MM = 1500.0


def default_radii_mm(machine: Machine, start_mm: float = DEFAULT_RADII_START_MM,
                     step_mm: float = DEFAULT_RADII_STEP_MM) -> FloatArray:
    """Radii of the default chart: ``start_mm`` to the greatest reach by ``step_mm``, the
    greatest reach (rounded down to the millimetre) included as the last radius.

    As ``START:max:STEP`` of :mod:`railspectrum.ranges` lands on its stop: a chart of a
    machine that reaches 6.9 m does not end at 6 m. If the greatest reach is below
    ``start_mm``, the one radius is the greatest reach.
    """
    reach = float(math.floor(greatest_reach_mm(machine)))
    if reach < start_mm:
        return np.array([reach])
    count = math.floor((reach - start_mm) / step_mm + 1e-9) + 1
    out: FloatArray = start_mm + step_mm * np.arange(count, dtype=float)
    if reach - out[-1] > 1e-9 * step_mm:
        out = np.append(out, reach)
    return out


#: Slew columns of at most this many angles (over the side, over the end) may be evaluated
#: apart from the wider ones (all round, the sectors), so that their configurations are
#: not evaluated at the wide columns' angles (:class:`_Objective`).
_NARROW_SLEWS = 8
#: The work of one more engine (its set-up and an evaluation's fixed part: numpy calls on
#: small arrays), in configurations evaluated: :class:`_Objective` evaluates the narrow
#: columns apart from the wide ones where that saves more than this. Measured on the
#: default chart: a second engine costs more than the 26 × 178 configurations it saves;
#: with radii every 250 mm (about 400 × 178) it is much less.
_ENGINE_CONFIGURATIONS = 16_384


@dataclass(frozen=True)
class _SlewGroup:
    """Slew columns evaluated by one engine: their angles, and each column's among them."""

    modes: tuple[int, ...]
    slew_deg: FloatArray  # the columns' angles, each distinct value (bit for bit) once
    rows: tuple[IntArray | None, ...]  # per column: its angles' rows in slew_deg, its
    # order (None: all the rows, in order)


def _slew_group(slews: Sequence[FloatArray], modes: list[int]) -> _SlewGroup:
    bits = np.concatenate([slews[m] for m in modes]).view(np.uint64)
    distinct, inverse = np.unique(bits, return_inverse=True)
    ends = np.cumsum([slews[m].size for m in modes])[:-1]
    rows = np.split(inverse.ravel().astype(np.int64), ends)
    every = np.arange(distinct.size)
    return _SlewGroup(tuple(modes), distinct.view(np.float64),
                      tuple(None if np.array_equal(r, every) else r for r in rows))


def _slew_groups(slews: Sequence[FloatArray], most: int, *, apart: bool) -> list[_SlewGroup]:
    """The columns with angles, as groups of at most ``most`` distinct angles each.

    ``apart``: narrow columns (at most :data:`_NARROW_SLEWS` angles) and wide ones go to
    separate groups. A column wider than ``most`` is a group of its own.
    """
    with_angles = [m for m, a in enumerate(slews) if a.size]
    pools = ([m for m in with_angles if slews[m].size <= _NARROW_SLEWS],
             [m for m in with_angles if slews[m].size > _NARROW_SLEWS]) if apart \
        else (with_angles,)
    groups: list[_SlewGroup] = []
    for pool in pools:
        current: list[int] = []
        for m in pool:
            trial = [*current, m]
            if current and _slew_group(slews, trial).slew_deg.size > most:
                groups.append(_slew_group(slews, current))
                current = [m]
            else:
                current = trial
        if current:
            groups.append(_slew_group(slews, current))
    return groups


class _Objective:
    """m_t of configurations for the chart's slew columns: min over each one's angles (eq. 25).

    The configurations of the columns of one :class:`_SlewGroup` are evaluated by one
    :class:`railspectrum.engine.Engine` at all the group's angles, and each column takes
    the minimum over its own angles: the engine computes every (angle, configuration) on
    its own, so each value is the one an engine of that column's angles alone gives.
    """

    def __init__(self, machine: Machine, slews: Sequence[FloatArray],
                 gravity: ArrayLike | None, duty: Duty, most_slews: int) -> None:
        self.machine = machine
        self.slews = [np.asarray(a, dtype=float) for a in slews]
        self.gravity = gravity
        self.duty = duty
        self.together = _slew_groups(self.slews, most_slews, apart=False)
        self.apart = _slew_groups(self.slews, most_slews, apart=True)

    def _groups(self, per_mode: IntArray) -> list[_SlewGroup]:
        """The grouping that costs less for ``per_mode`` configurations of each column."""
        def cost(groups: list[_SlewGroup]) -> int:
            return sum(_ENGINE_CONFIGURATIONS + int(per_mode[list(g.modes)].sum())
                       * g.slew_deg.size for g in groups)
        return self.apart if cost(self.apart) < cost(self.together) else self.together

    def __call__(self, strokes: FloatArray, ok: BoolArray, mode: IntArray | None = None, *,
                 value_only: bool = False
                 ) -> tuple[FloatArray, NDArray[np.int8], FloatArray, NDArray[np.int16]]:
        """Evaluate P configurations (strokes ``(3, P)``, ``ok`` ``(P,)``).

        ``mode``: the column (index into the slews) of each configuration, shape ``(P,)``;
        None: every column at every configuration.

        Returns the value (−inf where not ``ok``), the governing limit (index into
        ``LIMITS``, −1 where not ok; within :data:`TIE_RTOL` the earlier name), the slew
        angle where the value holds, and the binding limits as a bit mask (bit k for
        ``LIMITS[k]``); shape ``(P,)``, or ``(columns, P)`` with ``mode`` None. With
        ``value_only`` only the value is formed (the others are left empty).
        """
        n = ok.size
        shape = (len(self.slews), n) if mode is None else (n,)
        value = np.full(shape, -np.inf)
        limit = np.full(shape, -1, dtype=np.int8)
        binding = np.zeros(shape, dtype=np.int16)
        slew = np.full(shape, np.nan)
        idx = np.nonzero(ok)[0]
        if idx.size == 0:
            return value, limit, slew, binding
        pose = arm_pose(self.machine, strokes[:, idx])
        bits = (1 << np.arange(len(LIMITS)))[:, None]
        groups = self.together if mode is None else self._groups(
            np.bincount(mode[idx], minlength=len(self.slews)))
        for group in groups:
            lane_mode = None if mode is None else mode[idx]
            if lane_mode is None or len(groups) == 1:
                lanes, sub = idx, pose
            else:
                chosen = np.isin(lane_mode, group.modes)
                if not chosen.any():
                    continue
                lanes, sub, lane_mode = idx[chosen], pose.subset(chosen), lane_mode[chosen]
            engine = Engine(self.machine, sub, self.gravity, support=CHART_SUPPORT,
                            duty=self.duty)
            block = engine.evaluate(group.slew_deg)
            for m, rows in zip(group.modes, group.rows, strict=True):
                at: tuple[Any, ...]
                mt_all = block.mt_kg if rows is None else block.mt_kg[rows]
                if lane_mode is None:
                    cols, at = None, (m, lanes)
                else:
                    cols = np.nonzero(lane_mode == m)[0]
                    if cols.size == 0:
                        continue
                    mt_all = mt_all[:, cols]
                    at = (lanes[cols],)
                worst = np.argmin(mt_all, axis=0)
                mt = mt_all[worst, np.arange(worst.size)]
                value[at] = mt
                if value_only:
                    continue
                r = worst if rows is None else rows[worst]
                c = np.arange(worst.size) if cols is None else cols
                inf = np.full(worst.size, np.inf)
                each = np.stack([
                    block.mts_kg[r, c],
                    inf if block.wheel_lift_kg is None else block.wheel_lift_kg[r, c],
                    inf if block.min_wheel_load_kg is None else block.min_wheel_load_kg[r, c],
                    *(mti[r, c] for mti in block.mti_kg),
                    inf if block.max_wheel_load_kg is None else block.max_wheel_load_kg[r, c],
                    *(inf if block.track_limits_kg is None else block.track_limits_kg[k, r, c]
                      for k in range(len(TRACK_LIMITS)))])
                tied = each <= mt * (1.0 + TIE_RTOL)
                limit[at] = np.argmax(tied, axis=0).astype(np.int8)
                binding[at] = np.sum(tied * bits, axis=0).astype(np.int16)
                slew[at] = self.slews[m][worst]
        return value, limit, slew, binding


def lift_chart(
    machine: Machine,
    heights_mm: ArrayLike | None = None,
    radii_mm: ArrayLike | None = None,
    *,
    gravity: ArrayLike | None = None,
    all_round_step_deg: float = DEFAULT_ALL_ROUND_STEP_DEG,
    sectors: Sequence[SectorSpec] = (),
    duty: Duty | str | None = None,
    samples: int = DEFAULT_SAMPLES,
    refine_samples: int = DEFAULT_REFINE_SAMPLES,
) -> LiftChart:
    """Compute the rated lift-capacity chart (module docstring).

    Parameters
    ----------
    machine
        The machine (:func:`railspectrum.load_machine`).
    heights_mm
        Load-point heights above the support plane, mm (default
        :func:`default_heights_mm`: −3000 to 6000 by 1500).
    radii_mm
        Load-point radii from the slew axis, mm (default :func:`default_radii_mm`: 3000 to
        the greatest reach by 1500).
    gravity
        Gravity in the machine frame, m/s² (default: the machine's ``[track]`` cant and
        gradient), as for :class:`railspectrum.engine.Engine`.
    all_round_step_deg
        Step of the slew angles of the all-round column and of the other sectors,
        degrees.
    sectors
        Slew sectors beyond the three defaults and the duty's own (:func:`chart_sectors`).
    duty
        The duty to rate by (:class:`railspectrum.machine.Duty` or its name; default the
        machine's first, :meth:`railspectrum.machine.Machine.duty`): its factors and axle
        set m_t (:class:`railspectrum.engine.Engine`), its ``sectors`` follow the defaults.
    samples
        Values of the C3 stroke sampled per elbow branch to find the feasible intervals.
    refine_samples
        Points sampled on each feasible interval before the golden-section refinement.

    Returns
    -------
    LiftChart

    Raises
    ------
    InputError
        For empty, non-finite, repeated or negative radii, repeated heights, a bad slew
        step, two sectors of one name, a duty the machine does not have, too few samples,
        or more than :data:`MAX_CHART_CELLS` cells.
    """
    heights = _axis(default_heights_mm() if heights_mm is None else heights_mm, "heights",
                    nonnegative=False)
    radii = _axis(default_radii_mm(machine) if radii_mm is None else radii_mm, "radii",
                  nonnegative=True)
    if heights.size * radii.size > MAX_CHART_CELLS:
        raise InputError(f"the chart has {heights.size} heights × {radii.size} radii = "
                         f"{heights.size * radii.size} cells; at most {MAX_CHART_CELLS}")
    hh, rr = np.meshgrid(heights, radii, indexing="ij")
    cap = lift_capacity(machine, rr.ravel(), hh.ravel(), gravity=gravity,
                        all_round_step_deg=all_round_step_deg, sectors=sectors, duty=duty,
                        samples=samples, refine_samples=refine_samples)
    shape = (len(cap.modes), heights.size, radii.size)
    mass3 = cap.mass_kg.reshape(shape)
    payload3 = cap.payload_kg.reshape(shape)
    limit3 = cap.limit.reshape(shape)
    binding3 = cap.binding.reshape(shape)
    slew3 = cap.governing_slew_deg.reshape(shape)
    strokes3 = cap.strokes_mm.reshape((3, *shape))
    explicit = gravity is not None
    track = (None, None) if explicit else (float(machine.track.cant_mm),
                                           float(machine.track.gradient_permille))
    table = _long_table(heights, radii, cap.modes, mass3, payload3, limit3, binding3, slew3,
                        strokes3, cap.duty.name, track, machine.tool.mass_kg)
    return LiftChart(machine, heights, radii, cap.modes, mass3, payload3, limit3, binding3,
                     slew3, strokes3, table, cap.settings, cap.duty)


@dataclass(frozen=True)
class LiftCapacity:
    """The chart's quantities at P separate load points (:func:`lift_capacity`).

    Arrays are indexed ``[mode, point]``; ``strokes_mm`` is ``(3, modes, P)``. The
    attributes mean what they mean in :class:`LiftChart`.
    """

    machine: Machine
    radius_mm: FloatArray
    height_mm: FloatArray
    modes: tuple[ChartMode, ...]
    mass_kg: FloatArray
    payload_kg: FloatArray
    limit: NDArray[np.int8]
    binding: NDArray[np.int16]
    governing_slew_deg: FloatArray
    strokes_mm: FloatArray
    settings: dict[str, Any]
    duty: Duty


def lift_capacity(
    machine: Machine,
    radius_mm: ArrayLike,
    height_mm: ArrayLike,
    *,
    gravity: ArrayLike | None = None,
    all_round_step_deg: float = DEFAULT_ALL_ROUND_STEP_DEG,
    sectors: Sequence[SectorSpec] = (),
    duty: Duty | str | None = None,
    samples: int = DEFAULT_SAMPLES,
    refine_samples: int = DEFAULT_REFINE_SAMPLES,
) -> LiftCapacity:
    """The largest allowable load at given load points, over the arm's redundancy.

    The same computation as one cell of :func:`lift_chart`, at points (radius, height)
    taken in pairs rather than as a grid.

    Parameters
    ----------
    machine
        The machine.
    radius_mm, height_mm
        Load-point radii from the slew axis and heights above the support plane, mm; they
        broadcast against each other (1-D after broadcasting).
    gravity, all_round_step_deg, sectors, duty, samples, refine_samples
        As for :func:`lift_chart`.

    Returns
    -------
    LiftCapacity

    Raises
    ------
    InputError
        For a negative or non-finite radius, a non-finite height, a bad slew step, two
        sectors of one name, a duty the machine does not have or too few samples.
    """
    if samples < 3 or refine_samples < 3:
        raise InputError("samples and refine_samples must be at least 3")
    ru, hv = np.broadcast_arrays(np.atleast_1d(np.asarray(radius_mm, dtype=float)),
                                 np.atleast_1d(np.asarray(height_mm, dtype=float)))
    if ru.ndim != 1:
        raise InputError("radius_mm and height_mm must be numbers or 1-D sequences (mm)")
    if not (np.all(np.isfinite(ru)) and np.all(np.isfinite(hv))):
        raise InputError("every radius and height must be a finite number of mm")
    if np.any(ru < 0):
        raise InputError(f"a radius is a distance from the slew axis and cannot be negative "
                         f"(got {float(ru.min()):g} mm)")
    rated = duty if isinstance(duty, Duty) else machine.duty(duty)
    own = duty_sectors(rated)
    try:
        chart_sectors(machine, all_round_step_deg, own)
    except InputError as exc:  # a duty's sectors come from the machine file: say where
        raise InputError(f"{machine.source_label}: duty {rated.name!r}: {exc}") from None
    modes = chart_sectors(machine, all_round_step_deg, [*own, *sectors], rated, gravity)
    geo = ChartGeometry.of(machine)
    tip_u = ru.astype(float).copy()
    tip_v = hv + machine.tool.load_offset_mm
    cells = _Cells.empty(len(modes), tip_u.size)
    iv = feasible_intervals(geo, tip_u, tip_v, samples)
    searched = [np.zeros(0) if mode.least_of else mode.slew_deg for mode in modes]
    active = [m for m, angles in enumerate(searched) if angles.size]
    if iv.cell.size and active:
        frac = np.linspace(0.0, 1.0, refine_samples)
        ts = iv.lo[:, None] + (iv.hi - iv.lo)[:, None] * frac[None, :]
        tu, tv = tip_u[iv.cell][:, None], tip_v[iv.cell][:, None]
        ok, strokes, _ = geo.feasible(ts, tu, tv, iv.branch[:, None])
        most = max(all_round_count(all_round_step_deg) + 2,
                   max(angles.size for angles in searched))
        objective = _Objective(machine, searched, gravity, rated, most)
        f = objective(strokes.reshape(3, -1), ok.ravel(), value_only=True)[0]
        f = f.reshape((len(modes), *ok.shape))
        _best_per_cell(geo, objective, iv, ts, f, tip_u, tip_v, cells, active)
        _refine_sector_minima(machine, gravity, rated, modes, cells)
    for m, mode in enumerate(modes):
        if mode.least_of:
            cells.least_of(m, mode.least_of)
    g = np.asarray(gravity, dtype=float) if gravity is not None else None
    settings = {
        "gravity_m_s2": None if g is None else [float(x) for x in g],
        "all_round_step_deg": float(all_round_step_deg),
        "sectors": [[spec.name, spec.from_deg, spec.to_deg] for spec in sectors],
        "support": CHART_SUPPORT,
        "samples": samples,
        "refine_samples": refine_samples,
    }
    return LiftCapacity(machine, ru.astype(float), hv.astype(float), modes, cells.mass,
                        payload_of(cells.mass, machine.tool.mass_kg), cells.limit,
                        cells.binding, cells.slew, cells.strokes, settings, rated)


def payload_of(mass_kg: ArrayLike, tool_mass_kg: float) -> FloatArray:
    """The payload a rated total mass permits, kg: ``mass − tool`` where the rating holds
    at least the tool, NaN where it does not (:data:`NOT_PERMITTED`) or is empty."""
    mass = np.asarray(mass_kg, dtype=float)
    with np.errstate(invalid="ignore"):
        held = (mass > 0.0) & (tool_mass_kg <= mass * (1.0 + 1e-12))
        out: FloatArray = np.where(held, np.maximum(mass - tool_mass_kg, 0.0), np.nan)
    return out


#: Sampled local minima of a sector within this share of its least sample are refined.
_REFINE_NEAR = 0.01
#: Lanes (configurations) of one engine in the refinement between slew samples.
_REFINE_LANES = 128
#: Golden-section steps of that refinement: a bracket of two 2° steps shrinks to about
#: 2e-5° (4e-7 rad), where a smooth minimum is within some 1e-13 of its value.
_REFINE_STEPS = 25
#: A refined minimum replaces the sampled one only where it is lower by more than this
#: share (the rounding of the sines and cosines alone is some 1e-16).
_REFINE_RTOL = 1e-12


def _refine_sector_minima(machine: Machine, gravity: ArrayLike | None, duty: Duty,
                          modes: Sequence[ChartSector], cells: _Cells) -> None:
    """The minimum over the continuous sector, not over its samples (module docstring).

    For each cell of a sector of several angles, its best configuration is held and m_t is
    minimised over φ2 between the samples: around each sampled local minimum within
    :data:`_REFINE_NEAR` of the least, by golden-section search on its two neighbours
    (around the ring for a whole circle). Where a lower value is found, the cell takes it,
    with its angle, limit and binding limits; the rating can only fall.
    """
    lanes_m: list[int] = []
    lanes_c: list[int] = []
    lanes_a: list[float] = []
    lanes_b: list[float] = []
    for m, mode in enumerate(modes):
        angles = np.sort(mode.slew_deg)
        if mode.least_of or angles.size < 2:
            continue
        ring = mode.key == ALL_ROUND and angles[-1] - angles[0] + (angles[1] - angles[0]) \
            >= 360.0 - 1e-9
        todo = np.nonzero(np.isfinite(cells.mass[m]))[0]
        if todo.size == 0:
            continue
        values = _sector_values(machine, gravity, duty, cells.strokes[:, m, todo], angles)
        least = values.min(axis=0)
        n = angles.size
        if ring:
            left, right = np.roll(values, 1, axis=0), np.roll(values, -1, axis=0)
        else:
            inf = np.full((1, values.shape[1]), np.inf)
            left = np.concatenate([inf, values[:-1]])
            right = np.concatenate([values[1:], inf])
        # A local minimum of the samples (strictly below one neighbour: not inside a
        # plateau, where the limit does not depend on φ2) near the least.
        near = ((values <= left) & (values <= right) & ((values < left) | (values < right))
                & (values <= least * (1 + _REFINE_NEAR)))
        k, j = np.nonzero(near)
        lo_k, hi_k = k - 1, k + 1
        if ring:
            a = angles[lo_k % n] - np.where(lo_k < 0, 360.0, 0.0)
            b = angles[hi_k % n] + np.where(hi_k >= n, 360.0, 0.0)
        else:
            a, b = angles[np.maximum(lo_k, 0)], angles[np.minimum(hi_k, n - 1)]
        keep = b > a
        lanes_m += [m] * int(keep.sum())
        lanes_c += todo[j[keep]].tolist()
        lanes_a += a[keep].tolist()
        lanes_b += b[keep].tolist()
    if not lanes_m:
        return
    lm, lc = np.array(lanes_m), np.array(lanes_c)
    la, lb = np.array(lanes_a), np.array(lanes_b)
    for start in range(0, lm.size, _REFINE_LANES):
        sl = slice(start, start + _REFINE_LANES)
        m_, c_ = lm[sl], lc[sl]
        pose = arm_pose(machine, cells.strokes[:, m_, c_])
        engine = Engine(machine, pose, gravity, support=CHART_SUPPORT, duty=duty)
        diag = np.arange(m_.size)

        def neg_mt(phi: FloatArray, engine: Engine = engine, diag: IntArray = diag
                   ) -> FloatArray:
            out: FloatArray = -engine.evaluate(phi).mt_kg[diag, diag]
            return out

        x, fx = _golden_max(neg_mt, la[sl], lb[sl], _REFINE_STEPS)
        found = -fx
        block = engine.evaluate(x)
        for i in range(m_.size):
            m, c = int(m_[i]), int(c_[i])
            if not found[i] < cells.mass[m, c] * (1.0 - _REFINE_RTOL):
                continue
            mt = float(block.mt_kg[i, i])
            each = block.limits_kg[:, i, i]
            tied = each <= mt * (1.0 + TIE_RTOL)
            cells.mass[m, c] = mt
            cells.limit[m, c] = int(np.argmax(tied))
            cells.binding[m, c] = int(np.sum(tied * (1 << np.arange(len(LIMITS)))))
            cells.slew[m, c] = float(np.round(x[i], 6))


def _sector_values(machine: Machine, gravity: ArrayLike | None, duty: Duty,
                   strokes: FloatArray, angles: FloatArray) -> FloatArray:
    """m_t of configurations (strokes ``(3, P)``) at each angle, kg, shape ``(S, P)``."""
    engine = Engine(machine, arm_pose(machine, strokes), gravity, support=CHART_SUPPORT,
                    duty=duty)
    out: FloatArray = engine.evaluate(angles).mt_kg
    return out


@dataclass(frozen=True)
class _Cells:
    """Per (mode, cell) results being filled in; NaN / −1 / 0 where empty."""

    mass: FloatArray
    limit: NDArray[np.int8]
    binding: NDArray[np.int16]
    slew: FloatArray
    strokes: FloatArray

    def least_of(self, m: int, sources: Sequence[int]) -> None:
        """Fill column ``m`` with the smaller of the columns ``sources``, cell by cell (an
        empty source, out of reach or not allowed by the slew range, does not count; on
        a tie the first)."""
        mass = np.where(np.isnan(self.mass[list(sources)]), np.inf, self.mass[list(sources)])
        pick = np.asarray(sources)[np.argmin(mass, axis=0)]
        cells = np.arange(self.mass.shape[1])
        found = np.isfinite(np.min(mass, axis=0))
        for name in ("mass", "limit", "binding", "slew"):
            a = getattr(self, name)
            a[m] = np.where(found, a[pick, cells], a[m])
        self.strokes[:, m] = np.where(found, self.strokes[:, pick, cells], self.strokes[:, m])

    @classmethod
    def empty(cls, n_modes: int, n_cells: int) -> _Cells:
        return cls(np.full((n_modes, n_cells), np.nan),
                   np.full((n_modes, n_cells), -1, dtype=np.int8),
                   np.zeros((n_modes, n_cells), dtype=np.int16),
                   np.full((n_modes, n_cells), np.nan),
                   np.full((3, n_modes, n_cells), np.nan))


def _best_per_cell(geo: ChartGeometry, objective: _Objective, iv: Intervals, ts: FloatArray,
                   f: FloatArray, tip_u: FloatArray, tip_v: FloatArray, cells: _Cells,
                   modes: Sequence[int]) -> None:
    """Refine the best local maxima of ``f`` (columns × intervals × samples); keep the best.

    For each column of ``modes``: a sample is a local maximum when no neighbour on its
    interval is higher (the interval ends count, with one neighbour). The best
    :data:`_TOP_CANDIDATES` of each cell are refined by golden-section search between
    their neighbours; a cell's value is the best refined or sampled value, so it is never
    below any sample. The searches of every column run as lanes of one golden-section
    search.
    """
    k = ts.shape[1]
    picked = []  # per column: its candidates' (interval rows, samples, cells, values)
    for m in modes:
        fm = f[m]
        fin = np.isfinite(fm)
        left = np.concatenate([np.full((fm.shape[0], 1), -np.inf), fm[:, :-1]], axis=1)
        right = np.concatenate([fm[:, 1:], np.full((fm.shape[0], 1), -np.inf)], axis=1)
        peak = fin & (fm >= left) & (fm >= right)
        r_pk, j_pk = np.nonzero(peak)
        if r_pk.size == 0:
            continue
        cell = iv.cell[r_pk]
        values = fm[r_pk, j_pk]
        order = np.lexsort((-values, cell))
        cell_o = cell[order]
        rank = np.arange(order.size) - np.searchsorted(cell_o, cell_o, side="left")
        keep = order[rank < _TOP_CANDIDATES]
        picked.append((m, r_pk[keep], j_pk[keep], cell[keep], values[keep]))
    if not picked:
        return
    mode = np.concatenate([np.full(p[1].size, p[0], dtype=np.int64) for p in picked])
    rows, js, cell, values = (np.concatenate([p[i] for p in picked]) for i in range(1, 5))
    a = ts[rows, np.maximum(js - 1, 0)]
    b = ts[rows, np.minimum(js + 1, k - 1)]
    tu, tv, br = tip_u[cell], tip_v[cell], iv.branch[rows]
    inside = geo.inside(tu, tv)

    def fun(t: FloatArray) -> FloatArray:
        ok, strokes, _ = geo.feasible(t, tu, tv, br, inside)
        return objective(strokes, ok, mode, value_only=True)[0]

    x, fx = _golden_max(fun, a, b)
    use = fx > values
    t_best = np.where(use, x, ts[rows, js])
    v_best = np.where(use, fx, values)
    # Each cell's best candidate, per column.
    bounds = np.cumsum([0] + [p[1].size for p in picked])
    firsts = []
    for lo, hi in itertools.pairwise(bounds):
        c_m = cell[lo:hi]
        order = np.lexsort((-v_best[lo:hi], c_m))
        cell_o = c_m[order]
        firsts.append(lo + order[np.r_[True, cell_o[1:] != cell_o[:-1]]])
    best = np.concatenate(firsts)
    sel = cell[best]
    ok, strokes, _ = geo.feasible(t_best[best], tip_u[sel], tip_v[sel], br[best], inside[best])
    value, lim, sl, bind = objective(strokes, ok, mode[best])
    mass = np.where(ok, value, np.nan)
    strokes = np.where(ok, strokes, np.nan)
    for m in modes:
        here = mode[best] == m
        at = sel[here]
        cells.mass[m, at] = mass[here]
        cells.limit[m, at] = lim[here]
        cells.binding[m, at] = bind[here]
        cells.slew[m, at] = sl[here]
        cells.strokes[:, m, at] = strokes[:, here]


def binding_names(mask: int) -> str:
    """The limits of a ``binding`` bit mask, joined by ``+`` (``"stability+C3"``)."""
    return "+".join(name for k, name in enumerate(LIMITS) if mask >> k & 1)


def _long_table(heights: FloatArray, radii: FloatArray, modes: Sequence[ChartSector],
                mass: FloatArray, payload: FloatArray, limit: NDArray[np.int8],
                binding: NDArray[np.int16], slew: FloatArray, strokes: FloatArray,
                duty: str, track: tuple[float | None, float | None],
                tool_mass_kg: float) -> pa.Table:
    n_m, n_h, n_r = mass.shape
    n = n_m * n_h * n_r
    mode_keys = [m.key for m in modes for _ in range(n_h * n_r)]
    mode_names = [m.name for m in modes for _ in range(n_h * n_r)]
    hh = np.tile(np.repeat(heights, n_r), n_m)
    rr = np.tile(radii, n_m * n_h)
    lim = limit.ravel()
    empty = lim < 0

    def col(a: FloatArray) -> pa.Array:
        flat = np.ravel(a)
        return float64_array(flat, valid=~(empty | ~np.isfinite(flat)))

    def const(value: float | None) -> pa.Array:
        if value is None:
            return float64_array(np.full(n, np.nan), valid=np.zeros(n, dtype=bool))
        return float64_array(np.full(n, float(value)))

    return pa.table({
        "slew": string_array(mode_keys),
        "height_mm": float64_array(hh),
        "radius_mm": float64_array(rr),
        "mass_kg": col(mass),
        "payload_kg": col(payload),
        "limit": string_array([None if c < 0 else LIMITS[c] for c in lim.tolist()]),
        "binding": string_array([None if c < 0 else binding_names(int(bm))
                                 for c, bm in zip(lim.tolist(), binding.ravel().tolist(),
                                                  strict=True)]),
        "governing_slew_deg": col(slew),
        "c3_mm": col(strokes[0]),
        "c4_mm": col(strokes[1]),
        "c5_mm": col(strokes[2]),
        "duty": string_array([duty] * n),
        "sector": string_array(mode_names),
        "cant_mm": const(track[0]),
        "gradient_permille": const(track[1]),
        "permitted": pa.array([None if e else bool(math.isfinite(p))
                               for e, p in zip(empty.tolist(), np.ravel(payload).tolist(),
                                               strict=True)], type=pa.bool_()),
    })


def curve_chart(chart: LiftChart, step_mm: float = DEFAULT_CURVE_STEP_MM) -> LiftChart:
    """The same chart at radii every ``step_mm`` (for smooth capacity curves).

    Radii run from the smallest multiple of ``step_mm`` at or above the working field's
    least reach (at least ``step_mm``) to the greatest reach; heights, slew columns and
    settings are those of ``chart``.
    """
    if not (math.isfinite(step_mm) and step_mm > 0):
        raise InputError(f"the curve step must be a positive number of mm, got {step_mm:g}")
    machine = chart.machine
    reach = greatest_reach_mm(machine)
    start = max(step_mm, math.ceil(machine.working_field.min_reach_mm / step_mm) * step_mm)
    radii = np.arange(start, reach + 1e-9, step_mm)
    if radii.size == 0:
        radii = np.array([reach])
    s = chart.settings
    return lift_chart(machine, chart.heights_mm, radii,
                      gravity=s["gravity_m_s2"], all_round_step_deg=s["all_round_step_deg"],
                      sectors=[SectorSpec(n, a, b) for n, a, b in s["sectors"]],
                      duty=chart.duty, samples=s["samples"], refine_samples=s["refine_samples"])
