"""The engine: allowable load and wheel loads for many (slew angle, position) pairs at once.

docs/model.md, section "The sweep"; the equations are those of "Stability (eqs. 12, 16,
20, 21)", "Hydraulics (eqs. 17–19, 22–24)" and "Reduced force and moment, wheel loads
(eqs. 14, 15, 26–29)", with gravity as in "Tilted gravity: cant and gradient".

:class:`Engine` holds the part of the model that does not depend on the slew angle — the
arm poses (:mod:`railspectrum.kinematics`), the first moments of the slewing masses, the
slew-independent coefficients of the edge stability (:func:`railspectrum.stability.
edge_stability`), the joint statics and, on level track, the hydraulic limits
(:mod:`railspectrum.hydraulics`) — computed once for a set of positions.
:meth:`Engine.evaluate` then runs the slew-dependent part vectorised over a block of slew
angles × positions, calling the model's functions with preallocated ``out=`` arrays:

1. the stability limit m_ts (eqs. 20, 21): :meth:`railspectrum.stability.EdgeStability.
   limit_into` — over the support rectangle, or with the duty's axle free over the triangle
   of the three-point support;
1b. the duty's further limits, only when it has them: the wheel-lift limit (m_1/k_1
   with the axle locked, :func:`railspectrum.support.wheel_load_mass` of
   :func:`railspectrum.support.wheel_load_coefficients`; the triangle's tipping load over k_1
   with it free) and the minimum-wheel-load mass;
2. m_t = min(m_ts, [wheel lift], [minimum wheel load], m_t3, m_t4, m_t5) (eq. 25 for the
   paper's duty) and which limit governs (here, :data:`LIMITS`);
3. the first moment H = Σ m·r of machine and load (here: the slew split of eq. 15's sum),
   M_o = H × g (:func:`railspectrum.support.reduced_moment`) and W = −F_o·j
   (:func:`railspectrum.support.normal_load`, eq. 14);
4. the resultant point and the wheel loads (eqs. 26–29):
   :func:`railspectrum.support.moment_wheel_loads` (:func:`railspectrum.support.wheel_loads` at
   :func:`railspectrum.support.resultant_xz`)
   (axle locked) or :func:`railspectrum.support.three_point_loads` (axle free).

The duty (:class:`railspectrum.machine.Duty`, docs/model.md "Duties: wheel lift, the
oscillating axle (beyond the paper)") sets k_s, k_h, the axle state and the further limits;
the default duty of a machine without ``[[duties]]``, ``paper``, runs exactly the paper's
steps, bit for bit and at the same speed.

The engine works none of these equations out itself: there is one implementation of each.
:func:`evaluate_point` is the same engine at one configuration, with a labelled result.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from railspectrum.errors import InputError
from railspectrum.field import field_mask, slew_mask
from railspectrum.gravity import gravity_vector
from railspectrum.hydraulics import JointStatics, boom_plane_gravity, joint_statics
from railspectrum.inputfile import real_argument, shown
from railspectrum.kinematics import ArmPose, arm_pose, lump_masses, to_absolute
from railspectrum.loadcase import (
    LOAD_CASE_KEYS,
    LoadCase,
    fixed_mass,
    horizontal_basis,
    largest_mass,
    machine_loads,
)
from railspectrum.machine import CYLINDER_NAMES, Duty, Machine, require_machine
from railspectrum.stability import EdgeStability, edge_stability, support_edges
from railspectrum.support import (
    WHEEL_SIGNS,
    WHEELS,
    FreeAxle,
    SupportModel,
    check_support_model,
    moment_wheel_loads,
    normal_load,
    reduced_force,
    reduced_moment,
    resultant_point,
    resultant_xz,
    three_point_loads,
    wheel_load_coefficients,
    wheel_load_mass,
)
from railspectrum.track import TrackStructure, rail_response

__all__ = ["LIMITS", "Block", "Engine", "PointResult", "evaluate_point", "machine_gravity"]

FloatArray = NDArray[np.float64]

#: Configurations evaluated at once inside :meth:`Engine.evaluate`. Measured (
#: benchmarks/sweep.py, 2 threads): at 32,768 the two threads gain nothing over one (each
#: waits for Python's global lock between its many short numpy passes, 19 M/s); at 98,304
#: they reach 24 M/s on the paper's, a middle and the fine sweep, with about 10 MB more
#: peak memory; larger chunks fall out of the cache (at 524,288: 11 M/s).
CHUNK_CONFIGURATIONS = 98_304


def _chunks(n_s: int, n_p: int) -> list[tuple[slice, slice]]:
    """(slew rows, positions) of the chunks of an ``(n_s, n_p)`` block.

    Each chunk is contiguous in the block's arrays: whole rows where a row has at most
    :data:`CHUNK_CONFIGURATIONS` positions, else equal parts of one row.
    """
    if n_s == 0 or n_p == 0:
        return []
    if n_p <= CHUNK_CONFIGURATIONS:
        step = CHUNK_CONFIGURATIONS // n_p
        return [(slice(s0, min(s0 + step, n_s)), slice(None)) for s0 in range(0, n_s, step)]
    parts = -(-n_p // CHUNK_CONFIGURATIONS)
    bounds = [n_p * k // parts for k in range(parts + 1)]
    return [(slice(s0, s0 + 1), slice(bounds[k], bounds[k + 1]))
            for s0 in range(n_s) for k in range(parts)]


def _run_chunks(run: Callable[[Any], None], chunks: Sequence[Any]) -> None:
    """``run`` each chunk: by :data:`THREADS` threads where there are several chunks (each
    writes its own slice of the results, so the bytes do not depend on it), else here.

    The threads live only for this call: nothing is left running when the caller forks
    (the figures' worker processes). An error or an interrupt drops the chunks not started.
    """
    if THREADS > 1 and len(chunks) > 1:
        pool = ThreadPoolExecutor(THREADS, thread_name_prefix="railspectrum-engine")
        try:
            for _ in pool.map(run, chunks):
                pass
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise
        pool.shutdown(wait=True)
    else:
        for chunk in chunks:
            run(chunk)


def _usable_cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on every platform
        return os.cpu_count() or 1


#: Threads that evaluate chunks at once in :meth:`Engine.evaluate` (numpy releases the GIL
#: inside its loops; each chunk writes its own slice, so the bytes do not depend on it).
THREADS = min(2, _usable_cores())

#: Names of the limits of a duty's rated mass (eq. 25 and the duties), in the order of
#: ``Block.limited_by`` codes: tipping (two wheels unloaded), one wheel unloaded, the
#: minimum wheel load, the three cylinders, and the track's wheel-load limit
#: (``track.max_wheel_load_kN``, ``--max-wheel-load``: no wheel above it). Ties go to the
#: earlier name.
LIMITS = ("stability", "wheel-lift", "min-wheel-load", *CYLINDER_NAMES, "max-wheel-load",
          "max-rail-stress", "max-rail-seat-load", "max-ballast-pressure")
#: Code of the wheel-load limit in :data:`LIMITS`.
MAX_WHEEL_LOAD = LIMITS.index("max-wheel-load")
#: The track structure's limits (docs/model.md "The track"): the rail's bending stress,
#: the rail-seat load and the ballast pressure (``track.max_rail_stress_MPa``, …), in the
#: order of :data:`LIMITS`.
TRACK_LIMITS = LIMITS[MAX_WHEEL_LOAD + 1:]
#: The limits of a machine without a track structure: the outputs name only these.
BASE_LIMITS = LIMITS[:MAX_WHEEL_LOAD + 1]
#: The wheel on the same rail as each of O11…O14 (O11 with O12 on the +x rail, O13 with
#: O14 on the −x rail).
RAIL_PARTNER = (1, 0, 3, 2)
#: Bisection steps of the wheel-load limit where a wheel has lifted (no-tension support):
#: the mass is then found to 2⁻⁶⁰ of its bracket, some 1e-18 relative.
_MAX_WHEEL_STEPS = 60
#: The upper end of that bisection where the linear loads never reach the limit, kg.
MAX_WHEEL_BRACKET_KG = 1e13
#: Code of C3 in :data:`LIMITS` (C4, C5 follow).
_C3 = LIMITS.index("C3")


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
        Allowable total mass at the load point m_t (eq. 25; the duty's rated mass), tool
        included, kg.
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
    duty
        The duty the masses are rated for (:class:`railspectrum.machine.Duty`).
    wheel_lift_kg
        The wheel-lift limit after its factor, kg: m_1/k_1 with the axle locked, the
        three-point tipping load over k_1 with it free; +inf where no wheel lifts; ``None``
        where the duty has no wheel-lift factor.
    min_wheel_load_kg
        The mass at which the least wheel load falls to the duty's ``min_wheel_load_kN``,
        kg (no factor); +inf where it never does; ``None`` where the duty has none.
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
    duty: Duty
    wheel_lift_kg: FloatArray | None = None
    min_wheel_load_kg: FloatArray | None = None
    max_wheel_load_kg: FloatArray | None = None
    """The mass up to which no wheel exceeds ``track.max_wheel_load_kN``, kg (0 where the
    empty machine already exceeds it, +inf where no load makes a wheel exceed it);
    ``None`` where the track sets no limit."""
    track_limits_kg: FloatArray | None = None
    """The masses up to which the track structure's quantities stay within their limits
    (:data:`TRACK_LIMITS`), kg, shape ``(3, S, P)``: +inf where a limit is not given;
    ``None`` where none is."""
    load_case_force_n: FloatArray | None = None
    """With a load case (docs/model.md "Load cases"): F_o of every force, gravity, wind and
    inertia, at ``load_kg`` in the governing sense and wind direction, N, shape ``(3, S,
    P)``; ``None`` for a static duty (F_o is then (M + m)·g)."""
    wind_direction_deg: FloatArray | None = None
    """With wind: the direction it blows toward in the governing limit's worst case,
    degrees from h1 (+x) toward h2 (+z) (:func:`railspectrum.loadcase.horizontal_basis`);
    ``None`` without wind."""

    @property
    def limits_kg(self) -> FloatArray:
        """Every limit in the order of :data:`LIMITS`, kg, shape ``(10, S, P)``.

        +inf where a limit is unlimited or not part of the duty; ``limited_by`` indexes
        the first axis, and ``mt_kg`` is the minimum over it.
        """
        inf = np.full(self.mt_kg.shape, np.inf)
        return np.stack([self.mts_kg,
                         inf if self.wheel_lift_kg is None else self.wheel_lift_kg,
                         inf if self.min_wheel_load_kg is None else self.min_wheel_load_kg,
                         *self.mti_kg,
                         inf if self.max_wheel_load_kg is None else self.max_wheel_load_kg,
                         *([inf] * len(TRACK_LIMITS) if self.track_limits_kg is None
                           else self.track_limits_kg)])

    @property
    def force_n(self) -> FloatArray:
        """F_o = (m + load)·g (eq. 14, :func:`railspectrum.support.reduced_force`), N,
        shape ``(3, S, P)``; with a load case, every force's sum (``load_case_force_n``)."""
        if self.load_case_force_n is not None:
            return self.load_case_force_n
        return reduced_force(self.machine_mass_kg + self.load_kg, self.gravity)

    @property
    def permitted(self) -> NDArray[np.bool_]:
        """True where the load is at most the allowable mass m_t (always, at m_t itself)."""
        out: NDArray[np.bool_] = self.load_kg <= self.mt_kg * (1.0 + 1e-12)
        return out


def _check_gravity(gravity: ArrayLike) -> FloatArray:
    """``gravity`` as a float array of shape (3,), or :class:`InputError` naming it."""
    try:
        g = np.asarray(gravity, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"gravity: must be three numbers in m/s², got {gravity!r}") from None
    if g.shape != (3,):
        raise InputError(f"gravity: must be three numbers in m/s², got shape {g.shape}")
    if not np.isfinite(g).all():
        raise InputError(f"gravity: every component must be finite, got {g.tolist()} m/s²")
    if not g[1] < 0.0:
        raise InputError(f"gravity: must point down through the support plane (y component "
                         f"< 0), got {g.tolist()} m/s²")
    return g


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
        Support model for the wheel loads with the axle locked: ``"no-tension"`` or
        ``"linear"`` (with the axle free the three-point support is statically
        determinate and needs no model).
    duty
        The duty to rate for (:class:`railspectrum.machine.Duty`), or its name; default
        the machine's first (:meth:`railspectrum.machine.Machine.duty`).

    Raises
    ------
    railspectrum.errors.InputError
        If ``gravity`` is not three finite numbers with a negative y component (zero
        gravity included), ``support`` is not a support model, or ``duty`` is not one of
        the machine's duties.
    """

    def __init__(
        self,
        machine: Machine,
        pose: ArmPose,
        gravity: ArrayLike | None = None,
        support: SupportModel = "no-tension",
        duty: Duty | str | None = None,
    ) -> None:
        self.machine = machine
        self.pose = pose
        self.support: SupportModel = check_support_model(support, "support")
        self.duty: Duty = duty if isinstance(duty, Duty) else machine.duty(duty)
        self.gravity = machine_gravity(machine) if gravity is None else _check_gravity(gravity)
        g = self.gravity
        self.a1 = machine.track.half_gauge_mm
        self.b1 = machine.track.half_wheelbase_mm
        self.k_s = self.duty.stability_factor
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
        self._hy0 = self.G0[1] + self.V  # the slew- and load-independent part of H_y

        # The duty: the support polygon, and which limits beyond eq. (25) it has.
        duty = self.duty
        #: The free axle's name ("front"/"rear") when the duty frees it, else "none".
        self.free_axle: FreeAxle = machine.track.oscillating_axle if duty.axle == "free" \
            else "none"
        self._k1 = duty.wheel_lift_factor
        self._least_n = None if duty.min_wheel_load_kN is None else duty.min_wheel_load_kN * 1e3
        most = machine.track.max_wheel_load_kN
        #: The track's wheel-load limit, N (``None``: none).
        self._most_n = None if most is None else most * 1e3
        #: The track structure (``None``: none) and its limits as combinations of the
        #: wheel loads: code → (C, F), C (4, 4) and F (4,) with each rail quantity under
        #: wheel i within its limit exactly where (C·f)_i ≤ F_i.
        self.structure: TrackStructure | None = machine.track.structure
        self._track_lines: dict[int, tuple[FloatArray, FloatArray]] = {}
        if self.structure is not None:
            for name, (scale, share, limit) in self.structure.limits().items():
                comb = np.eye(4)
                for i, j in enumerate(RAIL_PARTNER):
                    comb[i, j] = share
                self._track_lines[LIMITS.index(name)] = (comb, np.full(4, limit / scale))
        #: Eqs. (20), (21): the slew-independent coefficients of the edge stability, over
        #: the rectangle with k_s (the paper's, bit for bit), or over the triangle of the
        #: free axle at k = 1 (m_tip; the kernel divides by k_s and by k_1).
        self.stability: EdgeStability = edge_stability(
            self.mass, self.G0, self.U, self.V, self.axis_x, self.ut, self.vt,
            self.a1, self.b1, g, self.k_s if self.free_axle == "none" else 1.0,
            self.free_axle)
        _ = self.stability.never_tips  # formed once here, not in the threads

        self.statics: JointStatics = joint_statics(machine, pose, self.duty.hydraulic_factor)
        #: The duty's load case (docs/model.md "Load cases"); ``None``: static, the model
        #: of the paper and the duties as before, bit for bit.
        case = LoadCase.of(self.duty, machine)
        self.load_case: LoadCase | None = None if case.static else case
        if self.load_case is not None:
            self._loads = machine_loads(machine, pose)
            self._basis = horizontal_basis(g)
            self._edges = support_edges(self.a1, self.b1, self.free_axle)
            ml = self._loads
            self._windy = self.load_case.pressure_pa > 0.0 and (
                ml.area_m2 > 0.0 or self.load_case.load_wind_n_per_kg > 0.0)
        # In-plane gravity: g_u = g·(cos φ2, 0, sin φ2), g_v = g·j. Level track: g_u = 0,
        # so the hydraulic limits do not depend on φ2 and are computed once here.
        self._level = bool(g[0] == 0.0 and g[2] == 0.0)
        self._mti_level = self.statics.limits(0.0, g[1]) if self._level else None
        if self._mti_level is not None:  # their least and its code (eq. 25), once too
            self._hyd_min_level = np.min(self._mti_level, axis=0)
            self._hyd_code_level = np.argmin(self._mti_level, axis=0).astype(np.int8) + _C3

    @property
    def size(self) -> int:
        """Number of positions P."""
        return self.pose.size

    def hydraulic_limits(self, slew_rad: FloatArray) -> FloatArray:
        """m_t3…m_t5 (eq. 23) at the slew angles φ2 (radians), kg, shape ``(3, S, P)``."""
        if self._mti_level is not None:
            return np.broadcast_to(self._mti_level[:, None, :],
                                   (3, slew_rad.size, self.size))
        g_u, g_v = boom_plane_gravity(self.gravity, slew_rad)
        lim = self.statics.limits(g_u[:, None, None], g_v)  # (S, 3, P)
        return np.moveaxis(lim, 1, 0)

    def hydraulic_least(self, slew_rad: FloatArray
                        ) -> tuple[FloatArray, FloatArray, NDArray[np.int8]]:
        """:meth:`hydraulic_limits` at the slew angles φ2 (radians), their least ``(S, P)``
        and the :data:`LIMITS` code of the least (the first of equal ones): the hydraulic
        part of eq. (25) of a static duty, which does not depend on the load (a load
        case's kernel forms its own)."""
        mti = self.hydraulic_limits(slew_rad)
        if self._mti_level is not None:
            shape = (slew_rad.size, self.size)
            return (mti, np.broadcast_to(self._hyd_min_level, shape),
                    np.broadcast_to(self._hyd_code_level, shape))
        return mti, np.min(mti, axis=0), (np.argmin(mti, axis=0) + _C3).astype(np.int8)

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

        Returns
        -------
        Block

        Raises
        ------
        railspectrum.errors.InputError
            If ``load_kg`` is not a finite number ≥ 0.

        Notes
        -----
        The work is done in chunks small enough for the processor's cache (about
        :data:`CHUNK_CONFIGURATIONS` configurations at a time: whole rows of slew angles,
        or part of one row where a row is larger), each a contiguous piece of every
        result array, in place, by :data:`THREADS` threads; every configuration is
        computed the same way whichever chunk and thread it falls in.
        """
        if load_kg is not None and not (math.isfinite(load_kg) and load_kg >= 0):
            raise InputError(f"load_kg: must be a finite number ≥ 0 kg, got {load_kg:g}")
        slew = np.atleast_1d(np.asarray(slew_deg, dtype=float))
        rad = np.radians(slew)
        n_s, n_p = slew.size, self.size
        if self.load_case is not None:
            mti = np.empty((3, n_s, n_p))
            hyd_min = np.empty((0, 0))  # formed by the load case's kernel
            hyd_code = np.empty((0, 0), dtype=np.int8)
        else:
            mti, hyd_min, hyd_code = self.hydraulic_least(rad)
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
            duty=self.duty,
            wheel_lift_kg=None if self._k1 is None else np.empty((n_s, n_p)),
            min_wheel_load_kg=None if self._least_n is None else np.empty((n_s, n_p)),
            max_wheel_load_kg=None if self._most_n is None else np.empty((n_s, n_p)),
            track_limits_kg=None if not self._track_lines
            else np.full((len(TRACK_LIMITS), n_s, n_p), np.inf),
            **self._load_case_arrays((n_s, n_p)),
        )
        cos = np.cos(rad)[:, None]
        sin = np.sin(rad)[:, None]
        chunks = _chunks(n_s, n_p)

        def run(chunk: tuple[slice, slice]) -> None:
            rows, sl = chunk
            with np.errstate(divide="ignore", invalid="ignore"):  # per thread
                if self.load_case is not None:
                    self._kernel_load_case(out, rows, sl, cos[rows], sin[rows])
                else:
                    self._kernel(out, rows, sl, cos[rows], sin[rows], hyd_min, hyd_code)

        _run_chunks(run, chunks)
        return out

    def evaluate_rows(self, slew_deg: ArrayLike, load_kg: ArrayLike | None = None) -> Block:
        """Evaluate each position at its own slew angle (and its own load): P pairs.

        The same kernel as :meth:`evaluate`, with the slew angle varying along the
        positions instead of across rows: the result is a :class:`Block` of shape
        ``(1, P)`` whose configuration p is position p at ``slew_deg[p]`` (a log's rows,
        each a pose, a slew angle and a load at once).

        Parameters
        ----------
        slew_deg
            φ2 of each position, degrees, shape ``(P,)``.
        load_kg
            ``None``: at the allowable mass m_t; else the total mass at the load point
            of each position (tool included), kg, shape ``(P,)`` or a number.

        Raises
        ------
        railspectrum.errors.InputError
            If the shapes do not match the positions or a load is not finite and ≥ 0.
        """
        n_p = self.size
        slew = np.asarray(slew_deg, dtype=float).reshape(-1)
        if slew.size != n_p:
            raise InputError(f"slew_deg: give one angle per position ({n_p}), got {slew.size}")
        if load_kg is not None:
            load = np.broadcast_to(np.asarray(load_kg, dtype=float), (n_p,))
            if not np.all(np.isfinite(load) & (load >= 0.0)):
                raise InputError("load_kg: every load must be a finite number ≥ 0 kg")
        rad = np.radians(slew)[None, :]
        if self.load_case is not None:
            mti = np.empty((3, 1, n_p))
            hyd_min = np.empty((0, 0))  # formed by the load case's kernel
            hyd_code = np.empty((0, 0), dtype=np.int8)
        elif self._mti_level is not None:
            mti = self._mti_level[:, None, :]
            hyd_min = self._hyd_min_level[None, :]
            hyd_code = self._hyd_code_level[None, :]
        else:
            g_u, g_v = boom_plane_gravity(self.gravity, rad[0])
            mti = self.statics.limits(g_u, g_v)[:, None, :]
            hyd_min = np.min(mti, axis=0)
            hyd_code = (np.argmin(mti, axis=0) + _C3).astype(np.int8)
        mt_kg = np.empty((1, n_p))
        out = Block(
            slew_deg=slew, mts_kg=np.empty((1, n_p)), mti_kg=mti, mt_kg=mt_kg,
            limited_by=np.empty((1, n_p), dtype=np.int8),
            moment_nmm=np.empty((3, 1, n_p)), wheel_n=np.empty((4, 1, n_p)),
            machine_mass_kg=self.mass, gravity=self.gravity,
            load_kg=mt_kg if load_kg is None else np.array(load, dtype=float)[None, :],
            duty=self.duty,
            wheel_lift_kg=None if self._k1 is None else np.empty((1, n_p)),
            min_wheel_load_kg=None if self._least_n is None else np.empty((1, n_p)),
            max_wheel_load_kg=None if self._most_n is None else np.empty((1, n_p)),
            track_limits_kg=None if not self._track_lines or self.load_case is None
            else np.full((len(TRACK_LIMITS), 1, n_p), np.inf),
            **self._load_case_arrays((1, n_p)),
        )
        cos = np.cos(rad)
        sin = np.sin(rad)
        rows = slice(0, 1)
        chunks = [slice(a, min(a + CHUNK_CONFIGURATIONS, n_p))
                  for a in range(0, n_p, CHUNK_CONFIGURATIONS)]

        def run(sl: slice) -> None:
            with np.errstate(divide="ignore", invalid="ignore"):
                if self.load_case is not None:
                    self._kernel_load_case(out, rows, sl, cos[:, sl], sin[:, sl])
                else:
                    self._kernel(out, rows, sl, cos[:, sl], sin[:, sl], hyd_min, hyd_code)

        _run_chunks(run, chunks)
        return out

    def first_moment(self, slew_deg: ArrayLike, load_kg: ArrayLike) -> FloatArray:
        """H = Σ m·r of the machine and ``load_kg`` at the load point, kg·mm (eq. 15's sum).

        Parameters
        ----------
        slew_deg
            Slew angles φ2, degrees, shape ``(S,)``.
        load_kg
            The total mass at the load point, kg, broadcast to ``(S, P)`` (e.g.
            ``Block.load_kg``).

        Returns
        -------
        numpy.ndarray
            Shape ``(3, S, P)``: the very values the engine takes M_o = H × g of
            (:func:`railspectrum.support.reduced_moment`).
        """
        rad = np.radians(np.atleast_1d(np.asarray(slew_deg, dtype=float)))
        load = np.broadcast_to(np.asarray(load_kg, dtype=float), (rad.size, self.size))
        return np.stack(self._first_moment(load, np.cos(rad)[:, None], np.sin(rad)[:, None],
                                           slice(None)))

    def _first_moment(self, load: FloatArray, cos: FloatArray, sin: FloatArray, sl: slice,
                      with_y: bool = True) -> tuple[FloatArray, FloatArray, FloatArray]:
        """H = G0 + (U·cos φ2, V, U·sin φ2) + m·(x_axis + u_t·cos φ2, v_t, u_t·sin φ2).

        The first moment of machine and load split by slew (kinematics.to_absolute of
        every mass); ``load`` (kg) and the result have shape ``(S, p)``. ``with_y=False``
        leaves H_y unformed (a zero placeholder): M_o needs it only off level track
        (:func:`railspectrum.support.reduced_moment` skips the products with g_x = g_z = 0).
        """
        U, ut = self.U[sl], self.ut[sl]
        hx = np.multiply(U, cos)
        hx += self.G0[0]
        tmp = np.multiply(ut, cos)
        tmp += self.axis_x
        tmp *= load
        hx += tmp
        if with_y:
            hy = np.multiply(load, self.vt[sl])
            hy += self._hy0[sl]
        else:
            hy = np.zeros(())
        hz = np.multiply(U, sin)
        hz += self.G0[2]
        np.multiply(ut, sin, out=tmp)
        tmp *= load
        hz += tmp
        return hx, hy, hz

    def _kernel(self, out: Block, rows: slice, sl: slice, cos: FloatArray, sin: FloatArray,
                hyd_min: FloatArray, hyd_code: NDArray[np.int8]) -> None:
        """Evaluate the chunk ``rows`` (slew angles) × ``sl`` (positions), into ``out``.

        ``cos``, ``sin``: of the chunk's slew angles, shape ``(s, 1)``. The paper's duty
        (axle locked, no wheel-lift factor, no minimum wheel load) runs exactly the
        paper's steps; a duty's further limits are formed only when it has them.
        """
        # 1. Stability limit m_ts (eqs. 20, 21): rectangle with k_s, or the free axle's
        #    triangle at k = 1 over k_s; with a free axle one wheel lifting is tipping, so
        #    its wheel-lift limit is the same tipping load over k_1.
        mts = out.mts_kg[rows, sl]
        if self.free_axle == "none":
            self.stability.limit_into(mts, cos, sin, sl)
        else:
            tip = np.empty(mts.shape)
            self.stability.limit_into(tip, cos, sin, sl)
            np.divide(tip, self.k_s, out=mts)
            if out.wheel_lift_kg is not None and self._k1 is not None:
                np.divide(tip, self._k1, out=out.wheel_lift_kg[rows, sl])

        # 1b. Locked axle: one wheel fully unloaded (m_1 / k_1); any axle state: the
        #     minimum wheel load (no factor). Both from f_k(m) = A_k + m·B_k.
        extra = out.min_wheel_load_kg is not None or (
            out.wheel_lift_kg is not None and self.free_axle == "none")
        if extra:
            a, b = self._wheel_load_lines(cos, sin, sl)
            if out.wheel_lift_kg is not None and self.free_axle == "none" and \
                    self._k1 is not None:
                wl = out.wheel_lift_kg[rows, sl]
                wheel_load_mass(a, b, 0.0, out=wl)
                wl /= self._k1
            if out.min_wheel_load_kg is not None and self._least_n is not None:
                wheel_load_mass(a, b, self._least_n, out=out.min_wheel_load_kg[rows, sl])

        # 2. The rated mass: the least limit (eq. 25 for the paper's duty); ties go to the
        #    earlier name of LIMITS.
        hmin = hyd_min[rows, sl]
        mt = out.mt_kg[rows, sl]
        code = out.limited_by[rows, sl]
        if out.wheel_lift_kg is None and out.min_wheel_load_kg is None:
            np.minimum(mts, hmin, out=mt)
            stable = np.less_equal(mts, hmin)
            np.copyto(code, hyd_code[rows, sl])
            np.copyto(code, 0, where=stable)
        else:
            code.fill(0)
            np.copyto(mt, mts)
            for k, limit in ((1, out.wheel_lift_kg), (2, out.min_wheel_load_kg)):
                if limit is not None:
                    lower = limit[rows, sl] < mt
                    np.copyto(mt, limit[rows, sl], where=lower)
                    code[lower] = k
            lower = hmin < mt
            np.copyto(mt, hmin, where=lower)
            np.copyto(code, hyd_code[rows, sl], where=lower)
        if out.max_wheel_load_kg is not None and self._most_n is not None:
            # 2b. The track's wheel-load limit: the mass up to which no wheel exceeds it,
            #     never above the other limits' least (beyond it, it does not govern).
            most = out.max_wheel_load_kg[rows, sl]
            self._max_wheel_mass(most, cos, sin, sl)
            lower = most < mt
            np.copyto(mt, most, where=lower)
            code[lower] = MAX_WHEEL_LOAD
        if out.track_limits_kg is not None:
            # 2c. The track structure's limits: linear in the two wheel loads of a rail.
            for k, (comb, limit) in self._track_lines.items():
                mass = out.track_limits_kg[k - MAX_WHEEL_LOAD - 1, rows, sl]
                self._combination_mass(mass, cos, sin, sl, comb, limit)
                lower = mass < mt
                np.copyto(mt, mass, where=lower)
                code[lower] = k

        # 3. Eqs. (14), (15) with m_t (or the given load) at the load point.
        load = out.load_kg[rows, sl]
        h = self._first_moment(load, cos, sin, sl, with_y=not self._level)
        moment = reduced_moment(h, self.gravity, out=out.moment_nmm[:, rows, sl])
        total = np.add(load, self.mass)
        normal = normal_load(total, self.gravity, out=total)

        # 4. Wheel loads from W and the resultant point (e_x, e_z) = (−M_oz, M_ox)/W: four
        #    wheels (the support model) with the axle locked, three points with it free.
        if self.free_axle == "none":
            moment_wheel_loads(normal, moment, self.a1, self.b1, self.support,
                               out=out.wheel_n[:, rows, sl])
        else:
            ex, ez = resultant_xz(normal, moment)
            three_point_loads(normal, ex, ez, self.a1, self.b1, self.free_axle,
                              out=out.wheel_n[:, rows, sl])

    def _load_case_arrays(self, shape: tuple[int, int]) -> dict[str, FloatArray | None]:
        """The :class:`Block` arrays only a load case fills (none for a static duty)."""
        lc = self.load_case
        if lc is None:
            return {}
        return {"load_case_force_n": np.empty((3, *shape)),
                "wind_direction_deg": np.empty(shape) if lc.wind_speed_m_s > 0.0 else None}

    def _case_sources(self, cos: FloatArray, sin: FloatArray, sl: slice
                      ) -> tuple[list[_Case], list[tuple[_Source, _Source]]]:
        """The force systems of a chunk with the duty's load case (docs/model.md "Load
        cases"), as (F, M) pairs: F the force (N), M its moment about the origin (N·mm).

        Returns one :class:`_Case` per sense (:attr:`railspectrum.loadcase.LoadCase.
        senses`): the machine's system without wind, that of 1 kg at the load point and
        the uniform fields they come from; and per horizontal basis vector h1, h2 the
        wind's systems on the machine and on 1 kg of load — empty without wind, or with
        its direction fixed (then folded into each case).
        """
        lc = self.load_case
        assert lc is not None
        ml = self._loads
        U, V, ut, vt = self.U[sl], self.V[sl], self.ut[sl], self.vt[sl]
        shape = np.broadcast_shapes(cos.shape, U.shape)
        zero = np.zeros(shape)
        ax = self.axis_x
        rt = (ax + ut * cos, zero + vt, ut * sin)
        first = (self.G0[0] + U * cos, zero + (self.G0[1] + V), self.G0[2] + U * sin)
        uhat = (zero + cos, zero, zero + sin)
        that = (zero - sin, zero, zero + cos)
        # per kg and mm from the slew axis (u in mm), N/(kg·mm)
        om2, alpha = lc.centrifugal_n_per_kg_mm, lc.tangential_n_per_kg_mm
        dec, hoist = lc.travel_deceleration_m_s2, lc.hoist_factor
        g = self.gravity
        suu, suv = ml.suu[sl], ml.suv[sl]
        # Centrifugal m·ω²·u·û and tangential m·α·u·t̂ of the slewing lumps: their force
        # and moment about the origin from Σ m·u, Σ m·u², Σ m·u·v (docs/model.md).
        cf_f = tuple(om2 * U * e for e in uhat)
        cf_m = (om2 * suv * sin, -om2 * ax * U * sin, -om2 * suv * cos)
        tg_f = tuple(alpha * U * e for e in that)
        tg_m = (alpha * suv * cos, -alpha * (ax * U * cos + suu), alpha * suv * sin)

        winds: list[tuple[_Source, _Source]] = []
        if self._windy:
            q, wl = lc.pressure_pa, lc.load_wind_n_per_kg
            centre = (q * (ml.fixed_area_mm[0] + ml.slewing_area_m2 * ax + ml.area_u[sl] * cos),
                      zero + q * (ml.fixed_area_mm[1] + ml.area_v[sl]),
                      q * (ml.fixed_area_mm[2] + ml.area_u[sl] * sin))
            for h in self._wind_basis():
                hv = (zero + h[0], zero + h[1], zero + h[2])
                wl_h = tuple(wl * e for e in hv)
                winds.append(((tuple(q * ml.area_m2 * e for e in hv), _cross(centre, hv)),
                              (wl_h, _cross(rt, wl_h))))

        cases: list[_Case] = []
        for brake, turn in lc.senses:
            ge = (float(g[0]), float(g[1]), float(g[2] + brake * dec))
            fm = _v3(self.mass * ge[i] + cf_f[i] + turn * tg_f[i] for i in range(3))
            mg = _cross(first, [zero + e for e in ge])
            mm = _v3(mg[i] + cf_m[i] + turn * tg_m[i] for i in range(3))
            fl = _v3(zero + hoist * g[i] + (brake * dec if i == 2 else 0.0)
                     + om2 * ut * uhat[i] + turn * alpha * ut * that[i] for i in range(3))
            machine: _Source = (fm, mm)
            load: _Source = (fl, _cross(rt, fl))
            if winds and len(winds) == 1:  # a fixed direction: part of every case
                machine = _add(machine, winds[0][0])
                load = _add(load, winds[0][1])
            cases.append(_Case(machine, load, ge, fl))
        return cases, [] if len(winds) == 1 else winds

    def _wind_basis(self) -> list[FloatArray]:
        """h1, h2 (the worst direction sought), or the fixed direction alone."""
        lc = self.load_case
        assert lc is not None
        h1, h2 = self._basis
        if lc.wind_direction_deg is None:
            return [h1, h2]
        psi = math.radians(lc.wind_direction_deg)
        return [math.cos(psi) * h1 + math.sin(psi) * h2]

    def _kernel_load_case(self, out: Block, rows: slice, sl: slice, cos: FloatArray,
                          sin: FloatArray) -> None:
        """Evaluate the chunk ``rows`` × ``sl`` with the duty's load case, into ``out``.

        docs/model.md "Load cases". Every limit of the static kernel is formed from the
        force systems of :meth:`_case_sources` as conditions c0 + c1·m + (d0 + d1·m)·u ≥ 0
        (:func:`railspectrum.loadcase.largest_mass`; :func:`railspectrum.loadcase.
        fixed_mass` without wind or with its direction fixed), each at its worst wind
        direction and the worse of each sense; the rated mass is their least (ties to the
        earlier name of :data:`LIMITS`), and F_o, M_o and the wheel loads are those of
        the governing limit's sense and direction.
        """
        lc = self.load_case
        assert lc is not None
        cases, winds = self._case_sources(cos, sin, sl)
        free = self.free_axle != "none"
        a1, b1 = self.a1, self.b1

        def solve(lin: Callable[[_Source], FloatArray], machine: _Source, load: _Source,
                  const: float = 0.0) -> tuple[FloatArray, FloatArray, FloatArray]:
            c0 = lin(machine) + const
            c1 = lin(load)
            if not winds:
                m = fixed_mass(c0, c1)
                return m, np.ones(m.shape), np.zeros(m.shape)
            d0 = (lin(winds[0][0]), lin(winds[1][0]))
            d1 = (lin(winds[0][1]), lin(winds[1][1]))
            return largest_mass(c0, c1, d0, d1)

        def least(parts: list[tuple[FloatArray, FloatArray, FloatArray]]
                  ) -> tuple[FloatArray, FloatArray, FloatArray]:
            m, ux, uy = (np.array(a, dtype=float) for a in parts[0])
            for pm, px, py in parts[1:]:
                lower = pm < m
                np.copyto(m, pm, where=lower)
                np.copyto(ux, px, where=lower)
                np.copyto(uy, py, where=lower)
            return m, ux, uy

        edges = self._edges
        wheel_lines = _three_point_lines(self.free_axle) if free else _FOUR_LINES

        def support(src: _Source) -> tuple[FloatArray, FloatArray, FloatArray]:
            f, m = src
            return -f[1], -m[2] / a1, m[0] / b1  # W, W·ξ, W·ζ

        def edge(k: int) -> Callable[[_Source], FloatArray]:
            n, p = edges.normals[k], edges.points[k]
            e = np.cross([0.0, 1.0, 0.0], n)

            def moment(src: _Source) -> FloatArray:  # −T_k: restoring positive
                f, m = src
                pf = _cross([float(x) for x in p], f)
                out_: FloatArray = -((m[0] - pf[0]) * e[0] + (m[1] - pf[1]) * e[1]
                                     + (m[2] - pf[2]) * e[2])
                return out_
            return moment

        def wheel(line: tuple[float, float, float], sign: float = 1.0
                  ) -> Callable[[_Source], FloatArray]:
            def value(src: _Source) -> FloatArray:
                w, x, z = support(src)
                out_: FloatArray = sign * (line[0] * w + line[1] * x + line[2] * z)
                return out_
            return value

        n_lim = len(LIMITS)
        per_case: list[dict[int, tuple[FloatArray, FloatArray, FloatArray]]] = []
        for case in cases:
            machine, load = case.machine, case.load
            lim: dict[int, tuple[FloatArray, FloatArray, FloatArray]] = {}
            tip = least([solve(edge(k), machine, load) for k in range(len(edges.names))])
            lim[0] = (tip[0] / self.k_s, tip[1], tip[2])
            if self._k1 is not None:
                if free:
                    lim[1] = (tip[0] / self._k1, tip[1], tip[2])
                else:
                    one = least([solve(wheel(line), machine, load) for line in wheel_lines])
                    lim[1] = (one[0] / self._k1, one[1], one[2])
            if self._least_n is not None:
                lim[2] = least([solve(wheel(line), machine, load, -self._least_n)
                                for line in wheel_lines])
            for k, mass in enumerate(self._cylinder_limits(case, cos, sin, sl)):
                lim[_C3 + k] = mass
            # No-tension loads exist only up to tipping (the resultant inside the
            # rectangle): there the wheel-load and track limits end, as in the static kernel.
            most = not free and self.support == "no-tension"
            if self._most_n is not None:
                lines = _MOST_LINES if most else wheel_lines
                lim[MAX_WHEEL_LOAD] = least([solve(wheel(line, -1.0), machine, load,
                                                   self._most_n) for line in lines]
                                            + ([tip] if most else []))
            for code, (comb, limit) in self._track_lines.items():
                parts = []
                for i in range(4):
                    j = RAIL_PARTNER[i]
                    share = float(comb[i, j])
                    row = (wheel_lines[i][0] + share * wheel_lines[j][0],
                           wheel_lines[i][1] + share * wheel_lines[j][1],
                           wheel_lines[i][2] + share * wheel_lines[j][2])
                    parts.append(solve(wheel(row, -1.0), machine, load, float(limit[i])))
                    if most:  # the no-tension loads' excess where a wheel has lifted
                        for sx, sz in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                            k_ = abs(1.0 - share) / 4.0
                            bound = (row[0] - k_, row[1] + k_ * sx, row[2] + k_ * sz)
                            parts.append(solve(wheel(bound, -1.0), machine, load,
                                               float(limit[i])))
                lim[code] = least(parts + ([tip] if most else []))
            per_case.append(lim)

        # The worse sense, limit by limit, and the least limit.
        shape = out.mt_kg[rows, sl].shape
        inf = np.full(shape, np.inf)
        # (The sense and direction of the governing limit are chosen below, with the loads.)
        limits = np.full((n_lim, *shape), np.inf)
        for c, lim in enumerate(per_case):
            for code, (m, _, _) in lim.items():
                np.copyto(limits[code], m, where=(m < limits[code]) if c else True)
        out.mts_kg[rows, sl] = limits[0]
        if out.wheel_lift_kg is not None:
            out.wheel_lift_kg[rows, sl] = limits[1]
        if out.min_wheel_load_kg is not None:
            out.min_wheel_load_kg[rows, sl] = limits[2]
        out.mti_kg[:, rows, sl] = limits[_C3:_C3 + 3]
        if out.max_wheel_load_kg is not None:
            out.max_wheel_load_kg[rows, sl] = limits[MAX_WHEEL_LOAD]
        if out.track_limits_kg is not None:
            out.track_limits_kg[:, rows, sl] = limits[MAX_WHEEL_LOAD + 1:]
        code = np.argmin(limits, axis=0).astype(np.int8)  # ties: the first, as LIMITS
        mt = np.take_along_axis(limits, code[None].astype(np.intp), 0)[0]
        out.mt_kg[rows, sl] = mt
        out.limited_by[rows, sl] = code

        # F_o, M_o and the wheel loads at the load, in the governing limit's sense and
        # direction. Where senses tie on the governing limit (a force its limit does not
        # feel: braking about an edge along the track), the one with the largest wheel
        # load: the more severe loads, and the same choice at a configuration and its
        # mirror image (so the engine's symmetry proof holds).
        pick = code[None].astype(np.intp)
        load_kg = out.load_kg[rows, sl]
        best = np.full(shape, -np.inf)
        force = [np.zeros(shape) for _ in range(3)]
        moment = [np.zeros(shape) for _ in range(3)]
        wheels = out.wheel_n[:, rows, sl]
        direction = np.zeros(shape)
        trial = np.empty((4, *shape))
        have = np.zeros(shape, dtype=bool)
        for c, (case, lim) in enumerate(zip(cases, per_case, strict=True)):
            value = np.stack([lim[k][0] if k in lim else inf for k in range(n_lim)])
            vx = np.stack([lim[k][1] if k in lim else np.ones(shape) for k in range(n_lim)])
            vy = np.stack([lim[k][2] if k in lim else np.zeros(shape) for k in range(n_lim)])
            mine = np.take_along_axis(value, pick, 0)[0]
            gx = np.take_along_axis(vx, pick, 0)[0]
            gy = np.take_along_axis(vy, pick, 0)[0]
            total = _add(case.machine, _scale(case.load, load_kg))
            for (wm, wlo), u in zip(winds, (gx, gy), strict=False):
                total = _add(total, _scale(_add(wm, _scale(wlo, load_kg)), u))
            mom = np.stack(total[1])
            normal = -total[0][1]
            if not free:
                moment_wheel_loads(normal, mom, a1, b1, self.support, out=trial)
            else:
                ex, ez = resultant_xz(normal, mom)
                three_point_loads(normal, ex, ez, a1, b1, "front" if self.free_axle == "front"
                                  else "rear", out=trial)
            worst = np.max(np.where(np.isnan(trial), -np.inf, trial), axis=0)
            tied = mine <= mt * (1.0 + 1e-12)
            if c == 0:  # a placeholder where it does not govern: the first tied one replaces it
                take = np.ones(shape, dtype=bool)
                have = tied
            else:
                take = tied & (~have | (worst > best))
                have = have | tied
            np.copyto(best, worst, where=take)
            for i in range(3):
                np.copyto(force[i], total[0][i], where=take)
                np.copyto(moment[i], total[1][i], where=take)
            np.copyto(wheels, trial, where=take[None])
            if winds:
                np.copyto(direction, np.degrees(np.arctan2(gy, gx)) + 0.0, where=take)
        assert out.load_case_force_n is not None
        for i in range(3):
            out.load_case_force_n[i, rows, sl] = force[i]
            out.moment_nmm[i, rows, sl] = moment[i]
        if out.wind_direction_deg is not None:
            out.wind_direction_deg[rows, sl] = direction if winds \
                else float(lc.wind_direction_deg or 0.0)

    def _cylinder_limits(self, case: _Case, cos: FloatArray, sin: FloatArray, sl: slice
                         ) -> list[tuple[FloatArray, FloatArray, FloatArray]]:
        """m_t3…m_t5 of a sense of the load case, each at its worst wind direction.

        Eq. (22) with every force on the chain distal to the joint: the in-plane components
        (f·û, f·j) of gravity with braking, the centrifugal m·ω²·u (its moment
        −ω²·Σ m·u·Δv) and the wind on the links at their wind centres; the tangential
        forces are normal to the boom plane and have no moment about the joint axes.
        F(m) = −(τ_c + k_h·m·τ_l)/λ within −F_pull … F_push.
        """
        lc = self.load_case
        assert lc is not None
        ml, st = self._loads, self.statics
        k_h = st.hydraulic_factor
        lam = st.lever[:, sl]
        om2 = lc.centrifugal_n_per_kg_mm  # N/(kg·mm)
        ge, fl = case.field, case.load_field
        ge_u = ge[0] * cos + ge[2] * sin  # (s, 1) or (1, p)
        fl_u = fl[0] * cos + fl[2] * sin
        du, dv = st.du[:, sl], st.dv[:, sl]
        # (3, s, p): joints first.
        tau_c = ge[1] * st.su[:, None, sl] - ge_u[None] * st.sv[:, None, sl] \
            - om2 * ml.chain_suv[:, None, sl]
        tau_l = du[:, None] * fl[1][None] - dv[:, None] * fl_u[None]
        wind_c: list[FloatArray] = []
        wind_l: list[FloatArray] = []
        if self._windy:
            q, wl = lc.pressure_pa, lc.load_wind_n_per_kg
            for h in self._wind_basis():
                hu = h[0] * cos + h[2] * sin
                wc = q * (ml.chain_area_u[:, None, sl] * h[1] - ml.chain_area_v[:, None, sl]
                          * hu[None])
                wlo = wl * (du[:, None] * h[1] - dv[:, None] * hu[None])
                wind_c.append(wc)
                wind_l.append(wlo)
            if lc.wind_direction_deg is not None:  # fixed: part of the forces
                tau_c = tau_c + wind_c[0]
                tau_l = tau_l + wind_l[0]
                wind_c, wind_l = [], []
        out: list[tuple[FloatArray, FloatArray, FloatArray]] = []
        for k in range(3):
            push, pull = float(st.push[k, 0]), float(st.pull[k, 0])
            sides = []
            for sign, limit in ((1.0, push), (-1.0, pull)):
                c0 = limit + sign * tau_c[k] / lam[k]
                c1 = sign * k_h * tau_l[k] / lam[k]
                if not wind_c:
                    m = fixed_mass(c0, c1)
                    sides.append((m, np.ones(m.shape), np.zeros(m.shape)))
                else:
                    d0 = (sign * wind_c[0][k] / lam[k], sign * wind_c[1][k] / lam[k])
                    d1 = (sign * k_h * wind_l[0][k] / lam[k], sign * k_h * wind_l[1][k] / lam[k])
                    sides.append(largest_mass(c0, c1, d0, d1))
            m, ux, uy = (np.array(a, dtype=float) for a in sides[0])
            lower = sides[1][0] < m
            np.copyto(m, sides[1][0], where=lower)
            np.copyto(ux, sides[1][1], where=lower)
            np.copyto(uy, sides[1][2], where=lower)
            out.append((m, ux, uy))
        return out

    def _max_wheel_mass(self, out: FloatArray, cos: FloatArray, sin: FloatArray, sl: slice
                        ) -> None:
        """The mass up to which no wheel exceeds the track's limit F, kg, into ``out``.

        docs/model.md "The wheel-load limit". The wheel loads f_k(m) = A_k + m·B_k are
        linear in the load (:func:`railspectrum.support.wheel_load_coefficients`): on
        three points (axle free) and on four with the linear model exactly, and with the
        no-tension model as long as no wheel has lifted. Per wheel m_k = (F − A_k)/B_k
        where B_k > 0 and A_k < F, 0 where A_k ≥ F (the empty machine already exceeds
        it), +inf otherwise; the limit is min over k. With no-tension support, where a
        wheel's linear load is negative at that mass (a wheel has lifted, and the others
        carry more than the linear loads say), the mass is found by bisection on the
        no-tension loads themselves between 0 and that mass (:data:`MAX_WHEEL_BRACKET_KG`
        where it is +inf): the largest mass known to keep every wheel within F. Where that
        is above the other limits it does not govern; the value is still the limit's own.
        :meth:`_combination_mass` with the wheels themselves.
        """
        assert self._most_n is not None
        self._combination_mass(out, cos, sin, sl, None, np.full(4, self._most_n))

    def _combination_mass(self, out: FloatArray, cos: FloatArray, sin: FloatArray,
                          sl: slice, comb: FloatArray | None, limit: FloatArray) -> None:
        """The mass up to which every combination C·f of the wheel loads stays within F,
        kg, into ``out`` (the track structure's limits; docs/model.md "The track").

        As :meth:`_max_wheel_mass`, for the rows of ``comb`` (4, 4) and ``limit`` (4,):
        with f_k(m) = A_k + m·B_k the combination i is (C·A)_i + m·(C·B)_i, so m_i =
        (F_i − (C·A)_i)/(C·B)_i where (C·B)_i > 0 and (C·A)_i < F_i, 0 where (C·A)_i ≥ F_i,
        +inf otherwise; the limit is the least over i. With no-tension support, where a
        wheel's linear load is negative at that mass, the mass is found by bisection on
        the combinations of the no-tension loads.
        """
        a, b = self._wheel_load_lines(cos, sin, sl)
        # comb None: the four wheel loads themselves (the track's wheel-load limit).
        ca = a if comb is None else np.einsum("ij,j...->i...", comb, a)
        cb = b if comb is None else np.einsum("ij,j...->i...", comb, b)
        f = limit.reshape((4,) + (1,) * (a.ndim - 1))
        with np.errstate(divide="ignore", invalid="ignore"):
            each = np.where(cb > 0.0, (f - ca) / cb, np.inf)
        each[ca >= f] = 0.0
        np.min(each, axis=0, out=out)
        if self.free_axle != "none" or self.support == "linear":
            return
        hi = np.where(np.isfinite(out), out, MAX_WHEEL_BRACKET_KG)
        lifted = np.any(a + hi * b < 0.0, axis=0) & (hi > 0.0)
        if not lifted.any():
            return
        s_idx, p_idx = np.nonzero(lifted)
        cos_v = np.broadcast_to(cos, lifted.shape)[s_idx, p_idx]
        sin_v = np.broadcast_to(sin, lifted.shape)[s_idx, p_idx]
        pos = np.arange(self.size)[sl][p_idx]
        upper = hi[s_idx, p_idx]

        def within(load: FloatArray) -> NDArray[np.bool_]:
            wheels = self._wheels_n(load, cos_v, sin_v, pos)
            each = wheels if comb is None else comb @ wheels
            ok: NDArray[np.bool_] = np.all(each <= limit[:, None], axis=0)
            return ok

        over = ~within(upper)
        good = np.zeros(upper.shape)
        bad = upper.copy()
        for _ in range(_MAX_WHEEL_STEPS):
            mid = 0.5 * (good + bad)
            ok = within(mid)
            good = np.where(ok, mid, good)
            bad = np.where(ok, bad, mid)
        out[s_idx, p_idx] = np.where(over, good, out[s_idx, p_idx])

    def _wheels_n(self, load: FloatArray, cos: FloatArray, sin: FloatArray,
                  pos: NDArray[np.intp]) -> FloatArray:
        """The no-tension (or linear) wheel loads with ``load`` kg at the load point, N,
        shape (4, n), of configurations given one by one (slew cos/sin and position index)."""
        U, ut = self.U[pos], self.ut[pos]
        hx = self.G0[0] + U * cos + load * (self.axis_x + ut * cos)
        hy = self._hy0[pos] + load * self.vt[pos]
        hz = self.G0[2] + U * sin + load * (ut * sin)
        moment = reduced_moment((hx, hy, hz), self.gravity)
        normal = normal_load(load + self.mass, self.gravity)
        out: FloatArray = np.asarray(moment_wheel_loads(normal, moment, self.a1, self.b1,
                                                        self.support))
        return out

    def _wheel_load_lines(self, cos: FloatArray, sin: FloatArray, sl: slice
                          ) -> tuple[FloatArray, FloatArray]:
        """A_k, B_k of the wheel loads f_k(m) = A_k + m·B_k at positions ``sl``, (4, S, p).

        :func:`railspectrum.support.wheel_load_coefficients` of the machine's first moment
        G = G0 + (U·cos φ2, V, U·sin φ2) and the load point (x_axis + u_t·cos φ2, v_t,
        u_t·sin φ2); four linear wheels with the axle locked, three points with it free.
        """
        U, ut = self.U[sl], self.ut[sl]
        shape = np.broadcast_shapes(cos.shape, U.shape)
        gx = np.multiply(U, cos)
        gx += self.G0[0]
        gy = np.broadcast_to(self.G0[1] + self.V[sl], shape)
        gz = np.multiply(U, sin)
        gz += self.G0[2]
        rx = np.multiply(ut, cos)
        rx += self.axis_x
        ry = np.broadcast_to(self.vt[sl], shape)
        rz = np.multiply(ut, sin)
        return wheel_load_coefficients(self.mass, (gx, gy, gz), (rx, ry, rz), self.gravity,
                                       self.a1, self.b1, self.free_axle)


# --------------------------------------------------------------------------------------
# Force systems of the load cases: (F, M) with F (N) and M about the origin (N·mm), each a
# triple of arrays.

_Vec = tuple[FloatArray, FloatArray, FloatArray]
_Source = tuple[_Vec, _Vec]


@dataclass(frozen=True)
class _Case:
    """One sense (braking, tangential) of a load case: the machine's force system, that
    of 1 kg at the load point, the uniform field on the machine (gravity with braking,
    m/s²) and the force on 1 kg of load (N/kg, arrays)."""

    machine: _Source
    load: _Source
    field: tuple[float, float, float]
    load_field: _Vec
#: The linear four-wheel loads f = W/4 + s_x·(W·ξ)/4 + s_z·(W·ζ)/4 of O11…O14 (eqs. 26–29)
#: as coefficients of (W, W·ξ, W·ζ).
_FOUR_LINES = tuple((0.25, 0.25 * sx, 0.25 * sz) for sx, sz in WHEEL_SIGNS)
#: The largest no-tension wheel load is the greatest of W/4 + (±W·ξ ± W·ζ)/4 (no wheel
#: lifted) and (±W·ξ ± W·ζ)/2 (one lifted: the nearest corner), docs/model.md "Load cases".
_MOST_LINES = tuple((0.25, 0.25 * sx, 0.25 * sz) for sx, sz in WHEEL_SIGNS) + tuple(
    (0.0, 0.5 * sx, 0.5 * sz) for sx, sz in WHEEL_SIGNS)


def _three_point_lines(free_axle: FreeAxle) -> tuple[tuple[float, float, float], ...]:
    """The three-point loads of O11…O14 as coefficients of (W, W·ξ, W·ζ) (docs/model.md
    "Axle free: three points")."""
    if free_axle == "front":
        return ((0.25, 0.0, 0.25), (0.25, 0.5, -0.25), (0.25, 0.0, 0.25), (0.25, -0.5, -0.25))
    return ((0.25, 0.5, 0.25), (0.25, 0.0, -0.25), (0.25, -0.5, 0.25), (0.25, 0.0, -0.25))


def _v3(items: Any) -> _Vec:
    """Three arrays as a triple (of a generator of three)."""
    a = tuple(items)
    return a[0], a[1], a[2]


def _cross(a: Sequence[Any], b: Sequence[Any]) -> _Vec:
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _add(a: _Source, b: _Source) -> _Source:
    return (_v3(a[0][i] + b[0][i] for i in range(3)), _v3(a[1][i] + b[1][i] for i in range(3)))


def _scale(a: _Source, k: Any) -> _Source:
    return (_v3(k * e for e in a[0]), _v3(k * e for e in a[1]))


def _combine(a: _Source, b: _Source, ka: float, kb: float) -> _Source:
    return _add(_scale(a, ka), _scale(b, kb))


def machine_gravity(machine: Machine) -> FloatArray:
    """Gravity in the machine frame for the machine's ``[track]`` cant and gradient, m/s².

    :func:`railspectrum.gravity.gravity_vector` of ``machine.track`` (docs/model.md
    "Tilted gravity: cant and gradient").
    """
    t = machine.track
    return gravity_vector(t.cant_mm, t.gradient_permille, t.cant_base_mm)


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
    the allowable mass m_t, or the tool plus the payload asked for. ``support_model`` is
    the support the wheel loads are of: the model asked for (``"no-tension"``,
    ``"linear"``) with the axle locked, ``"three-point"`` where the duty frees the axle.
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
    payload_kg: float | None
    load_kg: float
    given_payload_kg: float | None
    permitted: bool
    reduced_force_kN: tuple[float, float, float]
    reduced_moment_kNm: tuple[float, float, float]
    resultant_mm: tuple[float, float]
    wheel_loads_kN: dict[str, float]
    support_model: str
    cant_mm: float
    gradient_permille: float
    duty: Duty
    wheel_lift_kg: float | None = None
    """The wheel-lift limit after its factor; ``None`` where unlimited or not part of the
    duty (``duty.wheel_lift_factor is None``)."""
    min_wheel_load_kg: float | None = None
    """The minimum-wheel-load mass; ``None`` where unlimited or not part of the duty."""
    max_wheel_load_kg: float | None = None
    """The mass up to which no wheel exceeds the track's wheel-load limit; ``None`` where
    unlimited or the track has no limit."""
    max_wheel_load_kN: float | None = None
    """The track's wheel-load limit, kN (``track.max_wheel_load_kN``); ``None``: none."""
    rail_response: dict[str, dict[str, float]] | None = None
    """The track's response at the loads of the wheels (docs/model.md "The track"): rail
    (``"plus_x"``, ``"minus_x"``) → :data:`railspectrum.track.TRACK_QUANTITIES` → value;
    ``None`` where the track has no structure."""
    track_limits: dict[str, tuple[float, float | None]] | None = None
    """The track structure's limits given: name of :data:`LIMITS` (``"max-rail-stress"``)
    → (the limit in its unit, the mass up to which it holds, kg, ``None``: unlimited)."""
    load_case: dict[str, Any] | None = None
    """The duty's load case at this configuration (docs/model.md "Load cases"): its keys
    (:data:`railspectrum.loadcase.LOAD_CASE_KEYS`), ``wind_pressure_Pa``, the governing
    ``wind_direction_deg`` (toward; ``None`` without wind), ``wind_force_kN`` and
    ``inertia_force_kN`` (x, y, z on machine and load together, at ``load_kg``); ``None``
    for a static duty."""

    @property
    def tool_permitted(self) -> bool:
        """False where the rated total mass is below the tool's own mass: "not permitted:
        the tool alone exceeds the rating" (``payload_kg`` is then ``None``)."""
        return self.payload_kg is not None

    @property
    def track_force_kN(self) -> tuple[float, float]:
        """Force of the machine on the track in the track's plane, (across, along), kN.

        The components of F_o in the support plane: zero on level track; on cant or a
        gradient the flanges and brakes carry it.
        """
        return self.reduced_force_kN[0], self.reduced_force_kN[2]

    def to_json_dict(self) -> dict[str, Any]:
        """The ``point --json`` document of docs/interfaces.md (plus compatible extras)."""
        allowable: dict[str, float | None] = {"stability": self.mts_kg,
                                              "wheel_lift": self.wheel_lift_kg,
                                              "min_wheel_load": self.min_wheel_load_kg}
        allowable.update(self.mti_kg)
        if self.max_wheel_load_kN is not None:
            allowable["max_wheel_load"] = self.max_wheel_load_kg
        for name, (_, mass) in (self.track_limits or {}).items():
            allowable[name.replace("-", "_")] = mass
        allowable["total"] = self.mt_kg
        duty = self.duty
        doc: dict[str, Any] = {
            "machine": self.machine,
            "duty": duty.name,
            "axle": duty.axle,
            "duty_factors": {"stability_factor": duty.stability_factor,
                             "wheel_lift_factor": duty.wheel_lift_factor,
                             "hydraulic_factor": duty.hydraulic_factor,
                             "min_wheel_load_kN": duty.min_wheel_load_kN,
                             **({} if self.load_case is None else
                                {k: getattr(duty, k) for k in LOAD_CASE_KEYS})},
            "slew_deg": self.slew_deg,
            "strokes_mm": list(self.strokes_mm),
            "joint_angles_deg": list(self.joint_angles_deg),
            "tip_mm": {"reach": self.tip_reach_mm, "height": self.tip_height_mm},
            "load_point_mm": list(self.load_point_mm),
            "in_working_field": self.in_working_field,
            "allowable_mass_kg": allowable,
            "limited_by": self.limited_by,
            "payload_kg": self.payload_kg,
            "permitted": self.tool_permitted,
            "reduced_force_kN": list(self.reduced_force_kN),
            "reduced_moment_kNm": list(self.reduced_moment_kNm),
            "resultant_mm": {"x": self.resultant_mm[0], "z": self.resultant_mm[1]},
            "wheel_loads_kN": {k: _finite_or_none(v) for k, v in self.wheel_loads_kN.items()},
            "support_model": self.support_model,
            "track": {"cant_mm": self.cant_mm, "gradient_permille": self.gradient_permille},
            "track_force_kN": {"across": self.track_force_kN[0],
                               "along": self.track_force_kN[1]},
            "twist_moment_kNm": self.reduced_moment_kNm[1],
        }
        if self.max_wheel_load_kN is not None:
            doc["max_wheel_load_kN"] = self.max_wheel_load_kN
            worst = max((v for v in self.wheel_loads_kN.values() if math.isfinite(v)),
                        default=math.nan)
            doc["wheel_load_limit_exceeded"] = bool(worst > self.max_wheel_load_kN * (1 + 1e-12))
        if self.rail_response is not None:
            doc["rail_response"] = {rail: {q: _finite_or_none(v) for q, v in values.items()}
                                    for rail, values in self.rail_response.items()}
            doc["track_limits"] = {
                _TRACK_LIMIT_KEYS[name]: limit
                for name, (limit, _) in (self.track_limits or {}).items()}
        if self.load_case is not None:
            doc["load_case"] = self.load_case
        if not self.tool_permitted:
            doc["not_permitted"] = "the tool alone exceeds the rating"
        if self.given_payload_kg is not None:
            doc["load"] = {"payload_kg": self.given_payload_kg, "total_kg": self.load_kg,
                           "permitted": self.permitted,
                           "forbidden_by": None if self.permitted else self.limited_by}
        return doc



#: PointResult's names before they took the unit style of its JSON (``_kN``, ``_kNm``): old
#: name → new name, each kept as a deprecated alias that says the new one.
_DEPRECATED_NAMES = {"wheel_loads_kn": "wheel_loads_kN", "reduced_force_kn": "reduced_force_kN",
                     "reduced_moment_knm": "reduced_moment_kNm",
                     "max_wheel_load_kn": "max_wheel_load_kN",
                     "track_force_kn": "track_force_kN"}


def _deprecated_alias(old: str, new: str) -> property:
    def alias(self: PointResult) -> Any:
        import warnings

        warnings.warn(f"PointResult.{old} is deprecated; use PointResult.{new}",
                      DeprecationWarning, stacklevel=2)
        return getattr(self, new)

    alias.__doc__ = f"Deprecated: :attr:`{new}` (the same value)."
    return property(alias)


for _old, _new in _DEPRECATED_NAMES.items():
    setattr(PointResult, _old, _deprecated_alias(_old, _new))
del _old, _new


def evaluate_point(
    machine: Machine,
    slew_deg: float,
    strokes_mm: ArrayLike,
    support: SupportModel = "no-tension",
    gravity: ArrayLike | None = None,
    payload_kg: float | None = None,
    duty: Duty | str | None = None,
) -> PointResult:
    """Evaluate one configuration: :class:`Engine` at one slew angle and one position.

    docs/model.md "The sweep" (one of its configurations) and the sections of the
    equations it evaluates (module docstring).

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
    duty
        The duty (or its name) to rate for; default the machine's first.

    Returns
    -------
    PointResult

    Raises
    ------
    railspectrum.errors.InputError
        If the slew angle is not finite, the strokes are not three finite lengths within
        their cylinders' ranges, the payload is not a finite number ≥ 0, or ``gravity``,
        ``support`` or ``duty`` is bad (:class:`Engine`). One line, naming the argument.
    """
    machine = require_machine(machine, "evaluate_point")
    slew_deg = real_argument(slew_deg, "slew_deg: must be a finite angle in degrees")
    if not (math.isfinite(slew_deg) and abs(slew_deg) <= 3600.0):
        raise InputError(f"slew_deg: must be a finite angle in degrees within ±3,600°, got "
                         f"{slew_deg:g}")
    try:
        c = np.asarray(strokes_mm, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"strokes_mm: give three lengths (C3, C4, C5) in mm, got "
                         f"{shown(strokes_mm)}") from None
    if c.size != 3:
        raise InputError(f"strokes_mm: give three lengths (C3, C4, C5) in mm, got {c.size}")
    c = c.reshape(3)
    for k, cyl in enumerate(machine.cylinders):
        if not math.isfinite(c[k]):
            raise InputError(f"strokes_mm: {CYLINDER_NAMES[k]} length must be a finite "
                             f"number of mm, got {c[k]:g}")
        if not (cyl.length_min_mm <= c[k] <= cyl.length_max_mm):
            raise InputError(
                f"strokes_mm: {CYLINDER_NAMES[k]} length {c[k]:g} mm is outside its range "
                f"{cyl.length_min_mm:g}…{cyl.length_max_mm:g} mm"
            )
    if payload_kg is not None:
        payload_kg = real_argument(payload_kg, "payload_kg: must be a finite number ≥ 0 kg")
    if payload_kg is not None and not (math.isfinite(payload_kg) and payload_kg >= 0):
        raise InputError(f"payload_kg: must be a finite number ≥ 0 kg, got {payload_kg:g}")
    pose = arm_pose(machine, c[:, None])
    engine = Engine(machine, pose, gravity, support, duty)
    load = None if payload_kg is None else machine.tool.mass_kg + payload_kg
    b = engine.evaluate([slew_deg], load_kg=load)
    mt = float(b.mt_kg[0, 0])
    force = b.force_n[:, 0, 0]
    moment = b.moment_nmm[:, 0, 0]
    _, ex, ez = resultant_point(force, moment)
    load_point = to_absolute(pose.u["load"], pose.v["load"], math.radians(slew_deg),
                             engine.axis_x)
    return PointResult(
        machine=machine.name,
        slew_deg=float(slew_deg),
        strokes_mm=(float(c[0]), float(c[1]), float(c[2])),
        joint_angles_deg=_triple(np.degrees(pose.theta_rad[:, 0])),
        tip_reach_mm=float(pose.u["O6"][0]),
        tip_height_mm=float(pose.v["O6"][0]),
        load_point_mm=(float(load_point[0][0]), float(load_point[1][0]),
                       float(load_point[2][0])),
        in_working_field=bool(field_mask(machine, pose)[0]
                              and slew_mask(machine, np.array([float(slew_deg)]))[0]),
        mts_kg=_finite_or_none(float(b.mts_kg[0, 0])),
        mti_kg={name: _finite_or_none(float(b.mti_kg[k, 0, 0]))
                for k, name in enumerate(CYLINDER_NAMES)},
        mt_kg=mt,
        limited_by=LIMITS[int(b.limited_by[0, 0])],
        payload_kg=(max(mt - machine.tool.mass_kg, 0.0)
                    if mt > 0.0 and machine.tool.mass_kg <= mt * (1.0 + 1e-12) else None),
        load_kg=float(b.load_kg[0, 0]),
        given_payload_kg=payload_kg,
        permitted=bool(b.permitted[0, 0]),
        reduced_force_kN=_triple(force / 1e3),
        reduced_moment_kNm=_triple(moment / 1e6),
        resultant_mm=(float(ex), float(ez)),
        wheel_loads_kN={name: float(b.wheel_n[k, 0, 0]) / 1e3 for k, name in enumerate(WHEELS)},
        support_model="three-point" if engine.free_axle != "none" else support,
        cant_mm=machine.track.cant_mm,
        gradient_permille=machine.track.gradient_permille,
        duty=engine.duty,
        wheel_lift_kg=None if b.wheel_lift_kg is None
        else _finite_or_none(float(b.wheel_lift_kg[0, 0])),
        min_wheel_load_kg=None if b.min_wheel_load_kg is None
        else _finite_or_none(float(b.min_wheel_load_kg[0, 0])),
        max_wheel_load_kg=None if b.max_wheel_load_kg is None
        else _finite_or_none(float(b.max_wheel_load_kg[0, 0])),
        max_wheel_load_kN=machine.track.max_wheel_load_kN,
        rail_response=None if engine.structure is None else _rail_response(
            engine.structure, b.wheel_n[:, 0, 0]),
        track_limits=None if engine.structure is None else {
            name: (limit, None if b.track_limits_kg is None else _finite_or_none(
                float(b.track_limits_kg[TRACK_LIMITS.index(name), 0, 0])))
            for name, (_, _, limit) in engine.structure.limits().items()},
        load_case=_point_load_case(engine, b),
    )


def _point_load_case(engine: Engine, b: Block) -> dict[str, Any] | None:
    """:attr:`PointResult.load_case` of a one-configuration block."""
    lc = engine.load_case
    if lc is None:
        return None
    mass = float(b.load_kg[0, 0])
    wind = np.zeros(3)
    way = None
    if b.wind_direction_deg is not None:
        way = float(b.wind_direction_deg[0, 0])
        h1, h2 = engine._basis
        psi = math.radians(way)
        area = engine._loads.area_m2 + lc.load_area_m2_per_t * mass / 1000.0
        wind = lc.pressure_pa * area * (math.cos(psi) * h1 + math.sin(psi) * h2)
    weight = (engine.mass + lc.hoist_factor * mass) * engine.gravity
    inertia = b.force_n[:, 0, 0] - weight - wind
    return {**lc.as_dict(), "wind_pressure_Pa": lc.pressure_pa, "wind_direction_deg": way,
            "wind_force_kN": [float(x) / 1e3 for x in wind],
            "inertia_force_kN": [float(x) / 1e3 for x in inertia]}


#: The machine-file key of each track limit (the ``point --json`` ``track_limits`` keys).
_TRACK_LIMIT_KEYS = {"max-rail-stress": "max_rail_stress_MPa",
                     "max-rail-seat-load": "max_rail_seat_load_kN",
                     "max-ballast-pressure": "max_ballast_pressure_kPa"}


def _rail_response(structure: TrackStructure, wheel_n: FloatArray
                   ) -> dict[str, dict[str, float]]:
    """Each rail's response to the four wheel loads ``wheel_n`` (N)."""
    out: dict[str, dict[str, float]] = {}
    for rail, (i, j) in (("plus_x", (0, 1)), ("minus_x", (2, 3))):
        values = rail_response(wheel_n[i], wheel_n[j], structure)
        out[rail] = {q: float(v) for q, v in values.items()}
    return out


def _triple(a: NDArray[np.float64]) -> tuple[float, float, float]:
    return float(a[0]), float(a[1]), float(a[2])
