"""Which slew angles stand for the whole circle: the symmetry of the case, proven.

A sweep or a chart is asked about every direction the boom can take, 0° ≤ φ2 < 360°. It
need not evaluate all of them when the case is symmetric — but a shortcut taken where the
symmetry does not hold answers a question about one side only, and on canted track that
side is the better one (docs/model.md, "Which slew angles a sweep covers"). This module
decides the symmetry **from the numbers** of the case, and takes none it cannot show.

The two mirrors
---------------
The machine frame has x across the track, z along it, φ2 measured from +x toward +z, and
the manipulator, the platform and every slewing mass lie in the boom plane (the paper's
assumption, section 2). Two reflections can map the case onto itself:

``"x axis"`` — the mirror z → −z (about the vertical plane through the x axis)
    takes the boom at φ2 to −φ2 and the wheels O11 ↔ O12, O13 ↔ O14. It holds when the
    undercarriage's centre of mass has z = 0, the track has no gradient (gravity has no z
    component), the support is the same at both ends (the axle locked, or no oscillating
    axle) and the working field's slew range is its own mirror image.
``"z axis"`` — the mirror x → −x (about the vertical plane through the z axis)
    takes φ2 to 180° − φ2 and the wheels O11 ↔ O13, O12 ↔ O14. It holds when the
    undercarriage's centre of mass and the slew axis have x = 0, the track has no cant
    (gravity has no x component) and the slew range is its own mirror image. The
    three-point support of a free axle is symmetric in x (the pivot is at x = 0).

With both (``"both axes"``) the quadrant 0°…90° stands for the circle; with one, the half
circle it folds onto (0°…180° for ``"x axis"``, 90°…270° for ``"z axis"``); with none
(``"none"``) the full circle 0° ≤ φ2 < 360° is swept.

The proof
---------
The conditions above are read from the machine file, the track and the duty. Each mirror
they allow is then **checked on the engine itself** (:func:`slew_symmetry`): the allowable
mass, the governing limit and the four wheel loads of a grid of positions at angles off
the axes must equal those at the mirrored angles with the wheels exchanged, to a relative
:data:`PROOF_RTOL`. A mirror that fails that check is not taken, whatever the reason (a
new load case, a term the conditions do not know): the sweep then covers more of the
circle, never less.

:func:`default_slew_deg` gives the slew angles of a sweep that covers the circle for the
case, :func:`covers_circle` says whether given angles do, and :func:`coverage_warning` is
the one line said when they do not.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from railspectrum.field import field_mask, slew_mask, stroke_grid
from railspectrum.kinematics import arm_pose
from railspectrum.machine import Duty, Machine

__all__ = [
    "FULL_CIRCLE_RANGE",
    "PROOF_RTOL",
    "SYMMETRIES",
    "SlewChoice",
    "Symmetry",
    "certain_slew_deg",
    "coverage_warning",
    "covers_circle",
    "default_slew_deg",
    "inclusive_angles",
    "mirror_conditions",
    "slew_symmetry",
]

FloatArray = NDArray[np.float64]

#: The values of the symmetry a sweep used (``settings.slew_deg.symmetry`` in summary.json).
Symmetry = Literal["both axes", "x axis", "z axis", "none"]
SYMMETRIES: tuple[Symmetry, ...] = ("both axes", "x axis", "z axis", "none")

#: Relative tolerance of the proof on the engine (the results at mirrored angles differ by
#: the rounding of the sines and cosines only, some 1e-15).
PROOF_RTOL = 1e-9

#: The slew angles that stand for the circle, by symmetry: (start, stop), degrees, both
#: included, at the default step.
_HALVES: dict[Symmetry, tuple[float, float]] = {
    "both axes": (0.0, 90.0),
    "x axis": (0.0, 180.0),
    "z axis": (90.0, 270.0),
}
#: The whole circle at the default step as a ``--slew`` range (0° to 358° by 2°).
FULL_CIRCLE_RANGE = "0:358:2"

#: Angles the proof evaluates, degrees: none on an axis of either mirror.
_PROOF_ANGLES = np.array([7.0, 23.0, 41.0, 58.0, 77.0, 113.0, 151.0, 199.0, 247.0, 301.0,
                          338.0])
#: Strokes per cylinder of the proof's grid.
_PROOF_STROKES = 5
#: Wheel orders after each mirror (O11, O12, O13, O14 = +x+z, +x−z, −x+z, −x−z).
_Z_MIRROR_WHEELS = (1, 0, 3, 2)
_X_MIRROR_WHEELS = (2, 3, 0, 1)


@dataclass(frozen=True)
class SlewChoice:
    """The slew angles a sweep evaluates by default, and why.

    Attributes
    ----------
    slew_deg
        The angles, degrees, increasing.
    symmetry
        The symmetry they use (:data:`SYMMETRIES`); ``"none"`` also where the working
        field's slew range is swept whole.
    """

    slew_deg: tuple[float, ...]
    symmetry: Symmetry


def mirror_conditions(machine: Machine, duty: Duty | str | None = None,
                      gravity: ArrayLike | None = None, slew_range: bool = True
                      ) -> tuple[bool, bool]:
    """Whether the machine file, track and duty allow each mirror (module docstring).

    ``gravity`` (m/s², machine frame) replaces the track's cant and gradient where given;
    ``slew_range=False`` leaves the working field's slew range out (a chart rates each
    direction where the range allows it).

    Returns
    -------
    (bool, bool)
        The mirror z → −z (``"x axis"``: φ2 → −φ2) and the mirror x → −x (``"z axis"``:
        φ2 → 180° − φ2). Read from the numbers only; :func:`slew_symmetry` proves them.
    """
    d = duty if isinstance(duty, Duty) else machine.duty(duty)
    t, u, wf = machine.track, machine.undercarriage, machine.working_field
    free = d.axle == "free" and t.oscillating_axle != "none"
    lo, hi = (wf.slew_min_deg, wf.slew_max_deg) if slew_range else (None, None)
    limited = lo is not None or hi is not None
    full = lo is not None and hi is not None and hi - lo >= 360.0
    if gravity is None:
        level_x, level_z = t.cant_mm == 0.0, t.gradient_permille == 0.0
    else:
        g = np.asarray(gravity, dtype=float)
        level_x, level_z = bool(g[0] == 0.0), bool(g[2] == 0.0)
    z_ok = (u.com_mm[2] == 0.0 and level_z and not free
            and (not limited or full or (lo is not None and hi is not None
                                         and _same_angle(lo, -hi))))
    x_ok = (u.com_mm[0] == 0.0 and u.slew_joint_mm[0] == 0.0 and level_x
            and (not limited or full or (lo is not None and hi is not None
                                         and _same_angle(lo + hi, 180.0))))
    return z_ok, x_ok


def _same_angle(a: float, b: float) -> bool:
    d = (a - b) % 360.0
    return min(d, 360.0 - d) < 1e-9


def slew_symmetry(machine: Machine, duty: Duty | str | None = None,
                  support: str = "no-tension", *, gravity: ArrayLike | None = None,
                  slew_range: bool = True) -> Symmetry:
    """The symmetry of the case, proven on the engine (module docstring, "The proof").

    Parameters
    ----------
    machine
        The machine with its track (cant, gradient) and working field.
    duty
        The duty (its axle state), or its name; default the machine's first.
    support
        The support model of the wheel loads with the axle locked.
    gravity, slew_range
        As for :func:`mirror_conditions`.

    Returns
    -------
    str
        ``"both axes"``, ``"x axis"``, ``"z axis"`` or ``"none"``.
    """
    from railspectrum.engine import Engine

    z_ok, x_ok = mirror_conditions(machine, duty, gravity, slew_range)
    if z_ok or x_ok:
        strokes = stroke_grid(machine, _PROOF_STROKES)
        pose = arm_pose(machine, strokes)
        pose = pose.subset(field_mask(machine, pose))
        if pose.size:
            engine = Engine(machine, pose, gravity=gravity,
                            support=support,  # type: ignore[arg-type]
                            duty=duty)
            base = engine.evaluate(_PROOF_ANGLES)
            if z_ok:
                z_ok = _same(base, engine.evaluate(-_PROOF_ANGLES), _Z_MIRROR_WHEELS)
            if x_ok:
                x_ok = _same(base, engine.evaluate(180.0 - _PROOF_ANGLES), _X_MIRROR_WHEELS)
    if z_ok and x_ok:
        return "both axes"
    if z_ok:
        return "x axis"
    if x_ok:
        return "z axis"
    return "none"


def _same(a: object, b: object, wheels: tuple[int, ...]) -> bool:
    """Whether two engine blocks agree, b's wheels taken in the order ``wheels``."""
    pairs = [(a.mt_kg, b.mt_kg),  # type: ignore[attr-defined]
             (a.wheel_n, b.wheel_n[list(wheels)])]  # type: ignore[attr-defined]
    for x, y in pairs:
        if not np.allclose(x, y, rtol=PROOF_RTOL, atol=1e-9, equal_nan=True):
            return False
    same: bool = bool(np.array_equal(a.limited_by, b.limited_by))  # type: ignore[attr-defined]
    return same


