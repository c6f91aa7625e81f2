"""A drawing of the machine: what a machine file says, to the eye.

:func:`draw_machine` writes one picture (PNG, SVG or PDF, chosen from the file's suffix,
:func:`drawing_format`) with two views of a configuration (slew angle φ2 and the three
cylinder lengths):

* the **side view in the boom plane** (distance u from the slew axis along the boom, and
  height v above the support plane, both mm): the undercarriage with its wheels projected
  into the plane, the platform, the links L3…L5, the cylinders C3…C5 (barrel and rod), the
  pins, the mass centres, the load point with the allowable total mass m_t, the support
  plane, and the envelope of the working field (the outline of every arm-tip position the
  strokes reach, :func:`railspectrum.field.working_field_outline`);
* the **plan view** of the support rectangle, seen from above: the rails at x = ±a1, the
  wheels O11 (+a1, +b1), O12 (+a1, −b1), O13 (−a1, +b1), O14 (−a1, −b1) with their
  compressive loads (:func:`railspectrum.engine.evaluate_point`), the point where the
  resultant weight meets the support plane, the central diamond inside which no wheel
  lifts, and the boom direction at φ2 (measured from +x toward +z). For a duty that frees
  the oscillating axle the support is drawn as what it is, the triangle of the
  three-point support (:func:`support_polygon`: the locked axle's two wheels and the pivot
  P at the centre of the free axle, marked), with the three-point wheel loads, and the
  title says so. The view is drawn
  with z (along the track) to the right and x (across the track) up, which is the view
  from above of the right-handed frame OXYZ with y up; φ2 therefore turns clockwise on
  the page.

:func:`railspectrum.field.nominal_strokes` gives the mid-stroke configuration
(``railspectrum check --draw``). The drawing rates for a duty (default the machine's
first), and carries a stamp at its bottom (:mod:`railspectrum.render.stamp`): the machine and the
first 12 characters of its sha256, the duty and its axle, the cant and gradient, the
support model and the payload where one is given.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, cast

import matplotlib
import numpy as np
from matplotlib import patches
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, MaxNLocator
from numpy.typing import ArrayLike, NDArray

from railspectrum.engine import PointResult, evaluate_point
from railspectrum.errors import InputError
from railspectrum.field import working_field_outline
from railspectrum.kinematics import ArmPose, arm_pose
from railspectrum.machine import CYLINDER_NAMES, Duty, Machine
from railspectrum.readable import num
from railspectrum.render.labels import LabelPlacer
from railspectrum.render.stamp import (
    PNG_KEY,
    STAMP_GID,
    SVG_KEY,
    add_stamp,
    keep_layout,
    one_line,
    stamp_parts,
)
from railspectrum.support import (
    DEFAULT_SUPPORT_MODEL,
    WHEEL_SIGNS,
    WHEELS,
    FreeAxle,
    SupportModel,
)

__all__ = [
    "DRAWING_FORMATS",
    "draw_machine",
    "drawing_format",
    "drawing_metadata",
    "drawing_stamp",
    "free_axle_of",
    "machine_figure",
    "support_polygon",
]

FloatArray = NDArray[np.float64]

#: PNG resolution of the drawing, dots per inch.
DPI = 150

#: Size of the drawing (before the stamp's band), inches: as wide as the report shows it
#: (:data:`railspectrum.render.report.REPORT_WIDTH_PX` at 100 dpi is 9.6 in), so that
#: its text is read there at about its size in points × 96/72 (:func:`displayed_px`).
FIGSIZE_IN = (10.0, 6.4)
#: Font size of the labels (pins, mass centres, cylinders, wheels), points.
LABEL_FONTSIZE = 9.0
#: Font size of the titles, points; of the axis labels, ticks and legend, points.
TITLE_FONTSIZE = 10.0
TEXT_FONTSIZE = 8.5
#: Font size of the drawing's stamp, points.
STAMP_FONTSIZE = 8.5
#: The smallest a text of the drawing may be where it is read, pixels (CSS px).
MIN_DISPLAYED_PX = 11.0

_RC: dict[str, Any] = {
    "font.size": TEXT_FONTSIZE,
    "axes.titlesize": TITLE_FONTSIZE,
    "axes.labelsize": TEXT_FONTSIZE,
    "legend.fontsize": TEXT_FONTSIZE,
    "xtick.labelsize": TEXT_FONTSIZE,
    "ytick.labelsize": TEXT_FONTSIZE,
    "figure.titlesize": TITLE_FONTSIZE,
}


def displayed_px(fontsize_pt: float, figure_width_in: float, dpi: float,
                 shown_width_px: float) -> float:
    """The height of a font where a picture is shown, pixels.

    A PNG of a figure ``figure_width_in`` inches wide at ``dpi`` is
    ``figure_width_in·dpi`` pixels wide; a page that shows it at most ``shown_width_px``
    wide (CSS ``max-width: 100%`` in a column that wide) scales it by
    ``min(1, shown_width_px / (figure_width_in·dpi))``; a font of ``fontsize_pt`` points
    is ``fontsize_pt·dpi/72`` pixels in the PNG.
    """
    scale = min(1.0, shown_width_px / (figure_width_in * dpi))
    return fontsize_pt * dpi / 72.0 * scale

#: Keys of the Agg PNG metadata that carry no date and no version: same inputs, same bytes.
PNG_METADATA: dict[str, str | None] = {"Software": "railspectrum (matplotlib Agg)"}


#: The picture formats of a drawing, by the suffix of its file (lower case, without the dot).
DRAWING_FORMATS = ("png", "svg", "pdf")


def drawing_format(path: str | Path, what: str | None = None) -> str:
    """The format of a drawing written to ``path``, from its suffix: ``png``, ``svg``, ``pdf``.

    Parameters
    ----------
    path
        The file to write.
    what
        How the path is named in the message (``"--out"``); default the path itself.

    Raises
    ------
    InputError
        For any other suffix, or none: ``--out x.jpg: '.jpg' is not a picture format of a
        drawing; give .png, .svg or .pdf``.
    """
    target = Path(path)
    fmt = target.suffix.lower().lstrip(".")
    if fmt in DRAWING_FORMATS:
        return fmt
    label = f"{what} {target}" if what else str(target)
    formats = f"{', '.join('.' + f for f in DRAWING_FORMATS[:-1])} or .{DRAWING_FORMATS[-1]}"
    if not target.suffix:
        raise InputError(f"{label}: no suffix to choose the picture format by; give {formats}")
    raise InputError(f"{label}: {target.suffix!r} is not a picture format of a drawing; "
                     f"give {formats}")


def drawing_metadata(fig: Figure, fmt: str = "png") -> dict[str, str | None]:
    """The metadata of a drawing in format ``fmt``, without dates or versions (the same
    inputs give the same bytes): for PNG :data:`PNG_METADATA` and the stamp (``Comment``),
    for SVG the stamp as ``dc:source``, for PDF as ``Subject``."""
    stamps = [t.get_text() for t in fig.texts if t.get_gid() == STAMP_GID]
    stamp = one_line(stamps[0]) if stamps else None
    if fmt == "svg":
        return {"Date": None, "Creator": "railspectrum (matplotlib)",
                **({SVG_KEY: stamp} if stamp else {})}
    if fmt == "pdf":
        return {"CreationDate": None, "ModDate": None, "Creator": "railspectrum (matplotlib)",
                "Producer": "railspectrum (matplotlib)", **({"Subject": stamp} if stamp else {})}
    return {**PNG_METADATA, **({PNG_KEY: stamp} if stamp else {})}

_LINK_COLOURS = ("#f2c14e", "#f78154", "#4d9078")
_INK = "#222222"


# --------------------------------------------------------------------------------------
# The drawing


def _hull(points: FloatArray) -> FloatArray:
    """Convex hull of a few points (monotone chain), counter-clockwise, shape (K, 2)."""
    pts = sorted({(float(p[0]), float(p[1])) for p in points})
    if len(pts) < 3:
        return np.asarray(pts, dtype=float)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.asarray(lower[:-1] + upper[:-1], dtype=float)


def _pt(pose: ArmPose, name: str) -> tuple[float, float]:
    return float(pose.u[name][0]), float(pose.v[name][0])


def _mass_centre(ax: Axes, place: LabelPlacer, u: float, v: float, radius: float,
                 label: str) -> None:
    """The usual centre-of-mass symbol (a circle with two black quadrants) and a label."""
    for start, colour in ((0, "white"), (90, _INK), (180, "white"), (270, _INK)):
        ax.add_patch(patches.Wedge((u, v), radius, start, start + 90, facecolor=colour,
                                   edgecolor=_INK, linewidth=0.6, zorder=6))
    place.disc_data((u, v), radius)
    place.label((u, v), label, direction_deg=-30.0, fontsize=LABEL_FONTSIZE, color=_INK)


def _side_view(ax: Axes, machine: Machine, pose: ArmPose, res: PointResult,
               outline: Sequence[FloatArray]) -> LabelPlacer:
    phi = math.radians(res.slew_deg)
    cos, sin = math.cos(phi), math.sin(phi)
    a1, b1 = machine.track.half_gauge_mm, machine.track.half_wheelbase_mm
    axis_x = machine.undercarriage.slew_joint_mm[0]
    s1y = machine.undercarriage.slew_joint_mm[1]
    o2 = (0.0, s1y)
    scale = max(machine.links[1].length_mm, 1000.0)
    pin_r = 0.035 * scale
    com_r = 0.05 * scale
    place = LabelPlacer(ax)
    # The labels in the order they are placed: the result first, then the pins, the
    # mass centres, the cylinders and the wheels.
    load = _pt(pose, "load")
    place.label(load, f"m_t = {num(res.mt_kg, 0)} kg\n(limited by {res.limited_by})",
                direction_deg=-45.0, near_pt=6.0, fontsize=LABEL_FONTSIZE + 0.5,
                color="#c62828", fontweight="bold")

    # Working field envelope.
    for k, line in enumerate(outline):
        ax.plot(line[:, 0], line[:, 1], color="#1f77b4", linestyle="--", linewidth=0.9,
                label="working-field envelope of the arm tip O6" if k == 0 else None,
                zorder=1, gid="envelope")
        place.line(line, 0.9)

    # Support plane and slew axis.
    wheel_u = [(sx * a1 - axis_x) * cos + sz * b1 * sin for sx, sz in WHEEL_SIGNS]
    ax.axhline(0.0, color=_INK, linewidth=1.2, zorder=2)
    place.line([(-1e7, 0.0), (1e7, 0.0)], 1.2)
    ax.axvline(0.0, color="#777777", linestyle="-.", linewidth=0.8, zorder=1,
               label="slew axis")
    place.line([(0.0, -1e7), (0.0, 1e7)], 0.8, hard=False)
    # Undercarriage: a box over the wheels' span, wheels at their contacts' projections.
    wheel_r = min(0.3 * s1y, 420.0)
    lo, hi = min(wheel_u) - wheel_r, max(wheel_u) + wheel_r
    body_top = 0.82 * s1y
    ax.add_patch(patches.Rectangle((lo, wheel_r), hi - lo, body_top - wheel_r,
                                   facecolor="#d9d9d9", edgecolor=_INK, linewidth=0.8,
                                   zorder=3, label="undercarriage L1"))
    place.polygon([(lo, wheel_r), (hi, wheel_r), (hi, body_top), (lo, body_top)], 0.8,
                  hard=False)
    for u in wheel_u:
        ax.add_patch(patches.Circle((u, wheel_r), wheel_r, facecolor="#9e9e9e",
                                    edgecolor=_INK, linewidth=0.8, zorder=4))
        place.disc_data((u, wheel_r), wheel_r, hard=False)
    # Slew ring and platform.
    ax.add_patch(patches.Rectangle((-0.3 * scale, body_top), 0.6 * scale, s1y - body_top,
                                   facecolor="#bdbdbd", edgecolor=_INK, linewidth=0.6,
                                   zorder=3))
    o3 = _pt(pose, "O3")
    b3 = _pt(pose, "B3")
    g2 = _pt(pose, "G2")
    tail = min(g2[0] - 0.35 * scale, -0.35 * scale)
    front = max(o3[0], b3[0]) + 0.08 * scale
    top = max(o3[1], g2[1]) + 0.12 * scale
    ax.add_patch(patches.Rectangle((tail, s1y), front - tail, top - s1y,
                                   facecolor="#e8e8e8", edgecolor=_INK, linewidth=0.8,
                                   zorder=3, label="platform L2"))
    place.polygon([(tail, s1y), (front, s1y), (front, top), (tail, top)], 0.8, hard=False)
    ax.plot([o3[0], b3[0]], [o3[1], b3[1]], color=_INK, linewidth=1.4, zorder=4)
    place.line([o3, b3], 1.4)

    # Links as the hulls of their pins.
    members = (("O3", "A3", "B4", "O4"), ("O4", "A4", "B5", "O5"), ("O5", "A5", "O6"))
    for k, names in enumerate(members):
        hull = _hull(np.array([_pt(pose, n) for n in names]))
        link = machine.links[k]
        ax.add_patch(patches.Polygon(hull, closed=True, facecolor=_LINK_COLOURS[k],
                                     edgecolor=_INK, linewidth=0.9, alpha=0.9, zorder=5,
                                     label=f"L{k + 3} {link.name}"))
        place.polygon(hull, 0.9)
    # Cylinders: barrel from B, rod from A (labelled after the pins and mass centres).
    cylinder_labels: list[tuple[tuple[float, float], str, float]] = []
    for k, cyl in enumerate(machine.cylinders):
        i = k + 3
        bu, bv = _pt(pose, f"B{i}")
        au, av = _pt(pose, f"A{i}")
        length = math.hypot(au - bu, av - bv)
        barrel = min(0.62, max(0.3, 0.9 * cyl.length_min_mm / max(length, 1.0)))
        mu, mv = bu + barrel * (au - bu), bv + barrel * (av - bv)
        ax.plot([bu, mu], [bv, mv], color="#37474f", linewidth=5.0, solid_capstyle="butt",
                zorder=6)
        ax.plot([mu, au], [mv, av], color="#b0bec5", linewidth=2.2, solid_capstyle="butt",
                zorder=6)
        place.line([(bu, bv), (mu, mv)], 5.0)
        place.line([(mu, mv), (au, av)], 2.2)
        count = f"{cyl.count}× " if cyl.count > 1 else ""
        # Preferably across the cylinder.
        normal = math.degrees(math.atan2(au - bu, -(av - bv)))
        cylinder_labels.append((((bu + au) / 2, (bv + av) / 2),
                                f"{CYLINDER_NAMES[k]} {count}{num(length, 0)} mm", normal))
    # Pins.
    ax.add_patch(patches.Circle(o2, pin_r, facecolor="white", edgecolor=_INK, zorder=7))
    place.disc_data(o2, pin_r)
    place.label(o2, "O2", direction_deg=135.0, fontsize=LABEL_FONTSIZE, fontweight="bold")
    for name in ("O3", "O4", "O5", "O6", "A3", "B3", "A4", "B4", "A5", "B5"):
        u, v = _pt(pose, name)
        ax.add_patch(patches.Circle((u, v), pin_r, facecolor="white", edgecolor=_INK,
                                    linewidth=0.8, zorder=7))
        place.disc_data((u, v), pin_r)
        if name.startswith("O"):
            place.label((u, v), name, direction_deg=30.0, fontsize=LABEL_FONTSIZE,
                        fontweight="bold")
    # Mass centres: L1 projected into the plane, L2…L5.
    t1 = machine.undercarriage.com_mm
    _mass_centre(ax, place, (t1[0] - axis_x) * cos + t1[2] * sin, t1[1], com_r,
                 f"G1 {num(machine.undercarriage.mass_kg)} kg")
    _mass_centre(ax, place, *g2, com_r, f"G2 {num(machine.platform.mass_kg)} kg")
    for k, link in enumerate(machine.links):
        _mass_centre(ax, place, *_pt(pose, f"G{k + 3}"), com_r,
                     f"G{k + 3} {num(link.mass_kg)} kg")
    for xy, text, normal in cylinder_labels:
        place.label(xy, text, direction_deg=normal, fontsize=LABEL_FONTSIZE, color="#263238")
    # Wheels whose projections coincide share one label, below the support plane.
    groups: dict[float, list[str]] = {}
    for name, u in zip(WHEELS, wheel_u, strict=True):
        groups.setdefault(round(u, 1), []).append(name)
    for u in sorted(groups):
        place.label((u, 0.0), ", ".join(groups[u]), direction_deg=-90.0,
                    fontsize=LABEL_FONTSIZE, color=_INK)
    # Tool and load point.
    o6 = _pt(pose, "O6")
    if load != o6:
        ax.plot([o6[0], load[0]], [o6[1], load[1]], color=_INK, linewidth=1.0, zorder=6)
        place.line([o6, load], 1.0)
    arrow = 0.25 * scale
    ax.annotate("", xy=load, xytext=(load[0], load[1] + arrow),
                arrowprops={"arrowstyle": "-|>", "color": "#c62828", "linewidth": 1.6},
                zorder=9)
    place.line([load, (load[0], load[1] + arrow)], 6.0)
    ax.plot(*load, marker="o", color="#c62828", markersize=5, zorder=9, linestyle="none",
            label="load point")
    place.disc(load, 3.0)

    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("u, distance from the slew axis in the boom plane (mm)")
    ax.set_ylabel("height above the support plane (mm)")
    ax.set_title(f"Side view in the boom plane, φ2 = {num(res.slew_deg)}°")
    ax.grid(True, color="#eeeeee", linewidth=0.6, zorder=0)
    _axes_text(ax)
    return place


def _track_words(machine: Machine) -> str:
    """The track's cant and gradient with the sign convention (:mod:`railspectrum.gravity`)."""
    t = machine.track
    if t.cant_mm > 0:
        cant = f"cant {t.cant_mm:g} mm over {t.cant_base_mm:g} mm: high rail x = +a1 (O11, O12)"
    elif t.cant_mm < 0:
        cant = f"cant {t.cant_mm:g} mm over {t.cant_base_mm:g} mm: high rail x = −a1 (O13, O14)"
    else:
        cant = "no cant (cant > 0 raises the rail x = +a1, O11–O12)"
    if t.gradient_permille > 0:
        grad = f"gradient {t.gradient_permille:g} ‰: rises toward +z, falls toward −z"
    elif t.gradient_permille < 0:
        grad = f"gradient {t.gradient_permille:g} ‰: falls toward +z, rises toward −z"
    else:
        grad = "no gradient (gradient > 0 rises toward +z)"
    return f"{cant}\n{grad}"


