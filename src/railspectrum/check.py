"""The machine check: what an engineer looks at first, and whether the machine can work.

:func:`check_machine` evaluates, over the full stroke grid (every pose the cylinders can
take, inside the working field or not) and a full circle of slew angles, on the machine's
track (cant, gradient):

* the total mass, and each cylinder's push and pull force (eq. 24);
* the joint-angle range each stroke gives (the inverse cylinder law, docs/model.md);
* the reach and height of the arm tip over the working field;
* whether every cylinder holds the empty chain (no tool, no load) everywhere (eq. 22 with
  m = 0): a machine that cannot is not usable there;
* the empty machine's stability margin: how far inside the support rectangle the empty
  machine's centre of gravity stays (eq. 20 with m = 0), mm; and, where a duty frees the
  oscillating axle, how far inside the triangle of the three-point support
  (:class:`StabilityMargin`);
* each duty (:attr:`railspectrum.machine.Machine.duties`): its axle and factors, the least
  and greatest rated mass over the working field and the slew range, whether it can work —
  a duty whose rated mass is 0 everywhere cannot — and where it cannot hold its own tool
  (:func:`tool_not_permitted`: the tool alone exceeds the rating there), with the
  working-field limits or the locked axle that would cure it;
* plausibility warnings for a rail machine (:func:`plausibility_warnings`): values that are
  possible but unusual, such as a 14 m gauge or a pressure in bar.

The machine fails the check where a cylinder cannot hold the empty chain, the working
field is empty, the empty machine tips with the axle locked (over the rectangle), or a
duty is permitted nowhere (its rated mass is 0, or below the tool's mass, in every
configuration). A duty that cannot hold its tool in part of the field is reported, not
failed: those configurations are "not permitted" in its outputs.

A machine whose stroke passes a dead centre is already refused when its file is read
(:mod:`railspectrum.machine`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from railspectrum.engine import Engine
from railspectrum.field import field_mask, slew_mask, stroke_grid
from railspectrum.kinematics import ArmPose, arm_pose, joint_angle
from railspectrum.machine import CYLINDER_NAMES, Duty, Machine
from railspectrum.plausible import plausibility_warnings
from railspectrum.readable import num
from railspectrum.stability import EDGES, support_edges
from railspectrum.support import FreeAxle
from railspectrum.sweep import DEFAULT_PER_CYLINDER, DEFAULT_SLEW_STEP_DEG
from railspectrum.symmetry import certain_slew_deg, default_slew_deg

__all__ = ["CheckReport", "CylinderCheck", "DutyCheck", "StabilityMargin", "ToolNotPermitted",
           "check_machine", "gate_problems", "holds_empty_chain", "plausibility_warnings",
           "tool_exceeds_rating", "tool_not_permitted"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class CylinderCheck:
    """One cylinder: forces (N), joint-angle range (deg), and whether it holds the chain."""

    name: str
    label: str
    push_n: float
    pull_n: float
    theta_min_deg: float
    theta_max_deg: float
    holds_empty_chain: bool
    positions_not_held: int


@dataclass(frozen=True)
class StabilityMargin:
    """How far inside a support polygon the empty machine's centre of gravity stays.

    Over the full stroke grid and the circle of slew angles, the point where the empty
    machine's weight meets the support plane along g (the centre of gravity on level
    track) and its signed distance to each edge, mm (eq. 20 with m = 0; positive inside).

    Attributes
    ----------
    free_axle
        ``"none"``: the rectangle of the four wheels (the axle locked); ``"front"`` or
        ``"rear"``: the triangle of the three-point support with that axle free
        (:func:`railspectrum.stability.support_edges`).
    margin_mm
        The least distance, mm; ≤ 0 where the empty machine tips.
    edge
        The edge it is least from (:data:`railspectrum.stability.EDGES`, or the
        triangle's ``"z-"``, ``"O12-pivot"``, ``"O14-pivot"`` and the like).
    slew_deg, strokes_mm
        Where: the slew angle φ2, degrees, and the strokes (C3, C4, C5), mm.
    tips_share
        The share of the grid's configurations (slew angles × grid positions) where the
        margin is ≤ 0.
    """

    free_axle: FreeAxle
    margin_mm: float
    edge: str
    slew_deg: float
    strokes_mm: tuple[float, float, float]
    tips_share: float

    @property
    def polygon(self) -> str:
        """The support polygon in words: ``"support rectangle"`` or ``"three-point
        support triangle"``."""
        return "support rectangle" if self.free_axle == "none" else \
            "three-point support triangle"


@dataclass(frozen=True)
class ToolNotPermitted:
    """Where a duty cannot hold its own tool: the tool alone exceeds the rating.

    The configurations are the slew angles × the working field's positions of a stroke
    grid (:func:`tool_not_permitted`); at each the duty's rated total mass m_t is compared
    with the tool's mass (:func:`tool_exceeds_rating`).

    Attributes
    ----------
    duty
        The duty.
    tool_name, tool_mass_kg
        The machine's tool and its mass, kg.
    slew_deg
        The slew angles, degrees, shape ``(S,)``.
    reach_mm, height_mm
        The arm tip O6's reach and height at the positions, mm, shape ``(P,)``.
    strokes_mm
        The positions' strokes (C3, C4, C5), mm, shape ``(3, P)``.
    mask
        True where the tool alone exceeds the rating, shape ``(S, P)``: those
        configurations are "not permitted" in the duty's outputs.
    cures
        What would remove every such configuration, in words, the one that keeps the
        most of the working field first: locking the axle, a slew range, a reach or
        height limit (each with the share of the configurations it keeps); empty where
        none of these does (or nothing needs curing).
    """

    duty: Duty
    tool_name: str
    tool_mass_kg: float
    slew_deg: FloatArray
    reach_mm: FloatArray
    height_mm: FloatArray
    strokes_mm: FloatArray
    mask: NDArray[np.bool_]
    cures: tuple[str, ...] = ()

    @property
    def count(self) -> int:
        """The configurations where the tool alone exceeds the rating."""
        return int(self.mask.sum())

    @property
    def configurations(self) -> int:
        """All configurations compared (S × P)."""
        return int(self.mask.size)

    @property
    def share(self) -> float:
        """``count / configurations`` (0 without configurations)."""
        return self.count / self.configurations if self.configurations else 0.0

    @property
    def everywhere(self) -> bool:
        """True when the duty is permitted nowhere (and there is something to compare)."""
        return bool(self.configurations) and self.count == self.configurations

    @property
    def slew_arc_deg(self) -> tuple[float, float] | None:
        """The shortest arc of slew angles that holds every such configuration, (from, to),
        degrees, counter-clockwise from ``from``; ``None`` where there is none, and
        (0, 360) where they lie all round (no gap wider than the step)."""
        return _arc(self.slew_deg[self.mask.any(axis=1)], self.slew_deg)

    @property
    def reach_range_mm(self) -> tuple[float, float]:
        """Least and greatest arm-tip reach of those configurations, mm (NaN: none)."""
        return _span(self.reach_mm[self.mask.any(axis=0)])

    @property
    def height_range_mm(self) -> tuple[float, float]:
        """Least and greatest arm-tip height of those configurations, mm (NaN: none)."""
        return _span(self.height_mm[self.mask.any(axis=0)])

    def words(self) -> str:
        """Where, in words: ``"the hook (200 kg) alone exceeds the rating in 4.8 % of the
        configurations (34,561 of 717,300): φ2 = 122° to 220°, reach 2,771 to 6,903 mm,
        height -2,551 to 4,546 mm"``."""
        arc = self.slew_arc_deg
        where = "" if arc is None else (
            ": all round" if arc == (0.0, 360.0) else f": φ2 = {num(arc[0])}° to {num(arc[1])}°")
        if arc is not None:
            r, h = self.reach_range_mm, self.height_range_mm
            where += (f", reach {num(r[0], 0)} to {num(r[1], 0)} mm, height {num(h[0], 0)} to "
                      f"{num(h[1], 0)} mm")
        return (f"the {self.tool_name} ({num(self.tool_mass_kg)} kg) alone exceeds the rating "
                f"in {_percent(self.share)} of the configurations ({num(self.count)} of "
                f"{num(self.configurations)}){where}")


@dataclass(frozen=True)
class DutyCheck:
    """One duty over the working field and the slew range (every 2°, the grid's poses).

    ``rated_min_kg``, ``rated_max_kg``: the least and greatest rated total mass, kg (NaN
    without a position in the working field); ``zero_share``: the share of configurations
    where it is 0; ``can_work``: the rated mass is above 0 somewhere; ``margin``: the
    empty machine's stability on the duty's own support (the rectangle, or the
    three-point triangle where the duty frees the axle); ``not_permitted``: where the
    tool alone exceeds the rating (``None`` without a position in the working field).
    """

    duty: Duty
    rated_min_kg: float
    rated_max_kg: float
    zero_share: float
    margin: StabilityMargin | None = None
    not_permitted: ToolNotPermitted | None = None

    @property
    def can_work(self) -> bool:
        """True when the rated mass is above 0 somewhere."""
        return bool(self.rated_max_kg > 0.0)

    @property
    def holds_tool_everywhere(self) -> bool:
        """True when the tool alone is within the rating in every configuration."""
        return self.not_permitted is None or self.not_permitted.count == 0


@dataclass(frozen=True)
class CheckReport:
    """The result of :func:`check_machine`. ``problems`` is empty for a machine that works."""

    machine: Machine
    per_cylinder: int
    mass_kg: float
    mass_with_tool_kg: float
    cylinders: tuple[CylinderCheck, ...]
    reach_mm: tuple[float, float]
    height_mm: tuple[float, float]
    field_positions: int
    grid_positions: int
    stability_margin_mm: float
    margin_edge: str
    margin_slew_deg: float
    margin_strokes_mm: tuple[float, float, float]
    problems: list[str] = field(default_factory=list)
    duties: tuple[DutyCheck, ...] = ()
    margins: tuple[StabilityMargin, ...] = ()
    """The empty machine's stability on each support a duty stands on: the rectangle
    first (the fields ``stability_margin_mm`` … ``margin_strokes_mm``), then the triangle
    of the free axle where a duty frees it."""
    warnings: tuple[str, ...] = ()
    """:func:`plausibility_warnings` of the machine: unusual values, not failures."""

    @property
    def ok(self) -> bool:
        """True when the machine can work."""
        return not self.problems


def _not_held(engine: Engine, slew_step_deg: float) -> NDArray[np.bool_]:
    """Where each cylinder cannot hold the empty chain, ``(3, P)``: the force it needs with
    m = 0 (eq. 22) lies outside its range (eq. 24) at some slew angle 0°…360° by
    ``slew_step_deg`` (on cant the in-plane gravity depends on it)."""
    g = engine.gravity
    check_slews = np.radians(np.arange(0.0, 360.0, slew_step_deg))
    g_u = g[0] * np.cos(check_slews) + g[2] * np.sin(check_slews)
    # F(0) depends on the slew angle only through g_u, so where g_u is the same at every
    # angle (level track: 0) it is evaluated once instead of 180 times. F(0)
    # is force_line's (eq. 22) without its slope: needed_force(0, ...) = F(0) + slope·0,
    # which is F(0) wherever the slope is finite (the lever is not 0: the machine's check
    # keeps cylinders off dead centre); where the lever is 0, F(0) is ±inf or NaN, which
    # no cylinder holds, as before.
    #
    # Elsewhere only the least and the greatest g_u are needed: for each cylinder and
    # position F(0) = −(g_v·s_u − g_u·s_v)/λ is a chain of correctly rounded operations each
    # monotone in g_u (a product by a constant, a difference from one, a quotient by one),
    # so over the slew angles it is largest and least at the extremes of g_u, bit for bit;
    # a cylinder holds the chain at every angle exactly where it does at those two.
    statics = engine.statics
    if np.all(g_u == g_u[0]):
        g_u = g_u[:1]  # (not np.unique: it imports numpy.ma, 0.04 s)
    else:
        g_u = np.array([g_u.min(), g_u.max()])
    f0 = -statics.chain_moment(g_u[:, None, None], g[1]) / statics.lever  # (S or 1, 3, P)
    push, pull = statics.push, statics.pull
    held: NDArray[np.bool_] = (f0 <= push) & (f0 >= -pull)
    not_held: NDArray[np.bool_] = np.any(~held, axis=0)
    return not_held


def holds_empty_chain(machine: Machine, per_cylinder: int = DEFAULT_PER_CYLINDER,
                      slew_step_deg: float = DEFAULT_SLEW_STEP_DEG) -> bool:
    """Whether every cylinder holds the empty chain over the stroke grid: the part of
    :func:`check_machine` that ``railspectrum run`` needs before it sweeps, without the
    duties' rated masses (the costly part of the check).

    Returns
    -------
    bool
        ``all(c.holds_empty_chain for c in check_machine(machine, per_cylinder,
        slew_step_deg).cylinders)``.
    """
    engine = Engine(machine, arm_pose(machine, stroke_grid(machine, per_cylinder)))
    return not bool(_not_held(engine, slew_step_deg).any())


def check_machine(machine: Machine, per_cylinder: int = DEFAULT_PER_CYLINDER,
                  slew_step_deg: float = DEFAULT_SLEW_STEP_DEG, *,
                  details: bool = True, pose: ArmPose | None = None) -> CheckReport:
    """Check a machine over an n³ stroke grid and slew angles 0°…360° by ``slew_step_deg``.

    The defaults are the default sweep's (:data:`railspectrum.sweep.DEFAULT_PER_CYLINDER`
    strokes per cylinder; its slew step, :data:`railspectrum.sweep.DEFAULT_SLEW_STEP_DEG`
    degrees, here over the whole circle).

    ``details=False`` is the gate of the commands that compute (``run``, ``tools``,
    ``chart``, ``study``): the same ``problems``, found with less work — each duty is
    rated only at the slew angles that stand for the circle by the case's proven symmetry
    (:func:`railspectrum.symmetry.default_slew_deg`, the rule the sweep uses), and where
    its tool is not permitted is not described. The gate passes a duty at the first angles
    where some position holds the tool, and looks first at the positions nearest the slew
    axis, then at the whole field, at the angles that the sweep's rule takes whatever its
    symmetry proof finds (:func:`railspectrum.symmetry.certain_slew_deg`): the proof runs
    only for a duty that holds its tool at none of them.

    ``pose``: ``arm_pose(machine, stroke_grid(machine, per_cylinder))`` if already formed
    (a study's variants of one geometry share it).
    """
    strokes = stroke_grid(machine, per_cylinder)
    if pose is None:
        pose = arm_pose(machine, strokes)
    engine = Engine(machine, pose)
    # Empty chain: the force each cylinder needs with m = 0 must lie within its range, at
    # every slew angle.
    not_held = _not_held(engine, slew_step_deg)
    cylinders = []
    problems: list[str] = []
    for k, cyl in enumerate(machine.cylinders):
        ends = np.degrees(joint_angle(cyl, [cyl.length_min_mm, cyl.length_max_mm]))
        bad = int(not_held[k].sum())
        cylinders.append(CylinderCheck(
            name=CYLINDER_NAMES[k], label=cyl.name, push_n=cyl.push_force_n,
            pull_n=cyl.pull_force_n, theta_min_deg=float(ends.min()),
            theta_max_deg=float(ends.max()), holds_empty_chain=bad == 0,
            positions_not_held=bad))
        if bad:
            problems.append(f"{CYLINDER_NAMES[k]} ({cyl.name}) cannot hold the empty chain in "
                            f"{bad} of {pose.size} grid positions")

    inside = pose.u["O6"] >= machine.working_field.min_reach_mm
    if inside.any():
        reach = (float(pose.u["O6"][inside].min()), float(pose.u["O6"][inside].max()))
        height = (float(pose.v["O6"][inside].min()), float(pose.v["O6"][inside].max()))
    else:
        reach = height = (float("nan"), float("nan"))
        problems.append(f"no grid position has the arm tip at or beyond min_reach_mm = "
                        f"{machine.working_field.min_reach_mm:g} mm: the working field is empty")

    # Empty machine: where its weight's line of action meets the support plane (the centre
    # of gravity on level track; on cant or a gradient the point below it along g), and how
    # far that point lies inside each edge: of the rectangle (axle locked), and of the
    # triangle of each free axle a duty stands on.
    slews = np.arange(0.0, 360.0, slew_step_deg)
    # Over the rectangle each edge's margin is affine in cos φ2 (x edges) or sin φ2 (z
    # edges): its least is at 0°, 90°, 180° or 270°, angles of the grid when the step
    # divides 90°, so the gate looks at those four alone (the same value, edge, angle and
    # position; the share of tipping positions is the details').
    quarter = not details and math.isclose(90.0 / slew_step_deg, round(90.0 / slew_step_deg))
    edge_slews = np.array([0.0, 90.0, 180.0, 270.0]) if quarter else slews
    cx, cz = _empty_point(engine, edge_slews)
    rectangle = _margin(engine, cx, cz, edge_slews, strokes, "none")
    margins = [rectangle]
    if rectangle.margin_mm <= 0:
        problems.append(f"the empty machine tips over edge {rectangle.edge} at slew "
                        f"{rectangle.slew_deg:g}° (centre of gravity "
                        f"{-rectangle.margin_mm:.0f} mm outside)")
    free = machine.track.oscillating_axle
    if details and free != "none" and any(d.axle == "free" for d in machine.duties):
        margins.append(_margin(engine, cx, cz, slews, strokes, free))

    # Each duty: its rated mass over the working field's poses and the slew range, and
    # where the tool alone exceeds it.
    duties = []
    field = field_mask(machine, pose)
    duty_slews = slews[slew_mask(machine, slews)]
    if field.any() and duty_slews.size:
        field_pose = pose.subset(field)
        by_symmetry = not details and machine.working_field.slew_min_deg is None and \
            machine.working_field.slew_max_deg is None
        near = _nearest(field_pose) if not details else None
        for duty in machine.duties:
            angles = duty_slews
            if not details:  # the gate: stop at the first angles where the tool is held
                certain = np.asarray(certain_slew_deg(machine, duty, step_deg=slew_step_deg)) \
                    if by_symmetry else angles
                if near is not None and certain.size and _holds_tool(
                        machine, Engine(machine, near, duty=duty), certain[:1]):
                    continue  # held near the slew axis at an angle of every symmetry
                engine_d = Engine(machine, field_pose, duty=duty)
                if by_symmetry:
                    if certain.size and _holds_tool(machine, engine_d, certain):
                        continue  # held at angles of every symmetry: no proof needed
                    angles = np.asarray(default_slew_deg(machine, duty,
                                                         step_deg=slew_step_deg).slew_deg)
                problem = _duty_problem(machine, duty, engine_d, angles)
                if problem is not None:
                    problems.append(problem)
                continue
            engine_d = Engine(machine, field_pose, duty=duty)
            rated = engine_d.evaluate(angles).mt_kg
            margin = margins[-1] if duty.axle == "free" and free != "none" else rectangle
            exceeds = _not_permitted(machine, duty, field_pose, angles, rated, details)
            check = DutyCheck(duty, float(rated.min()), float(rated.max()),
                              float(np.mean(rated <= 0.0)), margin, exceeds)
            duties.append(check)
            if not check.can_work:
                problems.append(_cannot_work(duty))
            elif exceeds.everywhere:
                problems.append(_cannot_hold(machine, duty))
    return CheckReport(
        machine=machine, per_cylinder=per_cylinder, mass_kg=machine.mass_kg,
        mass_with_tool_kg=machine.mass_kg + machine.tool.mass_kg,
        cylinders=tuple(cylinders), reach_mm=reach, height_mm=height,
        field_positions=int(inside.sum()), grid_positions=pose.size,
        stability_margin_mm=rectangle.margin_mm, margin_edge=rectangle.edge,
        margin_slew_deg=rectangle.slew_deg, margin_strokes_mm=rectangle.strokes_mm,
        problems=problems, duties=tuple(duties), margins=tuple(margins),
        warnings=tuple(plausibility_warnings(machine)),
    )


def _empty_point(engine: Engine, slews: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Where the empty machine's weight meets the support plane along g, (x, z), mm, each
    ``(S, P)``: the point on the line r = G/M + t·g with y = 0."""
    rad = np.radians(slews)[:, None]
    gx = engine.G0[0] + engine.U[None, :] * np.cos(rad)
    gy = engine.G0[1] + np.broadcast_to(engine.V[None, :], gx.shape)
    gz = engine.G0[2] + engine.U[None, :] * np.sin(rad)
    g = engine.gravity
    t = -(gy / engine.mass) / g[1]
    return gx / engine.mass + t * g[0], gz / engine.mass + t * g[2]


def _margin(engine: Engine, cx: FloatArray, cz: FloatArray, slews: FloatArray,
            strokes: FloatArray, free_axle: FreeAxle) -> StabilityMargin:
    """The empty machine's :class:`StabilityMargin` on the rectangle (``"none"``) or the
    triangle of ``free_axle``: per edge k the distance (p_k − c)·n_k of the point c from
    the edge, positive inside (:func:`railspectrum.stability.support_edges`)."""
    a1, b1 = engine.a1, engine.b1
    if free_axle == "none":
        names: tuple[str, ...] = EDGES
        margins = np.stack([a1 - cx, a1 + cx, b1 - cz, b1 + cz])  # order of EDGES
    else:
        edges = support_edges(a1, b1, free_axle)
        names = edges.names
        margins = np.stack([(p[0] - cx) * n[0] + (p[2] - cz) * n[2]
                            for n, p in zip(edges.normals, edges.points, strict=True)])
    e, i, j = np.unravel_index(int(np.argmin(margins)), margins.shape)
    least = margins.min(axis=0)
    return StabilityMargin(
        free_axle=free_axle, margin_mm=float(margins[e, i, j]), edge=names[e],
        slew_deg=float(slews[i]),
        strokes_mm=(float(strokes[0, j]), float(strokes[1, j]), float(strokes[2, j])),
        tips_share=float(np.mean(least <= 0.0)))


# --------------------------------------------------------------------------------------
# Where a duty cannot hold its own tool


def _cannot_work(duty: Duty) -> str:
    return (f"duty {duty.name!r} cannot work: its rated mass is 0 in every position of the "
            f"working field")


def _cannot_hold(machine: Machine, duty: Duty) -> str:
    return (f"duty {duty.name!r} cannot hold its tool: the {machine.tool.name} "
            f"({num(machine.tool.mass_kg)} kg) alone exceeds its rating in every position of "
            f"the working field")


#: Slew angles the gate rates a duty at, at a time, until the tool is held somewhere.
_GATE_SLEWS = 4


#: Positions of the working field the gate rates a duty at first: those whose arm tip is
#: nearest the slew axis, where the rating is highest.
_GATE_POSITIONS = 64


def _nearest(field_pose: ArmPose) -> ArmPose | None:
    """The :data:`_GATE_POSITIONS` positions of ``field_pose`` nearest the slew axis (in
    their order), or ``None`` where it has no more than that. Each configuration's rating
    is its own (the engine works position by position), so a tool held at one of them is
    held there in the whole field (tests/test_study_fast.py holds the bits)."""
    if field_pose.size <= _GATE_POSITIONS:
        return None
    keep = np.zeros(field_pose.size, dtype=bool)
    keep[np.argsort(field_pose.u["O6"], kind="stable")[:_GATE_POSITIONS]] = True
    return field_pose.subset(keep)


def _holds_tool(machine: Machine, engine: Engine, angles: FloatArray) -> bool:
    """Whether some position holds the tool at some of ``angles`` (the first alone, then a
    few at a time, stopping at the first that do)."""
    for k0, k1 in [(0, 1), *((k, k + _GATE_SLEWS) for k in range(1, angles.size, _GATE_SLEWS))]:
        rated = engine.evaluate(angles[k0:k1]).mt_kg
        if not tool_exceeds_rating(rated, machine.tool.mass_kg).all():
            return True
    return False


def _duty_problem(machine: Machine, duty: Duty, engine: Engine, angles: FloatArray
                  ) -> str | None:
    """The problem of ``check_machine`` for a duty (cannot work, cannot hold its tool), or
    ``None``: the duty is rated a few angles at a time and passes at the first angles
    where some position holds the tool (the same verdict as rating every angle)."""
    best = -np.inf
    for k in range(0, angles.size, _GATE_SLEWS):
        rated = engine.evaluate(angles[k:k + _GATE_SLEWS]).mt_kg
        best = max(best, float(rated.max()))
        if not tool_exceeds_rating(rated, machine.tool.mass_kg).all():
            return None
    return _cannot_work(duty) if not best > 0.0 else _cannot_hold(machine, duty)


def gate_problems(machine: Machine, per_cylinder: int = DEFAULT_PER_CYLINDER, *,
                  pose: ArmPose | None = None) -> list[str]:
    """Why a command that computes must not compute ``machine``: the problems of
    :func:`check_machine` (``details=False``), none for an empty working field (the sweep
    and the chart say that in their own words). ``run``, ``tools``, ``chart`` and each
    variant of a ``study`` refuse a machine with problems. ``pose``: as for
    :func:`check_machine`."""
    report = check_machine(machine, per_cylinder, details=False, pose=pose)
    return [] if report.field_positions == 0 else list(report.problems)


def tool_exceeds_rating(rated_kg: ArrayLike, tool_mass_kg: float) -> NDArray[np.bool_]:
    """Where the tool alone exceeds the rating: the configurations a duty does not permit.

    True where the rated total mass m_t (tool included, eq. 25 and the duty's limits) is
    0 or less, or below the tool's mass (beyond the 1e-12 relative tolerance of
    :attr:`railspectrum.engine.Block.permitted`): there the machine cannot hold even its
    empty tool, the payload m_t − tool would be negative, and the position is "not
    permitted: the tool alone exceeds the rating". For any grid of configurations, so
    that ``run``, ``chart`` and ``tools`` mark the same ones.

    Parameters
    ----------
    rated_kg
        m_t, kg, any shape.
    tool_mass_kg
        The tool's mass, kg (``machine.tool.mass_kg``).
    """
    mt = np.asarray(rated_kg, dtype=float)
    out: NDArray[np.bool_] = (mt <= 0.0) | (tool_mass_kg > mt * (1.0 + 1e-12))
    return out


def tool_not_permitted(machine: Machine, duty: Duty | str | None = None,
                       per_cylinder: int = DEFAULT_PER_CYLINDER,
                       slew_step_deg: float = DEFAULT_SLEW_STEP_DEG) -> ToolNotPermitted:
    """Where ``duty`` cannot hold the machine's own tool, over the check's configurations.

    The configurations are those of :func:`check_machine`: the working field's positions
    of an ``per_cylinder``³ stroke grid, at the slew angles 0°…360° by ``slew_step_deg``
    that the working field's slew range allows. At each, the duty's rated total mass m_t
    is compared with the tool's mass (:func:`tool_exceeds_rating`). The result says the
    share, where (slew arc, reach and height ranges), and what would cure it
    (:attr:`ToolNotPermitted.cures`). ``check`` reports it per duty and fails a duty
    permitted nowhere.

    Parameters
    ----------
    machine
        The machine.
    duty
        The duty or its name; default the machine's first.
    per_cylinder, slew_step_deg
        The grid, as :func:`check_machine`'s.

    Returns
    -------
    ToolNotPermitted
        With no configurations (an empty working field or slew range) its ``mask`` is
        empty.
    """
    duty = duty if isinstance(duty, Duty) else machine.duty(duty)
    pose = arm_pose(machine, stroke_grid(machine, per_cylinder))
    field_pose = pose.subset(field_mask(machine, pose))
    slews = np.arange(0.0, 360.0, slew_step_deg)
    slews = slews[slew_mask(machine, slews)]
    if field_pose.size and slews.size:
        rated = Engine(machine, field_pose, duty=duty).evaluate(slews).mt_kg
    else:
        rated = np.zeros((slews.size, field_pose.size))
    return _not_permitted(machine, duty, field_pose, slews, rated)


def _not_permitted(machine: Machine, duty: Duty, pose: ArmPose, slews: FloatArray,
                   rated: FloatArray, cures_too: bool = True) -> ToolNotPermitted:
    mask = tool_exceeds_rating(rated, machine.tool.mass_kg)
    cures = _cures(machine, duty, pose, slews, mask) \
        if cures_too and mask.any() and not mask.all() else ()
    return ToolNotPermitted(duty, machine.tool.name, machine.tool.mass_kg, slews,
                            pose.u["O6"], pose.v["O6"], pose.strokes_mm, mask, cures)


#: Working-field limits are suggested in whole steps of this, mm.
CURE_STEP_MM = 100.0
#: At most this many cures are named, and only those that keep at least this share of
#: the configurations.
MAX_CURES = 3
MIN_CURE_SHARE = 0.01


def _cures(machine: Machine, duty: Duty, pose: ArmPose, slews: FloatArray,
           mask: NDArray[np.bool_]) -> tuple[str, ...]:
    """What removes every configuration of ``mask`` and keeps some: locking the axle (where
    the locked duty holds the tool there), or one working-field limit — a slew range
    that leaves out the arc, a reach or height limit past the configurations (in whole
    :data:`CURE_STEP_MM`) — with the share of the configurations it keeps, most first."""
    found: list[tuple[float, str]] = []
    bad_s, bad_p = mask.any(axis=1), mask.any(axis=0)
    if duty.axle == "free" and machine.track.oscillating_axle != "none":
        locked = duty.model_copy(update={"axle": "locked"})
        sub = pose.subset(np.asarray(bad_p, dtype=bool))
        rated = Engine(machine, sub, duty=locked).evaluate(slews[bad_s]).mt_kg
        if not np.any(tool_exceeds_rating(rated, machine.tool.mass_kg)
                      & mask[np.ix_(bad_s, bad_p)]):
            found.append((1.0, 'lock the axle (axle = "locked")'))
    wf = machine.working_field
    reach, height = pose.u["O6"], pose.v["O6"]
    step = CURE_STEP_MM
    limits = (
        ("--max-reach", math.floor(reach[bad_p].min() / step - 1e-9) * step, reach, -1.0),
        ("--min-reach", math.ceil(reach[bad_p].max() / step + 1e-9) * step, reach, 1.0),
        ("--min-height", math.ceil(height[bad_p].max() / step + 1e-9) * step, height, 1.0),
        ("--max-height", math.floor(height[bad_p].min() / step - 1e-9) * step, height, -1.0),
    )
    for option, value, where, sense in limits:
        keep_p = where >= value if sense > 0 else where <= value
        if option == "--max-reach" and value <= wf.min_reach_mm:
            continue
        if keep_p.any() and not np.any(mask[:, keep_p]):
            found.append((float(keep_p.mean()), f"{option} {num(value)}"))
    arc = _arc(slews[bad_s], slews)
    if arc is not None and arc != (0.0, 360.0) and wf.slew_min_deg is None and \
            wf.slew_max_deg is None:
        step_deg = float(np.min(np.diff(slews))) if slews.size > 1 else 360.0
        lo, hi = arc[1] + step_deg, arc[0] - step_deg
        while hi < lo:
            hi += 360.0
        if hi > 360.0:
            lo, hi = lo - 360.0, hi - 360.0
        keep_s = ~bad_s
        if keep_s.any():
            found.append((float(keep_s.mean()), f"--slew-min {num(lo)} --slew-max {num(hi)}"))
    found.sort(key=lambda c: -c[0])
    found = [c for c in found if c[0] >= MIN_CURE_SHARE][:MAX_CURES]
    return tuple(text if share == 1.0 else f"{text} (keeps {_percent(share)} of the "
                 f"configurations)" for share, text in found)


def _arc(angles: FloatArray, all_angles: FloatArray) -> tuple[float, float] | None:
    """The shortest arc (from, to), degrees, counter-clockwise, that holds ``angles``
    (taken modulo 360°); (0, 360) where no gap between them is wider than the grid's step
    (of ``all_angles``); ``None`` without angles."""
    a = np.unique(np.mod(np.asarray(angles, dtype=float), 360.0))
    if a.size == 0:
        return None
    grid = np.unique(np.mod(np.asarray(all_angles, dtype=float), 360.0))
    step = float(np.min(np.diff(grid))) if grid.size > 1 else 360.0
    gaps = np.diff(np.append(a, a[0] + 360.0))
    k = int(np.argmax(gaps))
    if gaps[k] <= step * (1.0 + 1e-9) and a.size > 1:
        return (0.0, 360.0)
    start, end = float(a[(k + 1) % a.size]), float(a[k])
    return start, end


def _span(values: FloatArray) -> tuple[float, float]:
    if values.size == 0:
        return float("nan"), float("nan")
    return float(values.min()), float(values.max())


def _percent(share: float) -> str:
    """A share as a percentage for a person: one decimal, never "0.0 %" for a share above
    0 nor "100.0 %" for one below 1."""
    if 0.0 < share < 0.001:
        return "< 0.1 %"
    if 0.999 < share < 1.0:
        return "> 99.9 %"
    return f"{num(share * 100.0, 1)} %"