def default_slew_deg(machine: Machine, duty: Duty | str | None = None,
                     support: str = "no-tension", step_deg: float = 2.0, *,
                     symmetric: bool = True) -> SlewChoice:
    """The slew angles that cover the circle for this case at ``step_deg``, degrees.

    By :func:`slew_symmetry`: 0°…90° (both axes), 0°…180° (x axis), 90°…270° (z axis) or
    0°…(360° − step) (none). A machine whose working field limits the slew
    (``slew_min_deg``/``slew_max_deg``) sweeps that range whole, at the step, both ends
    included (a missing end: 0° or 360° − step), with no symmetry taken.
    ``symmetric=False`` takes no symmetry at all: the whole circle (or the slew range),
    each direction at its own angle, as the collectives weighted by a log's slew angles
    need (a mirror exchanges the wheels).
    """
    wf = machine.working_field
    lo, hi = wf.slew_min_deg, wf.slew_max_deg
    if lo is not None or hi is not None:
        start = 0.0 if lo is None else float(lo)
        stop = (360.0 - step_deg) if hi is None else float(hi)
        if hi is not None and lo is None and stop < 0:
            start = stop - 360.0 + step_deg
        if lo is not None and hi is None:
            stop = max(start, 360.0 - step_deg) if start < 360.0 else start
        return SlewChoice(inclusive_angles(start, stop, step_deg), "none")
    symmetry = slew_symmetry(machine, duty, support) if symmetric else "none"
    if symmetry == "none":
        return SlewChoice(inclusive_angles(0.0, 360.0 - step_deg, step_deg), "none")
    start, stop = _HALVES[symmetry]
    return SlewChoice(inclusive_angles(start, stop, step_deg), symmetry)