def free_axle_of(machine: Machine, duty: Duty) -> FreeAxle:
    """The axle that swings under ``duty``: the machine's ``track.oscillating_axle``
    (``"front"`` or ``"rear"``) where the duty frees it, else ``"none"`` (as
    :attr:`railspectrum.engine.Engine.free_axle`)."""
    return machine.track.oscillating_axle if duty.axle == "free" else "none"


def support_polygon(a1_mm: float, b1_mm: float, free_axle: FreeAxle = "none") -> FloatArray:
    """The support polygon the plan view draws, (x, z) of its corners, mm, shape (K, 2).

    The axle locked (``"none"``): the rectangle O11 (+a1, +b1), O13 (−a1, +b1),
    O14 (−a1, −b1), O12 (+a1, −b1). An axle free: the triangle of the three-point
    support (docs/model.md "Duties: wheel lift, the oscillating axle (beyond the paper)",
    :func:`railspectrum.stability.support_edges`), the two wheels of the locked axle and
    the pivot P = (0, ±b1) at the centre of the free one: front free, O12 (+a1, −b1),
    O14 (−a1, −b1), P (0, +b1); rear free, O11 (+a1, +b1), O13 (−a1, +b1), P (0, −b1).
    On three points a wheel unloads exactly where the resultant reaches an edge, so the
    triangle is both the tipping edges and where no wheel lifts.
    """
    if free_axle == "none":
        return np.array([[a1_mm, b1_mm], [-a1_mm, b1_mm], [-a1_mm, -b1_mm], [a1_mm, -b1_mm]])
    side = 1.0 if free_axle == "front" else -1.0  # z of the pivot, in units of b1
    return np.array([[a1_mm, -side * b1_mm], [-a1_mm, -side * b1_mm], [0.0, side * b1_mm]])


