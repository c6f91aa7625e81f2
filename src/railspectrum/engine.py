"""The engine: allowable load and wheel loads for many (slew angle, position) pairs at once.

:class:`Engine` holds the part of the model that does not depend on the slew angle — the
arm poses (:mod:`railspectrum.kinematics`), the first moments of the slewing masses, the
joint statics and, on level track, the hydraulic limits (:mod:`railspectrum.hydraulics`) —
computed once for a set of positions. :meth:`Engine.evaluate` then runs the slew-dependent
part vectorised over a block of slew angles × positions:

1. the stability limit m_ts about each edge of the support rectangle (eqs. 20, 21,
   :mod:`railspectrum.stability`), written here in a form whose per-configuration cost is
   two multiply–adds per edge (see :meth:`Engine.evaluate`);
2. m_t = min(m_ts, m_t3, m_t4, m_t5) (eq. 25) and which limit governs;
3. F_o and M_o with m_t at the load point (eqs. 14, 15);
4. the wheel loads (eqs. 26–29, :mod:`railspectrum.support`).

:func:`evaluate_point` is the same engine at one configuration, with a labelled result.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from railspectrum.field import field_mask
from railspectrum.gravity import gravity_vector
from railspectrum.hydraulics import JointStatics, joint_statics
from railspectrum.kinematics import ArmPose, arm_pose, lump_masses
from railspectrum.machine import CYLINDER_NAMES, Machine
from railspectrum.stability import edge_vectors
from railspectrum.support import WHEELS, SupportModel, wheel_loads

__all__ = ["LIMITS", "Block", "Engine", "PointResult", "evaluate_point", "machine_gravity"]

FloatArray = NDArray[np.float64]

#: Configurations evaluated at once inside :meth:`Engine.evaluate` (sized for the cache).
CHUNK_CONFIGURATIONS = 32_768

#: Names of the limits of eq. (25), in the order of ``Block.limited_by`` codes.
LIMITS = ("stability", *CYLINDER_NAMES)


@dataclass(frozen=True)
class Block:
    """Results for S slew angles × P positions. Arrays are ``(S, P)`` unless stated.

    Attributes
    ----------
    slew_deg
        φ2, shape ``(S,)``.
    mts_kg
        Stability limit m_ts (eq. 21), kg; +inf where the load point is inside the
        support rectangle (no limit).
    mti_kg
        Hydraulic limits m_t3, m_t4, m_t5 (eq. 23), kg, shape ``(3, S, P)``.
    mt_kg
        Allowable total mass at the load point m_t (eq. 25), tool included, kg.
    limited_by
        Index into :data:`LIMITS` of the governing limit (ties go to the earlier name).
    moment_nmm
        M_o (eq. 15), N·mm, shape ``(3, S, P)``.
    wheel_n
        Compressive wheel loads of O11…O14, N, shape ``(4, S, P)``; NaN where no static
        solution exists (the machine tips).
    machine_mass_kg
        Mass of the machine without the load, kg.
    gravity
        Gravity in the machine frame, m/s².
    load_kg
        The total mass at the load point that F_o, M_o and the wheel loads are evaluated
        with: m_t itself (the paper's allowable-load mode) or a given mass (tool plus a
        real payload), kg.
    """

    slew_deg: FloatArray
    mts_kg: FloatArray
    mti_kg: FloatArray
    mt_kg: FloatArray
    limited_by: NDArray[np.int8]
    moment_nmm: FloatArray
    wheel_n: FloatArray
    machine_mass_kg: float
    gravity: FloatArray
    load_kg: FloatArray

    @property
    def force_n(self) -> FloatArray:
        """F_o = (m + load)·g (eq. 14), N, shape ``(3, S, P)``."""
        total = self.machine_mass_kg + self.load_kg
        return np.stack([total * self.gravity[0], total * self.gravity[1],
                         total * self.gravity[2]])

    @property
    def permitted(self) -> NDArray[np.bool_]:
        """True where the load is at most the allowable mass m_t (always, at m_t itself)."""
        out: NDArray[np.bool_] = self.load_kg <= self.mt_kg * (1.0 + 1e-12)
        return out


class Engine:
    """The slew-independent part of the model for a set of positions.

    Parameters
    ----------
    machine
        The machine.
    pose
        Arm poses at P positions (:func:`railspectrum.kinematics.arm_pose`).
    gravity
        Gravity in the machine frame, m/s²; default: from the machine's ``[track]`` cant
        and gradient (:func:`railspectrum.gravity.gravity_vector`; level: (0, −g, 0)).
    support
        Support model for the wheel loads: ``"no-tension"`` or ``"linear"``.
    """

    def __init__(
        self,
        machine: Machine,
        pose: ArmPose,
        gravity: ArrayLike | None = None,
        support: SupportModel = "no-tension",
    ) -> None:
        self.machine = machine
        self.pose = pose
        self.support: SupportModel = support
        self.gravity = machine_gravity(machine) if gravity is None else \
            np.asarray(gravity, dtype=float)
        g = self.gravity
        self.a1 = machine.track.half_gauge_mm
        self.b1 = machine.track.half_wheelbase_mm
        self.k_s = machine.safety.stability_factor
        self.axis_x = machine.undercarriage.slew_joint_mm[0]

        masses = lump_masses(machine)
        self.slewing_mass = sum(masses.values())
        self.mass = machine.undercarriage.mass_kg + self.slewing_mass
        # First moments of the slewing masses in the boom plane, kg·mm (eqs. 9, 11, 15).
        self.U: FloatArray = sum((m * pose.u[p] for p, m in masses.items()),
                                 start=np.zeros(pose.size))
        self.V: FloatArray = sum((m * pose.v[p] for p, m in masses.items()),
                                 start=np.zeros(pose.size))
        m1 = machine.undercarriage.mass_kg
        t1 = np.asarray(machine.undercarriage.com_mm, dtype=float)
        # Slew-independent part of the machine's first moment Σ m·r (kg·mm):
        # G = G0 + (U·cos φ2, V, U·sin φ2).
        self.G0 = m1 * t1 + np.array([self.slewing_mass * self.axis_x, 0.0, 0.0])
        self.ut = pose.u["load"]
        self.vt = pose.v["load"]

        # Stability (eq. 20) about edge k, with w_k = g × ê_k and c_k = p_k·w_k:
        #   restoring_k   = M·c_k − w_k·G      = beta_k  − alpha_k(φ2)·U
        #   overturning_k = w_k·r_t − c_k      = gamma_k + alpha_k(φ2)·u_t
        # with alpha_k(φ2) = w_kx·cos φ2 + w_kz·sin φ2.
        w, c = edge_vectors(self.a1, self.b1, g)
        assert np.allclose(w[1], -w[0]) and np.allclose(w[3], -w[2])  # see _kernel
        self._w = w
        self._beta = (self.mass * c - w @ self.G0)[:, None] - w[:, 1:2] * self.V[None, :]
        self._gamma = (w[:, 0] * self.axis_x - c)[:, None] + w[:, 1:2] * self.vt[None, :]

        self.statics: JointStatics = joint_statics(machine, pose)
        # In-plane gravity: g_u = g·(cos φ2, 0, sin φ2), g_v = g·j. Level track: g_u = 0,
        # so the hydraulic limits do not depend on φ2 and are computed once here.
        self._level = bool(g[0] == 0.0 and g[2] == 0.0)
        self._mti_level = self.statics.limits(0.0, g[1]) if self._level else None

    @property
    def size(self) -> int:
        """Number of positions P."""
        return self.pose.size

    def hydraulic_limits(self, slew_rad: FloatArray) -> FloatArray:
        """m_t3…m_t5, kg, shape ``(3, S, P)``."""
        if self._mti_level is not None:
            return np.broadcast_to(self._mti_level[:, None, :],
                                   (3, slew_rad.size, self.size))
        g = self.gravity
        g_u = (g[0] * np.cos(slew_rad) + g[2] * np.sin(slew_rad))[:, None, None]
        lim = self.statics.limits(g_u, g[1])  # (S, 3, P)
        return np.moveaxis(lim, 1, 0)

    def evaluate(self, slew_deg: ArrayLike, load_kg: float | None = None) -> Block:
        """Evaluate every position at each slew angle of ``slew_deg`` (degrees).

        Parameters
        ----------
        slew_deg
            Slew angles φ2, degrees.
        load_kg
            ``None`` (default): F_o, M_o and the wheel loads at the allowable mass m_t, as
            the paper does. A number: at that total mass at the load point (the tool's mass
            plus a real payload), kg; ``Block.permitted`` then says where it is allowed.

        The work is done in chunks of positions small enough for the processor's cache
        (about :data:`CHUNK_CONFIGURATIONS` configurations at a time), in place.
        """
        if load_kg is not None and not (math.isfinite(load_kg) and load_kg >= 0):
            raise ValueError(f"load mass must be a finite number ≥ 0 kg, got {load_kg}")
        slew = np.atleast_1d(np.asarray(slew_deg, dtype=float))
        rad = np.radians(slew)
        n_s, n_p = slew.size, self.size
        mti = self.hydraulic_limits(rad)
        if self._mti_level is not None:
            hyd_min = np.broadcast_to(np.min(self._mti_level, axis=0), (n_s, n_p))
            hyd_code = np.broadcast_to(np.argmin(self._mti_level, axis=0).astype(np.int8) + 1,
                                       (n_s, n_p))
        else:
            hyd_min = np.min(mti, axis=0)
            hyd_code = (np.argmin(mti, axis=0) + 1).astype(np.int8)
        mt_kg = np.empty((n_s, n_p))
        out = Block(
            slew_deg=slew,
            mts_kg=np.empty((n_s, n_p)),
            mti_kg=mti,
            mt_kg=mt_kg,
            limited_by=np.empty((n_s, n_p), dtype=np.int8),
            moment_nmm=np.empty((3, n_s, n_p)),
            wheel_n=np.empty((4, n_s, n_p)),
            machine_mass_kg=self.mass,
            gravity=self.gravity,
            load_kg=mt_kg if load_kg is None else np.full((n_s, n_p), float(load_kg)),
        )
        step = max(1, CHUNK_CONFIGURATIONS // max(n_s, 1))
        cos = np.cos(rad)[:, None]
        sin = np.sin(rad)[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            for p0 in range(0, n_p, step):
                self._kernel(out, slice(p0, min(p0 + step, n_p)), cos, sin, hyd_min, hyd_code)
        return out

    def _kernel(self, out: Block, sl: slice, cos: FloatArray, sin: FloatArray,
                hyd_min: FloatArray, hyd_code: NDArray[np.int8]) -> None:
        """Evaluate positions ``sl`` at every slew angle of ``out``, writing into ``out``."""
        g = self.gravity
        w = self._w
        U, ut, vt = self.U[sl], self.ut[sl], self.vt[sl]
        shape = (cos.shape[0], U.size)
        restoring = np.empty(shape)
        overturning = np.empty(shape)
        ratio = np.empty(shape)
        least_restoring = np.full(shape, np.inf)
        mts = out.mts_kg[:, sl]
        mts.fill(np.inf)

        # 1. Stability limit m_ts (eqs. 20, 21), edge form (see __init__):
        #    restoring_k = beta_k − alpha_k·U, overturning_k = gamma_k + alpha_k·u_t.
        # Opposite edges (x+ and x−, z+ and z−) have w_k of opposite sign, so they share
        # alpha·U and alpha·u_t.
        alpha_u = np.empty(shape)
        alpha_ut = np.empty(shape)
        for first in (0, 2):
            alpha = w[first, 0] * cos + w[first, 2] * sin
            np.multiply(alpha, U, out=alpha_u)
            np.multiply(alpha, ut, out=alpha_ut)
            for k, sign in ((first, 1.0), (first + 1, -1.0)):
                if sign > 0:
                    np.subtract(self._beta[k, sl], alpha_u, out=restoring)
                    np.add(self._gamma[k, sl], alpha_ut, out=overturning)
                else:
                    np.add(self._beta[k, sl], alpha_u, out=restoring)
                    np.subtract(self._gamma[k, sl], alpha_ut, out=overturning)
                np.minimum(least_restoring, restoring, out=least_restoring)
                np.divide(restoring, overturning, out=ratio)
                np.copyto(ratio, np.inf, where=overturning <= 0)
                np.minimum(mts, ratio, out=mts)
        mts /= self.k_s
        mts[least_restoring < 0] = 0.0  # the empty machine tips

        # 2. Eq. (25): m_t = min(m_ts, m_t3, m_t4, m_t5); ties go to stability.
        hmin = hyd_min[:, sl]
        mt = out.mt_kg[:, sl]
        np.minimum(mts, hmin, out=mt)
        out.limited_by[:, sl] = np.where(mts <= hmin, np.int8(0), hyd_code[:, sl])

        # 3. Eqs. (14), (15) with m_t (or the given load) at the load point:
        #    H = Σ m·r (kg·mm), M_o = H × g.
        mt = out.load_kg[:, sl]
        hx = np.multiply(U, cos)
        hx += self.G0[0]
        tmp = np.multiply(ut, cos)
        tmp += self.axis_x
        tmp *= mt
        hx += tmp
        hy = np.multiply(mt, vt)
        hy += self.G0[1] + self.V[sl]
        hz = np.multiply(U, sin)
        hz += self.G0[2]
        np.multiply(ut, sin, out=tmp)
        tmp *= mt
        hz += tmp
        mx, my, mz = out.moment_nmm[0, :, sl], out.moment_nmm[1, :, sl], out.moment_nmm[2, :, sl]
        _cross_into(mx, hy, g[2], hz, g[1])
        _cross_into(my, hz, g[0], hx, g[2])
        _cross_into(mz, hx, g[1], hy, g[0])

        # 4. Wheel loads from W = −F_o·j and the resultant point (e_x, e_z) = (−M_oz, M_ox)/W.
        normal = np.add(mt, self.mass)
        normal *= -g[1]
        ex = np.divide(mz, normal)
        ex *= -1.0
        ez = np.divide(mx, normal)
        wheel_loads(normal, ex, ez, self.a1, self.b1, self.support, out=out.wheel_n[:, :, sl])


def machine_gravity(machine: Machine) -> FloatArray:
    """Gravity in the machine frame for the machine's ``[track]`` cant and gradient, m/s²."""
    t = machine.track
    return gravity_vector(t.cant_mm, t.gradient_permille, t.cant_base_mm)


