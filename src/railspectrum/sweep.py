"""The sweep of the whole working space (Section 3 of the paper).

Slew angles φ2 from a start to a stop by a step, and for each the cylinder strokes over a
grid of n values per cylinder, evenly spaced from ``length_min_mm`` to ``length_max_mm``
inclusive (the paper's "5,000 positions" is n = 17: 4,913). Poses with the arm tip nearer
the slew axis than ``working_field.min_reach_mm`` are left out.

The arm poses and everything else that does not depend on φ2 are computed once
(:class:`railspectrum.engine.Engine`); the slew angles are then evaluated in blocks, so
that a fine sweep streams through memory (:func:`iter_blocks`). :func:`run_sweep` reduces
the blocks to the per-slew spectrum and the headline results, and can keep or stream the
table of every (slew angle, position).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pyarrow as pa
from numpy.typing import ArrayLike, NDArray

from railspectrum._arrow import (
    bool_array,
    dictionary_array,
    float64_array,
    int64_array,
    string_array,
)
from railspectrum._version import __version__
from railspectrum.collectives import CollectiveAccumulator, Collectives, CollectiveSettings
from railspectrum.engine import BASE_LIMITS, LIMITS, Block, Engine, PointResult, evaluate_point
from railspectrum.errors import InputError
from railspectrum.field import DEFAULT_POSITIONS, field_mask, slew_mask, stroke_grid
from railspectrum.gravity import STANDARD_GRAVITY
from railspectrum.kinematics import ArmPose, arm_pose
from railspectrum.machine import MAX_MASS_KG, Machine, require_machine
from railspectrum.plausible import plausibility_warnings
from railspectrum.ranges import RangeSpec, common_step, parse_range
from railspectrum.readable import num
from railspectrum.support import (
    DEFAULT_SUPPORT_MODEL,
    EDGE_TOLERANCE,
    SUPPORT_MODELS,
    WHEELS,
    SupportModel,
    reduced_force,
)
from railspectrum.symmetry import (
    coverage_warning,
    covers_circle,
    default_slew_deg,
    inclusive_angles,
    slew_symmetry,
)
from railspectrum.track import TRACK_QUANTITIES, TrackStructure, rail_response

__all__ = [
    "DEFAULT_PER_CYLINDER",
    "DEFAULT_POSITIONS",
    "DEFAULT_SLEW_DEG",
    "DEFAULT_SLEW_RANGE",
    "DEFAULT_SLEW_START_DEG",
    "DEFAULT_SLEW_STEP_DEG",
    "DEFAULT_SLEW_STOP_DEG",
    "MAX_SLEW_ABS_DEG",
    "MAX_SLEW_ANGLES",
    "NULLABLE_POSITION_COLUMNS",
    "POSITIONS_SCHEMA",
    "POSITION_COLUMNS",
    "POSITION_POSE_COLUMNS",
    "SLEW_DECIMALS",
    "SPECTRUM_COLUMNS",
    "TRACK_POSITIONS_SCHEMA",
    "TRACK_POSITION_COLUMNS",
    "WIND_POSITION_COLUMN",
    "PointResult",
    "SweepResult",
    "SweepSettings",
    "evaluate_point",
    "field_mask",
    "first_of_direction",
    "iter_blocks",
    "parse_slew",
    "per_cylinder",
    "positions_schema",
    "resolve_settings",
    "run_output_bytes",
    "run_sweep",
    "slew_mask",
    "slew_range",
    "slews_of_range",
    "stroke_grid",
    "sweep_headline",
    "sweep_memory_bytes",
    "track_columns",
    "weighs_by_log",
    "working_positions",
]

FloatArray = NDArray[np.float64]

#: Configurations evaluated at once (slew angles × positions); bounds the memory of a block.
BLOCK_CONFIGURATIONS = 400_000

#: Columns of ``positions.parquet`` (docs/interfaces.md).
POSITION_COLUMNS = (
    "slew_deg", "c3_mm", "c4_mm", "c5_mm", "theta3_deg", "theta4_deg", "theta5_deg",
    "x6_mm", "y6_mm", "mts_kg", "mt3_kg", "mt4_kg", "mt5_kg", "mt_kg", "limited_by",
    "payload_kg", "Fo_kN", "Mox_kNm", "Moz_kNm", "Mo_kNm", "F11_kN", "F12_kN", "F13_kN",
    "F14_kN",
    # Extensions (appended, docs/interfaces.md stays valid): the track's in-plane force and
    # twist, the load the wheel loads are for, and the flags of payload mode and wheel limit.
    "Fx_kN", "Fz_kN", "Moy_kNm", "load_kg", "permitted", "wheel_max_kN", "within_wheel_limit",
    # The duty's limits beyond the paper's: null where not part of the duty.
    "wheel_lift_kg", "min_wheel_load_kg",
)

#: The columns of ``positions.parquet`` of the track's response (docs/model.md "The
#: track"), appended only where the machine's track has a structure: per rail (``plus_x``:
#: wheels O11, O12; ``minus_x``: O13, O14) each of :data:`railspectrum.track.
#: TRACK_QUANTITIES`, at the load of the wheel columns.
TRACK_POSITION_COLUMNS = tuple(f"rail_{side}_{q}" for side in ("plus_x", "minus_x")
                               for q in TRACK_QUANTITIES)
#: The rails of the track columns: name → the indices of its two wheels in ``WHEELS``.
RAILS = {"plus_x": (0, 1), "minus_x": (2, 3)}

#: The pose columns of ``positions.parquet`` (the same values at every slew angle, or one
#: per slew angle): the tip dictionary-encoded in the file, the others plain
#: (``railspectrum.run.POSITIONS_DICTIONARY_COLUMNS``).
POSITION_POSE_COLUMNS = POSITION_COLUMNS[:9]

_SPECTRUM_QUANTITIES = ("mt_kg", "Gt_kN", "Fo_kN", "Mo_kNm", "Mox_kNm", "Moz_kNm",
                        "F11_kN", "F12_kN", "F13_kN", "F14_kN")
#: Columns of ``spectrum.csv`` (docs/interfaces.md).
SPECTRUM_COLUMNS = ("slew_deg", "positions", *(
    f"{q.split('_')[0]}_{end}_{q.split('_')[1]}" for q in _SPECTRUM_QUANTITIES
    for end in ("min", "max")),
    # Extensions (appended): positions that permit the payload (all, at the allowable
    # load), the largest in-plane track force, the share within the wheel-load limit.
    "permitted_positions", "permitted_share", "Ft_max_kN", "within_wheel_limit_share")
#: The columns of :data:`SPECTRUM_COLUMNS` that are counts (``int64``); the rest are
#: ``float64``.
SPECTRUM_COUNT_COLUMNS = ("positions", "permitted_positions")


#: Slew angles of a range are rounded to this many decimals (of a degree).
SLEW_DECIMALS = 9
#: The most slew angles a range may have.
MAX_SLEW_ANGLES = 100_000
#: A wheel load counts as within the track's limit up to this factor of it (1 + 1e-12):
#: where the limit governs the rating, the rated mass puts a wheel on it to the rounding.
WITHIN_RTOL = 1.0 + 1e-12
#: Slew angles of the whole circle at the default step (0° to 358° by 2°): the most a
#: default sweep evaluates.
FULL_CIRCLE_SLEWS = 180
#: Slew angles are given within ±this, degrees (ten turns either way; an angle is the same
#: direction as itself ± 360°, and the sweep evaluates each direction once).
MAX_SLEW_ABS_DEG = 3600.0

#: The default sweep's slew angles φ2: from this start to this stop (both included) by this
#: step, degrees — 0° (boom across the track) to 90° (along it) by 2°, the range of the
#: paper's Figs. 3–6.
DEFAULT_SLEW_START_DEG = 0.0
DEFAULT_SLEW_STOP_DEG = 90.0
DEFAULT_SLEW_STEP_DEG = 2.0
#: The default slew angles as a range (``"0:90:2"``): ``--slew`` and a study's ``[sweep]
#: slew`` when not given.
DEFAULT_SLEW_RANGE = (f"{DEFAULT_SLEW_START_DEG:g}:{DEFAULT_SLEW_STOP_DEG:g}:"
                      f"{DEFAULT_SLEW_STEP_DEG:g}")
#: Stroke values per cylinder n of the default sweep (:attr:`SweepSettings.per_cylinder`,
#: :func:`railspectrum.check.check_machine`): round(5000^(1/3)) = 17, n³ = 4,913 positions.
DEFAULT_PER_CYLINDER = 17


def slew_range(text: str, *, what: str | None = "slew range") -> RangeSpec:
    """Read a range of slew angles (:mod:`railspectrum.ranges`), degrees.

    ``START:STOP:STEP`` (inclusive), ``A,B,C`` or one angle; at most
    :data:`MAX_SLEW_ANGLES` angles, those of ``START:STOP:STEP`` rounded to
    :data:`SLEW_DECIMALS` decimals. ``what`` begins the messages (``"--slew"``).

    Raises
    ------
    InputError
        With a one-line reason, for anything else.
    """
    spec = parse_range(text, what=what, unit="degrees", example=DEFAULT_SLEW_RANGE,
                       decimals=SLEW_DECIMALS, max_count=MAX_SLEW_ANGLES)
    for end in (spec.start, spec.stop):
        if end is not None and abs(end) > MAX_SLEW_ABS_DEG:
            raise InputError(f"{spec.subject}: {num(end)}° is outside the plausible range "
                             f"±{num(MAX_SLEW_ABS_DEG)}° (an angle and the same angle ± 360° "
                             f"are one direction)")
    return spec


def parse_slew(text: str, *, what: str | None = "slew range") -> FloatArray:
    """Slew angles from ``"START:STOP:STEP"`` (inclusive), ``"A,B,C"`` or one ``"ANGLE"``, deg.

    The grammar of :mod:`railspectrum.ranges` (:func:`slew_range`).

    Parameters
    ----------
    text
        The range, for example ``"0:90:2"``, ``"0,45,90"`` or ``"38"``.
    what
        What the range is, for messages.

    Returns
    -------
    numpy.ndarray
        The angles, degrees, increasing.

    Raises
    ------
    InputError
        With a one-line reason, for anything else.
    """
    return slew_range(text, what=what).values()


def per_cylinder(positions: int) -> int:
    """Stroke values per cylinder for about ``positions`` positions: round(N^(1/3)).

    Any whole number ≥ 1, however large (beyond 2⁵³ the cube root is taken in integers).

    Raises
    ------
    InputError
        If ``positions`` is not a whole number ≥ 1.
    """
    if isinstance(positions, bool) or not isinstance(positions, int | np.integer):
        raise InputError(f"positions must be a whole number ≥ 1, got {positions!r}")
    positions = int(positions)
    if positions < 1:
        raise InputError(f"positions must be at least 1, got {positions}")
    if positions <= 2**53:
        return max(1, math.floor(math.pow(positions, 1.0 / 3.0) + 0.5))
    # n = ⌊∛N + ½⌋ exactly: (2n − 1)³ ≤ 8N < (2n + 1)³, from m = ⌊∛(8N)⌋.
    target = 8 * positions
    m = 1 << -(-target.bit_length() // 3)  # above the root
    while True:
        nxt = (2 * m + target // (m * m)) // 3
        if nxt >= m:
            break
        m = nxt
    while m**3 > target:
        m -= 1
    while (m + 1) ** 3 <= target:
        m += 1
    return (m + 1) // 2


#: The default sweep's slew angles, degrees (:data:`DEFAULT_SLEW_RANGE`: 0, 2, …, 90).
DEFAULT_SLEW_DEG: tuple[float, ...] = tuple(float(x) for x in parse_slew(DEFAULT_SLEW_RANGE))


def working_positions(machine: Machine, n: int) -> tuple[ArmPose, int]:
    """Arm poses of the stroke grid inside the working field, and the grid's size."""
    strokes = stroke_grid(machine, n)
    pose = arm_pose(machine, strokes)
    return pose.subset(field_mask(machine, pose)), strokes.shape[1]