#: The ``gid`` of the plan view's artists of the three-point support: the triangle, the
#: free axle's beam and its pivot.
SUPPORT_TRIANGLE_GID = "support triangle"
FREE_AXLE_GID = "free axle"
PIVOT_GID = "pivot"


def _three_point_support(ax: Axes, place: LabelPlacer, a1: float, b1: float,
                         free: FreeAxle) -> None:
    """The three-point support in the plan view (page coordinates (z, x)): the triangle
    of :func:`support_polygon` as the tipping edges, the free axle as a beam between its
    wheels, and its pivot P, marked and labelled."""
    corners = support_polygon(a1, b1, free)[:, ::-1]  # (x, z) -> page (z, x)
    ax.add_patch(patches.Polygon(corners, closed=True, fill=False, edgecolor=_INK,
                                 linestyle="--", linewidth=0.9, zorder=3,
                                 gid=SUPPORT_TRIANGLE_GID,
                                 label="three-point support triangle (tipping edges; no "
                                       "wheel lifts inside)"))
    place.polygon(corners, 0.9, hard=False)
    pz = float(corners[2, 0])
    ax.plot([pz, pz], [-a1, a1], color="#8d6e63", linewidth=2.0, zorder=4,
            gid=FREE_AXLE_GID, label=f"free {free} axle (swings about its pivot P)")
    place.line([(pz, -a1), (pz, a1)], 2.0, hard=False)
    ax.plot(pz, 0.0, marker="D", markersize=7, color="#8d6e63", markeredgecolor=_INK,
            zorder=6, linestyle="none", gid=PIVOT_GID)
    place.disc((pz, 0.0), 4.5)
    place.label((pz, 0.0), "P pivot", direction_deg=0.0 if pz > 0 else 180.0,
                fontsize=LABEL_FONTSIZE, color=_INK)


