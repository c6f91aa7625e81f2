"""The machine's data model: the sections of a machine file and their single-value checks.

The pydantic models of a machine file (:class:`Machine` and its sections) with the
bounds no railroad excavator comes near (:data:`PLAUSIBLE`). Reading a file into them is
:mod:`railspectrum.machine.reader`'s; the reference of their keys,
:mod:`railspectrum.machine.keys`'.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any, Literal

from annotated_types import Len
from pydantic import BaseModel, BeforeValidator, ConfigDict, Field
from pydantic_core import PydanticCustomError

from railspectrum.errors import InputError
from railspectrum.gravity import DEFAULT_CANT_BASE_MM
from railspectrum.track import RAIL_PROFILES, TrackStructure

CYLINDER_NAMES = ("C3", "C4", "C5")
#: Names of the links in chain order (the paper's L3, L4, L5).
LINK_NAMES = ("L3", "L4", "L5")


#: The largest machine file read, bytes (the default machine's file is 6 kB).
MAX_FILE_BYTES = 1 << 20
#: The deepest nesting of tables and lists a machine file may have (it needs 3).
MAX_NESTING = 8
#: The most parts a dotted key may have (``a.b.c`` has 3): Python's TOML reader takes a
#: time that grows with the square of it (8000 parts: 1.4 s).
MAX_KEY_PARTS = 32
_SEGMENT = r"""(?:[A-Za-z0-9_-]++|"[^"\\\n]*+"|'[^'\n]*+')"""
#: A key of more than :data:`MAX_KEY_PARTS` parts, followed by ``=`` or ``]``.
LONG_KEY = re.compile(rf"(?<![A-Za-z0-9_\-.\"'])(?:{_SEGMENT}[ \t]*+\.[ \t]*+)"
                       rf"{{{MAX_KEY_PARTS},}}+{_SEGMENT}[ \t]*+[=\]]")
#: The smallest distance of a cylinder's pin from its joint, mm (its lever arm).
MIN_PIN_RADIUS_MM = 1.0

