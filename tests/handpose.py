"""One pose of the default machine, worked out by hand from Table 1 and the file's estimates.

The test modules that mirror the physics (test_kinematics, test_hydraulics, test_stability,
test_sweep) compare the package with these numbers. Nothing here calls the package: every
point is written as the arithmetic a reader can follow, with r3 = √3.

Values from the paper's Table 1: s1y = 1150, s2 = (570, 860), s3 = 1630, s4 = 3210,
s5 = 2200 mm; m1 = 9000, m2 = 7800, m3 = 1000, m4 = 1500, m5 = 625 kg; a1 = 717,
b1 = 2400 mm. Estimates of ``machines/default-22t.toml`` (Table 1 is silent): the centres
of mass t1 = (0, 600, 0), t2 = (−900, 600), t3 = (815, 100), t4 = (1500, 200),
t5 = (900, 80); the cylinder pins b3 = (200, −700), a3 = (950, −150), b4 = (−1300, 300),
a4 = (671, −436), b5 = (−2000, 640), a5 = (−499, 26); the cylinder masses 2 × 150, 300,
220 kg; the hook 200 kg hanging at the arm tip (load offset 0).

The pose: joint angles θ3 = 30°, θ4 = −60°, θ5 = −90° (inside the strokes: θ3 0…65°,
θ4 −100…−30°, θ5 −155…−40°), so the pitch angles (eq. 5) are φ3 = 30°, φ4 = −30°,
φ5 = −120°. A member at pitch φ maps its frame's (x, y) to R(φ)(x, y) =
(x·cos φ − y·sin φ, x·sin φ + y·cos φ), and

    cos 30° = √3/2,  sin 30° = 1/2;   cos(−30°) = √3/2,  sin(−30°) = −1/2;
    cos(−120°) = −1/2,  sin(−120°) = −√3/2.

Coordinates are (u, v) in the boom plane: u the horizontal distance from the slew axis,
v the height above the support plane, mm.
"""

from __future__ import annotations

import math

R3 = math.sqrt(3.0)

#: Joint angles θ3, θ4, θ5 and pitch angles φ3, φ4, φ5 (eqs. 4, 5), degrees.
THETA_DEG = (30.0, -60.0, -90.0)
PHI_DEG = (30.0, -30.0, -120.0)

#: Planar points of the pose, (u, v) mm.
POINTS: dict[str, tuple[float, float]] = {
    # Platform (pitch 0): boom foot O3 = (s2x, s1y + s2y) = (570, 1150 + 860).
    "O3": (570.0, 2010.0),
    # Platform centre of mass: (t2x, s1y + t2y) = (−900, 1150 + 600).
    "G2": (-900.0, 1750.0),
    # C3 base pin on the platform: O3 + b3 = (570 + 200, 2010 − 700).
    "B3": (770.0, 1310.0),
    # L3 at φ3 = 30°. A3 = O3 + R(30°)(950, −150)
    #   = (570 + 950·√3/2 + 150/2, 2010 + 950/2 − 150·√3/2).
    "A3": (645.0 + 475.0 * R3, 2485.0 - 75.0 * R3),
    # G3 = O3 + R(30°)(815, 100) = (570 + 815·√3/2 − 100/2, 2010 + 815/2 + 100·√3/2).
    "G3": (520.0 + 407.5 * R3, 2417.5 + 50.0 * R3),
    # O4 = O3 + s3·(cos 30°, sin 30°) = (570 + 1630·√3/2, 2010 + 1630/2).
    "O4": (570.0 + 815.0 * R3, 2825.0),
    # C4 base pin on L3: B4 = O4 + R(30°)(−1300, 300)
    #   = O4 + (−1300·√3/2 − 300/2, −1300/2 + 300·√3/2) = O4 + (−650·√3 − 150, −650 + 150·√3).
    "B4": (420.0 + 165.0 * R3, 2175.0 + 150.0 * R3),
    # L4 at φ4 = −30°. A4 = O4 + R(−30°)(671, −436)
    #   = O4 + (671·√3/2 − 436/2, −671/2 − 436·√3/2).
    "A4": (352.0 + 1150.5 * R3, 2489.5 - 218.0 * R3),
    # G4 = O4 + R(−30°)(1500, 200) = O4 + (1500·√3/2 + 200/2, −1500/2 + 200·√3/2).
    "G4": (670.0 + 1565.0 * R3, 2075.0 + 100.0 * R3),
    # O5 = O4 + s4·(cos(−30°), sin(−30°)) = O4 + (3210·√3/2, −3210/2).
    "O5": (570.0 + 2420.0 * R3, 1220.0),
    # C5 base pin on L4: B5 = O5 + R(−30°)(−2000, 640)
    #   = O5 + (−2000·√3/2 + 640/2, 2000/2 + 640·√3/2).
    "B5": (890.0 + 1420.0 * R3, 2220.0 + 320.0 * R3),
    # L5 at φ5 = −120°. A5 = O5 + R(−120°)(−499, 26)
    #   = O5 + (499/2 + 26·√3/2, 499·√3/2 − 26/2).
    "A5": (819.5 + 2433.0 * R3, 1207.0 + 249.5 * R3),
    # G5 = O5 + R(−120°)(900, 80) = O5 + (−900/2 + 80·√3/2, −900·√3/2 − 80/2).
    "G5": (120.0 + 2460.0 * R3, 1180.0 - 450.0 * R3),
    # Arm tip O6 = O5 + s5·(cos(−120°), sin(−120°)) = O5 + (−2200/2, −2200·√3/2).
    "O6": (-530.0 + 2420.0 * R3, 1220.0 - 1100.0 * R3),
}
#: The load hangs at the arm tip (load offset 0, eq. 10).
POINTS["load"] = POINTS["O6"]