def _cross_into(out: FloatArray, a: FloatArray, ga: float, b: FloatArray, gb: float) -> None:
    """out = a·ga − b·gb, skipping terms whose gravity component is zero."""
    if ga == 0.0 and gb == 0.0:
        out.fill(0.0)
    elif gb == 0.0:
        np.multiply(a, ga, out=out)
    elif ga == 0.0:
        np.multiply(b, -gb, out=out)
    else:
        np.multiply(a, ga, out=out)
        out -= b * gb


# --------------------------------------------------------------------------------------
# One configuration


def _finite_or_none(x: float) -> float | None:
    return None if not math.isfinite(x) else float(x)


@dataclass(frozen=True)
class PointResult:
    """Everything the model says about one configuration (slew angle, three strokes).

    Units are in the names. Masses are total masses at the load point (tool included)
    unless named payload. ``mts_kg`` is ``None`` where stability sets no limit. F_o, M_o,
    the wheel loads and the track forces are evaluated with ``load_kg`` at the load point:
    the allowable mass m_t, or the tool plus the payload asked for.
    """

    machine: str
    slew_deg: float
    strokes_mm: tuple[float, float, float]
    joint_angles_deg: tuple[float, float, float]
    tip_reach_mm: float
    tip_height_mm: float
    load_point_mm: tuple[float, float, float]
    in_working_field: bool
    mts_kg: float | None
    mti_kg: dict[str, float | None]
    mt_kg: float
    limited_by: str
    payload_kg: float
    load_kg: float
    given_payload_kg: float | None
    permitted: bool
    reduced_force_kn: tuple[float, float, float]
    reduced_moment_knm: tuple[float, float, float]
    resultant_mm: tuple[float, float]
    wheel_loads_kn: dict[str, float]
    support_model: str
    cant_mm: float
    gradient_permille: float

    @property
    def track_force_kn(self) -> tuple[float, float]:
        """Force of the machine on the track in the track's plane, (across, along), kN.

        The components of F_o in the support plane: zero on level track; on cant or a
        gradient the flanges and brakes carry it.
        """
        return self.reduced_force_kn[0], self.reduced_force_kn[2]

    def to_json_dict(self) -> dict[str, Any]:
        """The ``point --json`` document of docs/interfaces.md (plus compatible extras)."""
        allowable: dict[str, float | None] = {"stability": self.mts_kg}
        allowable.update(self.mti_kg)
        allowable["total"] = self.mt_kg
        doc: dict[str, Any] = {
            "machine": self.machine,
            "slew_deg": self.slew_deg,
            "strokes_mm": list(self.strokes_mm),
            "joint_angles_deg": list(self.joint_angles_deg),
            "tip_mm": {"reach": self.tip_reach_mm, "height": self.tip_height_mm},
            "load_point_mm": list(self.load_point_mm),
            "in_working_field": self.in_working_field,
            "allowable_mass_kg": allowable,
            "limited_by": self.limited_by,
            "payload_kg": self.payload_kg,
            "reduced_force_kN": list(self.reduced_force_kn),
            "reduced_moment_kNm": list(self.reduced_moment_knm),
            "resultant_mm": {"x": self.resultant_mm[0], "z": self.resultant_mm[1]},
            "wheel_loads_kN": {k: _finite_or_none(v) for k, v in self.wheel_loads_kn.items()},
            "support_model": self.support_model,
            "track": {"cant_mm": self.cant_mm, "gradient_permille": self.gradient_permille},
            "track_force_kN": {"across": self.track_force_kn[0],
                               "along": self.track_force_kn[1]},
            "twist_moment_kNm": self.reduced_moment_knm[1],
        }
        if self.given_payload_kg is not None:
            doc["load"] = {"payload_kg": self.given_payload_kg, "total_kg": self.load_kg,
                           "permitted": self.permitted,
                           "forbidden_by": None if self.permitted else self.limited_by}
        return doc