#: Plausibility bounds, inclusive: a group of keys → (smallest, largest, unit). Wide beyond
#: any railroad excavator (a 1000 t machine, 100 m links); they keep every number the model
#: computes finite. ``*`` stands for any list index.
PLAUSIBLE: dict[tuple[str, ...], tuple[float, float, str]] = {
    ("track.half_gauge_mm", "track.half_wheelbase_mm", "track.cant_base_mm",
     "links[*].length_mm", "cylinders[*].length_min_mm", "cylinders[*].length_max_mm"):
        (1.0, 100_000.0, "mm"),
    ("cylinders[*].bore_mm", "cylinders[*].rod_mm"): (1.0, 2_000.0, "mm"),
    ("undercarriage.com_mm[*]", "undercarriage.slew_joint_mm[*]", "platform.com_mm[*]",
     "platform.boom_joint_mm[*]", "links[*].com_mm[*]", "cylinders[*].base_pin_mm[*]",
     "cylinders[*].rod_pin_mm[*]", "track.cant_mm", "working_field.min_height_mm",
     "working_field.max_height_mm"): (-100_000.0, 100_000.0, "mm"),
    ("tool.load_offset_mm", "working_field.min_reach_mm", "working_field.max_reach_mm"):
        (0.0, 100_000.0, "mm"),
    ("undercarriage.mass_kg", "platform.mass_kg", "links[*].mass_kg", "cylinders[*].mass_kg",
     "tool.mass_kg"): (0.0, 1_000_000.0, "kg"),
    ("cylinders[*].count",): (1, 16, "cylinders"),
    ("cylinders[*].supply_pressure_mpa", "cylinders[*].return_pressure_mpa"):
        (0.0, 10_000.0, "MPa"),
    ("safety.stability_factor", "safety.hydraulic_factor", "duties[*].stability_factor",
     "duties[*].wheel_lift_factor", "duties[*].hydraulic_factor"): (1.0, 10.0, ""),
    ("track.max_wheel_load_kN", "track.max_rail_seat_load_kN"): (0.0, 100_000.0, "kN"),
    ("track.rail_EI_kNm2",): (100.0, 100_000.0, "kN·m²"),
    ("track.rail_W_foot_cm3", "track.rail_W_head_cm3"): (10.0, 10_000.0, "cm³"),
    ("track.sleeper_spacing_mm",): (100.0, 2_000.0, "mm"),
    ("track.track_modulus_N_mm2",): (1.0, 1_000.0, "N/mm²"),
    ("track.sleeper_bearing_mm[*]",): (10.0, 5_000.0, "mm"),
    ("track.dynamic_factor",): (1.0, 10.0, ""),
    ("track.max_rail_stress_MPa",): (0.0, 10_000.0, "MPa"),
    ("track.max_ballast_pressure_kPa",): (0.0, 100_000.0, "kPa"),
    ("undercarriage.wind_area_m2", "platform.wind_area_m2", "links[*].wind_area_m2"):
        (0.0, 1_000.0, "m²"),
    ("undercarriage.wind_centre_mm[*]", "platform.wind_centre_mm[*]",
     "links[*].wind_centre_mm[*]"): (-100_000.0, 100_000.0, "mm"),
    ("wind.load_area_m2_per_t",): (0.0, 100.0, "m²/t"),
    ("duties[*].hoist_factor",): (1.0, 10.0, ""),
    ("duties[*].wind_speed_m_s",): (0.0, 100.0, "m/s"),
    ("duties[*].wind_direction_deg",): (-360.0, 360.0, "°"),
    ("duties[*].slew_speed_rpm",): (0.0, 60.0, "rpm"),
    ("duties[*].slew_acceleration_deg_s2",): (0.0, 1_000.0, "°/s²"),
    ("duties[*].travel_deceleration_m_s2",): (0.0, 20.0, "m/s²"),
}
#: The largest mass anything may have, kg (also the largest payload).
MAX_MASS_KG = 1_000_000.0

Finite = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
NonNegative = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]
Vec2 = Annotated[list[Finite], Len(2, 2)]
Vec3 = Annotated[list[Finite], Len(3, 3)]
Factor = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=1)]

#: The keys of ``[track]`` that describe the track structure (docs/model.md "The track"),
#: read from the machine file or from ``--track FILE``.
STRUCTURE_KEYS = ("rail", "rail_EI_kNm2", "rail_W_foot_cm3", "rail_W_head_cm3",
                  "sleeper_spacing_mm", "track_modulus_N_mm2", "sleeper_bearing_mm",
                  "max_rail_stress_MPa", "max_rail_seat_load_kN", "max_ballast_pressure_kPa")
#: The keys ``--track FILE`` may give: the structure and its dynamic factor.
TRACK_FILE_KEYS = (*STRUCTURE_KEYS, "dynamic_factor")


class _Section(BaseModel):
    # The attribute docstrings are the fields' descriptions: `railspectrum keys` prints them
    # (key_reference, field_description), so the reference of the keys is the model's own
    # text. They are read from this module's source only when asked for, not by pydantic's
    # use_attribute_docstrings, which parses the source of every model at import: 0.1 s of
    # every run.
    model_config = ConfigDict(extra="forbid", frozen=True)