def _plan_view(ax: Axes, machine: Machine, res: PointResult) -> LabelPlacer:
    a1, b1 = machine.track.half_gauge_mm, machine.track.half_wheelbase_mm
    axis_x = machine.undercarriage.slew_joint_mm[0]
    phi = math.radians(res.slew_deg)
    lx, _, lz = res.load_point_mm
    span_z = max(b1 + 1500.0, abs(lz) + 800.0)
    place = LabelPlacer(ax)
    # Rails (x = ±a1, along z): page coordinates are (z, x).
    for sx in (1, -1):
        ax.plot([-span_z, span_z], [sx * a1, sx * a1], color="#616161", linewidth=3.0,
                solid_capstyle="butt", zorder=2, label="rails" if sx > 0 else None)
        place.line([(-span_z, sx * a1), (span_z, sx * a1)], 3.0)
    free = free_axle_of(machine, res.duty)
    if free == "none":
        ax.add_patch(patches.Rectangle((-b1, -a1), 2 * b1, 2 * a1, fill=False, edgecolor=_INK,
                                       linestyle="--", linewidth=0.9, zorder=3,
                                       label="support rectangle (tipping edges)"))
        place.polygon([(-b1, -a1), (b1, -a1), (b1, a1), (-b1, a1)], 0.9, hard=False)
        diamond = [(b1, 0), (0, a1), (-b1, 0), (0, -a1)]
        ax.add_patch(patches.Polygon(diamond, closed=True,
                                     fill=False, edgecolor="#2e7d32", linestyle=":",
                                     linewidth=1.0, zorder=3, label="no wheel lifts inside"))
        place.polygon(diamond, 1.0, hard=False)
    else:
        _three_point_support(ax, place, a1, b1, free)
    finite = [v for v in res.wheel_loads_kN.values() if math.isfinite(v)]
    biggest = max([abs(v) for v in finite] + [1.0])
    for name, (sx, sz) in zip(WHEELS, WHEEL_SIGNS, strict=True):
        load = res.wheel_loads_kN[name]
        size = 6.0 + 14.0 * (abs(load) / biggest if math.isfinite(load) else 0.0)
        colour = "#1565c0" if math.isfinite(load) and load > 0 else "#bdbdbd"
        ax.plot(sz * b1, sx * a1, marker="o", markersize=size, color=colour,
                markeredgecolor=_INK, zorder=5, linestyle="none")
        place.disc((sz * b1, sx * a1), 0.5 * size + 0.5)
    # Boom direction: from the slew axis to the load point.
    ax.plot(0.0, axis_x, marker="+", markersize=10, color=_INK, zorder=6, linestyle="none")
    place.disc((0.0, axis_x), 5.0, hard=False)
    ax.annotate("", xy=(lz, lx), xytext=(0.0, axis_x),
                arrowprops={"arrowstyle": "-|>", "color": "#c62828", "linewidth": 1.5},
                zorder=7)
    place.line([(0.0, axis_x), (lz, lx)], 4.0)
    ax.plot(lz, lx, marker="o", color="#c62828", markersize=5, zorder=7, linestyle="none",
            label=f"load point, boom at φ2 = {num(res.slew_deg)}° from +x toward +z")
    place.disc((lz, lx), 3.0)
    arc_r = 0.6 * a1
    arc = np.linspace(0.0, phi, 40)
    arc_line = np.column_stack([arc_r * np.sin(arc), axis_x + arc_r * np.cos(arc)])
    ax.plot(arc_line[:, 0], arc_line[:, 1], color="#c62828", linewidth=0.8, zorder=7)
    place.line(arc_line, 0.8, hard=False)
    ex, ez = res.resultant_mm
    if math.isfinite(ex) and math.isfinite(ez):
        ax.plot(ez, ex, marker="X", markersize=9, color="#6a1b9a", zorder=9,
                linestyle="none",
                label=f"resultant W = {num(-res.reduced_force_kN[1], 1)} kN at "
                      f"(x {num(ex, 0)}, z {num(ez, 0)}) mm")
        place.disc((ez, ex), 5.0)
    # The wheels' loads, outward from each wheel; above the track's limit, flagged.
    limit = res.max_wheel_load_kN
    for name, (sx, sz) in zip(WHEELS, WHEEL_SIGNS, strict=True):
        load = res.wheel_loads_kN[name]
        if not math.isfinite(load):
            text = f"{name}\nno static solution"
        elif limit is not None and load > limit * (1 + 1e-12):
            text = f"{name}\n{num(load, 1)} kN\nEXCEEDS {num(limit)} kN"
        elif load > 0:
            text = f"{name}\n{num(load, 1)} kN"
        elif load == 0:
            text = f"{name}\nlifts (0 kN)"
        else:
            text = f"{name}\nlifts ({num(load, 1)} kN)"
        place.label((sz * b1, sx * a1), text, direction_deg=math.degrees(math.atan2(sx, sz)),
                    fontsize=LABEL_FONTSIZE, color=_INK)
    # Room for the wheels' labels beyond the rails, whatever the track's proportions.
    ymax = max(max(a1, abs(lx - axis_x) + abs(axis_x)) + 0.6 * a1 + 900.0, 0.55 * span_z)
    ax.set_xlim(-span_z, span_z)
    ax.set_ylim(-ymax, ymax)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("z, along the track (mm)\n" + _track_words(machine))
    ax.set_ylabel("x, across the track (mm)")
    ax.set_title("Plan view from above:\nwheel loads (" + (
        f"{res.support_model} supports" if free == "none"
        else f"three-point support, {free} axle free") + ")")
    ax.grid(True, color="#eeeeee", linewidth=0.6, zorder=0)
    _axes_text(ax)
    return place


