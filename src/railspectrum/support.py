"""Reduced force and moment, and the loads of the four rail wheels (eqs. 14, 15, 26–29).

All the weights — machine and allowable load — reduce to the origin (the centre of the
support plane) as a force F_o (eq. 14, the total weight) and a moment M_o (eq. 15), signs as
in the paper: on level track F_o = −g·m·j, M_ox = g·Σ m·z, M_oz = −g·Σ m·x.

The normal load W = −F_o·j meets the support plane at the resultant point

    e_x = −M_oz / W,   e_z = M_ox / W,

and the four wheels O11 (+a1, +b1), O12 (+a1, −b1), O13 (−a1, +b1), O14 (−a1, −b1) carry it.
Wheel loads are reported as **compressive forces, positive** (the force each wheel puts on
its rail): the paper's F11…F14 with the sign flipped.

Two support models:

``linear``
    Eqs. (26)–(29) as printed (rigid frame on four equal springs that can pull):
    ``f_k = W/4·(1 + x_k·e_x/a1² + z_k·e_z/b1²)``. Gives a negative (tensile) load at the
    far corner when the resultant leaves the diamond |e_x|/a1 + |e_z|/b1 ≤ 1; negative values
    are kept and mean that the wheel lifts.
``no-tension`` (default)
    A wheel cannot pull the rail down. Where the linear value at one corner is negative
    that wheel lifts and the other three carry the machine (statically determinate; see
    docs/model.md). With (sx, sz) the signs of the quadrant of the resultant: the nearest
    corner carries W/2·(|e_x|/a1 + |e_z|/b1), the other corner on the same rail
    W/2·(1 − |e_z|/b1), the corner on the other rail at the same end W/2·(1 − |e_x|/a1).
    Where the resultant lies outside the rectangle there is no static solution (the
    machine tips): NaN.

Both balance W and the moments about the x and z axes exactly; the paper's remark that
F13 = F14 = 0 over a zone cannot come from eqs. (20)–(29) and is not reproduced.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "SUPPORT_MODELS",
    "WHEELS",
    "WHEEL_SIGNS",
    "SupportModel",
    "reduced_force",
    "reduced_moment",
    "resultant_point",
    "wheel_loads",
]

FloatArray = NDArray[np.float64]
SupportModel = Literal["no-tension", "linear"]
SUPPORT_MODELS: tuple[SupportModel, ...] = ("no-tension", "linear")

#: Relative distance (of a1, b1) beyond an edge still taken as on it.
EDGE_TOLERANCE = 1e-9

#: The wheels, and the signs of their (x, z) corners: O1k = (sx·a1, sz·b1).
WHEELS = ("O11", "O12", "O13", "O14")
WHEEL_SIGNS = ((1, 1), (1, -1), (-1, 1), (-1, -1))


def reduced_force(total_mass_kg: ArrayLike, gravity: ArrayLike) -> FloatArray:
    """F_o = m·g, N, shape ``(3, ...)`` (eq. 14; on level track −g·m·j)."""
    g = np.asarray(gravity, dtype=float)
    m = np.asarray(total_mass_kg, dtype=float)
    out: FloatArray = g.reshape((3,) + (1,) * m.ndim) * m
    return out


def reduced_moment(first_moment_kgmm: ArrayLike, gravity: ArrayLike) -> FloatArray:
    """M_o = (Σ m·r) × g, N·mm, shape ``(3, ...)`` (eq. 15)."""
    s = np.asarray(first_moment_kgmm, dtype=float)
    g = np.asarray(gravity, dtype=float)
    out: FloatArray = np.stack([
        s[1] * g[2] - s[2] * g[1],
        s[2] * g[0] - s[0] * g[2],
        s[0] * g[1] - s[1] * g[0],
    ])
    return out


def resultant_point(
    force_n: ArrayLike, moment_nmm: ArrayLike
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Normal load W = −F_o·j (N) and where it meets the support plane, (e_x, e_z) mm."""
    f = np.asarray(force_n, dtype=float)
    m = np.asarray(moment_nmm, dtype=float)
    w = -f[1]
    return w, -m[2] / w, m[0] / w


def wheel_loads(
    normal_n: ArrayLike,
    ex_mm: ArrayLike,
    ez_mm: ArrayLike,
    a1_mm: float,
    b1_mm: float,
    model: SupportModel = "no-tension",
    out: FloatArray | None = None,
) -> FloatArray:
    """Compressive loads of O11, O12, O13, O14, N, shape ``(4, ...)`` (eqs. 26–29).

    Parameters
    ----------
    normal_n
        W, the load normal to the support plane, N.
    ex_mm, ez_mm
        Where W meets the support plane, mm.
    a1_mm, b1_mm
        Half gauge and half wheelbase, mm.
    model
        ``"no-tension"`` (default) or ``"linear"`` (module docstring).
    out
        An array of shape ``(4, ...)`` to write the loads into (returned).
    """
    w = np.asarray(normal_n, dtype=float)
    xi = np.asarray(ex_mm, dtype=float) / a1_mm
    zeta = np.asarray(ez_mm, dtype=float) / b1_mm
    if model not in SUPPORT_MODELS:
        raise ValueError(f"unknown support model {model!r}; use one of {SUPPORT_MODELS}")
    # Linear distribution (eqs. 26-29): f = W/4 + (W/4)·sx·ξ + (W/4)·sz·ζ.
    quarter = 0.25 * w
    qx = quarter * xi
    qz = quarter * zeta
    base_p = quarter + qx
    base_m = quarter - qx
    if out is None:
        out = np.empty((4, *np.shape(base_p)))
    np.add(base_p, qz, out=out[0])
    np.subtract(base_p, qz, out=out[1])
    np.add(base_m, qz, out=out[2])
    np.subtract(base_m, qz, out=out[3])
    if model == "linear":
        return out
    # No tension: where the linear load of a corner is negative (|ξ| + |ζ| > 1), that
    # wheel lifts and the other three carry the machine.
    lifts = np.abs(xi) + np.abs(zeta) > 1.0
    if lifts.any():
        xs, zs = xi[lifts], zeta[lifts]
        half = 0.5 * np.broadcast_to(w, lifts.shape)[lifts]
        ax, az = np.abs(xs), np.abs(zs)
        # On an edge (k_s = 1 at the stability limit) rounding may put the resultant a
        # hair outside: within EDGE_TOLERANCE it is on the edge, beyond it the machine tips.
        outside = (ax > 1.0 + EDGE_TOLERANCE) | (az > 1.0 + EDGE_TOLERANCE)
        ax, az = np.minimum(ax, 1.0), np.minimum(az, 1.0)
        near = half * (ax + az)
        same_rail = half * (1.0 - az)
        same_end = half * (1.0 - ax)
        xpos, zpos = xs >= 0, zs >= 0
        for k, (sx, sz) in enumerate(WHEEL_SIGNS):
            on_x = xpos if sx > 0 else ~xpos
            on_z = zpos if sz > 0 else ~zpos
            three = np.where(on_x, np.where(on_z, near, same_rail),
                             np.where(on_z, same_end, 0.0))
            three[outside] = np.nan
            out[k][lifts] = three
    return out