class Track(_Section):
    """The support rectangle: rail wheels at (±a1, ±b1) in the support plane."""

    half_gauge_mm: Positive
    """a1: half the distance between the two rail support lines, mm."""
    half_wheelbase_mm: Positive
    """b1: half the distance between front and rear rail wheels, mm."""
    cant_mm: Finite = 0.0
    """Cant h, mm: positive raises the +x rail (wheels O11, O12); see
    :mod:`railspectrum.gravity`."""
    gradient_permille: Finite = 0.0
    """Gradient p, ‰: positive rises toward +z (the O11, O13 end)."""
    cant_base_mm: Positive = DEFAULT_CANT_BASE_MM
    """Distance between the rail-head centres over which cant is measured, mm."""
    max_wheel_load_kN: Positive | None = None
    """Largest wheel load the track may take, kN: positions above it are flagged."""
    oscillating_axle: Literal["none", "front", "rear"] = "none"
    """The rail axle that can oscillate (:class:`Duty`): ``"front"`` (wheels O11,
    O13 at z = +b1), ``"rear"`` (O12, O14 at z = −b1) or ``"none"``."""
    # The track structure (docs/model.md "The track"): all optional; the rail's response
    # is computed only where a structure is given (rail, spacing, modulus, bearing).
    rail: Literal["60E1", "54E1", "49E1"] | None = None
    """The rail profile (EN 13674-1: ``"60E1"``, ``"54E1"``, ``"49E1"``), or give
    ``rail_EI_kNm2``, ``rail_W_foot_cm3`` and ``rail_W_head_cm3`` instead."""
    rail_EI_kNm2: Positive | None = None
    """The rail's bending stiffness E·I, kN·m², 100 to 100,000 (60E1: 6380)."""
    rail_W_foot_cm3: Positive | None = None
    """The rail's section modulus at the foot, cm³, 10 to 10,000 (60E1: 375.5)."""
    rail_W_head_cm3: Positive | None = None
    """The rail's section modulus at the head, cm³, 10 to 10,000 (60E1: 333.6)."""
    sleeper_spacing_mm: Positive | None = None
    """The sleeper spacing a, centre to centre, mm, 100 to 2,000 (600 on main lines)."""
    track_modulus_N_mm2: Positive | None = None
    """u, the support stiffness of one rail per mm of rail per mm of deflection, N/mm²
    (N/mm per mm), 1 to 1,000 (concrete sleepers on good ballast: 20 to 40)."""
    sleeper_bearing_mm: Annotated[list[Positive], Len(2, 2)] | None = None
    """[b, l]: the effective width and length of the sleeper's bearing on the ballast
    under one rail seat, mm, each 10 to 5,000 (B70 concrete sleeper: [260, 950])."""
    dynamic_factor: Factor = 1.0
    """φ_d ≥ 1 on the wheel loads for the track's response, 1 to 10 (1: static; a machine
    at work has no train-speed factor: give your own)."""
    max_rail_stress_MPa: Positive | None = None
    """The largest rail bending stress (foot or head) the track may take, MPa, up to
    10,000: a limit of the rating (``--max-rail-stress``); needs the structure."""
    max_rail_seat_load_kN: Positive | None = None
    """The largest rail-seat load the sleepers may take, kN, up to 100,000: a limit of
    the rating (``--max-rail-seat-load``); needs the structure."""
    max_ballast_pressure_kPa: Positive | None = None
    """The largest ballast pressure under a rail seat, kPa, up to 100,000: a limit of the
    rating (``--max-ballast-pressure``); needs the structure."""

    @property
    def has_structure(self) -> bool:
        """Whether any key of the track structure is given (:data:`STRUCTURE_KEYS`)."""
        return any(getattr(self, k) is not None for k in STRUCTURE_KEYS)

    @property
    def structure(self) -> TrackStructure | None:
        """The track structure (:class:`railspectrum.track.TrackStructure`), or ``None``
        where the file gives none (validation makes a given one complete)."""
        if not self.has_structure or self.sleeper_spacing_mm is None or \
                self.track_modulus_N_mm2 is None or self.sleeper_bearing_mm is None:
            return None
        if self.rail is not None:
            profile = RAIL_PROFILES[self.rail]
            ei, wf, wh = profile.ei_nmm2, profile.w_foot_cm3, profile.w_head_cm3
        elif self.rail_EI_kNm2 is not None and self.rail_W_foot_cm3 is not None and \
                self.rail_W_head_cm3 is not None:
            ei, wf, wh = self.rail_EI_kNm2 * 1e9, self.rail_W_foot_cm3, self.rail_W_head_cm3
        else:
            return None
        b, length = self.sleeper_bearing_mm
        return TrackStructure(
            ei_nmm2=ei, w_foot_mm3=wf * 1e3, w_head_mm3=wh * 1e3,
            spacing_mm=self.sleeper_spacing_mm, modulus_n_mm2=self.track_modulus_N_mm2,
            bearing_mm=(b, length), dynamic_factor=self.dynamic_factor,
            wheel_distance_mm=2.0 * self.half_wheelbase_mm,
            max_stress_MPa=self.max_rail_stress_MPa,
            max_seat_load_kN=self.max_rail_seat_load_kN,
            max_ballast_pressure_kPa=self.max_ballast_pressure_kPa)