def certain_slew_deg(machine: Machine, duty: Duty | str | None = None,
                     support: str = "no-tension", step_deg: float = 2.0) -> tuple[float, ...]:
    """The angles of :func:`default_slew_deg` that it returns whatever its proof finds.

    Read from :func:`mirror_conditions` alone, without the proof: each mirror they allow
    may be proven or not, so :func:`default_slew_deg` returns one of the angle sets of the
    symmetries that can result; these are the angles common to all of them, in order
    (0°…180° where only the mirror z → −z is allowed, 90°…270° where only x → −x is, 90°
    where both are, the whole circle where neither is). A check that passes at some of
    them passes at the angles of :func:`default_slew_deg` too (used by the machine check's
    gate, :func:`railspectrum.check.check_machine`).
    """
    wf = machine.working_field
    if wf.slew_min_deg is not None or wf.slew_max_deg is not None:
        return default_slew_deg(machine, duty, support, step_deg).slew_deg
    return _common_angles(*mirror_conditions(machine, duty), float(step_deg))


@functools.lru_cache(maxsize=32)
def _common_angles(z_ok: bool, x_ok: bool, step_deg: float) -> tuple[float, ...]:
    """:func:`certain_slew_deg` from the mirrors the conditions allow."""
    results: list[Symmetry] = ["none"]
    if z_ok:
        results.append("x axis")
    if x_ok:
        results.append("z axis")
    if z_ok and x_ok:
        results.append("both axes")
    choices = [inclusive_angles(0.0, 360.0 - step_deg, step_deg) if r == "none"
               else inclusive_angles(*_HALVES[r], step_deg) for r in results]
    common = set(choices[0]).intersection(*choices[1:])
    return tuple(a for a in choices[0] if a in common)


