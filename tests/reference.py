"""An independent, scalar implementation of the paper's model, for the tests.

Written straight from Section 2 of the paper (eqs. 5–29), one configuration at a time,
with the paper's 3-D transformation matrices (6) and (7) as 3×3 numpy matrices and plain
Python loops. It does not import any of railspectrum's computing modules (kinematics,
hydraulics, stability, support, engine, sweep): it only reads parameters from the
:class:`railspectrum.machine.Machine` model, so that an error in the engine is not
repeated here.

Errata and readings applied (docs ``model.md``):

* eq. (12): the switch angle of the penetration point S is arctan(b1/a1);
* eq. (22): the moment of the extending cylinder force F·e_ci, applied at pin A, about the
  joint axis is F·(a_i × e_ci)·e_i, with a_i the absolute vector from O_i to pin A (the
  printed order e_ci × a_i is the moment of a *pulling* force: with push positive, as in
  eq. 24, the three terms of eq. 22 could then never balance for a boom held up by a
  pushing cylinder). :func:`needed_force` uses a_i × e_ci; the tests check it against
  virtual work, which needs no cross product at all;
* eq. (24): the pull force uses d_i1 (the printed d_3l is a misprint);
* the hydraulic limit is the force range: the largest m with −F_pull ≤ F(m) ≤ F_push,
  0 if the empty chain cannot be held, +inf if the load has no moment about the joint;
* the stability limit in the *edge form*: for each edge of the support rectangle, the
  restoring moment of the machine ≥ k_s × the overturning moment of the load; the least
  ratio over the edges the load lies beyond; +inf if the load is beyond none; 0 if the
  empty machine already tips over an edge. The paper's own e-projection form (eqs. 12,
  16, 21) is :func:`stability_projection`;
* wheel loads are compressive forces, positive: −F of eqs. (26)–(29); the no-tension
  model lifts the wheel whose linear load is negative and solves the three others from
  the three equilibrium equations (statically determinate).

Units: mm, kg, N, N·mm; angles in radians inside, degrees at the edges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from railspectrum.gravity import STANDARD_GRAVITY
from railspectrum.machine import Cylinder, Machine

G = STANDARD_GRAVITY
I_ = np.array([1.0, 0.0, 0.0])
J_ = np.array([0.0, 1.0, 0.0])
K_ = np.array([0.0, 0.0, 1.0])

LIMIT_NAMES = ("stability", "C3", "C4", "C5", "max-wheel-load")
WHEEL_NAMES = ("O11", "O12", "O13", "O14")
#: (x, z) corners of the wheels, in units of (a1, b1) (model.md).
WHEEL_CORNERS = ((1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0))


# --------------------------------------------------------------------------------------
# Eqs. (6), (7): transformation matrices


def a01() -> np.ndarray:
    """A01 (eq. 6): the undercarriage does not move."""
    return np.eye(3)


def a02(phi2: float) -> np.ndarray:
    """A02 (eq. 6), as printed."""
    c, s = math.cos(phi2), math.sin(phi2)
    return np.array([[c, 0.0, -s],
                     [0.0, 1.0, 0.0],
                     [s, 0.0, c]])


def a0i(phi_i: float, phi2: float) -> np.ndarray:
    """A0i (eq. 7), i = 3…6, as printed."""
    ci, si = math.cos(phi_i), math.sin(phi_i)
    c2, s2 = math.cos(phi2), math.sin(phi2)
    return np.array([[ci * c2, -si * c2, -s2],
                     [si, ci, 0.0],
                     [ci * s2, -si * s2, c2]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of two 3-vectors (numpy's general np.cross is slow for single vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1],
                     a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def _vec2(v: list[float]) -> np.ndarray:
    """A planar member-frame vector (x, y) as the 3-vector (x, y, 0)."""
    return np.array([float(v[0]), float(v[1]), 0.0])


def _wrap_deg(angle: float) -> float:
    """Wrap degrees to (−180, 180]."""
    a = math.fmod(angle, 360.0)
    if a <= -180.0:
        a += 360.0
    elif a > 180.0:
        a -= 360.0
    return a


# --------------------------------------------------------------------------------------
# Cylinder lengths → joint angles (model.md, "Kinematics")


def joint_angle(cyl: Cylinder, length_mm: float) -> float:
    """θi (radians, (−π, π]) for a cylinder length, by intersecting two circles.

    In the preceding member's frame, with the joint O_i at the origin, pin B is fixed at
    b_i and pin A lies on the circle of radius |a_i| about O_i and on the circle of
    radius c about B. Of the two intersections, ``assembly`` picks the one on the
    counter-clockwise (+1) or clockwise (−1) side of the line O_i B. Pin A's direction is
    then θi + α (α the polar angle of a_i in link L_i's frame).
    """
    bx, by = cyl.base_pin_mm
    ax, ay = cyl.rod_pin_mm
    ra = math.hypot(ax, ay)
    rb = math.hypot(bx, by)
    c = float(length_mm)
    ub = np.array([bx, by]) / rb          # unit vector O_i → B
    perp = np.array([-ub[1], ub[0]])       # ub turned +90°
    along = (ra * ra - c * c + rb * rb) / (2.0 * rb)
    h2 = ra * ra - along * along
    if h2 < 0.0:
        raise ValueError("the pins cannot be that far apart")
    a_pos = along * ub + cyl.assembly * math.sqrt(h2) * perp
    direction = math.atan2(a_pos[1], a_pos[0])
    theta = math.degrees(direction - math.atan2(ay, ax))
    return math.radians(_wrap_deg(theta))


# --------------------------------------------------------------------------------------
# Geometry at one configuration (eqs. 5, 8–11, 13)


@dataclass
class Geometry:
    """All points of the chain at one configuration, absolute, mm."""

    slew: float                     # φ2, rad
    theta: tuple[float, float, float]  # θ3, θ4, θ5, rad
    phi: dict[int, float]           # φ2…φ6, rad (eq. 5)
    A: dict[int, np.ndarray]        # A01…A06
    r: dict[int, np.ndarray]        # joint centres r2…r6 (eq. 8)
    rt: dict[int, np.ndarray]       # centres of mass r_t1…r_t5 (eq. 9)
    r_load: np.ndarray              # r_t (eq. 10)
    pin_b: dict[int, np.ndarray]    # r_{i,i-1}, i = 3, 4, 5 (eq. 11)
    pin_a: dict[int, np.ndarray]    # r_{i,i}, i = 3, 4, 5 (eq. 11)
    e: dict[int, np.ndarray] = field(default_factory=dict)  # joint axes e_i, absolute

    @property
    def boom_direction(self) -> np.ndarray:
        """The horizontal unit vector of the boom plane: A02 applied to the platform's x."""
        return self.A[2] @ I_

    @property
    def tip_reach(self) -> float:
        """X6: horizontal distance of the arm tip O6 from the slew axis, signed, mm."""
        return float((self.r[6] - self.r[2]) @ self.boom_direction)

    @property
    def tip_height(self) -> float:
        """Y6: height of the arm tip above the support plane, mm."""
        return float(self.r[6][1])

    def cylinder_length(self, i: int) -> float:
        """Pin-to-pin length of cylinder Ci, mm."""
        return float(np.linalg.norm(self.pin_a[i] - self.pin_b[i]))

    def e_c(self, i: int) -> np.ndarray:
        """e_ci (eq. 13): unit vector from pin B to pin A."""
        d = self.pin_a[i] - self.pin_b[i]
        return d / np.linalg.norm(d)


def geometry_from_angles(machine: Machine, slew_deg: float,
                         theta_rad: tuple[float, float, float]) -> Geometry:
    """The chain's points for slew angle φ2 (degrees) and joint angles θ3…θ5 (radians)."""
    phi2 = math.radians(slew_deg)
    t3, t4, t5 = (float(x) for x in theta_rad)
    phi = {2: phi2, 3: t3, 4: t3 + t4, 5: t3 + t4 + t5, 6: -math.pi / 2}  # eq. (5)
    A = {1: a01(), 2: a02(phi2)}
    for i in (3, 4, 5, 6):
        A[i] = a0i(phi[i], phi2)

    uc, pf = machine.undercarriage, machine.platform
    s_hat = {1: _vec2(uc.slew_joint_mm), 2: _vec2(pf.boom_joint_mm)}
    t_hat = {2: _vec2(pf.com_mm)}
    for k, link in enumerate(machine.links):
        s_hat[k + 3] = np.array([link.length_mm, 0.0, 0.0])
        t_hat[k + 3] = _vec2(link.com_mm)

    # Eq. (8): r_i = Σ_{k=2}^{i} A0,k-1 ŝ_{k-1}.
    r: dict[int, np.ndarray] = {}
    acc = np.zeros(3)
    for i in range(2, 7):
        acc = acc + A[i - 1] @ s_hat[i - 1]
        r[i] = acc.copy()
    # Eq. (9); the undercarriage's centre of mass is given absolute (r1 = 0, A01 = I).
    rt = {1: np.array(uc.com_mm, dtype=float)}
    for i in (2, 3, 4, 5):
        rt[i] = r[i] + A[i] @ t_hat[i]
    # Eq. (10): the load hangs below the arm tip (φ6 = −90°, t̂ along the tool's x).
    r_load = r[6] + A[6] @ np.array([machine.tool.load_offset_mm, 0.0, 0.0])
    # Eq. (11).
    pin_b, pin_a = {}, {}
    for k, cyl in enumerate(machine.cylinders):
        i = k + 3
        pin_b[i] = r[i] + A[i - 1] @ _vec2(cyl.base_pin_mm)
        pin_a[i] = r[i] + A[i] @ _vec2(cyl.rod_pin_mm)
    e = {i: A[i] @ K_ for i in (3, 4, 5)}  # eq. (2): ê_i = (0, 0, 1)
    return Geometry(phi2, (t3, t4, t5), phi, A, r, rt, r_load, pin_b, pin_a, e)


def geometry(machine: Machine, slew_deg: float, strokes_mm: tuple[float, float, float]
             ) -> Geometry:
    """The chain's points for slew angle φ2 (degrees) and cylinder lengths c3, c4, c5."""
    theta = tuple(joint_angle(cyl, c) for cyl, c in zip(machine.cylinders, strokes_mm,
                                                            strict=True))
    return geometry_from_angles(machine, slew_deg, theta)  # type: ignore[arg-type]


# --------------------------------------------------------------------------------------
# Masses


def machine_lumps(machine: Machine, geo: Geometry) -> list[tuple[float, np.ndarray, str]]:
    """(mass kg, point, label) of every mass of eq. (15) except the load m_t.

    Members L1…L5 at their centres of mass; each cylinder's n_ci·m_ci half at each pin.
    """
    out = [(machine.undercarriage.mass_kg, geo.rt[1], "L1"),
           (machine.platform.mass_kg, geo.rt[2], "L2")]
    for k, link in enumerate(machine.links):
        out.append((link.mass_kg, geo.rt[k + 3], f"L{k + 3}"))
    for k, cyl in enumerate(machine.cylinders):
        i = k + 3
        half = cyl.mass_kg * cyl.count / 2.0
        out.append((half, geo.pin_b[i], f"B{i}"))
        out.append((half, geo.pin_a[i], f"A{i}"))
    return out


def machine_mass(machine: Machine) -> float:
    """Σ m_i (i = 1…5) + Σ n_ci·m_ci, kg (eq. 14 without m_t)."""
    total = machine.undercarriage.mass_kg + machine.platform.mass_kg
    total += sum(link.mass_kg for link in machine.links)
    total += sum(cyl.mass_kg * cyl.count for cyl in machine.cylinders)
    return total


def distal_lumps(machine: Machine, geo: Geometry, i: int
                 ) -> list[tuple[float, np.ndarray]]:
    """The masses distal to joint O_i (eqs. 17–19): links L_i…L5, half of C_i at pin A,
    both halves of every cylinder further out."""
    out = []
    for k, link in enumerate(machine.links):
        if k + 3 >= i:
            out.append((link.mass_kg, geo.rt[k + 3]))
    for k, cyl in enumerate(machine.cylinders):
        j = k + 3
        half = cyl.mass_kg * cyl.count / 2.0
        if j >= i:
            out.append((half, geo.pin_a[j]))
        if j > i:
            out.append((half, geo.pin_b[j]))
    return out


# --------------------------------------------------------------------------------------
# Eqs. (14), (15): reduced force and moment


def reduced_force(machine: Machine, mt: float) -> np.ndarray:
    """F_o (eq. 14), N."""
    return -G * (mt + machine_mass(machine)) * J_


def reduced_moment(machine: Machine, geo: Geometry, mt: float) -> np.ndarray:
    """M_o (eq. 15), N·mm."""
    acc = np.zeros(3)
    for m, p, _ in machine_lumps(machine, geo):
        acc = acc + m * cross(p, J_)
    acc = acc + mt * cross(geo.r_load, J_)
    return -G * acc


# --------------------------------------------------------------------------------------
# Stability (eqs. 12, 16, 20, 21)


def _edges(machine: Machine) -> list[tuple[np.ndarray, np.ndarray]]:
    """(outward normal n_k, a point p_k on the edge) of the four support edges."""
    a1, b1 = machine.track.half_gauge_mm, machine.track.half_wheelbase_mm
    return [(I_, a1 * I_), (-I_, -a1 * I_), (K_, b1 * K_), (-K_, -b1 * K_)]


def edge_tipping_moment(mass: float, point: np.ndarray, normal: np.ndarray,
                        on_edge: np.ndarray) -> float:
    """Moment of the weight of ``mass`` at ``point`` about the edge, positive outward, N·mm.

    The edge's axis is ê = j × n (the direction about which tipping outward over the edge
    is a positive rotation); the weight is −g·m·j.
    """
    axis = cross(J_, normal)
    return float(cross(point - on_edge, -G * mass * J_) @ axis)


def stability_edge(machine: Machine, geo: Geometry) -> tuple[float, int]:
    """m_ts in the edge form, kg, and the index of the governing edge (−1 if unlimited)."""
    k_s = machine.safety.stability_factor
    lumps = machine_lumps(machine, geo)
    best, which = math.inf, -1
    tips = False
    for k, (n, p) in enumerate(_edges(machine)):
        restoring = -sum(edge_tipping_moment(m, q, n, p) for m, q, _ in lumps)
        if restoring < 0.0:
            tips = True
        overturning = edge_tipping_moment(1.0, geo.r_load, n, p)
        if overturning > 0.0:
            ratio = restoring / (k_s * overturning)
            if ratio < best:
                best, which = ratio, k
    if tips:
        return 0.0, which
    return best, which


def penetration_point(machine: Machine, slew_rad: float) -> np.ndarray:
    """r_s (eq. 12) with the corrected switch angle arctan(b1/a1), φ2 ∈ [0, π/2]."""
    a1, b1 = machine.track.half_gauge_mm, machine.track.half_wheelbase_mm
    if slew_rad <= math.atan(b1 / a1):
        return a1 * I_ + a1 * math.tan(slew_rad) * K_
    return b1 / math.tan(slew_rad) * I_ + b1 * K_


def stability_projection(machine: Machine, geo: Geometry) -> float:
    """m_ts in the paper's own form (eqs. 16, 21), for φ2 ∈ [0, π/2]: moments about the
    axis e = e3 through S. Returned as computed (negative where the load is on the
    inner side of S, where the paper's form does not apply)."""
    rs = penetration_point(machine, geo.slew)
    e = geo.e[3]
    acc = np.zeros(3)
    for m, p, _ in machine_lumps(machine, geo):
        acc = acc + m * cross(p - rs, J_)
    ms = -G * acc                                                    # eq. (16)
    arm = float(cross(geo.r_load - rs, -J_) @ e)
    return float(-(ms @ e) / (G * machine.safety.stability_factor * arm))  # eq. (21)


# --------------------------------------------------------------------------------------
# Hydraulics (eqs. 17–19, 22–24)


def push_pull(cyl: Cylinder) -> tuple[float, float]:
    """Eq. (24) with the erratum: push and pull force, both positive, N."""
    d1, d2 = cyl.bore_mm, cyl.rod_mm
    p1, p2 = cyl.supply_pressure_mpa, cyl.return_pressure_mpa
    k = math.pi / 4.0 * cyl.efficiency * cyl.count
    push = k * (d1 * d1 * p1 - (d1 * d1 - d2 * d2) * p2)
    pull = k * ((d1 * d1 - d2 * d2) * p1 - d1 * d1 * p2)
    return push, pull


def chain_moment(machine: Machine, geo: Geometry, i: int) -> np.ndarray:
    """M_oi (eqs. 17–19), N·mm."""
    acc = np.zeros(3)
    for m, p in distal_lumps(machine, geo, i):
        acc = acc + m * cross(p - geo.r[i], J_)
    return -G * acc


def lever_arm(geo: Geometry, i: int) -> float:
    """(a_i × e_ci)·e_i, mm: the moment of a unit extending force at pin A (eq. 22,
    corrected order; a_i is the absolute vector O_i → A)."""
    a_vec = geo.pin_a[i] - geo.r[i]
    return float(cross(a_vec, geo.e_c(i)) @ geo.e[i])


def load_moment_per_kg(geo: Geometry, i: int) -> float:
    """g·((r_t − r_i) × −j)·e_i, N·mm per kg at the load point."""
    return float(G * (cross(geo.r_load - geo.r[i], -J_) @ geo.e[i]))


def needed_force(machine: Machine, geo: Geometry, i: int, mass: float) -> float:
    """The cylinder force (push positive) that balances eq. (22) with m at the load, N."""
    k_h = machine.safety.hydraulic_factor
    tau = float(chain_moment(machine, geo, i) @ geo.e[i])
    return -(tau + k_h * mass * load_moment_per_kg(geo, i)) / lever_arm(geo, i)


def hydraulic_limit(machine: Machine, geo: Geometry, i: int) -> float:
    """m_ti (eq. 23, range reading), kg."""
    push, pull = push_pull(machine.cylinders[i - 3])
    f0 = needed_force(machine, geo, i, 0.0)
    if not (-pull <= f0 <= push):
        return 0.0
    per_kg = load_moment_per_kg(geo, i)
    if per_kg == 0.0:
        return math.inf
    slope = -machine.safety.hydraulic_factor * per_kg / lever_arm(geo, i)  # dF/dm
    bound = push if slope > 0 else -pull
    return max((bound - f0) / slope, 0.0)


# --------------------------------------------------------------------------------------
# Eqs. (26)–(29) and the no-tension supports


def wheel_loads_linear(machine: Machine, fo: np.ndarray, mo: np.ndarray) -> np.ndarray:
    """Compressive wheel loads O11…O14, N: −F of eqs. (26)–(29) as printed."""
    a1, b1 = machine.track.half_gauge_mm, machine.track.half_wheelbase_mm
    fj, mi, mk = fo @ J_, mo @ I_, mo @ K_
    f11 = fj / 4 - mi / (4 * b1) + mk / (4 * a1)
    f12 = fj / 4 + mi / (4 * b1) + mk / (4 * a1)
    f13 = fj / 4 - mi / (4 * b1) - mk / (4 * a1)
    f14 = fj / 4 + mi / (4 * b1) - mk / (4 * a1)
    return -np.array([f11, f12, f13, f14])


def wheel_loads_no_tension(machine: Machine, fo: np.ndarray, mo: np.ndarray) -> np.ndarray:
    """Compressive wheel loads with wheels that cannot pull, N.

    If every linear load is ≥ 0 they stand. Otherwise the wheel with the negative load
    lifts, and the other three follow from ΣF = W, Σ f·x = W·e_x, Σ f·z = W·e_z. NaN when
    the resultant lies outside the support rectangle (no static solution); on its edge,
    two wheels carry everything.
    """
    a1, b1 = machine.track.half_gauge_mm, machine.track.half_wheelbase_mm
    lin = wheel_loads_linear(machine, fo, mo)
    if min(lin) >= 0.0:
        return lin
    w = -(fo @ J_)
    ex, ez = -(mo @ K_) / w, (mo @ I_) / w
    # On an edge (the tipping load with k_s = 1) the resultant may sit a rounding error
    # outside: within 1e-9 of a1, b1 it is on the edge; beyond, the machine tips.
    if abs(ex) > a1 * (1 + 1e-9) or abs(ez) > b1 * (1 + 1e-9):
        return np.full(4, math.nan)
    lifted = int(np.argmin(lin))
    rows = [k for k in range(4) if k != lifted]
    mat = np.array([[1.0] * 3,
                    [WHEEL_CORNERS[k][0] * a1 for k in rows],
                    [WHEEL_CORNERS[k][1] * b1 for k in rows]])
    sol = np.linalg.solve(mat, np.array([w, w * ex, w * ez]))
    out = np.zeros(4)
    out[rows] = sol
    return out


# --------------------------------------------------------------------------------------
# One configuration


@dataclass
class Result:
    """The reference's answer at one configuration (units in the names)."""

    geometry: Geometry
    theta_deg: tuple[float, float, float]
    tip_reach_mm: float
    tip_height_mm: float
    load_point_mm: np.ndarray
    mts_kg: float
    mti_kg: tuple[float, float, float]
    mt_kg: float
    limited_by: str
    force_n: np.ndarray
    moment_nmm: np.ndarray
    wheels_linear_n: np.ndarray
    wheels_no_tension_n: np.ndarray

    def wheels_n(self, support: str) -> np.ndarray:
        return self.wheels_linear_n if support == "linear" else self.wheels_no_tension_n


def wheel_limit_mass(largest_load: Any, limit_n: float) -> float:
    """The largest m ≥ 0 up to which ``largest_load(m)`` (the largest wheel load at load
    mass m, N) stays within ``limit_n``: 0 where the empty machine exceeds it; +inf beyond
    1e13 kg. By bisection on the wheel loads themselves (the track's wheel-load limit)."""
    return first_mass_below(lambda m: -float(largest_load(m)), -limit_n)


#: EN 13674-1 profiles (I_x cm⁴, W head cm³, W foot cm³), written out again here.
_PROFILES = {"60E1": (3038.3, 333.6, 375.5), "54E1": (2337.9, 275.5, 311.2),
             "49E1": (1816.0, 240.3, 247.5)}


def rail_quantities(machine: Machine, wheels_n: np.ndarray) -> dict[str, float]:
    """The largest rail stress (MPa), rail-seat load (kN) and ballast pressure (kPa) over
    both rails for four wheel loads (N): Zimmermann's beam on an elastic foundation,
    superposing each rail's two wheels 2·b1 apart, under each wheel (docs/model.md "The
    track"), written out from the textbook formulas."""
    t = machine.track
    if t.rail is not None:
        i_cm4, w_head, w_foot = _PROFILES[t.rail]
        ei = 210_000.0 * i_cm4 * 1e4
    else:
        ei, w_head, w_foot = t.rail_EI_kNm2 * 1e9, t.rail_W_head_cm3, t.rail_W_foot_cm3
    u, a = t.track_modulus_N_mm2, t.sleeper_spacing_mm
    b, l_ = t.sleeper_bearing_mm
    big_l = (4 * ei / u) ** 0.25
    x = 2 * t.half_wheelbase_mm / big_l
    eta = math.exp(-x) * (math.cos(x) + math.sin(x))
    mu = math.exp(-x) * (math.cos(x) - math.sin(x))
    phi = t.dynamic_factor
    out = {"stress": -math.inf, "seat": -math.inf, "ballast": -math.inf}
    for qi, qj in ((0, 1), (1, 0), (2, 3), (3, 2)):
        w = phi * (wheels_n[qi] + eta * wheels_n[qj]) / (2 * u * big_l)
        m = phi * big_l / 4 * (wheels_n[qi] + mu * wheels_n[qj])
        out["stress"] = max(out["stress"], m / (min(w_head, w_foot) * 1e3))
        out["seat"] = max(out["seat"], u * a * w / 1e3)
        out["ballast"] = max(out["ballast"], u * a * w / (b * l_) * 1e3)
    return out


def track_limit_masses(machine: Machine, wheels: Any) -> dict[str, float]:
    """The masses up to which the track's quantities stay within their limits (NaN: no
    limit), by bisection on the rail quantities of ``wheels(m)`` (N)."""
    t = machine.track
    out = {"max-rail-stress": math.nan, "max-rail-seat-load": math.nan,
           "max-ballast-pressure": math.nan}
    for name, key, limit in (("max-rail-stress", "stress", t.max_rail_stress_MPa),
                             ("max-rail-seat-load", "seat", t.max_rail_seat_load_kN),
                             ("max-ballast-pressure", "ballast", t.max_ballast_pressure_kPa)):
        if limit is not None:
            out[name] = first_mass_below(
                lambda m, key=key: -rail_quantities(machine, wheels(m))[key], -limit)
    return out


def evaluate_geometry(machine: Machine, geo: Geometry, support: str = "no-tension") -> Result:
    """Everything at one configuration given its geometry (``support``: the wheel loads the
    track's wheel-load limit is on, where ``track.max_wheel_load_kN`` sets one)."""
    mts, _ = stability_edge(machine, geo)
    mti = tuple(hydraulic_limit(machine, geo, i) for i in (3, 4, 5))
    most = machine.track.max_wheel_load_kN
    limits: tuple[float, ...] = (mts, *mti)
    if most is not None:
        def largest(m: float) -> float:
            fo, mo = reduced_force(machine, m), reduced_moment(machine, geo, m)
            wheels = wheel_loads_linear(machine, fo, mo) if support == "linear" else \
                wheel_loads_no_tension(machine, fo, mo)
            return float(np.max(wheels))
        limits = (*limits, wheel_limit_mass(largest, most * 1e3))
    mt = min(limits)
    limited_by = LIMIT_NAMES[limits.index(mt)]  # ties: the first name
    fo = reduced_force(machine, mt)
    mo = reduced_moment(machine, geo, mt)
    return Result(
        geometry=geo,
        theta_deg=tuple(math.degrees(t) for t in geo.theta),  # type: ignore[arg-type]
        tip_reach_mm=geo.tip_reach,
        tip_height_mm=geo.tip_height,
        load_point_mm=geo.r_load.copy(),
        mts_kg=mts,
        mti_kg=mti,  # type: ignore[arg-type]
        mt_kg=mt,
        limited_by=limited_by,
        force_n=fo,
        moment_nmm=mo,
        wheels_linear_n=wheel_loads_linear(machine, fo, mo),
        wheels_no_tension_n=wheel_loads_no_tension(machine, fo, mo),
    )


def evaluate(machine: Machine, slew_deg: float, strokes_mm: tuple[float, float, float],
             support: str = "no-tension") -> Result:
    """Everything at one configuration (slew angle in degrees, cylinder lengths in mm)."""
    return evaluate_geometry(machine, geometry(machine, slew_deg, strokes_mm), support)


def in_working_field(machine: Machine, geo: Geometry) -> bool:
    """The ``[working_field]`` limits on the arm tip (reach and height), docs/interfaces."""
    wf = machine.working_field
    reach, height = geo.tip_reach, geo.tip_height
    if reach < wf.min_reach_mm:
        return False
    if wf.max_reach_mm is not None and reach > wf.max_reach_mm:
        return False
    if wf.min_height_mm is not None and height < wf.min_height_mm:
        return False
    return not (wf.max_height_mm is not None and height > wf.max_height_mm)


# --------------------------------------------------------------------------------------
# Comparison


def assert_close(actual: object, expected: object, *, scale: float = 0.0, rel: float = 1e-9,
                 what: str = "") -> None:
    """Assert |actual − expected| ≤ rel·max(|expected|, scale), elementwise.

    Infinities must match exactly (same sign), NaN must meet NaN. ``scale`` is the size of
    the quantity (a weight for wheel loads, say), so that a component that happens to be
    near zero is held to the precision of the whole.
    """
    a = np.asarray(actual, dtype=float)
    e = np.asarray(expected, dtype=float)
    assert a.shape == e.shape, f"{what}: shape {a.shape} != {e.shape}"
    nan_a, nan_e = np.isnan(a), np.isnan(e)
    assert np.array_equal(nan_a, nan_e), f"{what}: NaN where expected {e[nan_a ^ nan_e]}, " \
        f"got {a[nan_a ^ nan_e]}"
    inf = np.isinf(e) | np.isinf(a)
    assert np.array_equal(a[inf], e[inf]), f"{what}: {a[inf]} != {e[inf]}"
    ok = ~(nan_e | inf)
    tol = rel * np.maximum(np.abs(e[ok]), scale)
    err = np.abs(a[ok] - e[ok])
    bad = err > tol
    assert not bad.any(), (f"{what}: got {a[ok][bad]}, expected {e[ok][bad]} "
                           f"(error {err[bad]}, tolerance {tol[bad]})")


# --------------------------------------------------------------------------------------
# Duties (issue 8): wheel lift, the oscillating axle, the minimum wheel load, on any track
#
# Written from the physics, not from the package: gravity is a vector g (cant and
# gradient as docs model.md defines them); every weight's moment is m·(r × g); stability
# is the moment of the weights about each edge of the support polygon, whose edges and
# outward normals are built here from its corners; the three-point wheel loads are the
# solution of the 3×3 equilibrium (numpy.linalg.solve); the masses that unload a wheel
# are found by bisection on the wheel load, not from a closed form.


def gravity_of(machine: Machine) -> np.ndarray:
    """g in the machine frame for the machine's cant and gradient, m/s² (model.md)."""
    t = machine.track
    up_x = t.cant_mm / t.cant_base_mm
    up_z = t.gradient_permille / math.hypot(1000.0, t.gradient_permille)
    up_y = math.sqrt(1.0 - up_x * up_x - up_z * up_z)
    return -G * np.array([up_x, up_y, up_z])


def weights(machine: Machine, geo: Geometry, mt: float, g: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray]:
    """F_o = Σ m·g and M_o = Σ m·(r × g) of the machine and ``mt`` at the load point."""
    lumps = [(m, p) for m, p, _ in machine_lumps(machine, geo)] + [(mt, geo.r_load)]
    force = sum(m for m, _ in lumps) * g
    moment = np.zeros(3)
    for m, p in lumps:
        moment = moment + m * cross(p, g)
    return force, moment


def support_corners(machine: Machine, free_axle: str) -> list[np.ndarray]:
    """The corners of the support polygon (y = 0), mm: the four wheels, or with an axle
    free the two wheels of the fixed axle and the free axle's pivot at its centre."""
    a1, b1 = machine.track.half_gauge_mm, machine.track.half_wheelbase_mm
    if free_axle == "none":
        return [np.array([sx * a1, 0.0, sz * b1]) for sx, sz in
                ((1, 1), (1, -1), (-1, -1), (-1, 1))]
    zp = b1 if free_axle == "front" else -b1
    return [np.array([a1, 0.0, -zp]), np.array([-a1, 0.0, -zp]), np.array([0.0, 0.0, zp])]


def polygon_edges(corners: list[np.ndarray]) -> list[tuple[np.ndarray, np.ndarray]]:
    """(outward unit normal, a point) of each side of a convex polygon in the plane y = 0."""
    centre = sum(corners) / len(corners)
    out = []
    for k, p in enumerate(corners):
        q = corners[(k + 1) % len(corners)]
        n = cross(q - p, J_)
        n = n / np.linalg.norm(n)
        if (centre - p) @ n > 0:
            n = -n
        out.append((n, p))
    return out


def tipping_mass(machine: Machine, geo: Geometry, g: np.ndarray, free_axle: str) -> float:
    """m_tip (k = 1): the least load mass whose moment about an edge of the support polygon
    equals the machine's restoring moment; +inf if the load is beyond no edge, 0 if the
    empty machine tips over an edge. Moments about the edge, axis j × n, weights m·g."""
    lumps = [(m, p) for m, p, _ in machine_lumps(machine, geo)]
    best, tips = math.inf, False
    for n, p in polygon_edges(support_corners(machine, free_axle)):
        axis = cross(J_, n)
        restoring = -sum(float(cross(q - p, m * g) @ axis) for m, q in lumps)
        tips = tips or restoring < 0.0
        overturning = float(cross(geo.r_load - p, g) @ axis)
        if overturning > 0.0:
            best = min(best, restoring / overturning)
    return 0.0 if tips else best


def hydraulic_limit_g(machine: Machine, geo: Geometry, i: int, g: np.ndarray,
                      k_h: float) -> float:
    """m_ti (eq. 23, force range) with gravity g and factor k_h, kg."""
    tau = sum(float(cross(p - geo.r[i], m * g) @ geo.e[i])
              for m, p in distal_lumps(machine, geo, i))
    per_kg = float(cross(geo.r_load - geo.r[i], g) @ geo.e[i])
    lam = lever_arm(geo, i)
    push, pull = push_pull(machine.cylinders[i - 3])
    f0 = -tau / lam
    if not (-pull <= f0 <= push):
        return 0.0
    if per_kg == 0.0:
        return math.inf
    slope = -k_h * per_kg / lam
    return max(((push if slope > 0 else -pull) - f0) / slope, 0.0)


def three_point_wheel_loads(machine: Machine, fo: np.ndarray, mo: np.ndarray,
                            free_axle: str) -> np.ndarray:
    """Compressive loads O11…O14 on three points (axle ``free_axle`` free), N: the normal
    forces at the fixed wheels and the pivot from ΣF = W and the moments about the x and
    z axes (numpy.linalg.solve), the pivot's force shared equally by its two wheels."""
    a1, b1 = machine.track.half_gauge_mm, machine.track.half_wheelbase_mm
    w = -(fo @ J_)
    ex, ez = -(mo @ K_) / w, (mo @ I_) / w
    zp = b1 if free_axle == "front" else -b1
    points = [(a1, -zp), (-a1, -zp), (0.0, zp)]          # fixed +x, fixed −x, pivot
    mat = np.array([[1.0, 1.0, 1.0], [x for x, _ in points], [z for _, z in points]])
    f_plus, f_minus, f_pivot = np.linalg.solve(mat, np.array([w, w * ex, w * ez]))
    if free_axle == "front":   # pivot wheels O11, O13; fixed O12 (+x), O14 (−x)
        return np.array([f_pivot / 2, f_plus, f_pivot / 2, f_minus])
    return np.array([f_plus, f_pivot / 2, f_minus, f_pivot / 2])


def first_mass_below(least_load: Any, threshold: float) -> float:
    """Smallest m ≥ 0 with least_load(m) ≤ threshold, by bisection; +inf beyond 1e13 kg.

    ``least_load`` is the least wheel load at load mass m (concave in m: a minimum of
    linear loads), so the masses above the threshold form an interval from 0."""
    if least_load(0.0) <= threshold:
        return 0.0
    hi = 1.0
    while least_load(hi) > threshold:
        hi *= 2.0
        if hi > 1e13:
            return math.inf
    lo = 0.0
    for _ in range(400):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if least_load(mid) > threshold:
            lo = mid
        else:
            hi = mid
    return hi


@dataclass
class DutyResult:
    """The reference's rating of one configuration for one duty."""

    limits_kg: dict[str, float]   # "stability", "wheel-lift", "min-wheel-load", "C3"… (nan: absent)
    mt_kg: float
    limited_by: str
    wheels_n: np.ndarray


def evaluate_duty(machine: Machine, slew_deg: float, strokes_mm: tuple[float, float, float],
                  duty: Any, support: str = "no-tension") -> DutyResult:
    """A duty's limits, rated mass and wheel loads at one configuration (issue 8).

    Locked axle: tipping over the rectangle / k_s; one wheel fully unloaded on the linear
    four-wheel loads / k_1; the minimum wheel load on the linear loads. Free axle: tipping
    over the triangle / k_s and / k_1; the minimum wheel load on the three-point loads.
    Hydraulics with the duty's k_h. The wheel loads at the rated mass: the support model
    (locked) or the three-point loads (free; NaN where the machine tips)."""
    geo = geometry(machine, slew_deg, strokes_mm)
    g = gravity_of(machine)
    free = machine.track.oscillating_axle if duty.axle == "free" else "none"
    tip = tipping_mass(machine, geo, g, free)

    def loads(m: float) -> np.ndarray:
        fo, mo = weights(machine, geo, m, g)
        if free == "none":
            return wheel_loads_linear(machine, fo, mo)
        return three_point_wheel_loads(machine, fo, mo, free)

    limits = {name: math.nan for name in ("stability", "wheel-lift", "min-wheel-load",
                                          "C3", "C4", "C5")}
    limits["stability"] = tip / duty.stability_factor
    if duty.wheel_lift_factor is not None:
        one = tip if free != "none" else first_mass_below(lambda m: float(min(loads(m))), 0.0)
        limits["wheel-lift"] = one / duty.wheel_lift_factor
    if duty.min_wheel_load_kN is not None:
        limits["min-wheel-load"] = first_mass_below(lambda m: float(min(loads(m))),
                                                    duty.min_wheel_load_kN * 1e3)
    for i in (3, 4, 5):
        limits[f"C{i}"] = hydraulic_limit_g(machine, geo, i, g, duty.hydraulic_factor)
    limits["max-wheel-load"] = math.nan
    most = machine.track.max_wheel_load_kN
    if most is not None:
        def largest(m: float) -> float:
            fo, mo = weights(machine, geo, m, g)
            if free != "none":
                return float(np.max(three_point_wheel_loads(machine, fo, mo, free)))
            return float(np.max(wheel_loads_linear(machine, fo, mo) if support == "linear"
                                else wheel_loads_no_tension(machine, fo, mo)))
        limits["max-wheel-load"] = wheel_limit_mass(largest, most * 1e3)

    def track_wheels(m: float) -> np.ndarray:
        fo, mo = weights(machine, geo, m, g)
        if free != "none":
            return three_point_wheel_loads(machine, fo, mo, free)
        return wheel_loads_linear(machine, fo, mo) if support == "linear" else \
            wheel_loads_no_tension(machine, fo, mo)
    limits.update(track_limit_masses(machine, track_wheels))
    present = [(v, k) for k, v in limits.items() if not math.isnan(v)]
    mt = min(v for v, _ in present)
    limited_by = next(k for v, k in present if v == mt)
    fo, mo = weights(machine, geo, mt, g)
    if free == "none":
        wheels = wheel_loads_linear(machine, fo, mo) if support == "linear" else \
            wheel_loads_no_tension(machine, fo, mo)
    else:
        wheels = three_point_wheel_loads(machine, fo, mo, free)
        if min(wheels) < -1e-9 * abs(fo @ J_):
            wheels = np.full(4, math.nan)
        wheels = np.maximum(wheels, 0.0)
    return DutyResult(limits, mt, limited_by, wheels)


# --------------------------------------------------------------------------------------
# Load cases (docs/model.md "Load cases"): external forces at points, one at a time


def _wind_points(machine: Machine, geo: Geometry) -> list[tuple[float, np.ndarray, int]]:
    """(effective area m², wind centre, member 1…5) of every part with a wind area."""
    uc, pf = machine.undercarriage, machine.platform
    out = [(uc.wind_area_m2, np.array(uc.wind_centre_mm if uc.wind_centre_mm is not None
                                      else uc.com_mm, dtype=float), 1),
           (pf.wind_area_m2, geo.r[2] + geo.A[2] @ _vec2(
               pf.wind_centre_mm if pf.wind_centre_mm is not None else pf.com_mm), 2)]
    for k, link in enumerate(machine.links):
        centre = link.wind_centre_mm if link.wind_centre_mm is not None else link.com_mm
        out.append((link.wind_area_m2, geo.r[k + 3] + geo.A[k + 3] @ _vec2(centre), k + 3))
    return out


def load_case_point_forces(machine: Machine, geo: Geometry, load_kg: float,
                           gravity: np.ndarray, *, hoist: float = 1.0, wind_pa: float = 0.0,
                           wind_dir: np.ndarray | None = None, omega: float = 0.0,
                           alpha: float = 0.0, decel: float = 0.0
                           ) -> list[tuple[np.ndarray, np.ndarray, int]]:
    """Every force of a load case as (force N, point mm, member: 1 undercarriage, 2
    platform, 3…5 the links and their cylinders' halves, 6 the load).

    Gravity with braking (a·k added, the sense in ``decel``'s sign) on every mass; the
    centrifugal m·ω²·ρ and the tangential m·α·(ρ × j) (ρ the distance vector from the slew
    axis normal to it, in m; the sense in ``alpha``'s sign) on the slewing masses and the
    load; the wind q·A·d on each wind area and q·a·m·d on the load; φ_h on the load's
    weight. Written from the physics, point by point.
    """
    g = np.asarray(gravity, dtype=float) + decel * K_
    axis = geo.r[2]
    d = np.zeros(3) if wind_dir is None else np.asarray(wind_dir, dtype=float)

    def inertia(m: float, p: np.ndarray) -> np.ndarray:
        rho = p - axis
        rho = rho - (rho @ J_) * J_
        return m * (omega ** 2 * rho + alpha * cross(rho, J_)) / 1000.0

    members = {"L1": 1, "L2": 2, "L3": 3, "L4": 4, "L5": 5, "B3": 2, "A3": 3, "B4": 3,
               "A4": 4, "B5": 4, "A5": 5}
    out = []
    for m, p, label in machine_lumps(machine, geo):
        f = m * g + (inertia(m, p) if label != "L1" else 0.0)
        out.append((f, p, members[label]))
    for area, p, member in _wind_points(machine, geo):
        out.append((wind_pa * area * d, p, member))
    a_load = machine.wind.load_area_m2_per_t / 1000.0
    f_load = load_kg * (hoist * np.asarray(gravity, dtype=float) + decel * K_) \
        + inertia(load_kg, geo.r_load) + wind_pa * a_load * load_kg * d
    out.append((f_load, geo.r_load, 6))
    return out


def resultant(forces: list[tuple[np.ndarray, np.ndarray, int]]) -> tuple[np.ndarray, np.ndarray]:
    """Σ F and Σ r × F about the origin, N and N·mm."""
    f = sum((x for x, _, _ in forces), start=np.zeros(3))
    m = sum((cross(p, x) for x, p, _ in forces), start=np.zeros(3))
    return f, m


def joint_moment(forces: list[tuple[np.ndarray, np.ndarray, int]], geo: Geometry, i: int,
                 load_factor: float = 1.0) -> float:
    """The moment about joint axis e_i of the forces distal to O_i, N·mm; the load's
    (member 6) times ``load_factor`` (k_h)."""
    acc = 0.0
    for f, p, member in forces:
        if member >= i:
            k = load_factor if member == 6 else 1.0
            acc += k * float(cross(p - geo.r[i], f) @ geo.e[i])
    return acc