class Safety(_Section):
    """Safety factors of ISO 10567 (the paper's ref. 25)."""

    stability_factor: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=1)]
    """k_s, eq. (20): the tipping load divided by the allowable load (4/3 for 75 %)."""
    hydraulic_factor: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=1)]
    """k_h, eq. (22): the hydraulic capacity divided by the allowable load (1/0.87)."""


class Undercarriage(_Section):
    """L1: the support moving member; does not slew."""

    mass_kg: NonNegative
    """m1: mass of the undercarriage, kg."""
    com_mm: Vec3
    """t1: centre of mass, absolute (x across, y up, z along the track), mm."""
    slew_joint_mm: Vec2
    """s1: the slew-ring centre O2, absolute (x, y), mm; the slew axis is vertical through it."""
    wind_area_m2: NonNegative = 0.0
    """Effective wind area (projected area × shape coefficient), m²; 0: no wind on it."""
    wind_centre_mm: Vec3 | None = None
    """Where the wind force on it acts, absolute as ``com_mm``, mm; default ``com_mm``."""


class Platform(_Section):
    """L2: the rotary platform (superstructure and counterweight)."""

    mass_kg: NonNegative
    """m2: mass of the platform with its counterweight, kg."""
    com_mm: Vec2
    """t2: centre of mass in the platform frame (x along the boom plane, y up), mm."""
    boom_joint_mm: Vec2
    """s2: the boom foot O3 relative to O2 in the platform frame, mm."""
    wind_area_m2: NonNegative = 0.0
    """Effective wind area (projected area × shape coefficient), m²; 0: no wind on it."""
    wind_centre_mm: Vec2 | None = None
    """Where the wind force on it acts, in the platform frame as ``com_mm``, mm; default
    ``com_mm``."""


class Link(_Section):
    """L3, L4 or L5: a link of the manipulator (three ``[[links]]`` tables, in chain order:
    boom, upper boom, arm)."""

    name: str
    """The link's name in the outputs (``"boom"``)."""
    length_mm: Positive
    """s_i: joint to next joint, along the link's x axis, mm."""
    mass_kg: NonNegative
    """m_i: mass of the link, kg."""
    com_mm: Vec2
    """t_i: centre of mass in the link frame, mm."""
    wind_area_m2: NonNegative = 0.0
    """Effective wind area (projected area × shape coefficient), m²; 0: no wind on it."""
    wind_centre_mm: Vec2 | None = None
    """Where the wind force on it acts, in the link frame as ``com_mm``, mm; default
    ``com_mm``."""


