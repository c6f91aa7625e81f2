"""Kinematics: cylinder strokes → joint angles → the points of the chain (eqs. 4–11).

Every member L2…L6 lies in the vertical plane through the slew axis at the slew angle φ2
(the paper's assumption, docs/model.md "Frames and signs"). This module works in that
*boom plane*, with planar coordinates

* ``u``: horizontal distance from the slew axis along the boom direction, mm;
* ``v``: height above the support plane, mm;

and :func:`to_absolute` places a planar point in the absolute frame OXYZ (x across the
track, y up, z along the track): ``(x_axis + u·cos φ2, v, u·sin φ2)``. This is exactly what
the paper's matrices (6) and (7) do — a pitch rotation by φi in the plane, then the slew
rotation — written without the matrices. Nothing in this module depends on φ2, so a sweep
computes it once for all slew angles.

Cylinder geometry (docs/model.md "Kinematics"): cylinder Ci joins pin B (``base_pin_mm``,
on the preceding member, its frame, relative to the joint O_i) to pin A (``rod_pin_mm``, on
link L_i, its frame, relative to O_i). With α, β the polar angles of a_i and b_i, its
pin-to-pin length is

    c² = |a|² + |b|² − 2·|a|·|b|·cos(θi + α − β),

and the machine's ``assembly`` (the sign of ψ = θi + α − β, wrapped to (−180°, 180°])
picks one of the two mirror solutions of the inverse.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from railspectrum.errors import InputError
from railspectrum.machine import Cylinder, Machine

__all__ = [
    "MASS_LUMPS",
    "ArmPose",
    "arm_pose",
    "cylinder_length",
    "joint_angle",
    "lump_masses",
    "to_absolute",
    "wrap_angle",
]

FloatArray = NDArray[np.float64]


def _polar(vec: list[float]) -> tuple[float, float]:
    return math.hypot(vec[0], vec[1]), math.atan2(vec[1], vec[0])


def wrap_angle(angle: FloatArray) -> FloatArray:
    """Wrap radians to (−π, π]."""
    out: FloatArray = np.pi - np.mod(np.pi - angle, 2 * np.pi)
    return out


def joint_angle(cylinder: Cylinder, length_mm: ArrayLike) -> FloatArray:
    """Relative joint angle θi given by a cylinder length (inverse of the cylinder law).

    Parameters
    ----------
    cylinder
        The cylinder; its ``assembly`` picks the branch.
    length_mm
        Pin-to-pin length(s) c, mm.

    Returns
    -------
    numpy.ndarray
        θi in radians, wrapped to (−π, π]: the angle of link L_i's x axis from the
        preceding member's x axis, counter-clockwise positive (x forward, y up).
        NaN where the pins cannot be that far apart.
    """
    c = np.asarray(length_mm, dtype=float)
    ra, alpha = _polar(cylinder.rod_pin_mm)
    rb, beta = _polar(cylinder.base_pin_mm)
    cos_psi = (ra * ra + rb * rb - c * c) / (2.0 * ra * rb)
    with np.errstate(invalid="ignore"):
        psi = cylinder.assembly * np.arccos(np.where(np.abs(cos_psi) <= 1.0, cos_psi, np.nan))
    return wrap_angle(psi - alpha + beta)


def cylinder_length(cylinder: Cylinder, theta_rad: ArrayLike) -> FloatArray:
    """Pin-to-pin length of a cylinder at relative joint angle θi (radians), mm."""
    theta = np.asarray(theta_rad, dtype=float)
    ra, alpha = _polar(cylinder.rod_pin_mm)
    rb, beta = _polar(cylinder.base_pin_mm)
    out: FloatArray = np.sqrt(ra * ra + rb * rb - 2 * ra * rb * np.cos(theta + alpha - beta))
    return out


@dataclass(frozen=True)
class ArmPose:
    """The chain in the boom plane at P positions (arrays of shape ``(P,)``).

    Attributes
    ----------
    strokes_mm
        Cylinder lengths c3, c4, c5, shape ``(3, P)``, mm.
    theta_rad
        Relative joint angles θ3, θ4, θ5 (eq. 4), shape ``(3, P)``.
    phi_rad
        Absolute pitch angles φ3, φ4, φ5 = θ3, θ3+θ4, θ3+θ4+θ5 (eq. 5), shape ``(3, P)``.
    u, v
        Planar coordinates (mm) of the named points, each of shape ``(P,)``:
        ``O3``…``O6`` joint centres (eq. 8; O6 is the arm tip), ``load`` the load point
        (eq. 10), ``G2``…``G5`` mass centres (eq. 9), ``A3``/``B3``…``A5``/``B5`` the
        cylinder pins (eq. 11; A on the driven link, B on the preceding member).
    """

    strokes_mm: FloatArray
    theta_rad: FloatArray
    phi_rad: FloatArray
    u: dict[str, FloatArray]
    v: dict[str, FloatArray]

    @property
    def size(self) -> int:
        """Number of positions P."""
        return int(self.strokes_mm.shape[1])

    def subset(self, mask: NDArray[np.bool_]) -> ArmPose:
        """The positions where ``mask`` is true."""
        return ArmPose(
            self.strokes_mm[:, mask],
            self.theta_rad[:, mask],
            self.phi_rad[:, mask],
            {k: a[mask] for k, a in self.u.items()},
            {k: a[mask] for k, a in self.v.items()},
        )


def arm_pose(machine: Machine, strokes_mm: ArrayLike) -> ArmPose:
    """Joint angles and planar points for cylinder lengths (eqs. 4, 5, 8–11).

    Parameters
    ----------
    machine
        The machine.
    strokes_mm
        Cylinder lengths ``(c3, c4, c5)``, mm: shape ``(3,)`` or ``(3, P)``.

    Returns
    -------
    ArmPose

    Raises
    ------
    InputError
        If ``strokes_mm`` has another shape.
    """
    c = np.atleast_2d(np.asarray(strokes_mm, dtype=float))
    if c.shape[0] != 3:
        c = c.T
    if c.ndim != 2 or c.shape[0] != 3:
        raise InputError("strokes_mm must have shape (3,) or (3, P)")
    theta = np.stack([joint_angle(cyl, c[k]) for k, cyl in enumerate(machine.cylinders)])
    phi = np.cumsum(theta, axis=0)

    u: dict[str, FloatArray] = {}
    v: dict[str, FloatArray] = {}
    zeros = np.zeros(c.shape[1])
    s1y = machine.undercarriage.slew_joint_mm[1]
    s2 = machine.platform.boom_joint_mm
    t2 = machine.platform.com_mm
    # Platform (φ = 0 in the plane): boom foot O3 and platform centre of mass.
    u["O3"], v["O3"] = zeros + s2[0], zeros + (s1y + s2[1])
    u["G2"], v["G2"] = zeros + t2[0], zeros + (s1y + t2[1])
    cos = np.cos(phi)
    sin = np.sin(phi)
    # The preceding member's pitch for each joint: platform (0), L3 (φ3), L4 (φ4).
    prev_cos = np.vstack([np.ones_like(zeros), cos[:2]])
    prev_sin = np.vstack([np.zeros_like(zeros), sin[:2]])
    for k, (link, cyl) in enumerate(zip(machine.links, machine.cylinders, strict=True)):
        i = k + 3
        ou, ov = u[f"O{i}"], v[f"O{i}"]
        # Cylinder pins (eq. 11): B in the preceding member's frame, A in this link's frame.
        bx, by = cyl.base_pin_mm
        u[f"B{i}"] = ou + prev_cos[k] * bx - prev_sin[k] * by
        v[f"B{i}"] = ov + prev_sin[k] * bx + prev_cos[k] * by
        ax, ay = cyl.rod_pin_mm
        u[f"A{i}"] = ou + cos[k] * ax - sin[k] * ay
        v[f"A{i}"] = ov + sin[k] * ax + cos[k] * ay
        # Mass centre (eq. 9) and the next joint (eq. 8).
        tx, ty = link.com_mm
        u[f"G{i}"] = ou + cos[k] * tx - sin[k] * ty
        v[f"G{i}"] = ov + sin[k] * tx + cos[k] * ty
        u[f"O{i + 1}"] = ou + cos[k] * link.length_mm
        v[f"O{i + 1}"] = ov + sin[k] * link.length_mm
    # Load point (eq. 10): the tool hangs vertically, φ6 = −90°.
    u["load"] = u["O6"].copy()
    v["load"] = v["O6"] - machine.tool.load_offset_mm
    return ArmPose(c, theta, phi, u, v)


#: The slewing masses as lumps: (point, member the point rides on). Cylinder masses act
#: half at each pin (docs/model.md; eqs. 15–19). The member index selects the chain
#: distal to a joint: joint O_i carries every lump with member ≥ i (eqs. 17–19).
MASS_LUMPS: tuple[tuple[str, int], ...] = (
    ("G2", 2),
    ("B3", 2),
    ("A3", 3),
    ("G3", 3),
    ("B4", 3),
    ("A4", 4),
    ("G4", 4),
    ("B5", 4),
    ("A5", 5),
    ("G5", 5),
)


def lump_masses(machine: Machine) -> dict[str, float]:
    """Mass (kg) at each point of :data:`MASS_LUMPS`."""
    out = {"G2": machine.platform.mass_kg}
    for k, (link, cyl) in enumerate(zip(machine.links, machine.cylinders, strict=True)):
        i = k + 3
        half = 0.5 * cyl.mass_kg * cyl.count
        out[f"A{i}"] = half
        out[f"B{i}"] = half
        out[f"G{i}"] = link.mass_kg
    return out


def to_absolute(
    u: ArrayLike, v: ArrayLike, slew_rad: ArrayLike, axis_x_mm: float = 0.0
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Place planar points (u, v) of the boom plane at slew angle φ2 in OXYZ, mm.

    ``axis_x_mm`` is the x of the slew axis (``undercarriage.slew_joint_mm[0]``). The
    arrays broadcast against each other.
    """
    uu = np.asarray(u, dtype=float)
    slew = np.asarray(slew_rad, dtype=float)
    x = axis_x_mm + uu * np.cos(slew)
    y = np.broadcast_to(np.asarray(v, dtype=float), np.broadcast(uu, slew).shape).copy()
    z = uu * np.sin(slew)
    return x, y, z
