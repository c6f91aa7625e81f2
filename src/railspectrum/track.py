"""What the track feels: rail bending, rail-seat load and ballast pressure.

Each rail is a beam on an elastic (Winkler) foundation, loaded by the two wheels of the
machine that stand on it (docs/model.md "The track"). One function per model, in the
style of pvlib: every argument and result carries its unit in its name (N, mm, N·mm, MPa).

The method is Zimmermann's, as used in track design: the continuously supported rail of
bending stiffness E·I on a foundation of modulus u (support force per unit length of rail
per unit deflection, N/mm per mm = N/mm²), with the characteristic length
L = (4·E·I/u)^(1/4) and the influence lines η, μ of one wheel load. The rail-seat load of a
sleeper is the foundation's reaction over one sleeper spacing, and the ballast pressure is
that load over the effective bearing area under one rail seat.

References
----------
.. [1] H. Zimmermann, *Die Berechnung des Eisenbahnoberbaues*, Ernst & Sohn, Berlin, 1888
   (2nd ed. 1930): the long beam on an elastic foundation under a point load.
.. [2] M. Hetényi, *Beams on Elastic Foundation*, University of Michigan Press, 1946,
   ch. II: w(x) = Q·β/(2k)·e^(−βx)(cos βx + sin βx), M(x) = Q/(4β)·e^(−βx)(cos βx − sin βx),
   β = (k/(4EI))^(1/4) = 1/L.
.. [3] J. Eisenmann, "Die Schiene als Tragbalken", *Eisenbahningenieur* 55 (1969) and
   J. Eisenmann in *Der Eisenbahnbau*, Tetzlaff (the track-design use of [1]: the
   rail-seat load F_s = u·a·w_max of a sleeper at spacing a, and the mean ballast
   pressure under the sleeper p = F_s / A_bearing).
.. [4] C. Esveld, *Modern Railway Track*, 2nd ed., MRT-Productions, 2001, §5.3
   (Zimmermann's method, the influence lines η and μ and the superposition of wheels) and
   §5.5 (rail-seat load and ballast pressure).
.. [5] EN 13674-1:2011+A1:2017, *Railway applications — Track — Rail — Part 1: Vignole
   railway rails 46 kg/m and above*, Annex A (the profiles' section properties).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "RAIL_E_N_MM2",
    "RAIL_PROFILES",
    "TRACK_QUANTITIES",
    "RailProfile",
    "TrackStructure",
    "ballast_pressure_kPa",
    "characteristic_length_mm",
    "eta",
    "mu",
    "rail_lines",
    "rail_response",
    "seat_load_n",
    "under_wheel",
]

FloatArray = NDArray[np.float64]

#: Young's modulus of rail steel, N/mm² (EN 13674-1 rails; Esveld [4] §5.3).
RAIL_E_N_MM2 = 210_000.0


@dataclass(frozen=True)
class RailProfile:
    """A rail profile's section properties about its horizontal axis (EN 13674-1 [5]).

    Attributes
    ----------
    name
        The profile's designation (``"60E1"``).
    i_cm4
        I_x, the second moment of area, cm⁴.
    w_head_cm3
        W_x at the head (the top fibre), cm³.
    w_foot_cm3
        W_x at the foot (the bottom fibre), cm³.
    """

    name: str
    i_cm4: float
    w_head_cm3: float
    w_foot_cm3: float

    @property
    def ei_nmm2(self) -> float:
        """E·I with E = :data:`RAIL_E_N_MM2`, N·mm²."""
        return RAIL_E_N_MM2 * self.i_cm4 * 1e4


#: The rail profiles by name: EN 13674-1:2011+A1:2017 [5], Annex A, the calculated section
#: properties of each profile (I_x cm⁴; W_x head and foot cm³), as tabulated there and in
#: the rolling mills' data sheets of the same profiles.
RAIL_PROFILES: dict[str, RailProfile] = {
    "60E1": RailProfile("60E1", 3038.3, 333.6, 375.5),
    "54E1": RailProfile("54E1", 2337.9, 275.5, 311.2),
    "49E1": RailProfile("49E1", 1816.0, 240.3, 247.5),
}

#: The track's quantities per rail, in the order of the ``positions.parquet`` columns
#: ``rail_plus_x_<quantity>`` and ``rail_minus_x_<quantity>`` (docs/interfaces.md).
TRACK_QUANTITIES = ("deflection_mm", "moment_kNm", "stress_foot_MPa", "stress_head_MPa",
                    "seat_load_kN", "ballast_pressure_kPa")


def characteristic_length_mm(ei_nmm2: float, modulus_n_mm2: float) -> float:
    """The rail's characteristic length L = (4·E·I/u)^(1/4), mm (Zimmermann [1], [2]).

    Parameters
    ----------
    ei_nmm2
        The rail's bending stiffness E·I, N·mm².
    modulus_n_mm2
        The foundation modulus u of one rail: support force per mm of rail per mm of
        deflection, N/mm².

    Returns
    -------
    float
        L, mm (about 700–1000 mm for main-line track).
    """
    return float((4.0 * ei_nmm2 / modulus_n_mm2) ** 0.25)


def eta(xi: ArrayLike) -> FloatArray:
    """The deflection influence line η(ξ) = e^(−ξ)(cos ξ + sin ξ), ξ = |x|/L (dimensionless).

    η(0) = 1; w(x) = Q/(2·u·L)·η(|x|/L) under one load Q at x = 0 ([2] ch. II, [4] §5.3).
    """
    x = np.abs(np.asarray(xi, dtype=float))
    out: FloatArray = np.exp(-x) * (np.cos(x) + np.sin(x))
    return out


def mu(xi: ArrayLike) -> FloatArray:
    """The moment influence line μ(ξ) = e^(−ξ)(cos ξ − sin ξ), ξ = |x|/L (dimensionless).

    μ(0) = 1; M(x) = Q·L/4·μ(|x|/L) under one load Q at x = 0, positive sagging (the
    foot in tension) ([2] ch. II, [4] §5.3). Its least value is −e^(−π/2) ≈ −0.208 at ξ =
    π/2: the hogging moment beside a load.
    """
    x = np.abs(np.asarray(xi, dtype=float))
    out: FloatArray = np.exp(-x) * (np.cos(x) - np.sin(x))
    return out


def rail_lines(x_mm: ArrayLike, loads_n: ArrayLike, load_x_mm: ArrayLike, ei_nmm2: float,
               modulus_n_mm2: float) -> tuple[FloatArray, FloatArray]:
    """The deflection and bending moment along a rail under wheel loads, by superposition.

    Parameters
    ----------
    x_mm
        Where along the rail, mm.
    loads_n
        The wheel loads Q_k, N (downward positive).
    load_x_mm
        Where they stand along the rail, mm.
    ei_nmm2, modulus_n_mm2
        E·I, N·mm², and the foundation modulus u, N/mm².

    Returns
    -------
    w_mm, moment_nmm
        w(x) = Σ Q_k/(2·u·L)·η(|x − x_k|/L), mm (downward positive), and M(x) = Σ Q_k·L/4 ·
        μ(|x − x_k|/L), N·mm (sagging positive), each of the shape of ``x_mm``.
    """
    x = np.asarray(x_mm, dtype=float)
    q = np.atleast_1d(np.asarray(loads_n, dtype=float))
    xk = np.atleast_1d(np.asarray(load_x_mm, dtype=float))
    length = characteristic_length_mm(ei_nmm2, modulus_n_mm2)
    w = np.zeros(x.shape)
    m = np.zeros(x.shape)
    for qk, at in zip(q, xk, strict=True):
        xi = np.abs(x - at) / length
        w += qk / (2.0 * modulus_n_mm2 * length) * eta(xi)
        m += qk * length / 4.0 * mu(xi)
    return w, m


def under_wheel(q_n: ArrayLike, partner_n: ArrayLike, distance_mm: float, ei_nmm2: float,
                modulus_n_mm2: float, dynamic_factor: float = 1.0
                ) -> tuple[FloatArray, FloatArray]:
    """Deflection and moment under a wheel with one more wheel on its rail ([4] §5.3).

    w = φ_d·(Q_i + Q_j·η(d/L))/(2·u·L), M = φ_d·L/4·(Q_i + Q_j·μ(d/L)).

    Parameters
    ----------
    q_n
        Q_i, the load of the wheel, N.
    partner_n
        Q_j, the load of the other wheel of that rail, N.
    distance_mm
        d, the distance between the two wheels along the rail (2·b1), mm.
    ei_nmm2, modulus_n_mm2
        E·I, N·mm², and u, N/mm².
    dynamic_factor
        φ_d ≥ 1 on both loads (1: static).

    Returns
    -------
    w_mm, moment_nmm
        Under wheel i: mm and N·mm.
    """
    length = characteristic_length_mm(ei_nmm2, modulus_n_mm2)
    xi = distance_mm / length
    qi = np.asarray(q_n, dtype=float)
    qj = np.asarray(partner_n, dtype=float)
    w = dynamic_factor * (qi + qj * float(eta(xi))) / (2.0 * modulus_n_mm2 * length)
    m = dynamic_factor * length / 4.0 * (qi + qj * float(mu(xi)))
    return np.asarray(w, dtype=float), np.asarray(m, dtype=float)


def seat_load_n(w_mm: ArrayLike, modulus_n_mm2: float, spacing_mm: float) -> FloatArray:
    """The rail-seat load of the sleeper under the largest deflection, F_s = u·a·w, N.

    The foundation's reaction u·w over the length a of rail one sleeper supports
    (Zimmermann's equivalent continuous support of discrete sleepers; Eisenmann [3],
    Esveld [4] §5.5).
    """
    out: FloatArray = modulus_n_mm2 * spacing_mm * np.asarray(w_mm, dtype=float)
    return out


def ballast_pressure_kPa(seat_n: ArrayLike, bearing_mm: tuple[float, float]) -> FloatArray:
    """The mean ballast pressure under one rail seat, p = F_s/(b·l), kPa.

    ``bearing_mm``: (b, l), the effective width and length of the sleeper's bearing area
    under one rail seat, mm (Eisenmann [3], Esveld [4] §5.5). N/mm² = MPa = 1000 kPa.
    """
    out: FloatArray = np.asarray(seat_n, dtype=float) / (bearing_mm[0] * bearing_mm[1]) * 1e3
    return out


@dataclass(frozen=True)
class TrackStructure:
    """The track under the machine: rail, sleepers and bed, and its limits (``[track]``).

    Attributes
    ----------
    ei_nmm2
        The rail's E·I, N·mm².
    w_foot_mm3, w_head_mm3
        The rail's section moduli at the foot and at the head, mm³.
    spacing_mm
        The sleeper spacing a, mm.
    modulus_n_mm2
        The foundation modulus u of one rail, N/mm².
    bearing_mm
        (b, l), the effective bearing area under one rail seat, mm.
    dynamic_factor
        φ_d on the wheel loads.
    wheel_distance_mm
        d = 2·b1, the distance of a rail's two wheels, mm.
    max_stress_MPa, max_seat_load_kN, max_ballast_pressure_kPa
        The track's limits (``None``: none): the larger of foot and head stress, MPa; the
        rail-seat load, kN; the ballast pressure, kPa.
    """

    ei_nmm2: float
    w_foot_mm3: float
    w_head_mm3: float
    spacing_mm: float
    modulus_n_mm2: float
    bearing_mm: tuple[float, float]
    dynamic_factor: float
    wheel_distance_mm: float
    max_stress_MPa: float | None = None
    max_seat_load_kN: float | None = None
    max_ballast_pressure_kPa: float | None = None

    @property
    def length_mm(self) -> float:
        """L, mm (:func:`characteristic_length_mm`)."""
        return characteristic_length_mm(self.ei_nmm2, self.modulus_n_mm2)

    def factors(self) -> dict[str, tuple[float, float]]:
        """Each quantity of :data:`TRACK_QUANTITIES` under wheel i as s·(Q_i + c·Q_j).

        Returns
        -------
        dict
            quantity → (s, c): its unit per N of wheel load, and the share c of the other
            wheel's load (η(d/L) for the deflection and what follows from it, μ(d/L) for
            the moment and stresses).
        """
        length = self.length_mm
        xi = self.wheel_distance_mm / length
        e, m = float(eta(xi)), float(mu(xi))
        phi = self.dynamic_factor
        w = phi / (2.0 * self.modulus_n_mm2 * length)  # mm per N
        moment = phi * length / 4.0  # N·mm per N
        seat = w * self.modulus_n_mm2 * self.spacing_mm  # N per N
        return {
            "deflection_mm": (w, e),
            "moment_kNm": (moment / 1e6, m),
            "stress_foot_MPa": (moment / self.w_foot_mm3, m),
            "stress_head_MPa": (moment / self.w_head_mm3, m),
            "seat_load_kN": (seat / 1e3, e),
            "ballast_pressure_kPa": (seat / (self.bearing_mm[0] * self.bearing_mm[1]) * 1e3,
                                     e),
        }

    def limits(self) -> dict[str, tuple[float, float, float]]:
        """The limits given, as (s, c, limit) of :meth:`factors` (the stress: the smaller
        section modulus, so the larger of foot and head stress); name → tuple."""
        f = self.factors()
        out: dict[str, tuple[float, float, float]] = {}
        if self.max_stress_MPa is not None:
            s, c = f["stress_foot_MPa"] if self.w_foot_mm3 <= self.w_head_mm3 \
                else f["stress_head_MPa"]
            out["max-rail-stress"] = (s, c, self.max_stress_MPa)
        if self.max_seat_load_kN is not None:
            out["max-rail-seat-load"] = (*f["seat_load_kN"], self.max_seat_load_kN)
        if self.max_ballast_pressure_kPa is not None:
            out["max-ballast-pressure"] = (*f["ballast_pressure_kPa"],
                                           self.max_ballast_pressure_kPa)
        return out

    def to_json_dict(self) -> dict[str, Any]:
        """The structure as computed with (summary.json ``settings.track.structure``)."""
        return {"EI_kNm2": self.ei_nmm2 / 1e9, "W_foot_cm3": self.w_foot_mm3 / 1e3,
                "W_head_cm3": self.w_head_mm3 / 1e3, "sleeper_spacing_mm": self.spacing_mm,
                "track_modulus_N_mm2": self.modulus_n_mm2,
                "sleeper_bearing_mm": list(self.bearing_mm),
                "dynamic_factor": self.dynamic_factor,
                "characteristic_length_mm": self.length_mm,
                "max_rail_stress_MPa": self.max_stress_MPa,
                "max_rail_seat_load_kN": self.max_seat_load_kN,
                "max_ballast_pressure_kPa": self.max_ballast_pressure_kPa}


def rail_response(q1_n: ArrayLike, q2_n: ArrayLike, structure: TrackStructure
                  ) -> dict[str, FloatArray]:
    """The rail's largest response under its two wheels (docs/model.md "The track").

    Each quantity is the larger of its values under the two wheels (:func:`under_wheel`);
    since η(d/L) < 1 and μ(d/L) < 1 that is under the heavier wheel. NaN loads (no static
    solution) give NaN.

    Parameters
    ----------
    q1_n, q2_n
        The loads of the rail's two wheels, N (any matching shapes).
    structure
        The track (:class:`TrackStructure`).

    Returns
    -------
    dict
        :data:`TRACK_QUANTITIES` → values: deflection mm, moment kNm, stresses MPa (foot
        in tension, head in compression, both as positive numbers for a sagging moment),
        rail-seat load kN, ballast pressure kPa.
    """
    a = np.asarray(q1_n, dtype=float)
    b = np.asarray(q2_n, dtype=float)
    missing = np.isnan(a) | np.isnan(b)
    # Every quantity is s·max(a + c·b, b + c·a) with s > 0 and one of two influence values
    # c (η for deflection, seat load and ballast, μ for the moment and the stresses): the
    # larger of the two sums is formed once per c and scaled (rounding is monotonic, so
    # s·max(x, y) is max(s·x, s·y) to the bit).
    larger: dict[float, FloatArray] = {}
    out: dict[str, FloatArray] = {}
    for name, (s, c) in structure.factors().items():
        if c not in larger:
            larger[c] = np.where(missing, np.nan, np.fmax(a + c * b, b + c * a))
        out[name] = s * larger[c]
    return out