@dataclass(frozen=True)
class SweepSettings:
    """What a sweep covers.

    Attributes
    ----------
    slew_deg
        Slew angles φ2, degrees: finite numbers within ±:data:`MAX_SLEW_ABS_DEG` (any
        sequence of them; kept as a tuple of floats). ``None`` (the default): the angles
        that cover the whole circle for the case (:func:`railspectrum.symmetry.
        default_slew_deg`: 0°…90° only where machine, track and duty are symmetric about
        both track axes), chosen by :func:`run_sweep` for its machine.
    per_cylinder
        n: stroke values per cylinder (n³ grid positions), a whole number ≥ 1.
    support
        Support model for the wheel loads (:data:`railspectrum.support.SUPPORT_MODELS`).

    Raises
    ------
    InputError
        Naming the argument: slew angles that are not a sequence of finite numbers (text,
        NaN, inf) or none at all, ``per_cylinder`` not a whole number ≥ 1, an unknown
        support model, a payload that is not a finite number from 0 to
        :data:`railspectrum.machine.MAX_MASS_KG` kg.
    """

    slew_deg: tuple[float, ...] | None = None
    per_cylinder: int = DEFAULT_PER_CYLINDER
    support: SupportModel = DEFAULT_SUPPORT_MODEL
    payload_kg: float | None = None
    """``None``: the paper's mode, loads at the allowable mass. A number: loads with the tool
    plus this payload, kg, and where it is permitted."""
    duty: str | None = None
    """The name of the duty to rate for (:attr:`railspectrum.machine.Machine.duties`);
    ``None``: the machine's first."""

    def __post_init__(self) -> None:
        slews = self.slew_deg
        if slews is None:
            pass
        elif isinstance(slews, str | bytes) or not hasattr(slews, "__iter__"):
            raise InputError(f"SweepSettings: slew_deg must be a sequence of angles in degrees "
                             f"(text is read by railspectrum.sweep.parse_slew), got "
                             f"{_shown(slews)}")
        else:
            angles = tuple(_real(a, "slew_deg", "a finite angle in degrees") for a in slews)
            if not angles:
                raise InputError("SweepSettings: slew_deg: at least one slew angle is needed")
            for a in angles:
                if abs(a) > MAX_SLEW_ABS_DEG:
                    raise InputError(f"SweepSettings: slew_deg: {num(a)}° is outside the "
                                     f"plausible range ±{num(MAX_SLEW_ABS_DEG)}°")
            object.__setattr__(self, "slew_deg", angles)
        n = self.per_cylinder
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise InputError(f"SweepSettings: per_cylinder must be a whole number ≥ 1, got "
                             f"{_shown(n)}")
        object.__setattr__(self, "per_cylinder", int(n))
        if not isinstance(self.support, str) or self.support not in SUPPORT_MODELS:
            raise InputError(f"SweepSettings: support must be one of "
                             f"{', '.join(SUPPORT_MODELS)}, got {_shown(self.support)}")
        if self.payload_kg is not None:
            what = f"a finite number from 0 to {MAX_MASS_KG:g} kg"
            payload = _real(self.payload_kg, "payload_kg", what)
            if not 0 <= payload <= MAX_MASS_KG:
                raise InputError(f"SweepSettings: payload_kg must be {what}, got {payload:g}")
            object.__setattr__(self, "payload_kg", payload)


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:59] + "…"