def evaluate_point(
    machine: Machine,
    slew_deg: float,
    strokes_mm: ArrayLike,
    support: SupportModel = "no-tension",
    gravity: ArrayLike | None = None,
    payload_kg: float | None = None,
) -> PointResult:
    """Evaluate one configuration.

    Parameters
    ----------
    machine
        The machine (:func:`railspectrum.load_machine`).
    slew_deg
        Slew angle φ2, degrees from OX (across the track) toward OZ (along it).
    strokes_mm
        Cylinder lengths (c3, c4, c5), mm, each within its cylinder's range.
    support
        ``"no-tension"`` (default) or ``"linear"``.
    gravity
        Gravity in the machine frame, m/s² (default: the machine's cant and gradient).
    payload_kg
        ``None``: loads at the allowable mass m_t (the paper). A number: loads with the
        tool plus this payload, kg, and whether it is permitted there.

    Raises
    ------
    ValueError
        If a stroke lies outside its cylinder's range, or the payload is negative.
    """
    c = np.asarray(strokes_mm, dtype=float).reshape(3)
    for k, cyl in enumerate(machine.cylinders):
        if not (cyl.length_min_mm <= c[k] <= cyl.length_max_mm):
            raise ValueError(
                f"stroke of {CYLINDER_NAMES[k]} ({c[k]:g} mm) is outside its range "
                f"{cyl.length_min_mm:g}…{cyl.length_max_mm:g} mm"
            )
    if payload_kg is not None and not (math.isfinite(payload_kg) and payload_kg >= 0):
        raise ValueError(f"payload must be a finite number ≥ 0 kg, got {payload_kg:g}")
    pose = arm_pose(machine, c[:, None])
    engine = Engine(machine, pose, gravity, support)
    load = None if payload_kg is None else machine.tool.mass_kg + payload_kg
    b = engine.evaluate([slew_deg], load_kg=load)
    rad = math.radians(slew_deg)
    ut, vt = float(pose.u["load"][0]), float(pose.v["load"][0])
    mt = float(b.mt_kg[0, 0])
    force = b.force_n[:, 0, 0]
    moment = b.moment_nmm[:, 0, 0]
    normal = -force[1]
    return PointResult(
        machine=machine.name,
        slew_deg=float(slew_deg),
        strokes_mm=(float(c[0]), float(c[1]), float(c[2])),
        joint_angles_deg=_triple(np.degrees(pose.theta_rad[:, 0])),
        tip_reach_mm=float(pose.u["O6"][0]),
        tip_height_mm=float(pose.v["O6"][0]),
        load_point_mm=(engine.axis_x + ut * math.cos(rad), vt, ut * math.sin(rad)),
        in_working_field=bool(field_mask(machine, pose)[0]),
        mts_kg=_finite_or_none(float(b.mts_kg[0, 0])),
        mti_kg={name: _finite_or_none(float(b.mti_kg[k, 0, 0]))
                for k, name in enumerate(CYLINDER_NAMES)},
        mt_kg=mt,
        limited_by=LIMITS[int(b.limited_by[0, 0])],
        payload_kg=mt - machine.tool.mass_kg,
        load_kg=float(b.load_kg[0, 0]),
        given_payload_kg=payload_kg,
        permitted=bool(b.permitted[0, 0]),
        reduced_force_kn=_triple(force / 1e3),
        reduced_moment_knm=_triple(moment / 1e6),
        resultant_mm=(float(-moment[2] / normal), float(moment[0] / normal)),
        wheel_loads_kn={name: float(b.wheel_n[k, 0, 0]) / 1e3 for k, name in enumerate(WHEELS)},
        support_model=support,
        cant_mm=machine.track.cant_mm,
        gradient_permille=machine.track.gradient_permille,
    )


def _triple(a: NDArray[np.float64]) -> tuple[float, float, float]:
    return float(a[0]), float(a[1]), float(a[2])
