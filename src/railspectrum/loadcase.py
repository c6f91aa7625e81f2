"""Load cases of a duty: hoisting, wind, slewing and braking (docs/model.md "Load cases").

Every rating of the static model is gravity on the machine and on the load at the load
point, with the duty's factors. A duty may add, acting together with gravity:

1. **hoisting**: the suspended load's weight (tool and payload) × φ_h (``hoist_factor``);
2. **wind** at in-service speed v (``wind_speed_m_s``): q = ½·ρ·v² (ρ = 1.25 kg/m³,
   :data:`AIR_DENSITY_KG_M3`) on each part's effective area A at its wind centre, and
   q·a·m on a load of m kg (a = ``wind.load_area_m2_per_t`` per tonne), horizontal, from the
   direction that is worst for each limit (or from ``wind_direction_deg``);
3. **slewing** at ω (``slew_speed_rpm``) and α (``slew_acceleration_deg_s2``): m·ω²·r radial
   and m·α·r tangential on every slewing mass and the load, the tangential one in the worse
   sense;
4. **braking along the track** (``travel_deceleration_m_s2``): m·a on every mass along the
   track toward the worse end — gravity with a·ẑ added (the tilted-gravity path).

Each force is linear in the load mass m, and a wind force of fixed size is linear in its
direction's unit vector u: every limit of the model (tipping about each edge of the
support, each wheel's load, each cylinder's push and pull) is a condition

    c0 + c1·m + (d0 + d1·m)·u ≥ 0            for every horizontal unit vector u,

which holds exactly where c0 + c1·m ≥ |d0 + d1·m|: the worst direction has a closed form,
and so has the largest m (:func:`largest_mass`). The discrete senses (slewing and braking,
each ±) are each evaluated and the worse taken, limit by limit.

This module holds what the load cases add; :class:`railspectrum.engine.Engine` evaluates
them with the rest of the model (one implementation of each equation).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from railspectrum.kinematics import MASS_LUMPS, ArmPose, lump_masses

if TYPE_CHECKING:
    from railspectrum.machine import Duty, Machine

__all__ = [
    "AIR_DENSITY_KG_M3",
    "LOAD_CASE_KEYS",
    "LoadCase",
    "MachineLoads",
    "dynamic_pressure_pa",
    "fixed_mass",
    "horizontal_basis",
    "largest_mass",
    "machine_loads",
]

FloatArray = NDArray[np.float64]

#: The density of air of the wind's dynamic pressure, kg/m³ (EN 13001-2: q = 250 N/m² at
#: 20 m/s).
AIR_DENSITY_KG_M3 = 1.25

#: A duty's keys of its load case, in the order the outputs name them.
LOAD_CASE_KEYS = ("hoist_factor", "wind_speed_m_s", "wind_direction_deg", "slew_speed_rpm",
                  "slew_acceleration_deg_s2", "travel_deceleration_m_s2")


def dynamic_pressure_pa(speed_m_s: float) -> float:
    """q = ½·ρ·v², Pa (N/m²), with ρ = :data:`AIR_DENSITY_KG_M3` (EN 13001-2, 4.2.2.3).

    >>> dynamic_pressure_pa(20.0)
    250.0
    """
    return 0.5 * AIR_DENSITY_KG_M3 * speed_m_s ** 2


@dataclass(frozen=True)
class LoadCase:
    """A duty's load case (docs/model.md "Load cases"): all zero (and φ_h = 1) is static.

    Attributes
    ----------
    hoist_factor
        φ_h ≥ 1 on the suspended load's weight.
    wind_speed_m_s
        In-service wind speed, m/s.
    wind_direction_deg
        The direction the wind blows toward, degrees from h1 (+x, across the track) toward
        h2 (+z, along it) in the horizontal plane (:func:`horizontal_basis`); ``None``: the
        worst for each limit.
    slew_speed_rpm, slew_acceleration_deg_s2
        ω (rev/min) and α (°/s²) of the slew.
    travel_deceleration_m_s2
        a, m/s², along the track.
    load_area_m2_per_t
        The load's effective wind area per tonne, m²/t (the machine's ``[wind]``).
    """

    hoist_factor: float = 1.0
    wind_speed_m_s: float = 0.0
    wind_direction_deg: float | None = None
    slew_speed_rpm: float = 0.0
    slew_acceleration_deg_s2: float = 0.0
    travel_deceleration_m_s2: float = 0.0
    load_area_m2_per_t: float = 1.2

    @classmethod
    def of(cls, duty: Duty, machine: Machine) -> LoadCase:
        """The load case of ``duty`` of ``machine`` (its wind on the load from ``[wind]``)."""
        return cls(duty.hoist_factor, duty.wind_speed_m_s, duty.wind_direction_deg,
                   duty.slew_speed_rpm, duty.slew_acceleration_deg_s2,
                   duty.travel_deceleration_m_s2, machine.wind.load_area_m2_per_t)

    @property
    def static(self) -> bool:
        """True where the case adds nothing: the duty is rated as the static model."""
        return (self.hoist_factor == 1.0 and self.wind_speed_m_s == 0.0
                and self.slew_speed_rpm == 0.0 and self.slew_acceleration_deg_s2 == 0.0
                and self.travel_deceleration_m_s2 == 0.0)

    @property
    def pressure_pa(self) -> float:
        """q, Pa."""
        return dynamic_pressure_pa(self.wind_speed_m_s)

    @property
    def load_wind_n_per_kg(self) -> float:
        """The wind force on 1 kg of load, N/kg: q·a/1000 (a in m²/t)."""
        return self.pressure_pa * self.load_area_m2_per_t / 1000.0

    @property
    def omega_rad_s(self) -> float:
        """ω, rad/s."""
        return self.slew_speed_rpm * 2.0 * math.pi / 60.0

    @property
    def alpha_rad_s2(self) -> float:
        """α, rad/s²."""
        return math.radians(self.slew_acceleration_deg_s2)

    @property
    def centrifugal_n_per_kg_mm(self) -> float:
        """ω²/1000: the centrifugal force on 1 kg at 1 mm from the slew axis, N/(kg·mm)."""
        return self.omega_rad_s ** 2 / 1000.0

    @property
    def tangential_n_per_kg_mm(self) -> float:
        """α/1000: the tangential force on 1 kg at 1 mm from the slew axis, N/(kg·mm)."""
        return self.alpha_rad_s2 / 1000.0

    @property
    def senses(self) -> tuple[tuple[float, float], ...]:
        """The (braking, tangential) senses to evaluate, each ±1 where its force is not zero."""
        brake = (1.0, -1.0) if self.travel_deceleration_m_s2 > 0.0 else (1.0,)
        turn = (1.0, -1.0) if self.slew_acceleration_deg_s2 > 0.0 else (1.0,)
        return tuple((b, t) for b in brake for t in turn)

    def as_dict(self) -> dict[str, float | None]:
        """The duty's keys of :data:`LOAD_CASE_KEYS` and their values."""
        return {k: getattr(self, k) for k in LOAD_CASE_KEYS}