class Cylinder(_Section):
    """C3, C4 or C5: the hydraulic cylinder(s) driving the joint at the base of a link (eq. 3;
    three ``[[cylinders]]`` tables, in chain order)."""

    name: str
    """The cylinder's name in the outputs (``"boom cylinder"``)."""
    count: Annotated[int, Field(strict=True, ge=1)]
    """n_ci: cylinders acting side by side."""
    bore_mm: Positive
    """d_i1: piston diameter, mm."""
    rod_mm: Positive
    """d_i2: rod diameter, mm."""
    mass_kg: NonNegative
    """m_ci: mass of one cylinder, kg (half acts at each pin)."""
    base_pin_mm: Vec2
    """b_i: pin on the preceding member, in its frame, relative to the driven joint, mm."""
    rod_pin_mm: Vec2
    """a_i: pin on the driven link, in its frame, relative to the driven joint, mm."""
    length_min_mm: Positive
    """c_ip: retracted pin-to-pin length, mm."""
    length_max_mm: Positive
    """c_ik: extended pin-to-pin length, mm."""
    assembly: Literal[1, -1]
    """Sign of the angle from the joint's direction to pin B to its direction to pin A
    (counter-clockwise positive, x forward and y up): picks one of the two mirror
    solutions of the cylinder triangle."""
    efficiency: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=1)]
    """η_cmi: mechanical efficiency, 0 < η ≤ 1."""
    supply_pressure_mpa: Positive
    """p_i1, MPa."""
    return_pressure_mpa: NonNegative
    """p_i2, MPa."""

    @property
    def push_force_n(self) -> float:
        """Largest extending force, N: π/4·[d1²·p1 − (d1² − d2²)·p2]·η·n (eq. 24)."""
        d1, d2 = self.bore_mm, self.rod_mm
        p1, p2 = self.supply_pressure_mpa, self.return_pressure_mpa
        return math.pi / 4 * (d1**2 * p1 - (d1**2 - d2**2) * p2) * self.efficiency * self.count

    @property
    def pull_force_n(self) -> float:
        """Largest retracting force, N, as a positive number: π/4·[(d1² − d2²)·p1 − d1²·p2]·η·n.

        Eq. (24) as printed has ``d_3l`` in this term; ``d_i1`` is meant (docs/model.md).
        """
        d1, d2 = self.bore_mm, self.rod_mm
        p1, p2 = self.supply_pressure_mpa, self.return_pressure_mpa
        return math.pi / 4 * ((d1**2 - d2**2) * p1 - d1**2 * p2) * self.efficiency * self.count

    @property
    def pin_radii_mm(self) -> tuple[float, float]:
        """|a_i| and |b_i|: the pins' distances from the driven joint, mm."""
        return math.hypot(*self.rod_pin_mm), math.hypot(*self.base_pin_mm)


class Tool(_Section):
    """L6: the tool hanging from the arm tip; its mass is part of m_t (eq. 15)."""

    name: str
    """The tool's name in the outputs (``"hook"``)."""
    mass_kg: NonNegative
    """m6, kg."""
    load_offset_mm: NonNegative
    """The load point lies this far below the arm tip O6, mm (eq. 10 with φ6 = −90°)."""


class WorkingField(_Section):
    """Limits of the working field (all optional).

    Reach is the arm tip's horizontal distance from the slew axis, height its height above
    the support plane; the slew range is inclusive, degrees, with ``slew_min_deg`` ≤
    ``slew_max_deg`` (for example −30 to 30 for a neighbouring track on one side).
    """

    min_reach_mm: NonNegative = 0.0
    """Poses with the arm tip nearer the slew axis than this are left out, mm."""
    max_reach_mm: Positive | None = None
    """Poses with the arm tip farther from the slew axis are left out, mm."""
    min_height_mm: Finite | None = None
    """Poses with the arm tip lower (formation, ballast) are left out, mm."""
    max_height_mm: Finite | None = None
    """Poses with the arm tip higher (overhead line) are left out, mm."""
    slew_min_deg: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-360, le=360)] \
        | None = None
    """Smallest slew angle the work may use, degrees."""
    slew_max_deg: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-360, le=360)] \
        | None = None
    """Largest slew angle the work may use, degrees."""


# --------------------------------------------------------------------------------------
# Duties: how the machine is rated, and its oscillating axle

#: The values of ``track.oscillating_axle``.
OSCILLATING_AXLES = ("none", "front", "rear")
#: The values of a duty's ``axle``.
AXLE_STATES = ("locked", "free")