def inclusive_angles(start: float, stop: float, step: float) -> tuple[float, ...]:
    """``start`` to ``stop`` by ``step``, degrees, both included (the last step shorter
    where ``step`` does not divide the range), each rounded to 9 decimals; ``(start,)``
    where ``stop`` is not above ``start``."""
    if stop <= start:
        return (round(start, 9),)
    n = math.floor((stop - start) / step + 1e-9)
    angles = [round(start + k * step, 9) for k in range(n + 1)]
    if stop - angles[-1] > 1e-9:
        angles.append(round(stop, 9))
    return tuple(angles)


def _images(angles: FloatArray, symmetry: Symmetry) -> FloatArray:
    """The directions the angles stand for under ``symmetry``, in [0°, 360°)."""
    out = [angles]
    if symmetry in ("both axes", "x axis"):
        out.append(-angles)
    if symmetry in ("both axes", "z axis"):
        out.append(180.0 - angles)
    if symmetry == "both axes":
        out.append(180.0 + angles)
    folded: FloatArray = np.sort(np.round(np.mod(np.concatenate(out), 360.0), 9) % 360.0)
    return folded


def covers_circle(machine: Machine, angles: ArrayLike, symmetry: Symmetry,
                  step_deg: float = 2.0) -> bool:
    """Whether ``angles`` (degrees) stand for every allowed direction under ``symmetry``.

    Every direction the working field's slew range allows must lie within a step of a
    direction the angles stand for, the step being the angles' own (their least spacing)
    or ``step_deg``, whichever is larger: 0°…90° by 4° covers the circle of a symmetric
    case, 0°…90° by 2° does not cover canted track, one angle covers nothing.
    """
    a = np.asarray(angles, dtype=float).ravel()
    if a.size == 0:
        return False
    gaps = np.diff(np.sort(a))
    gaps = gaps[gaps > 1e-9]
    own = float(gaps.min()) if gaps.size else 0.0
    step = max(own, step_deg)
    points = _images(a, symmetry)
    fine = np.arange(0.0, 360.0, 0.25)
    allowed = fine[slew_mask(machine, fine)]
    if allowed.size == 0:
        return True
    # Circular distance from each allowed direction to the nearest point.
    ring = np.concatenate([points - 360.0, points, points + 360.0])
    k = np.clip(np.searchsorted(ring, allowed), 1, ring.size - 1)
    near = np.minimum(np.abs(allowed - ring[k - 1]), np.abs(ring[k] - allowed))
    return bool(np.all(near <= step + 1e-6))


def coverage_warning(angles: ArrayLike) -> str:
    """The line said when given slew angles do not cover the circle for the case."""
    a = np.asarray(angles, dtype=float).ravel()
    from railspectrum.readable import num

    span = (f"{num(float(a.min()))}°" if a.size and a.min() == a.max()
            else f"{num(float(a.min()))}–{num(float(a.max()))}°")
    return (f"the slew angles {span} cover only part of the circle on this track; the least "
            f"rating may lie outside (--slew {FULL_CIRCLE_RANGE} covers it)")