def _real(value: Any, name: str, what: str) -> float:
    """``value`` as a finite float, or an :class:`InputError` naming the argument."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise InputError(f"SweepSettings: {name} must be {what}, got {_shown(value)}")
    try:
        number = float(value)
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise InputError(f"SweepSettings: {name} must be {what}, got {_shown(value)}")
    return number


# --------------------------------------------------------------------------------------
# Sizes: the memory and the disk space a sweep needs (measured; README, "Size limits")

#: The interpreter with numpy and pyarrow, bytes.
BASE_BYTES = 128 << 20
#: Per position of the stroke grid: strokes, arm poses, the engine's per-position arrays.
GRID_POSITION_BYTES = 400
#: Per configuration of a block of slew angles: the block, its columns, its Arrow table and
#: the Parquet row group being written (``keep_positions=False``, streamed; the writer's
#: thread holds one table ahead, ``io.tables.WRITE_AHEAD_TABLES``, which shares the pose
#: columns with the next: the peak measured on the fine sweep did not grow).
BLOCK_CONFIGURATION_BYTES = 900
#: Per configuration kept in ``SweepResult.positions`` (``keep_positions=True``).
KEPT_CONFIGURATION_BYTES = 240
#: The pictures (figures rendered in two forked workers, chart, report, explorer): a base
#: and a part per grid position.
PICTURES_BYTES = 384 << 20
PICTURES_POSITION_BYTES = 1100
#: ``positions.parquet`` per configuration (zstd; 100–160 B measured), and the pictures'
#: files (figures, report, explorer: about 20 MB for the default run), bytes.
PARQUET_CONFIGURATION_BYTES = 160
PICTURE_FILES_BYTES = 32 << 20


def _block_configurations(slews: int, grid: int) -> int:
    return grid * min(slews, max(1, BLOCK_CONFIGURATIONS // max(grid, 1)))


def sweep_memory_bytes(slews: int, per_cylinder: int, *, keep_positions: bool = False,
                       figures: bool = False, level_sweep: bool = False) -> int:
    """An upper estimate of the peak memory of a sweep, bytes (any size: exact integers).

    Every grid position is taken to lie in the working field (an upper bound), and the
    sweep is evaluated in blocks of slew angles of about :data:`BLOCK_CONFIGURATIONS`
    configurations (at least one slew angle). Measured on the default machine, the estimate
    is 1.0–1.6 times the measured peak (README, "Size limits").

    Parameters
    ----------
    slews
        Number of slew angles.
    per_cylinder
        Strokes per cylinder n (n³ grid positions).
    keep_positions
        Whether the table of every configuration is kept (:func:`run_sweep`).
    figures
        Whether the pictures are made too (``railspectrum run`` without ``--no-figures``);
        they are made after the sweep, so the peak is the larger of the two.
    level_sweep
        Whether a second sweep on level track runs beside the pictures (a run on cant or a
        gradient, for the report's comparison).

    Returns
    -------
    int
        Bytes.
    """
    grid = int(per_cylinder) ** 3
    slews = int(slews)
    block = _block_configurations(slews, grid)
    sweep = GRID_POSITION_BYTES * grid + BLOCK_CONFIGURATION_BYTES * block
    peak = sweep + (KEPT_CONFIGURATION_BYTES * slews * grid if keep_positions else 0)
    if figures:
        pictures = PICTURES_BYTES + PICTURES_POSITION_BYTES * grid + (sweep if level_sweep
                                                                      else 0)
        peak = max(peak, pictures)
    return BASE_BYTES + peak


def run_output_bytes(settings: SweepSettings, *, figures: bool = True) -> int:
    """An estimate of the disk space of a run's folder, bytes (an upper bound).

    ``positions.parquet`` at :data:`PARQUET_CONFIGURATION_BYTES` per configuration of the
    whole grid, the small tables, and with ``figures`` :data:`PICTURE_FILES_BYTES`.
    Settings whose slew angles are left open (``None``) count the full circle's
    (:func:`resolve_settings` chooses them).
    """
    slews = FULL_CIRCLE_SLEWS if settings.slew_deg is None else len(settings.slew_deg)
    configurations = slews * settings.per_cylinder ** 3
    return PARQUET_CONFIGURATION_BYTES * configurations + (1 << 20) + (
        PICTURE_FILES_BYTES if figures else 0)


def _slews_per_block(positions: int) -> int:
    return max(1, BLOCK_CONFIGURATIONS // max(positions, 1))


def iter_blocks(engine: Engine, slew_deg: FloatArray, load_kg: float | None = None
                ) -> Iterator[Block]:
    """Evaluate ``engine`` at the slew angles, a block of slew angles at a time."""
    step = _slews_per_block(engine.size)
    for start in range(0, slew_deg.size, step):
        yield engine.evaluate(slew_deg[start:start + step], load_kg=load_kg)


# --------------------------------------------------------------------------------------
# Per-configuration columns


def _pose_tiles(engine: Engine, s: int) -> dict[str, NDArray[Any]]:
    """The pose columns of a block of ``s`` slew angles (each position's strokes, angles
    and tip, repeated for every slew angle), shape ``(S, P)``, read-only."""
    pose = engine.pose
    tile = (s, 1)
    tiles = {
        "c3_mm": np.tile(pose.strokes_mm[0], tile),
        "c4_mm": np.tile(pose.strokes_mm[1], tile),
        "c5_mm": np.tile(pose.strokes_mm[2], tile),
        "theta3_deg": np.tile(np.degrees(pose.theta_rad[0]), tile),
        "theta4_deg": np.tile(np.degrees(pose.theta_rad[1]), tile),
        "theta5_deg": np.tile(np.degrees(pose.theta_rad[2]), tile),
        "x6_mm": np.tile(pose.u["O6"], tile),
        "y6_mm": np.tile(pose.v["O6"], tile),
    }
    for a in tiles.values():
        a.flags.writeable = False
    return tiles


def block_columns(engine: Engine, block: Block,
                  pose_tiles: dict[int, dict[str, NDArray[Any]]] | None = None,
                  response: RailResponses | None = None) -> dict[str, NDArray[Any]]:
    """The quantities of ``positions.parquet`` for a block, each of shape ``(S, P)``.

    Masses kg, forces kN, moments kNm, angles degrees, lengths mm. Unlimited m_ts and m_ti
    are +inf here.

    ``pose_tiles``: a dictionary kept by the caller over the blocks of one sweep, in which
    the pose columns (the same for every block of as many slew angles) are formed once and
    then shared, read-only, by the blocks' columns and tables.
    """
    s, p = block.mt_kg.shape
    tiles = None if pose_tiles is None else pose_tiles.get(s)
    if tiles is None:
        tiles = _pose_tiles(engine, s)
        if pose_tiles is not None:
            pose_tiles[s] = tiles
    force, moment = block.force_n, block.moment_nmm
    cols: dict[str, NDArray[Any]] = {
        "slew_deg": np.repeat(block.slew_deg[:, None], p, axis=1),
        **tiles,
        "mts_kg": block.mts_kg,
        "mt3_kg": np.ascontiguousarray(block.mti_kg[0]),
        "mt4_kg": np.ascontiguousarray(block.mti_kg[1]),
        "mt5_kg": np.ascontiguousarray(block.mti_kg[2]),
        "mt_kg": block.mt_kg,
        "limited_by": block.limited_by,
        # m_t less the tool; NaN where the tool alone exceeds the rating (never negative).
        "payload_kg": _payload(block.mt_kg, engine.machine.tool.mass_kg),
        "Fo_kN": np.sqrt(force[0] ** 2 + force[1] ** 2 + force[2] ** 2) / 1e3,
        "Mox_kNm": moment[0] / 1e6,
        "Moz_kNm": moment[2] / 1e6,
        "Mo_kNm": np.sqrt(moment[0] ** 2 + moment[1] ** 2 + moment[2] ** 2) / 1e6,
    }
    for k, name in enumerate(WHEELS):
        cols[f"F{name[1:]}_kN"] = block.wheel_n[k] / 1e3
    cols["Fx_kN"] = force[0] / 1e3
    cols["Fz_kN"] = force[2] / 1e3
    cols["Moy_kNm"] = moment[1] / 1e6
    cols["load_kg"] = block.load_kg
    cols["permitted"] = block.permitted
    with np.errstate(invalid="ignore"):
        cols["wheel_max_kN"] = np.max(block.wheel_n, axis=0) / 1e3
    limit = engine.machine.track.max_wheel_load_kN
    if limit is None:
        cols["within_wheel_limit"] = np.full((s, p), np.nan)  # no limit given: null
    else:
        # Within, to the rounding (the rated mass puts a wheel on the limit itself).
        cols["within_wheel_limit"] = (cols["wheel_max_kN"] <= limit * WITHIN_RTOL
                                      ).astype(float)
    absent = np.full((s, p), np.nan)  # not part of the duty: null
    cols["wheel_lift_kg"] = absent if block.wheel_lift_kg is None else block.wheel_lift_kg
    cols["min_wheel_load_kg"] = absent if block.min_wheel_load_kg is None \
        else block.min_wheel_load_kg
    if engine.structure is not None:
        cols.update(track_columns(engine.structure, block.wheel_n, response))
    if block.wind_direction_deg is not None:  # a duty with wind: the governing direction
        cols[WIND_POSITION_COLUMN] = block.wind_direction_deg
    return cols


#: The track's response of a block per rail (``"plus_x"``, ``"minus_x"``) and quantity.
RailResponses = dict[str, dict[str, FloatArray]]


def rail_responses(structure: TrackStructure, wheel_n: NDArray[Any]) -> RailResponses:
    """:func:`railspectrum.track.rail_response` of each rail's two wheels of ``wheel_n``
    (4, …), N: formed once for a block and shared by its columns, its reduction and its
    collectives."""
    return {side: rail_response(wheel_n[i], wheel_n[j], structure)
            for side, (i, j) in RAILS.items()}


def track_columns(structure: TrackStructure, wheel_n: NDArray[Any],
                  response: RailResponses | None = None) -> dict[str, FloatArray]:
    """The track's response per rail (:data:`TRACK_POSITION_COLUMNS`) to the wheel loads
    ``wheel_n`` (4, …), N (``response``: :func:`rail_responses` of them, if formed)."""
    per_rail = response if response is not None else rail_responses(structure, wheel_n)
    return {f"rail_{side}_{q}": value for side in RAILS for q, value in per_rail[side].items()}


def _payload(mt_kg: FloatArray, tool_kg: float) -> FloatArray:
    """The payload a rated total mass permits, kg: m_t − tool where it holds the tool
    (to a relative 1e-12, then at least 0), NaN where the tool alone exceeds it."""
    with np.errstate(invalid="ignore"):
        held = (mt_kg > 0.0) & (tool_kg <= mt_kg * (1.0 + 1e-12))
        out: FloatArray = np.where(held, np.maximum(mt_kg - tool_kg, 0.0), np.nan)
    return out


_LIMIT_DICTIONARY = string_array(LIMITS)
#: The columns of ``positions.parquet`` that may hold nulls (no limit, no wheel-load limit
#: given, not part of the duty: :func:`columns_table` gives them a validity mask). The
#: others never do, and are declared so (``not null``: in the Parquet file, required
#: columns without definition levels, which take the writer a fifth less time).
NULLABLE_POSITION_COLUMNS = ("mts_kg", "mt3_kg", "mt4_kg", "mt5_kg", "within_wheel_limit",
                             "wheel_lift_kg", "min_wheel_load_kg")

#: Arrow schema of ``positions.parquet``.
POSITIONS_SCHEMA = pa.schema([
    pa.field(name, pa.dictionary(pa.int8(), pa.string()) if name == "limited_by"
             else pa.bool_() if name in ("permitted", "within_wheel_limit") else pa.float64(),
             nullable=name in NULLABLE_POSITION_COLUMNS)
    for name in POSITION_COLUMNS
])


_TRACK_LIMIT_DICTIONARY = string_array(LIMITS)
_BASE_LIMIT_DICTIONARY = string_array(BASE_LIMITS)

#: Arrow schema of ``positions.parquet`` with the track's response (a track structure).
TRACK_POSITIONS_SCHEMA = pa.schema([*POSITIONS_SCHEMA, *(
    pa.field(name, pa.float64(), nullable=False) for name in TRACK_POSITION_COLUMNS)])


#: The column of ``positions.parquet`` of a duty with wind (docs/model.md "Load cases"):
#: the direction the wind blows toward in the governing limit's worst case, degrees from h1
#: (+x) toward h2 (+z); appended last.
WIND_POSITION_COLUMN = "wind_direction_deg"


def positions_schema(machine: Machine, duty: str | None = None) -> pa.Schema:
    """The schema of the machine's ``positions.parquet`` for ``duty`` (default the
    machine's first): :data:`POSITIONS_SCHEMA`, the track columns where its track has a
    structure (:data:`TRACK_POSITIONS_SCHEMA`), and :data:`WIND_POSITION_COLUMN` where the
    duty has wind."""
    schema = TRACK_POSITIONS_SCHEMA if machine.track.structure is not None \
        else POSITIONS_SCHEMA
    if machine.duty(duty).wind_speed_m_s > 0.0:
        schema = schema.append(pa.field(WIND_POSITION_COLUMN, pa.float64(), nullable=False))
    return schema


def columns_table(cols: dict[str, NDArray[Any]]) -> pa.Table:
    """Flatten block columns (slew-major) into an Arrow table with ``POSITION_COLUMNS``
    (and :data:`TRACK_POSITION_COLUMNS` where the columns have them; ``limited_by`` then
    names every limit of :data:`railspectrum.engine.LIMITS`, else those of a machine
    without a track structure)."""
    track = TRACK_POSITION_COLUMNS[0] in cols
    names = (*POSITION_COLUMNS, *TRACK_POSITION_COLUMNS) if track else POSITION_COLUMNS
    arrays = []
    for name in names:
        a = np.ravel(cols[name])
        if name == "limited_by":
            arrays.append(dictionary_array(
                a, _TRACK_LIMIT_DICTIONARY if track else _BASE_LIMIT_DICTIONARY))
        elif name == "permitted":
            arrays.append(bool_array(a))
        elif name == "within_wheel_limit":
            arrays.append(bool_array(a == 1.0, valid=~np.isnan(a)))
        elif name in NULLABLE_POSITION_COLUMNS:  # the limits: null where unlimited
            arrays.append(float64_array(a, valid=np.isfinite(a)))
        else:
            arrays.append(float64_array(a))
    schema = TRACK_POSITIONS_SCHEMA if track else POSITIONS_SCHEMA
    if WIND_POSITION_COLUMN in cols:
        arrays.append(float64_array(np.ravel(cols[WIND_POSITION_COLUMN])))
        schema = schema.append(pa.field(WIND_POSITION_COLUMN, pa.float64(), nullable=False))
    return pa.Table.from_arrays(arrays, schema=schema)


# --------------------------------------------------------------------------------------
# Reduction to spectra and headline results


@dataclass
class _Extreme:
    """Where a quantity is largest (or smallest) so far."""

    value: float = math.nan
    where: dict[str, Any] = field(default_factory=dict)


@dataclass
class Reducer:
    """The reduction of a sweep's blocks to its spectrum rows and headline results.

    Fed block by block (:meth:`add`) by :func:`run_sweep` and by a study's variants
    (:mod:`railspectrum.study.compute`); :func:`sweep_summary_dict` makes the summary of it.
    """

    engine: Engine
    #: False: only what the headline results need (:func:`sweep_headline`; a study's
    #: variants): no spectrum rows, no track response, no unloaded or forbidden counts.
    spectrum: bool = True
    rows: list[dict[str, float]] = field(default_factory=list)
    limit_counts: NDArray[np.int64] = field(default_factory=lambda: np.zeros(len(LIMITS),
                                                                             dtype=np.int64))
    largest_wheel: _Extreme = field(default_factory=_Extreme)
    smallest_mt: _Extreme = field(default_factory=_Extreme)
    largest_mt: _Extreme = field(default_factory=_Extreme)
    largest_track: _Extreme = field(default_factory=_Extreme)
    configurations: int = 0
    permitted_count: int = 0
    within_count: int = 0
    forbidden_counts: NDArray[np.int64] = field(
        default_factory=lambda: np.zeros(len(LIMITS), dtype=np.int64))
    #: Configurations where a wheel is fully unloaded at the rated load m_t (the least
    #: wheel load 0 within the edge tolerance of W); counted where the loads are at m_t.
    unloaded_count: int = 0
    unloaded_known: bool = True
    #: The track's response (a track structure): the largest of each quantity over both
    #: rails where the load is permitted, and per limit given the configurations above it
    #: (of every configuration, at the load evaluated).
    largest_rail: dict[str, _Extreme] = field(default_factory=dict)
    above_counts: dict[str, int] = field(default_factory=dict)
    track_counted: int = 0

    def _add_track(self, block: Block, response: RailResponses | None = None) -> None:
        """Fold the track's response to the block's wheel loads into the track results:
        over the configurations that permit the load, as for the wheel loads."""
        structure = self.engine.structure
        if structure is None:
            return
        permitted = block.permitted
        self.track_counted += permitted.size
        per_rail = response if response is not None else rail_responses(structure,
                                                                           block.wheel_n)
        for q in TRACK_QUANTITIES:
            both = np.stack([np.where(permitted, per_rail[side][q], np.nan)
                             for side in RAILS])
            if not np.isfinite(both).any():
                continue
            r, i, j = (int(x) for x in np.unravel_index(np.nanargmax(both), both.shape))
            value = float(both[r, i, j])
            if not value <= self.largest_rail.get(q, _Extreme()).value:
                self.largest_rail[q] = _Extreme(value, {
                    "rail": ("+x", "-x")[r], **self._where(block.slew_deg[i], j)})
        limits = {"max_rail_stress_MPa": (structure.max_stress_MPa,
                                          ("stress_foot_MPa", "stress_head_MPa")),
                  "max_rail_seat_load_kN": (structure.max_seat_load_kN, ("seat_load_kN",)),
                  "max_ballast_pressure_kPa": (structure.max_ballast_pressure_kPa,
                                               ("ballast_pressure_kPa",))}
        for key, (limit, quantities) in limits.items():
            if limit is None:
                continue
            above = np.zeros(permitted.shape, dtype=bool)
            for side in RAILS:
                for q in quantities:
                    with np.errstate(invalid="ignore"):
                        above |= per_rail[side][q] > limit * WITHIN_RTOL
            # Over every configuration, at the load evaluated (a payload: also where it is
            # not permitted, so that the share says where it would overload the track).
            self.above_counts[key] = self.above_counts.get(key, 0) + int(
                np.count_nonzero(above))

    def _count_unloaded(self, block: Block) -> None:
        if block.load_kg is not block.mt_kg:  # the loads of a payload, not of m_t
            self.unloaded_known = False
            return
        wheels = block.wheel_n
        with np.errstate(invalid="ignore"):
            least = np.min(wheels, axis=0)
            self.unloaded_count += int(np.count_nonzero(
                least <= EDGE_TOLERANCE * np.sum(wheels, axis=0)))

    def _where(self, slew: float, pos: Any) -> dict[str, Any]:
        pose = self.engine.pose
        pos = int(pos)
        return {
            "slew_deg": float(slew),
            "strokes_mm": [float(x) for x in pose.strokes_mm[:, pos]],
            "tip_mm": {"reach": float(pose.u["O6"][pos]), "height": float(pose.v["O6"][pos])},
        }

    def add(self, block: Block, cols: dict[str, NDArray[Any]] | None = None,
            response: RailResponses | None = None) -> None:
        """Fold a block into the spectrum rows and the headline results.

        The allowable mass (m_t, G_t) is reduced over every position; the quantities that
        depend on the load (F_o, M_o, wheel loads, track force) over the positions that
        permit it — all of them at the allowable load itself, in payload mode those where
        the payload is at most m_t.

        ``cols``: the block's :func:`block_columns`, if already formed. At the allowable
        load on level track with every m_t finite, the block's own arrays are reduced
        directly (:meth:`_add_at_allowable`, the same numbers); otherwise the columns are
        (formed here if not given). ``response``: the block's :func:`rail_responses`, if
        formed.
        """
        if not self.spectrum:
            self._add_headline(block)
            return
        self._add_track(block, response)
        if self._add_at_allowable(block):
            return
        if cols is None:
            cols = block_columns(self.engine, block)
        s, p = block.mt_kg.shape
        self.configurations += s * p
        self._count_unloaded(block)
        permitted = block.permitted
        self.permitted_count += int(permitted.sum())
        within = cols["within_wheel_limit"]
        if p == 0:
            for slew in block.slew_deg:
                self.rows.append({"slew_deg": float(slew), "positions": 0.0,
                                  "permitted_positions": 0.0})
            return
        self.limit_counts += np.bincount(block.limited_by.ravel(),
                                         minlength=len(LIMITS))[: len(LIMITS)]
        self.within_count += int(np.nansum(within))
        quantities = {"mt_kg": cols["mt_kg"], "Gt_kN": cols["mt_kg"] * STANDARD_GRAVITY / 1e3}
        for q in _SPECTRUM_QUANTITIES[2:]:
            quantities[q] = np.where(permitted, cols[q], np.nan)
        track = np.where(permitted, np.hypot(cols["Fx_kN"], cols["Fz_kN"]), np.nan)
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slice stays NaN
            mins = {q: np.nanmin(a, axis=1) for q, a in quantities.items()}
            maxs = {q: np.nanmax(a, axis=1) for q, a in quantities.items()}
            track_max = np.nanmax(track, axis=1)
            within_share = np.nanmean(within, axis=1)
        for i, slew in enumerate(block.slew_deg):
            n_ok = int(permitted[i].sum())
            row: dict[str, float] = {"slew_deg": float(slew), "positions": float(p)}
            for q in _SPECTRUM_QUANTITIES:
                head, unit = q.split("_")
                row[f"{head}_min_{unit}"] = float(mins[q][i])
                row[f"{head}_max_{unit}"] = float(maxs[q][i])
            row["permitted_positions"] = float(n_ok)
            row["permitted_share"] = n_ok / p
            row["Ft_max_kN"] = float(track_max[i])
            row["within_wheel_limit_share"] = float(within_share[i])
            self.rows.append(row)
        wheels = np.where(permitted[None], block.wheel_n, np.nan) / 1e3
        if np.isfinite(wheels).any():
            k, i, j = (int(x) for x in np.unravel_index(np.nanargmax(wheels), wheels.shape))
            value = float(wheels[k, i, j])
            if not value <= self.largest_wheel.value:
                self.largest_wheel = _Extreme(value, {"support": WHEELS[k],
                                                      **self._where(block.slew_deg[i], j)})
        if np.isfinite(track).any():
            i, j = (int(x) for x in np.unravel_index(np.nanargmax(track), track.shape))
            if not float(track[i, j]) <= self.largest_track.value:
                self.largest_track = _Extreme(float(track[i, j]), {
                    "across_kN": float(cols["Fx_kN"][i, j]),
                    "along_kN": float(cols["Fz_kN"][i, j]),
                    **self._where(block.slew_deg[i], j)})
        self._add_mt_extremes(block)
        forbidden = ~permitted
        if forbidden.any():
            self.forbidden_counts += np.bincount(block.limited_by[forbidden],
                                                 minlength=len(LIMITS))[: len(LIMITS)]

    def _add_headline(self, block: Block) -> None:
        """:meth:`add` of the headline results alone (``spectrum=False``): the counts of
        the limits, of the permitted configurations and of those within the wheel-load
        limit, the largest wheel load and track force where the load is permitted, and the
        extremes of m_t — the same numbers as the columns' reduction, from the block's
        arrays (at the allowable load, every configuration with a finite m_t is permitted,
        as :meth:`_add_at_allowable` has it).

        The largest wheel load is the first largest of ``wheel_n / 1e3`` in (wheel, slew,
        position) order, as ``nanargmax`` finds it: dividing by 1e3 is monotone (each
        rounding included), so the largest kN is the largest load's kN, the rows (wheel,
        slew) whose largest load has that kN hold every configuration that has it, and the
        first of those in the first such row is the first in the block. Where a load is
        infinite, the block's columns are reduced as they are in :meth:`add`.
        """
        s, p = block.mt_kg.shape
        self.configurations += s * p
        if s * p == 0:
            return
        g = self.engine.gravity
        # Where add reduces the block's own arrays (_add_at_allowable), every configuration
        # counts as permitted.
        allowable = block.load_kg is block.mt_kg and g[0] == 0.0 and g[2] == 0.0 and \
            bool(np.isfinite(block.mt_kg).all())
        permitted = np.ones((s, p), dtype=bool) if allowable else block.permitted
        every = allowable or bool(permitted.all())
        self.permitted_count += s * p if every else int(np.count_nonzero(permitted))
        self.limit_counts += np.bincount(block.limited_by.ravel(),
                                         minlength=len(LIMITS))[: len(LIMITS)]
        wheel = block.wheel_n
        limit = self.engine.machine.track.max_wheel_load_kN
        if limit is not None:
            with np.errstate(invalid="ignore"):
                self.within_count += int(np.count_nonzero(
                    np.max(wheel, axis=0) / 1e3 <= limit * WITHIN_RTOL))
        loads = wheel if every else np.where(permitted[None], wheel, np.nan)
        row_max = np.fmax.reduce(loads, axis=2)  # (4, S): NaN where a row has no load
        top = float(np.fmax.reduce(row_max, axis=None))
        found = None
        if math.isfinite(top):
            value = top / 1e3
            for flat_row in np.flatnonzero(row_max.ravel() / 1e3 == value):
                k, i = divmod(int(flat_row), s)
                hits = np.flatnonzero(loads[k, i] / 1e3 == value)
                if hits.size:
                    found = (value, k, i, int(hits[0]))
                    break
        elif top == math.inf:  # an infinite load: as the columns' reduction
            kn = loads / 1e3
            if np.isfinite(kn).any():
                k, i, j = (int(x) for x in np.unravel_index(np.nanargmax(kn), kn.shape))
                found = (float(kn[k, i, j]), k, i, j)
        if found is not None:
            value, k, i, j = found
            if not value <= self.largest_wheel.value:
                self.largest_wheel = _Extreme(value, {"support": WHEELS[k],
                                                      **self._where(block.slew_deg[i], j)})
        self._add_track_force(block, permitted, every, allowable)
        self._add_mt_extremes(block)

    def _add_track_force(self, block: Block, permitted: NDArray[np.bool_], every: bool,
                         allowable: bool) -> None:
        """The largest in-plane track force where the load is permitted, as :meth:`add`
        has it (its value; where it occurs is the columns' reduction's): +0 where it
        reduces the block's own arrays (``allowable``: :meth:`_add_at_allowable`)."""
        load = block.load_kg
        if allowable:
            track_max = 0.0
        elif load is not block.mt_kg and block.load_case_force_n is None and \
                float(load.min()) == float(load.max()):
            # One given load everywhere (finite, Engine.evaluate's) and gravity alone: F_o
            # is the same in every configuration, so the largest is that of the first,
            # where any is permitted — by the same operations on the same numbers.
            force = reduced_force(block.machine_mass_kg + load[:1, :1], block.gravity)
            one = float(np.hypot(force[0] / 1e3, force[2] / 1e3)[0, 0])
            track_max = one if math.isfinite(one) and (every or permitted.any()) \
                else math.nan
        else:
            force = block.force_n
            track = np.hypot(force[0] / 1e3, force[2] / 1e3)
            if not every:
                track = np.where(permitted, track, np.nan)
            # The columns' reduction takes the nanargmax where some force is finite.
            track_max = float(np.fmax.reduce(track, axis=None)) \
                if np.isfinite(track).any() else math.nan
        if not math.isnan(track_max) and not track_max <= self.largest_track.value:
            self.largest_track = _Extreme(track_max)

    def _add_mt_extremes(self, block: Block) -> None:
        """The smallest and largest allowable mass m_t so far, where, and what limits it
        (the first of equal values, in the sweep's order)."""
        mt = block.mt_kg
        i, j = (int(x) for x in np.unravel_index(np.argmin(mt), mt.shape))
        if not float(mt[i, j]) >= self.smallest_mt.value:
            self.smallest_mt = _Extreme(float(mt[i, j]), {
                "limited_by": LIMITS[int(block.limited_by[i, j])],
                **self._where(block.slew_deg[i], j)})
        i, j = (int(x) for x in np.unravel_index(np.argmax(mt), mt.shape))
        if not float(mt[i, j]) <= self.largest_mt.value:
            self.largest_mt = _Extreme(float(mt[i, j]), {
                "limited_by": LIMITS[int(block.limited_by[i, j])],
                **self._where(block.slew_deg[i], j)})

    def _add_at_allowable(self, block: Block) -> bool:
        """:meth:`add` reduced from the block's arrays; False (nothing done) where it does
        not apply.

        It applies at the allowable load (``load_kg`` is m_t) on level track, for a block
        whose m_t is finite everywhere: then every configuration is permitted (m_t ≤
        m_t), so no masking is needed; F_o, G_t, the moments' and wheel loads' kN are
        monotone functions (non-decreasing, each rounding included) of what is reduced,
        so their extremes are those functions of the extremes of m_t, Σ M_o,i², M_ox,
        M_oz and the wheel loads; the in-plane track force is zero (g_x = g_z = 0, M_oy =
        0). Every number equals that of the columns' reduction, bit for bit.
        """
        engine = self.engine
        s, p = block.mt_kg.shape
        g = engine.gravity
        if block.load_kg is not block.mt_kg or p == 0 or not (g[0] == 0.0 and g[2] == 0.0):
            return False
        mt = block.mt_kg
        mt_min, mt_max = np.min(mt, axis=1), np.max(mt, axis=1)
        if not (np.isfinite(mt_min).all() and np.isfinite(mt_max).all()):
            return False
        self.configurations += s * p
        self._count_unloaded(block)
        self.permitted_count += s * p
        self.limit_counts += np.bincount(block.limited_by.ravel(),
                                         minlength=len(LIMITS))[: len(LIMITS)]
        limit = engine.machine.track.max_wheel_load_kN
        wheel = block.wheel_n
        if limit is None:
            with np.errstate(invalid="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # the nanmean of nulls:
                within_share = np.nanmean(np.full((s, 1), np.nan), axis=1)  # its NaN bits
        else:
            with np.errstate(invalid="ignore"):
                within = (np.max(wheel, axis=0) / 1e3 <= limit * WITHIN_RTOL).astype(float)
            self.within_count += int(np.nansum(within))
            within_share = np.mean(within, axis=1)
        # F_o and G_t of m_t: the block's own formulas at the extremes (reduced_force).
        extremes = np.stack([mt_min, mt_max])
        force = engine.gravity.reshape(3, 1, 1) * (engine.mass + extremes)
        fo = np.sqrt(force[0] ** 2 + force[1] ** 2 + force[2] ** 2) / 1e3
        gt = extremes * STANDARD_GRAVITY / 1e3
        moment = block.moment_nmm
        # M_oy = 0 on level track: Σ M_o,i² is M_ox² + M_oz² bit for bit.
        square = np.square(moment[0])
        square += np.square(moment[2])
        mo = np.sqrt(np.stack([np.min(square, axis=1), np.max(square, axis=1)])) / 1e6
        mox = np.stack([np.min(moment[0], axis=1), np.max(moment[0], axis=1)]) / 1e6
        moz = np.stack([np.min(moment[2], axis=1), np.max(moment[2], axis=1)]) / 1e6
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN slice stays NaN
            wheel_lo = np.nanmin(wheel, axis=2)  # (4, S)
            wheel_hi = np.nanmax(wheel, axis=2)
        wheels = np.stack([wheel_lo, wheel_hi]) / 1e3
        extreme = {"mt_kg": extremes, "Gt_kN": gt, "Fo_kN": fo, "Mo_kNm": mo,
                   "Mox_kNm": mox, "Moz_kNm": moz}
        for k, name in enumerate(WHEELS):
            extreme[f"F{name[1:]}_kN"] = wheels[:, k]
        for i, slew in enumerate(block.slew_deg):
            row: dict[str, float] = {"slew_deg": float(slew), "positions": float(p)}
            for q in _SPECTRUM_QUANTITIES:
                head, unit = q.split("_")
                row[f"{head}_min_{unit}"] = float(extreme[q][0, i])
                row[f"{head}_max_{unit}"] = float(extreme[q][1, i])
            row["permitted_positions"] = float(p)
            row["permitted_share"] = p / p
            row["Ft_max_kN"] = 0.0  # hypot(+0, +0): F_o,x = F_o,z = +0 of a finite mass
            row["within_wheel_limit_share"] = float(within_share[i])
            self.rows.append(row)
        if np.isfinite(wheel_hi).any():
            # The first largest of wheel_n / 1e3 in (wheel, slew, position) order: among
            # the loads within a relative 1e-12 of the largest (those whose kN can round to
            # the same), the first whose kN is the largest kN.
            top = float(np.nanmax(wheel_hi))
            value = top / 1e3
            near = np.flatnonzero(wheel_hi.ravel() >= top * (1.0 - 1e-12))
            for flat_row in near:  # in (wheel, slew) order
                k, i = divmod(int(flat_row), s)
                hits = np.flatnonzero(wheel[k, i] / 1e3 == value)
                if hits.size:
                    j = int(hits[0])
                    break
            if not value <= self.largest_wheel.value:
                self.largest_wheel = _Extreme(value, {"support": WHEELS[k],
                                                      **self._where(block.slew_deg[i], j)})
        if not 0.0 <= self.largest_track.value:  # every track force is +0: the first
            self.largest_track = _Extreme(0.0, {"across_kN": 0.0, "along_kN": 0.0,
                                                **self._where(block.slew_deg[0], 0)})
        self._add_mt_extremes(block)
        return True


@dataclass(frozen=True)
class SweepResult:
    """The result of :func:`run_sweep`.

    Attributes
    ----------
    machine, settings
        What was swept.
    engine
        The slew-independent part, with the arm poses of the working field.
    grid_positions
        n³, the size of the stroke grid before the working field is applied.
    spectrum
        One row per slew angle, ``SPECTRUM_COLUMNS`` (min and max over the positions).
    summary
        The headline results (the ``summary.json`` document).
    positions
        Every (slew angle, position), ``POSITION_COLUMNS`` — or ``None`` when not kept.
    collectives
        The load collectives of the track (:mod:`railspectrum.collectives`), when asked
        for (``run_sweep(collectives=...)``), else ``None``.
    """

    machine: Machine
    settings: SweepSettings
    engine: Engine
    grid_positions: int
    spectrum: pa.Table
    summary: dict[str, Any]
    positions: pa.Table | None
    collectives: Collectives | None = None

    @property
    def load_kg(self) -> float | None:
        """The total mass the loads are evaluated with: ``None`` at the allowable mass (the
        paper's mode), else the tool plus the settings' payload, kg."""
        return load_kg_of(self.machine, self.settings)

    def columns(self, slew_deg: ArrayLike) -> dict[str, NDArray[Any]]:
        """The columns of ``positions.parquet`` at the given slew angles, shape ``(S, P)``.

        The engine evaluated again exactly as the sweep did (same positions, gravity,
        support model and load), at angles inside or outside the sweep.
        """
        slews = np.atleast_1d(np.asarray(slew_deg, dtype=float))
        return block_columns(self.engine, self.engine.evaluate(slews, load_kg=self.load_kg))


def run_sweep(
    machine: Machine,
    settings: SweepSettings | None = None,
    *,
    keep_positions: bool = True,
    on_table: Callable[[pa.Table], None] | None = None,
    progress: Callable[[int, int], None] | None = None,
    max_memory_bytes: int | None = None,
    collectives: CollectiveSettings | None = None,
) -> SweepResult:
    """Sweep the machine over its working space.

    Parameters
    ----------
    machine
        The machine (:func:`railspectrum.load_machine`).
    settings
        Slew angles, grid and support model (default: the paper's sweep, 0°…90° by 2°,
        17 strokes per cylinder, no-tension supports).
    keep_positions
        Keep the per-configuration table in the result (``False`` for sweeps too large to
        hold; stream them with ``on_table`` instead). A sweep whose kept table would take
        the memory beyond the limit (:func:`sweep_memory_bytes` with ``keep_positions``) is
        refused before any work.
    on_table
        Called with the per-configuration table of each block, in order.
    progress
        Called with (configurations done, configurations in all) after each block.
    max_memory_bytes
        The memory limit for ``keep_positions``, bytes (default: half of the memory of this
        computer, :func:`railspectrum.memory.memory_limit`).
    collectives
        Count the load collectives of the track this way (:mod:`railspectrum.collectives`):
        ``result.collectives``, and ``collectives`` keys in the summary's ``settings`` and
        ``results``. ``None`` (default): not counted, the summary without them.

    Returns
    -------
    SweepResult

    Raises
    ------
    InputError
        If ``machine`` is not a :class:`~railspectrum.machine.Machine` or ``settings`` not a
        :class:`SweepSettings`, if no position lies in the working field, no slew angle in
        its slew range, the settings' duty is not one of the machine's, or
        ``keep_positions`` would need more memory than the limit.
    """
    require_machine(machine, "run_sweep")
    if settings is not None and not isinstance(settings, SweepSettings):
        raise InputError(f"run_sweep: settings must be a SweepSettings, got "
                         f"{type(settings).__name__}")
    # Collectives weighted by a log take its slew angles as they are: the whole circle
    # (an angle folded by a mirror would exchange the wheels).
    settings = resolve_settings(machine, settings or SweepSettings(),
                                symmetric=not weighs_by_log(collectives))
    _check_kept_memory(settings, keep_positions, max_memory_bytes)
    pose, grid = working_positions(machine, settings.per_cylinder)
    if pose.size == 0:
        raise InputError(f"{machine.source_label}: none of the {num(grid)} positions of the stroke "
                         f"grid puts the arm tip inside the working field (see "
                         f"[working_field] and the --min-/--max-reach and -height options)")
    engine = Engine(machine, pose, support=settings.support, duty=settings.duty)
    asked = np.asarray(settings.slew_deg, dtype=float)
    slews = asked[slew_mask(machine, asked) & first_of_direction(asked)]
    if slews.size == 0:
        wf = machine.working_field
        raise InputError(f"no slew angle asked for ({asked[0]:g}° to {asked[-1]:g}°) lies in the "
                         f"working field's slew range {wf.slew_min_deg}° to {wf.slew_max_deg}°")
    load = load_kg_of(machine, settings)
    reducer = Reducer(engine)
    collect = None if collectives is None else CollectiveAccumulator(
        collectives, engine.pose, slews, engine.structure)
    tables: list[pa.Table] = []
    total = slews.size * engine.size
    pose_tiles: dict[int, dict[str, NDArray[Any]]] = {}  # formed once for every block
    for block in iter_blocks(engine, slews, load):
        # The block's arrays (S slew angles × P positions): block.wheel_n, block.mt_kg,
        # block.permitted, ... — reduced here; the columns only for a table.
        tabled = keep_positions or on_table is not None
        # The track's response, once for the block's columns, reduction and collectives.
        response = None if engine.structure is None else rail_responses(engine.structure,
                                                                         block.wheel_n)
        cols = block_columns(engine, block, pose_tiles, response) if tabled else None
        reducer.add(block, cols, response)
        if collect is not None:
            # At m_t itself every configuration is permitted: no mask to form.
            collect.add(block.slew_deg, block.wheel_n,
                        None if load is None else block.permitted, response)
        if cols is not None:
            table = columns_table(cols)
            if keep_positions:
                tables.append(table)
            if on_table is not None:
                on_table(table)
        if progress is not None:
            progress(reducer.configurations, total)
    # The two counts are int64 columns, the rest float64 (built from buffers: a cast would
    # import pyarrow.compute, 0.07 s of every run).
    spectrum = pa.table({c: int64_array([r[c] for r in reducer.rows])
                         if c in SPECTRUM_COUNT_COLUMNS else
                         float64_array([r.get(c, math.nan) for r in reducer.rows])
                         for c in SPECTRUM_COLUMNS})
    summary = sweep_summary_dict(machine, settings, engine, grid, reducer, slews)
    positions = pa.concat_tables(tables) if keep_positions and tables else None
    counted = None if collect is None else collect.result()
    if counted is not None:
        summary["settings"]["collectives"] = counted.summary_settings()
        summary["results"]["collectives"] = counted.summary_results()
    return SweepResult(machine, settings, engine, grid, spectrum, summary, positions, counted)


def weighs_by_log(collectives: CollectiveSettings | None) -> bool:
    """Whether collectives are weighted by a log (then a sweep's default slew angles are
    the whole circle: :func:`resolve_settings` with ``symmetric=False``)."""
    return collectives is not None and collectives.weighting == "log"


def resolve_settings(machine: Machine, settings: SweepSettings, *,
                     symmetric: bool = True) -> SweepSettings:
    """``settings`` with its slew angles chosen for ``machine`` where it leaves them open.

    ``slew_deg = None`` becomes the angles that cover the whole circle for the machine, its
    track and the settings' duty and support (:func:`railspectrum.symmetry.
    default_slew_deg`; with ``symmetric=False`` the whole circle itself, whatever the
    symmetry); settings with angles are returned as they are.

    Raises
    ------
    InputError
        If the settings' duty is not one of the machine's.
    """
    duty = machine.duty(settings.duty)  # an unknown duty fails before any work
    if settings.slew_deg is not None:
        return settings
    choice = default_slew_deg(machine, duty, settings.support, symmetric=symmetric)
    return replace(settings, slew_deg=choice.slew_deg)


def first_of_direction(slew_deg: ArrayLike) -> NDArray[np.bool_]:
    """True for each angle whose direction (the angle modulo 360°) no earlier angle has.

    ``0:360:2`` evaluates 0° once, not also as 360°; −30° and 330° are one direction.
    """
    a = np.asarray(slew_deg, dtype=float).ravel()
    direction = np.round(np.mod(a, 360.0), SLEW_DECIMALS) % 360.0
    # The first of each run of equal directions in a stable sort (not np.unique: it
    # imports numpy.ma, 0.04 s of every run).
    order = np.argsort(direction, kind="stable")
    ranked = direction[order]
    new = np.ones(a.size, dtype=bool)
    new[1:] = ranked[1:] != ranked[:-1]
    out = np.zeros(a.shape, dtype=bool)
    out[order[new]] = True
    return out


def _check_kept_memory(settings: SweepSettings, keep_positions: bool,
                       max_memory_bytes: int | None) -> None:
    """Refuse a sweep whose kept table (``keep_positions``) would not fit in the limit."""
    from railspectrum.memory import format_bytes, memory_limit

    if max_memory_bytes is not None and (isinstance(max_memory_bytes, bool) or not isinstance(
            max_memory_bytes, int | np.integer) or max_memory_bytes < 1):
        raise InputError(f"run_sweep: max_memory_bytes must be a whole number of bytes ≥ 1 "
                         f"or None, got {_shown(max_memory_bytes)}")
    if not keep_positions:
        return
    slews, n = len(settings.slew_deg or ()), settings.per_cylinder
    needed = sweep_memory_bytes(slews, n, keep_positions=True)
    limit, text = memory_limit(max_memory_bytes, "max_memory_bytes")
    if limit is not None and needed > limit:
        raise InputError(
            f"run_sweep: keeping the positions of this sweep ({slews} slew angle"
            f"{'s' if slews > 1 else ''} × {n ** 3} grid positions, "
            f"{format_bytes(KEPT_CONFIGURATION_BYTES)} each) needs about "
            f"{format_bytes(needed)} of memory, more than {text}: pass keep_positions=False "
            f"(and on_table= to stream the table block by block), or fewer slew angles or "
            f"strokes per cylinder")


def _slew_settings(asked: tuple[float, ...], slews: FloatArray) -> dict[str, Any]:
    """``settings.slew_deg`` of the summary: the angles evaluated (after the slew range).

    ``start``, ``stop``, ``step`` (0 for one angle, ``None`` when the angles are not evenly
    spaced, and then ``angles`` lists them), ``count``, ``left_out_by_slew_range``,
    ``repeated_directions`` (angles left out as the direction of an earlier one, 360° after
    0°); :func:`run_sweep` adds ``symmetry`` and ``covers_circle``.
    """
    done = [float(x) for x in slews] or [float(x) for x in asked]
    step = common_step(done) if len(done) > 1 else 0.0
    repeated = len(asked) - int(first_of_direction(asked).sum()) if len(asked) else 0
    out: dict[str, Any] = {"start": done[0], "stop": done[-1], "step": step,
                           "count": int(slews.size),
                           "left_out_by_slew_range": len(asked) - repeated - int(slews.size),
                           "repeated_directions": repeated}
    if step is None:
        out["angles"] = done
    return out


def slews_of_range(lo: float | None, hi: float | None, step: float = DEFAULT_SLEW_STEP_DEG,
                   default: tuple[float, float] = (DEFAULT_SLEW_START_DEG, DEFAULT_SLEW_STOP_DEG)
                   ) -> tuple[float, ...]:
    """The slew angles that cover a slew range at ``step``, degrees, both ends included.

    A missing end is the ``default`` range's; the last step is shorter where ``step`` does
    not divide the range.
    """
    start = default[0] if lo is None else float(lo)
    stop = default[1] if hi is None else float(hi)
    if stop < start:
        return (start,) if hi is None else (stop,)
    return inclusive_angles(start, stop, step)


def sweep_summary_dict(machine: Machine, settings: SweepSettings, engine: Engine, grid: int,
                       reducer: Reducer, slews: FloatArray) -> dict[str, Any]:
    """``summary.json`` of a sweep (docs/interfaces.md) from its :class:`Reducer`: the
    machine, the settings (the slew angles evaluated, ``slews``, with their symmetry), the
    headline results and the warnings."""
    asked = settings.slew_deg or ()
    total = int(reducer.limit_counts.sum())
    names = LIMITS if engine.structure is not None else BASE_LIMITS
    track, wf = machine.track, machine.working_field
    results = _extreme_results(engine, reducer)
    if reducer.unloaded_known:
        results["unloaded_wheel_share"] = reducer.unloaded_count / total if total else 0.0
    symmetry = slew_symmetry(machine, engine.duty, settings.support)
    covered = covers_circle(machine, slews, symmetry)
    results["warnings"] = ([] if covered else [coverage_warning(slews)]) \
        + plausibility_warnings(machine)
    if settings.payload_kg is not None:
        forbidden = int(reducer.forbidden_counts.sum())
        results["payload"] = {
            "payload_kg": settings.payload_kg,
            "total_mass_kg": machine.tool.mass_kg + settings.payload_kg,
            "permitted_share": reducer.permitted_count / total if total else 0.0,
            "permitted_share_by_slew": [
                {"slew_deg": r["slew_deg"], "share": r.get("permitted_share")}
                for r in reducer.rows],
            "forbidden_by_share": {
                name: (float(reducer.forbidden_counts[k]) / forbidden if forbidden else 0.0)
                for k, name in enumerate(names)},
            # The payload's verdict over the whole space, and the largest payload that any
            # position permits: the largest m_t less the tool, where it occurs and what
            # limits it (negative where not even the tool alone is permitted anywhere).
            "permitted_nowhere": reducer.permitted_count == 0,
            "largest_permitted_payload_kg": {
                "value": _num(reducer.largest_mt.value - machine.tool.mass_kg),
                **reducer.largest_mt.where},
        }
    if track.max_wheel_load_kN is not None:
        results["wheel_load_limit"] = {
            "max_wheel_load_kN": track.max_wheel_load_kN,
            "within_share": reducer.within_count / total if total else 0.0,
            "within_share_by_slew": [
                {"slew_deg": r["slew_deg"], "share": r.get("within_wheel_limit_share")}
                for r in reducer.rows],
        }
    structure = engine.structure
    if structure is not None:
        counted = reducer.track_counted
        results["track"] = {
            "largest": {q: {"value": _num(reducer.largest_rail[q].value),
                            **reducer.largest_rail[q].where}
                        if q in reducer.largest_rail else {"value": None}
                        for q in TRACK_QUANTITIES},
            "above_limit_share": {key: (n / counted if counted else 0.0)
                                  for key, n in reducer.above_counts.items()},
            "characteristic_length_mm": structure.length_mm,
        }
    settings_track: dict[str, Any] = {
        "cant_mm": track.cant_mm, "cant_base_mm": track.cant_base_mm,
        "gradient_permille": track.gradient_permille,
        "max_wheel_load_kN": track.max_wheel_load_kN}
    if structure is not None:
        settings_track["structure"] = {"rail": track.rail, **structure.to_json_dict()}
    return {
        "program": f"railspectrum {__version__}",
        "machine": {"name": machine.name, "file": machine.source_label,
                    "sha256": machine.sha256},
        "settings": {
            "slew_deg": {**_slew_settings(asked, slews), "symmetry": symmetry,
                         "covers_circle": covered},
            "strokes_per_cylinder": settings.per_cylinder,
            "grid_positions": grid,
            "positions_in_working_field": engine.size,
            "working_field": wf.model_dump(),
            "configurations": reducer.configurations,
            "support_model": settings.support,
            "payload_kg": settings.payload_kg,
            "track": settings_track,
            "gravity_m_s2": [float(x) for x in engine.gravity],
            "stability_factor": engine.duty.stability_factor,
            "hydraulic_factor": engine.duty.hydraulic_factor,
            "duty": {"name": engine.duty.name, "axle": engine.duty.axle,
                     "oscillating_axle": track.oscillating_axle,
                     "stability_factor": engine.duty.stability_factor,
                     "wheel_lift_factor": engine.duty.wheel_lift_factor,
                     "hydraulic_factor": engine.duty.hydraulic_factor,
                     "min_wheel_load_kN": engine.duty.min_wheel_load_kN,
                     **({} if engine.load_case is None else engine.load_case.as_dict())},
        },
        "results": results,
    }


def _extreme_results(engine: Engine, reducer: Reducer) -> dict[str, Any]:
    """The first results of ``summary.json``: the extremes and the limits' shares."""
    counts = reducer.limit_counts
    total = int(counts.sum())
    names = LIMITS if engine.structure is not None else BASE_LIMITS
    return {
        "largest_wheel_load_kN": {"value": _num(reducer.largest_wheel.value),
                                  **reducer.largest_wheel.where},
        "smallest_allowable_mass_kg": {"value": _num(reducer.smallest_mt.value),
                                       **reducer.smallest_mt.where},
        "largest_allowable_mass_kg": {"value": _num(reducer.largest_mt.value),
                                      **reducer.largest_mt.where},
        "limited_by_share": {name: (float(counts[k]) / total if total else 0.0)
                             for k, name in enumerate(names)},
        "largest_track_force_kN": {"value": _num(reducer.largest_track.value),
                                   **reducer.largest_track.where},
    }


def sweep_headline(machine: Machine, settings: SweepSettings, engine: Engine,
                   reducer: Reducer) -> dict[str, Any]:
    """The headline of a sweep's summary from a :class:`Reducer` with ``spectrum=False``:
    of :func:`sweep_summary_dict`'s document, the results' extremes and limits' shares,
    ``payload.permitted_share`` (with a payload), ``wheel_load_limit.within_share`` (with
    a wheel-load limit) and ``settings.positions_in_working_field`` — the same values
    (a study's row of a variant, :mod:`railspectrum.study.compute`)."""
    total = int(reducer.limit_counts.sum())
    results = _extreme_results(engine, reducer)
    if settings.payload_kg is not None:
        results["payload"] = {
            "permitted_share": reducer.permitted_count / total if total else 0.0}
    if machine.track.max_wheel_load_kN is not None:
        results["wheel_load_limit"] = {
            "within_share": reducer.within_count / total if total else 0.0}
    return {"settings": {"positions_in_working_field": engine.size}, "results": results}


def load_kg_of(machine: Machine, settings: SweepSettings) -> float | None:
    """The total mass at the load point the loads are evaluated with, kg: the tool plus
    the settings' payload, or ``None`` (at the allowable mass m_t)."""
    return None if settings.payload_kg is None else machine.tool.mass_kg + settings.payload_kg


def _num(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None