def _axes_text(ax: Axes) -> None:
    """Tick labels at :data:`TEXT_FONTSIZE` (ticks are made when drawn, after the rc
    context), in the style of every number (:func:`railspectrum.readable.num`)."""
    ax.tick_params(labelsize=TEXT_FONTSIZE)
    ax.xaxis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))
    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_formatter(FuncFormatter(lambda x, _pos: num(x)))


def machine_figure(
    machine: Machine,
    slew_deg: float,
    strokes_mm: ArrayLike,
    support: SupportModel = DEFAULT_SUPPORT_MODEL,
    *,
    payload_kg: float | None = None,
    duty: Duty | str | None = None,
) -> tuple[Figure, PointResult]:
    """The figure of :func:`draw_machine`, and the point result it shows.

    The figure's stamp (:mod:`railspectrum.render.stamp`, the text artist with ``gid``
    ``"stamp"``) is :func:`drawing_stamp`. Arguments as :func:`draw_machine`.

    Raises
    ------
    InputError
        If a stroke lies outside its cylinder's range, the payload is not a finite number
        ≥ 0 kg, or the machine has no such duty.
    """
    res = evaluate_point(machine, slew_deg, strokes_mm, support=support,
                         payload_kg=payload_kg, duty=duty)
    pose = arm_pose(machine, np.asarray(res.strokes_mm, dtype=float)[:, None])
    outline = working_field_outline(machine)
    with matplotlib.rc_context(cast(Any, _RC)):
        fig = Figure(figsize=FIGSIZE_IN, layout="constrained")
        FigureCanvasAgg(fig)  # measures the labels' text
        grid = fig.add_gridspec(1, 2, width_ratios=(1.45, 1.0))
        side = fig.add_subplot(grid[0, 0])
        plan = fig.add_subplot(grid[0, 1])
        placers = [_side_view(side, machine, pose, res, outline),
                   _plan_view(plan, machine, res)]
        handles, labels = [], []
        for ax in (side, plan):
            h, lab = ax.get_legend_handles_labels()
            handles += h
            labels += lab
        fig.legend(handles, labels, loc="outside lower center", ncol=3, framealpha=0.9)
        strokes = ", ".join(f"{CYLINDER_NAMES[k]} {num(c)} mm"
                            for k, c in enumerate(res.strokes_mm))
        fig.suptitle(f"{machine.name} ({machine.source_label})\nφ2 = {num(res.slew_deg)}°, "
                     f"strokes {strokes}; tip reach {num(res.tip_reach_mm, 0)} mm, "
                     f"height {num(res.tip_height_mm, 0)} mm"
                     + ("" if res.in_working_field else " (outside the working field)"))
        add_stamp(fig, drawing_stamp(machine, res), fontsize=STAMP_FONTSIZE)
        # The labels are placed in the layout of everything else, which is then kept
        # (the constrained layout of equal-aspect axes moves a little on each run).
        renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
        keep_layout(fig)
        for ax in fig.axes:  # the equal aspect, as drawing the axes would apply it
            ax.apply_aspect()
        for place in placers:
            place.place(renderer)
    return fig, res