def _angle_pair(value: Any) -> Any:
    """``[from, to]`` of a sector: two values (their type is checked next)."""
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise PydanticCustomError(
            "angle_pair", "must be two angles [from, to] in degrees, got {value}",
            {"value": repr(value)})
    return tuple(value)


class Sector(_Section):
    """A named slew sector of a duty, for its charts (``[[duties]] sectors``).

    The sector runs from ``slew_deg[0]`` to ``slew_deg[1]`` (degrees, φ2 increasing), so
    it spans ``slew_deg[1] − slew_deg[0]``, more than 0° and at most 360°.
    """

    name: str
    """The sector's name (a column of the chart)."""
    slew_deg: Annotated[tuple[Finite, Finite], BeforeValidator(_angle_pair)]
    """(from, to), degrees: φ2 from ``from`` up to ``to``."""

    @property
    def span_deg(self) -> float:
        """The angle the sector spans, degrees."""
        return self.slew_deg[1] - self.slew_deg[0]


class DutyEntry(_Section):
    """One ``[[duties]]`` table as written; :attr:`Machine.duties` completes it.

    A factor left out takes ``[safety]``'s; ``wheel_lift_factor`` and ``min_wheel_load_kN``
    left out are not part of the duty.
    """

    name: str
    """The duty's name (``--duty NAME``); the first duty is the default."""
    axle: Literal["locked", "free"] = "locked"
    """``"locked"``: four-wheel support; ``"free"``: the oscillating axle swings, three-point
    support (needs ``track.oscillating_axle``)."""
    stability_factor: Factor | None = None
    """k_s ≥ 1 on the tipping load (two wheels unloaded); default ``[safety]``'s."""
    wheel_lift_factor: Factor | None = None
    """k_1 ≥ 1 on the load that fully unloads one wheel; left out: not part of the duty."""
    hydraulic_factor: Factor | None = None
    """k_h ≥ 1 on the hydraulic capacity (eq. 22); default ``[safety]``'s."""
    min_wheel_load_kN: NonNegative | None = None
    """The least load any wheel must keep, kN (no factor); left out: not part of the duty."""
    hoist_factor: Factor = 1.0
    """φ_h ≥ 1: the suspended load's weight (payload and tool) is multiplied by it in every
    limit and in the wheel loads (docs/model.md "Load cases")."""
    wind_speed_m_s: NonNegative = 0.0
    """In-service wind speed v, m/s: q = ½·ρ·v² on every wind area and on the load."""
    wind_direction_deg: Finite | None = None
    """The direction the wind blows toward, degrees from +x (across the track) toward +z
    (along it), horizontal; left out: the worst direction for each limit."""
    slew_speed_rpm: NonNegative = 0.0
    """Slew speed ω, revolutions per minute: the centrifugal force m·ω²·r on every slewing
    mass and the load."""
    slew_acceleration_deg_s2: NonNegative = 0.0
    """Slew acceleration α, °/s²: the tangential force m·α·r, in the worse sense."""
    travel_deceleration_m_s2: NonNegative = 0.0
    """Braking along the track a, m/s²: the force m·a on every mass, toward the worse end."""
    sectors: list[Sector] = Field(default_factory=list)
    """Named slew sectors for this duty's charts (``[{ name = "…", slew_deg = [80, 100] }]``)."""