def _distance(p: str, q: str) -> float:
    (pu, pv), (qu, qv) = POINTS[p], POINTS[q]
    return math.hypot(pu - qu, pv - qv)


#: Cylinder lengths of the pose: the distance from pin B to pin A (eq. 11), mm.
#: c3 = |(−125 + 475·√3, 1175 − 75·√3)| ≈ 1256.6, c4 ≈ 1670.4, c5 ≈ 2030.9.
STROKES_MM = (_distance("A3", "B3"), _distance("A4", "B4"), _distance("A5", "B5"))

#: The slewing lumps (mass at each point, kg): members at their centres of mass, each
#: cylinder half at each pin (eq. 15). C3 is 2 × 150 kg, so 150 kg at each pin; C4 300 kg,
#: 150 at each; C5 220 kg, 110 at each.
MASSES: dict[str, float] = {
    "G2": 7800.0, "B3": 150.0, "A3": 150.0, "G3": 1000.0, "B4": 150.0, "A4": 150.0,
    "G4": 1500.0, "B5": 110.0, "A5": 110.0, "G5": 625.0,
}
#: The undercarriage: m1 = 9000 kg at t1 = (0, 600, 0), absolute (not slewed).
UNDERCARRIAGE_KG = 9000.0
UNDERCARRIAGE_MM = (0.0, 600.0, 0.0)
#: Machine without the tool: 9000 + 7800 + 1000 + 1500 + 625 + 2·150 + 300 + 220 = 20,745 kg.
MACHINE_KG = 20_745.0
#: The hook (tool), part of the load m_t.
TOOL_KG = 200.0

#: What each joint carries (eqs. 17–19): everything distal to it, the driving cylinder's
#: rod-end half (at A) and both halves of every cylinder further out.
DISTAL: dict[str, tuple[str, ...]] = {
    "O3": ("A3", "G3", "B4", "A4", "G4", "B5", "A5", "G5"),
    "O4": ("A4", "G4", "B5", "A5", "G5"),
    "O5": ("A5", "G5"),
}

#: Half gauge and half wheelbase (Table 1: 2 × 717, 2 × 2400), mm.
A1 = 717.0
B1 = 2400.0
#: k_s and k_h as the machine file gives them (estimates: 1/0.75 and 1/0.87 to 12 digits).
K_S = 1.333333333333
K_H = 1.149425287356


def slewing_first_moment() -> tuple[float, float]:
    """Σ m·u and Σ m·v over the slewing lumps, kg·mm."""
    su = sum(m * POINTS[p][0] for p, m in MASSES.items())
    sv = sum(m * POINTS[p][1] for p, m in MASSES.items())
    return su, sv


def machine_first_moment(slew_deg: float) -> tuple[float, float, float]:
    """Σ m·r of the machine without the tool at slew angle φ2, absolute (x, y, z), kg·mm.

    A planar point (u, v) sits at (u·cos φ2, v, u·sin φ2); the undercarriage does not slew.
    """
    su, sv = slewing_first_moment()
    phi = math.radians(slew_deg)
    ux, uy, uz = UNDERCARRIAGE_MM
    return (UNDERCARRIAGE_KG * ux + su * math.cos(phi), UNDERCARRIAGE_KG * uy + sv,
            UNDERCARRIAGE_KG * uz + su * math.sin(phi))


def load_point(slew_deg: float) -> tuple[float, float, float]:
    """The load point at slew angle φ2, absolute (x, y, z), mm."""
    u, v = POINTS["load"]
    phi = math.radians(slew_deg)
    return (u * math.cos(phi), v, u * math.sin(phi))