def drawing_stamp(machine: Machine, res: PointResult) -> list[str]:
    """The parts of the drawing's stamp (:func:`railspectrum.render.stamp.stamp_parts`):
    the machine and its sha256, the duty and its axle, the track, the support model and
    the payload if one is given."""
    return ["railspectrum", *stamp_parts(machine, duty=res.duty, support=res.support_model,
                                         payload_kg=res.given_payload_kg)]


def draw_machine(
    machine: Machine,
    slew_deg: float,
    strokes_mm: ArrayLike,
    path: str | Path,
    support: SupportModel = DEFAULT_SUPPORT_MODEL,
    *,
    payload_kg: float | None = None,
    duty: Duty | str | None = None,
) -> Path:
    """Draw the machine at one configuration into a PNG, SVG or PDF file (by its suffix).

    Parameters
    ----------
    machine
        The machine (:func:`railspectrum.load_machine`).
    slew_deg
        Slew angle φ2, degrees from +x (across the track) toward +z (along it).
    strokes_mm
        Cylinder lengths (c3, c4, c5), mm, each within its cylinder's range
        (:func:`railspectrum.field.nominal_strokes` gives mid-stroke).
    path
        The file to write (atomically; its folder is created); its suffix, ``.png``,
        ``.svg`` or ``.pdf`` (any case), chooses the format (:func:`drawing_format`).
    support
        Support model of the wheel loads shown: ``"no-tension"`` or ``"linear"``.
    payload_kg
        The wheel loads are for the tool and this payload, kg (default: for the allowable
        total mass m_t).
    duty
        The duty m_t is rated for (:class:`railspectrum.machine.Duty` or its name; default
        the machine's first).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    InputError
        If the path's suffix is none of those formats, a stroke lies outside its
        cylinder's range, the payload is not a finite number ≥ 0 kg, or the machine has no
        such duty.
    """
    import matplotlib

    from railspectrum.io import atomic_path

    fmt = drawing_format(path)
    fig, _ = machine_figure(machine, slew_deg, strokes_mm, support, payload_kg=payload_kg,
                            duty=duty)
    target = Path(path)
    # A fixed SVG hash salt: the ids of the SVG's clip paths the same on every run.
    with matplotlib.rc_context({"svg.hashsalt": "railspectrum"}), atomic_path(target) as tmp:
        fig.savefig(tmp, format=fmt, dpi=DPI, metadata=drawing_metadata(fig, fmt))
    return target