class Duty(_Section):
    """How the machine is rated in one state of work (docs/model.md "Duties").

    The rated total mass at the load point is the least of m_tip/k_s (tipping: two wheels
    unloaded), m_1/k_1 (one wheel unloaded; with a free axle k_1 acts on the tipping load),
    the minimum-wheel-load mass and the hydraulic limits with k_h (:mod:`railspectrum.
    engine`). The duty ``"paper"`` ([safety]'s factors, axle locked, nothing else) is the
    paper's rating (eq. 25).
    """

    name: str
    axle: Literal["locked", "free"]
    """``"locked"``: four-wheel support; ``"free"``: the oscillating axle swings, three-point
    support (``track.oscillating_axle``)."""
    stability_factor: Factor
    """k_s ≥ 1 on the tipping load (two wheels unloaded)."""
    wheel_lift_factor: Factor | None
    """k_1 ≥ 1 on the load that fully unloads one wheel; ``None``: not part of the duty."""
    hydraulic_factor: Factor
    """k_h ≥ 1 on the hydraulic capacity (eq. 22)."""
    min_wheel_load_kN: NonNegative | None
    """Least load any wheel must keep, kN (no factor); ``None``: not part of the duty."""
    hoist_factor: Factor = 1.0
    """φ_h ≥ 1: the suspended load's weight (payload and tool) is multiplied by it in every
    limit and in the wheel loads (docs/model.md "Load cases")."""
    wind_speed_m_s: NonNegative = 0.0
    """In-service wind speed v, m/s: q = ½·ρ·v² on every wind area and on the load."""
    wind_direction_deg: Finite | None = None
    """The direction the wind blows toward, degrees from +x (across the track) toward +z
    (along it), horizontal; left out: the worst direction for each limit."""
    slew_speed_rpm: NonNegative = 0.0
    """Slew speed ω, revolutions per minute: the centrifugal force m·ω²·r on every slewing
    mass and the load."""
    slew_acceleration_deg_s2: NonNegative = 0.0
    """Slew acceleration α, °/s²: the tangential force m·α·r, in the worse sense."""
    travel_deceleration_m_s2: NonNegative = 0.0
    """Braking along the track a, m/s²: the force m·a on every mass, toward the worse end."""
    sectors: tuple[Sector, ...] = ()
    """Named slew sectors for this duty's charts."""


class Wind(_Section):
    """Wind on the load (docs/model.md "Load cases"); the parts' areas are in their tables."""

    load_area_m2_per_t: NonNegative = 1.2
    """Effective wind area of the load per tonne, m²/t (the chart practice of crane makers);
    a load of known area gives its own."""


