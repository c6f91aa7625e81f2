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
  machine's centre of gravity stays (eq. 20 with m = 0), mm;
* each duty (issue 8, :attr:`railspectrum.machine.Machine.duties`): its axle and factors,
  the least and greatest rated mass over the working field and the slew range, and whether
  it can work — a duty whose rated mass is 0 everywhere cannot.

A machine whose stroke passes a dead centre is already refused when its file is read
(:mod:`railspectrum.machine`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from railspectrum.engine import Engine
from railspectrum.field import field_mask, slew_mask, stroke_grid
from railspectrum.kinematics import arm_pose, joint_angle
from railspectrum.machine import CYLINDER_NAMES, Duty, Machine
from railspectrum.stability import EDGES
from railspectrum.sweep import DEFAULT_PER_CYLINDER, DEFAULT_SLEW_STEP_DEG

__all__ = ["CheckReport", "CylinderCheck", "DutyCheck", "check_machine", "holds_empty_chain"]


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
class DutyCheck:
    """One duty over the working field and the slew range (every 2°, the grid's poses).

    ``rated_min_kg``, ``rated_max_kg``: the least and greatest rated total mass, kg (NaN
    without a position in the working field); ``zero_share``: the share of configurations
    where it is 0; ``can_work``: the rated mass is above 0 somewhere.
    """

    duty: Duty
    rated_min_kg: float
    rated_max_kg: float
    zero_share: float

    @property
    def can_work(self) -> bool:
        """True when the rated mass is above 0 somewhere."""
        return bool(self.rated_max_kg > 0.0)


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
    statics = engine.statics
    if np.all(g_u == g_u[0]):
        g_u = g_u[:1]  # (not np.unique: it imports numpy.ma, 0.04 s)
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
                  slew_step_deg: float = DEFAULT_SLEW_STEP_DEG) -> CheckReport:
    """Check a machine over an n³ stroke grid and slew angles 0°…360° by ``slew_step_deg``.

    The defaults are the default sweep's (:data:`railspectrum.sweep.DEFAULT_PER_CYLINDER`
    strokes per cylinder; its slew step, :data:`railspectrum.sweep.DEFAULT_SLEW_STEP_DEG`
    degrees, here over the whole circle).
    """
    strokes = stroke_grid(machine, per_cylinder)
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
    # far that point lies inside each edge.
    slews = np.arange(0.0, 360.0, slew_step_deg)
    rad = np.radians(slews)[:, None]
    gx = engine.G0[0] + engine.U[None, :] * np.cos(rad)
    gy = engine.G0[1] + np.broadcast_to(engine.V[None, :], gx.shape)
    gz = engine.G0[2] + engine.U[None, :] * np.sin(rad)
    g = engine.gravity
    # Point on the line r = G/M + t·g with y = 0.
    t = -(gy / engine.mass) / g[1]
    cx, cz = gx / engine.mass + t * g[0], gz / engine.mass + t * g[2]
    a1, b1 = engine.a1, engine.b1
    margins = np.stack([a1 - cx, a1 + cx, b1 - cz, b1 + cz])  # order of EDGES
    flat = int(np.argmin(margins))
    e, i, j = np.unravel_index(flat, margins.shape)
    margin = float(margins[e, i, j])
    if margin <= 0:
        problems.append(f"the empty machine tips over edge {EDGES[e]} at slew "
                        f"{slews[i]:g}° (centre of gravity {-margin:.0f} mm outside)")

    # Each duty: its rated mass over the working field's poses and the slew range.
    duties = []
    field = field_mask(machine, pose)
    duty_slews = slews[slew_mask(machine, slews)]
    if field.any() and duty_slews.size:
        field_pose = pose.subset(field)
        for duty in machine.duties:
            rated = Engine(machine, field_pose, duty=duty).evaluate(duty_slews).mt_kg
            check = DutyCheck(duty, float(rated.min()), float(rated.max()),
                              float(np.mean(rated <= 0.0)))
            duties.append(check)
            if not check.can_work:
                problems.append(f"duty {duty.name!r} cannot work: its rated mass is 0 in "
                                f"every position of the working field")
    return CheckReport(
        machine=machine, per_cylinder=per_cylinder, mass_kg=machine.mass_kg,
        mass_with_tool_kg=machine.mass_kg + machine.tool.mass_kg,
        cylinders=tuple(cylinders), reach_mm=reach, height_mm=height,
        field_positions=int(inside.sum()), grid_positions=pose.size,
        stability_margin_mm=margin, margin_edge=EDGES[e], margin_slew_deg=float(slews[i]),
        margin_strokes_mm=tuple(float(x) for x in strokes[:, j]),  # type: ignore[arg-type]
        problems=problems, duties=tuple(duties),
    )