def horizontal_basis(gravity: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Two horizontal unit vectors in the machine frame: h1 nearest +x, h2 = h1 × up.

    "Horizontal" is normal to gravity (the world's up, −g/|g|); on level track h1 = +x and
    h2 = +z. A wind direction ψ is the unit vector cos ψ·h1 + sin ψ·h2.
    """
    g = np.asarray(gravity, dtype=float)
    up = -g / np.linalg.norm(g)
    x = np.array([1.0, 0.0, 0.0])
    h1 = x - (x @ up) * up
    h1 /= np.linalg.norm(h1)
    h2 = np.cross(h1, up)
    return h1, h2


def fixed_mass(c0: FloatArray, c1: FloatArray) -> FloatArray:
    """The largest m ≥ 0 with c0 + c1·m ≥ 0 (a limit with every force fixed), kg.

    0 where c0 < 0 (the empty machine already fails it), +inf where c1 ≥ 0 and c0 ≥ 0.
    """
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.where(c1 < 0.0, -c0 / c1, np.inf)
    out: FloatArray = np.where(c0 < 0.0, 0.0, m)
    return out


def largest_mass(c0: FloatArray, c1: FloatArray, d0: tuple[FloatArray, FloatArray],
                 d1: tuple[FloatArray, FloatArray]
                 ) -> tuple[FloatArray, FloatArray, FloatArray]:
    """The largest m ≥ 0 with c0 + c1·m + (d0 + d1·m)·u ≥ 0 for every unit vector u.

    The worst u for a given m is −d/|d| (d = d0 + d1·m), so the condition is
    g(m) = c0 + c1·m − |d0 + d1·m| ≥ 0. g is concave, so the masses that satisfy it form
    an interval [0, m*]:

    * m* = 0 where g(0) = c0 − |d0| < 0 (the empty machine fails in the worst direction);
    * m* = +inf where c1 ≥ |d1| (g never decreases);
    * else m* is the root of (c0 + c1·m)² = |d0 + d1·m|² with c0 + c1·m ≥ 0, i.e. of
      A·m² − 2·B·m + C = 0 with A = c1² − |d1|², B = d0·d1 − c0·c1, C = c0² − |d0|²:
      m* = C / (B + √D), D = B² − A·C = |c0·d1 − c1·d0|² − (d0 × d1)² (formed so, without
      the cancellation of B² − A·C), the root that g reaches first.

    Parameters
    ----------
    c0, c1
        The condition's value without wind and its slope in m (per kg).
    d0, d1
        The two components (along h1, h2) of the wind's share and its slope in m.

    Returns
    -------
    mass, ux, uy
        m* (kg) and the worst direction at m* (a unit vector; (1, 0) where the wind has no
        effect there).

    Notes
    -----
    With d0 = d1 = 0 this is :func:`fixed_mass` (D = 0, m* = C/B = −c0/c1).
    """
    c0, c1 = np.asarray(c0, dtype=float), np.asarray(c1, dtype=float)
    d0x, d0y = d0
    d1x, d1y = d1
    n0 = np.hypot(d0x, d0y)
    b = (d0x * d1x + d0y * d1y) - c0 * c1
    cc = (c0 - n0) * (c0 + n0)
    ex = c0 * d1x - c1 * d0x
    ey = c0 * d1y - c1 * d0y
    cross = d0x * d1y - d0y * d1x
    disc = np.maximum((ex * ex + ey * ey) - cross * cross, 0.0)
    den = b + np.sqrt(disc)
    with np.errstate(divide="ignore", invalid="ignore"):
        root = np.where(den > 0.0, cc / den, 0.0)
    unlimited = c1 >= np.hypot(d1x, d1y)
    m = np.where(unlimited, np.inf, np.maximum(root, 0.0))
    m = np.where(c0 - n0 < 0.0, 0.0, m)
    m = np.where(np.isnan(c0) | np.isnan(c1), np.nan, m)
    # The worst direction at m* (at m = 0 where m* is +inf: the direction of the empty
    # machine's wind share, which the limit never reaches).
    at = np.where(np.isfinite(m), m, 0.0)
    dx = d0x + d1x * at
    dy = d0y + d1y * at
    norm = np.hypot(dx, dy)
    with np.errstate(divide="ignore", invalid="ignore"):
        ux = np.where(norm > 0.0, -dx / norm, 1.0)
        uy = np.where(norm > 0.0, -dy / norm, 0.0)
    return m, ux, uy


@dataclass(frozen=True)
class MachineLoads:
    """What the load cases need of the machine at P positions, slew-independent.

    Attributes
    ----------
    suu, suv
        Σ m·u² (kg·mm²) and Σ m·u·v (kg·mm²) over the slewing lumps (u, v in the boom
        plane; u the distance from the slew axis): the moments of the slewing inertia
        forces.
    chain_suv
        Per joint O3, O4, O5: Σ m·u·(v − v_Oi) over the lumps distal to it, kg·mm², shape
        ``(3, P)``: the centrifugal forces' moment about the joint axis is −ω²·chain_suv.
    area_m2
        The machine's total effective wind area, m².
    fixed_area_mm
        Σ A·r_w of the undercarriage (fixed), m²·mm, shape ``(3,)``.
    slewing_area_m2
        Σ A of the platform and the links, m².
    area_u, area_v
        Σ A·u_w and Σ A·v_w of the platform and the links in the boom plane, m²·mm,
        shape ``(P,)``.
    chain_area_u, chain_area_v
        Per joint: Σ A·(u_w − u_Oi) and Σ A·(v_w − v_Oi) over the links distal to it,
        m²·mm, shape ``(3, P)``.
    """

    suu: FloatArray
    suv: FloatArray
    chain_suv: FloatArray
    area_m2: float
    fixed_area_mm: FloatArray
    slewing_area_m2: float
    area_u: FloatArray
    area_v: FloatArray
    chain_area_u: FloatArray
    chain_area_v: FloatArray


def _link_point(pose: ArmPose, k: int, local: tuple[float, float]
                ) -> tuple[FloatArray, FloatArray]:
    """A point of link k (0: L3) given in its frame, in the boom plane (u, v), mm."""
    i = k + 3
    c, s = np.cos(pose.phi_rad[k]), np.sin(pose.phi_rad[k])
    tx, ty = local
    return pose.u[f"O{i}"] + c * tx - s * ty, pose.v[f"O{i}"] + s * tx + c * ty


def machine_loads(machine: Machine, pose: ArmPose) -> MachineLoads:
    """The slew-independent sums of the load cases for ``pose`` (:class:`MachineLoads`)."""
    masses = lump_masses(machine)
    n = pose.size
    suu = np.zeros(n)
    suv = np.zeros(n)
    for point, m in masses.items():
        suu += m * pose.u[point] * pose.u[point]
        suv += m * pose.u[point] * pose.v[point]
    chain_suv = np.zeros((3, n))
    for k in range(3):
        ov = pose.v[f"O{k + 3}"]
        for point, member in MASS_LUMPS:
            if member >= k + 3:
                chain_suv[k] += masses[point] * pose.u[point] * (pose.v[point] - ov)

    under = machine.undercarriage
    centre1 = np.asarray(under.wind_centre_mm if under.wind_centre_mm is not None
                         else under.com_mm, dtype=float)
    plat = machine.platform
    pu, pv = plat.wind_centre_mm if plat.wind_centre_mm is not None else plat.com_mm
    s1y = under.slew_joint_mm[1]
    area_u = np.full(n, plat.wind_area_m2 * pu)
    area_v = np.full(n, plat.wind_area_m2 * (s1y + pv))
    chain_u = np.zeros((3, n))
    chain_v = np.zeros((3, n))
    links: list[tuple[int, float, FloatArray, FloatArray]] = []
    for k, link in enumerate(machine.links):
        centre = link.wind_centre_mm if link.wind_centre_mm is not None else link.com_mm
        wu, wv = _link_point(pose, k, (centre[0], centre[1]))
        area_u += link.wind_area_m2 * wu
        area_v += link.wind_area_m2 * wv
        links.append((k, link.wind_area_m2, wu, wv))
    for j in range(3):
        ou, ov = pose.u[f"O{j + 3}"], pose.v[f"O{j + 3}"]
        for k, area, wu, wv in links:
            if k >= j:
                chain_u[j] += area * (wu - ou)
                chain_v[j] += area * (wv - ov)
    slewing = plat.wind_area_m2 + sum(link.wind_area_m2 for link in machine.links)
    return MachineLoads(suu, suv, chain_suv, under.wind_area_m2 + slewing,
                        under.wind_area_m2 * centre1, slewing, area_u, area_v,
                        chain_u, chain_v)