class Machine(_Section):
    """A railroad excavator, as read from a machine file (``docs/interfaces.md``).

    Use :func:`load_machine` to read one; ``source_label`` and ``sha256`` name the file it
    came from.
    """

    name: str
    """The machine's name, shown in every output."""
    source: str | None = None
    """Where the values come from (a data sheet, a paper), shown in the report."""
    notes: str | None = None
    """Notes on the machine, shown in the report."""
    track: Track
    """The support rectangle of the rail wheels, and the track the machine stands on."""
    safety: Safety
    """The safety factors of the default duty."""
    undercarriage: Undercarriage
    """L1, the undercarriage."""
    platform: Platform
    """L2, the rotary platform."""
    links: Annotated[list[Link], Len(3, 3)]
    """L3, L4, L5: three ``[[links]]`` tables in chain order."""
    cylinders: Annotated[list[Cylinder], Len(3, 3)]
    """C3, C4, C5: three ``[[cylinders]]`` tables in chain order."""
    tool: Tool
    """L6, the tool at the arm tip."""
    working_field: WorkingField = WorkingField()
    """Limits of the working field (optional)."""
    wind: Wind = Wind()
    """The wind on the load (optional; a duty's ``wind_speed_m_s`` sets the speed)."""
    duty_entries: list[DutyEntry] | None = Field(default=None, alias="duties")
    """The duties: ``[[duties]]`` tables, the first the default; without them one duty,
    ``"paper"`` (``[safety]``'s factors, axle locked)."""
    estimated_keys: list[str] = Field(default_factory=list)
    """Keys (as ``section.key`` or ``links[2].com_mm``) whose values are estimates rather
    than data; the report marks them."""

    # Set by parse_machine; not part of the file.
    source_label: str = Field(default="<memory>", exclude=True)
    sha256: str = Field(default="", exclude=True)

    model_config = ConfigDict(extra="forbid", frozen=True, validate_by_alias=True,
                              validate_by_name=False, serialize_by_alias=True)

    @property
    def duties(self) -> tuple[Duty, ...]:
        """The machine's duties, the default first.

        The ``[[duties]]`` tables, each factor left out taken from ``[safety]``; without
        them one duty, ``"paper"``: [safety]'s factors, axle locked, no wheel-lift factor
        and no minimum wheel load (the paper's rating).
        """
        entries = self.duty_entries or [DutyEntry(name="paper")]
        safety = self.safety
        return tuple(Duty(
            name=e.name, axle=e.axle,
            stability_factor=safety.stability_factor if e.stability_factor is None
            else e.stability_factor,
            wheel_lift_factor=e.wheel_lift_factor,
            hydraulic_factor=safety.hydraulic_factor if e.hydraulic_factor is None
            else e.hydraulic_factor,
            min_wheel_load_kN=e.min_wheel_load_kN,
            hoist_factor=e.hoist_factor, wind_speed_m_s=e.wind_speed_m_s,
            wind_direction_deg=e.wind_direction_deg, slew_speed_rpm=e.slew_speed_rpm,
            slew_acceleration_deg_s2=e.slew_acceleration_deg_s2,
            travel_deceleration_m_s2=e.travel_deceleration_m_s2,
            sectors=tuple(e.sectors)) for e in entries)

    def duty(self, name: str | None = None) -> Duty:
        """The duty called ``name``; ``None``: the default (the first).

        Raises
        ------
        railspectrum.errors.InputError
            If the machine has no duty of that name (the message lists its duties).
        """
        duties = self.duties
        if name is None:
            return duties[0]
        for d in duties:
            if d.name == name:
                return d
        names = ", ".join(repr(d.name) for d in duties)
        raise InputError(f"duty {name!r} is not a duty of {self.source_label} (its duties: "
                         f"{names})")

    def with_default_duty(self, name: str | None) -> Machine:
        """The machine with the duty ``name`` first, so that it is the default.

        For consumers that take the machine's default duty (a drawing, a chart); ``None``
        returns the machine itself. Raises :class:`~railspectrum.errors.InputError` as
        :meth:`duty` does.
        """
        if name is None:
            return self
        chosen = self.duty(name)
        entries = list(self.duty_entries or [DutyEntry(name="paper")])
        k = next(i for i, e in enumerate(entries) if e.name == chosen.name)
        if k == 0:
            return self
        return self.model_copy(update={"duty_entries": [entries[k], *entries[:k],
                                                        *entries[k + 1:]]})

    def without_load_case(self, name: str) -> Machine:
        """The machine with the duty ``name``'s load case at zero (φ_h 1, no wind, no
        slewing, no braking): the same duty, rated statically (docs/model.md "Load
        cases"). Raises :class:`~railspectrum.errors.InputError` as :meth:`duty` does."""
        chosen = self.duty(name)
        static = {"hoist_factor": 1.0, "wind_speed_m_s": 0.0, "wind_direction_deg": None,
                  "slew_speed_rpm": 0.0, "slew_acceleration_deg_s2": 0.0,
                  "travel_deceleration_m_s2": 0.0}
        entries = [e.model_copy(update=static) if e.name == chosen.name else e
                   for e in self.duty_entries or [DutyEntry(name="paper")]]
        return self.model_copy(update={"duty_entries": entries})

    @property
    def slewing_mass_kg(self) -> float:
        """Mass that slews with the platform: L2…L5 and all cylinders, kg."""
        return (
            self.platform.mass_kg
            + sum(link.mass_kg for link in self.links)
            + sum(c.mass_kg * c.count for c in self.cylinders)
        )

    @property
    def mass_kg(self) -> float:
        """Mass of the machine without the tool, kg (eq. 14 without m_t)."""
        return self.undercarriage.mass_kg + self.slewing_mass_kg
