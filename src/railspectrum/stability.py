"""Allowable load from the machine's stability: m_ts (eqs. 12, 16, 20, 21).

The potential overturning lines are the four edges of the support rectangle, the lines
through the wheel–rail contacts O11 (+a1, +b1), O12 (+a1, −b1), O13 (−a1, +b1),
O14 (−a1, −b1) (docs/model.md). For each edge k, with gravity g (a vector in the machine
frame, :mod:`railspectrum.gravity`), the tipping moment of a mass m at r about the edge is

    T_k(r) = m·((r − p_k) × g)·ê_k,    ê_k = j × n_k,

with n_k the edge's outward normal and p_k a point on it; on level track this is
g·m·(distance of r beyond the edge). Stability with the factor k_s (eq. 20, ISO 10567)
asks, for every edge the load lies beyond,

    restoring moment of the machine ≥ k_s · tipping moment of the load,

so m_ts is the smallest ratio over those edges (:func:`stability_limit`; the engine,
:class:`railspectrum.engine.Engine`, evaluates the same expression split into its
slew-independent and slew-dependent parts). A load point on
the inner side of every edge cannot tip the machine: m_ts = +inf (unlimited). Where the
empty machine already tips over an edge, m_ts = 0.

The paper states the same condition through the point S where the boom plane leaves the
rectangle and moments about the axis e through S (eqs. 12, 16, 21). For masses that all
lie in the boom plane (undercarriage centre on the slew axis, slew axis through the
origin) both give the same m_ts; the edge form stays right when they do not.
:func:`penetration_point` and :func:`stability_limit_projection` implement the paper's
form for that cross-check.

Erratum, eq. (12): the switch between the two branches of r_s is at φ2 = arctan(b1/a1)
(73.4° for Table 1), not arctan(a1/b1) as printed: the ray at φ2 meets the edge x = a1 at
(a1, a1·tan φ2) while a1·tan φ2 ≤ b1.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "EDGES",
    "edge_vectors",
    "penetration_point",
    "stability_limit",
    "stability_limit_projection",
]

FloatArray = NDArray[np.float64]

#: The four edges of the support rectangle, by outward normal: the rail at x = +a1
#: (O11–O12), the rail at x = −a1 (O13–O14), the wheel pair at z = +b1 (O11–O13) and the
#: wheel pair at z = −b1 (O12–O14).
EDGES = ("x+", "x-", "z+", "z-")

_NORMALS = np.array([[1.0, 0, 0], [-1.0, 0, 0], [0, 0, 1.0], [0, 0, -1.0]])


def edge_vectors(a1_mm: float, b1_mm: float, gravity: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Per edge, ``w_k = g × ê_k`` (m/s², shape (4, 3)) and ``c_k = p_k·w_k`` (shape (4,)).

    The tipping moment of mass m at r about edge k is then ``m·(r·w_k − c_k)``.
    """
    g = np.asarray(gravity, dtype=float)
    up = np.array([0.0, 1.0, 0.0])
    axes = np.cross(up, _NORMALS)
    w = np.cross(g, axes)
    points = _NORMALS * np.array([a1_mm, 0.0, b1_mm])
    c = np.einsum("kj,kj->k", points, w)
    return w, c


def stability_limit(
    machine_moment_kgmm: ArrayLike,
    machine_mass_kg: float,
    load_mm: ArrayLike,
    a1_mm: float,
    b1_mm: float,
    gravity: ArrayLike,
    stability_factor: float,
) -> tuple[FloatArray, NDArray[np.int8]]:
    """m_ts, the total load mass the machine's stability allows (eqs. 20, 21, edge form).

    Parameters
    ----------
    machine_moment_kgmm
        Σ m·r over the machine without the load (first moment of mass), kg·mm,
        shape ``(3, ...)``.
    machine_mass_kg
        Mass of the machine without the load, kg.
    load_mm
        Load point r_t, mm, shape ``(3, ...)``.
    a1_mm, b1_mm
        Half gauge and half wheelbase of the support rectangle, mm.
    gravity
        Gravity in the machine frame, m/s².
    stability_factor
        k_s ≥ 1.

    Returns
    -------
    m_ts : numpy.ndarray
        kg; +inf where the load point is inside the support rectangle (stability sets no
        limit), 0 where the empty machine tips.
    edge : numpy.ndarray of int8
        Index into :data:`EDGES` of the governing edge, −1 where unlimited.
    """
    w, c = edge_vectors(a1_mm, b1_mm, gravity)
    gm = np.asarray(machine_moment_kgmm, dtype=float)
    rt = np.asarray(load_mm, dtype=float)
    shape = np.broadcast_shapes(gm.shape[1:], rt.shape[1:])
    best = np.full(shape, np.inf)
    edge = np.full(shape, -1, dtype=np.int8)
    tips = np.zeros(shape, dtype=bool)
    for k in range(4):
        restoring = machine_mass_kg * c[k] - (w[k, 0] * gm[0] + w[k, 1] * gm[1] + w[k, 2] * gm[2])
        overturning = w[k, 0] * rt[0] + w[k, 1] * rt[1] + w[k, 2] * rt[2] - c[k]
        tips |= restoring < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.where(overturning > 0, restoring / (stability_factor * overturning), np.inf)
        better = ratio < best
        best = np.where(better, ratio, best)
        edge = np.where(better, np.int8(k), edge)
    best = np.where(tips, 0.0, best)
    return best, edge


def penetration_point(slew_rad: ArrayLike, a1_mm: float, b1_mm: float) -> FloatArray:
    """r_s: where the boom plane at φ2 ∈ [0, π/2] leaves the support rectangle (eq. 12).

    With the corrected switch angle arctan(b1/a1) (module docstring). Returns shape
    ``(3, ...)``, mm.
    """
    phi = np.asarray(slew_rad, dtype=float)
    switch = math.atan2(b1_mm, a1_mm)
    with np.errstate(divide="ignore"):
        x = np.where(phi <= switch, a1_mm, b1_mm / np.tan(phi))
        z = np.where(phi <= switch, a1_mm * np.tan(phi), b1_mm)
    return np.stack([x, np.zeros_like(x), z])


def stability_limit_projection(
    masses_kg: ArrayLike,
    points_mm: ArrayLike,
    load_mm: ArrayLike,
    slew_rad: float,
    a1_mm: float,
    b1_mm: float,
    stability_factor: float,
    g: float = 9.80665,
) -> float:
    """m_ts in the paper's own form (eqs. 16 and 21), for level track, φ2 ∈ [0, π/2].

    ``masses_kg`` (N,) at ``points_mm`` (N, 3) are the machine without the load.
    Equal to :func:`stability_limit` only when every mass lies in the boom plane and the
    load point lies beyond S (nearer the slew axis the printed formula turns negative:
    there the load cannot tip the machine over that edge).
    """
    m = np.asarray(masses_kg, dtype=float)
    pts = np.asarray(points_mm, dtype=float)
    rs = penetration_point(np.array(slew_rad), a1_mm, b1_mm)
    j = np.array([0.0, 1.0, 0.0])
    e = np.array([-math.sin(slew_rad), 0.0, math.cos(slew_rad)])
    ms = -g * np.sum(m[:, None] * np.cross(pts - rs, j), axis=0)  # eq. (16)
    arm = np.dot(np.cross(np.asarray(load_mm, dtype=float) - rs, -j), e)
    return float(-np.dot(ms, e) / (g * stability_factor * arm))  # eq. (21)
