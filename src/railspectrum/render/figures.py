"""The paper's figures, drawn from a sweep: spectra against φ2 and fields over (X6, Y6).

:func:`write_figures` writes ``figures/NAME.png`` (and with ``svg`` ``figures/NAME.svg``,
``railspectrum run --svg``) for each figure of Section 3 of the paper (Figs. 3–7), from
the same arrays as ``spectrum.csv`` and ``positions.parquet``:

=========  ==========================================================================
fig3a      allowable load weight G_t = g·m_t and reduced force |F_o|, min and max, vs φ2
fig3b      |M_o| and M_ox, min and max, vs φ2
fig4a, b   |F_o| over the arm-tip coordinates (X6, Y6), at the slew angle of the sweep
           nearest 0° (boom across the track) and nearest 90° (boom along the track)
fig5a, b   |M_o| over (X6, Y6), at the same two slew angles
fig6a–d    the wheel loads of O11, O12, O13, O14, min and max, vs φ2
fig7a, b   the wheel load of the most loaded support and m_t over (X6, Y6), at the slew
           angle of the largest wheel load of the sweep (or ``field_slew_deg``)
=========  ==========================================================================

The spectra are the columns of ``result.spectrum`` as they are. The fields are evaluated
again by the engine at their slew angle (:meth:`railspectrum.engine.Engine.evaluate`,
:func:`railspectrum.sweep.block_columns`: the same numbers as ``positions.parquet``).
Many arm configurations reach nearly the same tip point, so a field is **reduced per
cell**: the tip points are binned on square cells (:class:`railspectrum.field.CellGrid`,
size chosen from the density of the tip points, stated on the figure) and each cell
shows the **maximum** over the configurations whose tip lies in it; cells that no
configuration reaches stay empty.
The envelope of the working field (:func:`railspectrum.field.working_field_outline`)
and the support plane Y6 = 0 are drawn on every field.

Every figure carries a stamp at its bottom (:mod:`railspectrum.render.stamp`): the
machine and the first 12 characters of its sha256, the duty and its axle, the cant and
gradient, the support model and the payload where one is given.

Output is deterministic: the same result gives the same bytes (fixed SVG hash salt, no
dates in the metadata). Each file carries its caption as metadata (PNG ``Description``,
SVG ``dc:description``), which the report shows (:mod:`railspectrum.render.report`), and
its stamp (PNG ``Comment``, SVG ``dc:source``).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import threading
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, cast

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import PathPatch
from matplotlib.path import Path as MplPath
from matplotlib.ticker import MultipleLocator
from numpy.typing import NDArray

from railspectrum._arrow import float64_values
from railspectrum.field import CellGrid, cell_grid, working_field_outline
from railspectrum.process import signals_held, start_worker
from railspectrum.readable import num
from railspectrum.render.stamp import (
    PNG_KEY,
    SVG_KEY,
    add_stamp,
    keep_layout,
    one_line,
    readable_ticks,
)
from railspectrum.render.workers import (
    MAX_WORKERS,
    StartMethod,
    figure_start_method,
    figure_workers,
)
from railspectrum.support import WHEELS
from railspectrum.sweep import SweepResult

__all__ = [
    "FIGURE_NAMES",
    "MAX_WORKERS",
    "TRACK_FIGURE_NAMES",
    "FigureJob",
    "FigureSpec",
    "Format",
    "StartMethod",
    "build_figures",
    "field_frame",
    "field_limits",
    "figure_specs",
    "figure_stamp",
    "figure_start_method",
    "figure_workers",
    "figures_in_background",
    "lay_out_once",
    "rc_params",
    "render_figure",
    "write_figures",
]

FloatArray = NDArray[np.float64]

#: The figures, in the paper's order.
FIGURE_NAMES = ("fig3a", "fig3b", "fig4a", "fig4b", "fig5a", "fig5b",
                "fig6a", "fig6b", "fig6c", "fig6d", "fig7a", "fig7b")

#: PNG resolution, dots per inch (a 16 cm wide figure is then 1260 px wide).
DPI = 200

#: Figure width, inches (16 cm: a printed page's text width).
WIDTH_IN = 6.3

_SPECTRUM_SIZE = (WIDTH_IN, 4.0)
#: Size of a field figure over (X6, Y6), inches (width, height); the tools' figures too.
FIELD_SIZE = (5.6, 6.6)


def rc_params() -> dict[str, Any]:
    """Matplotlib settings of every figure and drawing: readable at print size, reproducible."""
    return {
        "font.size": 9.0,
        "axes.titlesize": 10.0,
        "axes.labelsize": 9.0,
        "legend.fontsize": 8.0,
        "xtick.labelsize": 8.0,
        "ytick.labelsize": 8.0,
        "axes.linewidth": 0.8,
        "lines.linewidth": 1.4,
        "svg.hashsalt": "railspectrum",
        "svg.fonttype": "path",
        "path.simplify": False,
        "image.cmap": "viridis",
    }


@contextmanager
def figure_style() -> Iterator[None]:
    """The figures' matplotlib settings (:func:`rc_params`) for the ``with`` block."""
    with matplotlib.rc_context(cast(Any, rc_params())):
        yield


# --------------------------------------------------------------------------------------
# What each figure shows


@dataclass(frozen=True)
class FigureSpec:
    """One figure: its name, what it plots, and its caption.

    Attributes
    ----------
    name
        ``fig3a`` … ``fig7b`` (:data:`FIGURE_NAMES`).
    kind
        ``"spectrum"`` (columns of ``spectrum.csv`` against φ2) or ``"field"`` (a column
        of ``positions.parquet`` over (X6, Y6) at one slew angle, cell maxima).
    columns
        Spectrum columns plotted (for ``"spectrum"``), or the one position column (for
        ``"field"``).
    slew_deg
        The slew angle of a field, degrees (None for spectra).
    title
        The figure's title.
    caption
        What the figure shows and where it differs from the paper's.
    stamp
        The footer that says what the figure is of (:func:`figure_stamp`).
    """

    name: str
    kind: str
    columns: tuple[str, ...]
    slew_deg: float | None
    title: str
    caption: str
    stamp: str = ""


def _slews(result: SweepResult) -> FloatArray:
    return float64_values(result.spectrum["slew_deg"])


def _nearest_slew(slews: FloatArray, target: float) -> float:
    """The slew angle of the sweep nearest ``target`` on the circle."""
    if slews.size == 0:
        return target
    diff = np.abs((slews - target + 180.0) % 360.0 - 180.0)
    return float(slews[int(np.argmin(diff))])


def _direction(slew: float) -> str:
    c, s = math.cos(math.radians(slew)), math.sin(math.radians(slew))
    if abs(s) < 1e-9:
        return " (boom across the track)"
    if abs(c) < 1e-9:
        return " (boom along the track)"
    return ""


def _col(result: SweepResult, name: str) -> FloatArray:
    return float64_values(result.spectrum[name])


def _largest_wheel(result: SweepResult) -> tuple[str, float | None, float | None]:
    """(support, slew_deg, value_kN) of the largest wheel load in the summary."""
    w = result.summary.get("results", {}).get("largest_wheel_load_kN", {}) or {}
    support = w.get("support") or WHEELS[0]
    return str(support), w.get("slew_deg"), w.get("value")


def _fmt_angle(x: float) -> str:
    return f"{num(x)}°"


def figure_specs(result: SweepResult, field_slew_deg: float | None = None) -> list[FigureSpec]:
    """What each figure of :data:`FIGURE_NAMES` shows for this sweep, with its caption."""
    slews = _slews(result)
    n_pos = result.engine.size
    support_model = result.settings.support
    wheel, wheel_slew, wheel_value = _largest_wheel(result)
    transverse = _nearest_slew(slews, 0.0)
    longitudinal = _nearest_slew(slews, 90.0)
    if field_slew_deg is None:
        field_slew = float(wheel_slew) if wheel_slew is not None else transverse
    else:
        field_slew = float(field_slew_deg)
    over = (f"over the {num(n_pos)} positions of the working field at each slew angle φ2 "
            f"({slews.size} angles from {_fmt_angle(float(slews.min()))} to "
            f"{_fmt_angle(float(slews.max()))})" if slews.size else "")
    n_est = len(result.machine.estimated_keys)
    estimated = (f"{n_est} values of the machine file are estimates, not data (for the "
                 f"built-in machine: centres of mass, cylinder pins, strokes, tool and safety "
                 f"factors, which the paper's Table 1 does not give), so the numbers differ "
                 f"from the paper's; compare shapes and trends, not values." if n_est else
                 "The numbers are for this machine file; the paper's are for its own machine.")
    cells = ("Each cell shows the maximum over the arm configurations whose tip lies in it "
             "(the paper draws a smooth contour plot and does not state its reduction); empty "
             "cells are not reached. The dashed line is the envelope of the working field, "
             "the horizontal line the support plane Y6 = 0.")

    load = result.load_kg
    mode = ("" if load is None else
            f"Payload mode: F_o, M_o and the wheel loads are for the tool and a payload of "
            f"{num(load - result.machine.tool.mass_kg)} kg (a total of {num(load)} kg at the "
            f"load point);"
            f" their spectra against φ2 are over the positions that permit the payload (where "
            f"it is at most m_t), their fields over every position where the machine stands, "
            f"with the cells hatched where no configuration permits it. G_t and m_t are the "
            f"allowable load, as in the paper.")
    estimated = f"{mode} {estimated}"
    # Data-driven remarks.
    remarks: dict[str, str] = {}
    if slews.size:
        gmax = _col(result, "Gt_max_kN")
        t, lo = np.argmin(np.abs((slews - transverse + 180) % 360 - 180)), \
            np.argmin(np.abs((slews - longitudinal + 180) % 360 - 180))
        if transverse != longitudinal and np.isfinite(gmax[[t, lo]]).all():
            trend = "lower" if gmax[t] < gmax[lo] else "higher"
            agree = "as in the paper" if trend == "lower" else "unlike the paper, where it is lower"
            remarks["fig3a"] = (f"Here the largest G_t across the track (φ2 = "
                                f"{_fmt_angle(transverse)}, {num(gmax[t], 1)} kN) is {trend} than "
                                f"along it (φ2 = {_fmt_angle(longitudinal)}, "
                                f"{num(gmax[lo], 1)} kN), "
                                f"{agree}.")
    where = (f"The largest wheel load of the sweep is {num(wheel_value, 1)} kN on {wheel} at "
             f"φ2 = {_fmt_angle(float(wheel_slew))}" if wheel_value is not None
             and wheel_slew is not None else "The sweep has no wheel load")
    lift = ("Wheel loads are compressive, positive (−F of the paper's eqs. 26–29). "
            + ("With the no-tension support model a wheel that would be in tension lifts and "
               "carries 0, and the other three carry the machine; the paper's statement that "
               "F13 = F14 = 0 over the transverse zone does not follow from its eqs. (20)–(29) "
               "and is not reproduced." if support_model == "no-tension" else
               "With the linear support model (eqs. 26–29 as printed) a negative value is a "
               "tensile load that a wheel cannot carry: it lifts."))

    specs = [
        FigureSpec("fig3a", "spectrum", ("Gt_min_kN", "Gt_max_kN", "Fo_min_kN", "Fo_max_kN"),
                   None, "Allowable load weight G_t and reduced force F_o",
                   f"Fig. 3a. Allowable load weight G_t = g·m_t (the total mass at the load point, "
                   f"tool included) and the reduced force F_o (the total weight of machine and "
                   f"allowable load, eq. 14), minimum and maximum {over}. "
                   f"{remarks.get('fig3a', '')} {estimated}"),
        FigureSpec("fig3b", "spectrum", ("Mo_min_kNm", "Mo_max_kNm", "Mox_min_kNm",
                                         "Mox_max_kNm"),
                   None, "Reduced moment |M_o| and its component M_ox",
                   f"Fig. 3b. Magnitude of the reduced moment M_o (eq. 15) about the centre of "
                   f"the support plane and its component M_ox (about the axis across the "
                   f"track), minimum and maximum {over}. M_ox = g·Σm·z grows as the boom turns "
                   f"along the track, as in the paper. {estimated}"),
    ]
    for name, slew in (("fig4a", transverse), ("fig4b", longitudinal)):
        specs.append(FigureSpec(
            name, "field", ("Fo_kN",), slew,
            f"Reduced force F_o at φ2 = {_fmt_angle(slew)}{_direction(slew)}",
            f"Fig. {name[3:]}. Reduced force F_o (total weight of machine and allowable load) "
            f"over the arm-tip coordinates X6 (reach from the slew axis) and Y6 (height above "
            f"the support plane) at φ2 = {_fmt_angle(slew)}{_direction(slew)}; the paper's "
            f"is at {'0°' if name == 'fig4a' else '90°'}. {cells} {estimated}"))
    for name, slew in (("fig5a", transverse), ("fig5b", longitudinal)):
        specs.append(FigureSpec(
            name, "field", ("Mo_kNm",), slew,
            f"Reduced moment |M_o| at φ2 = {_fmt_angle(slew)}{_direction(slew)}",
            f"Fig. {name[3:]}. Magnitude of the reduced moment M_o over the arm-tip "
            f"coordinates (X6, Y6) at φ2 = {_fmt_angle(slew)}{_direction(slew)}; the paper's "
            f"is at {'0°' if name == 'fig5a' else '90°'}. {cells} {estimated}"))
    for k, wheel_name in enumerate(WHEELS):
        f = f"F{wheel_name[1:]}"
        specs.append(FigureSpec(
            f"fig6{'abcd'[k]}", "spectrum", (f"{f}_min_kN", f"{f}_max_kN"), None,
            f"Wheel load on {wheel_name}",
            f"Fig. 6{'abcd'[k]}. Load of wheel {wheel_name} on its rail, minimum and maximum "
            f"{over}; support model {support_model}. {lift} {where} (paper: O11 at 38°). "
            f"{estimated}"))
    col = f"F{wheel[1:]}_kN"
    specs.append(FigureSpec(
        "fig7a", "field", (col,), field_slew,
        f"Wheel load on {wheel} at φ2 = {_fmt_angle(field_slew)}",
        f"Fig. 7a. Load of wheel {wheel}, the most loaded support of the sweep, over the "
        f"arm-tip coordinates (X6, Y6) at φ2 = {_fmt_angle(field_slew)}"
        f"{' (where the largest wheel load occurs)' if field_slew_deg is None else ''}; the "
        f"paper's is O11 at 38°. {cells} {lift} {estimated}"))
    specs.append(FigureSpec(
        "fig7b", "field", ("mt_kg",), field_slew,
        f"Allowable total mass m_t at φ2 = {_fmt_angle(field_slew)}",
        f"Fig. 7b. Allowable total mass m_t at the load point (eq. 25, tool included) over "
        f"the arm-tip coordinates (X6, Y6) at φ2 = {_fmt_angle(field_slew)}, the slew angle "
        f"of Fig. 7a; the paper's is at 38°. {cells} {estimated}"))
    specs += _track_specs(result, cells, estimated)
    stamp = figure_stamp(result)
    return [FigureSpec(s.name, s.kind, s.columns, s.slew_deg, s.title,
                       " ".join(s.caption.split()), stamp) for s in specs]


def _track_specs(result: SweepResult, cells: str, estimated: str) -> list[FigureSpec]:
    """The track's figures (:data:`TRACK_FIGURE_NAMES`), where the track has a structure:
    the rail stress over the working field at the slew angle of its largest value, and the
    deflection and moment lines along both rails at that configuration."""
    track = result.summary.get("results", {}).get("track")
    structure = result.engine.structure
    if track is None or structure is None:
        return []
    head, foot = track["largest"]["stress_head_MPa"], track["largest"]["stress_foot_MPa"]
    if head.get("value") is None or foot.get("value") is None:
        return []
    big, fibre = (head, "head") if head["value"] >= foot["value"] else (foot, "foot")
    side = "plus_x" if big["rail"] == "+x" else "minus_x"
    slew = float(big["slew_deg"])
    rail = result.machine.track.rail or "the rail"
    about = (f"The rail ({rail}) is a beam on an elastic foundation of u = "
             f"{num(structure.modulus_n_mm2)} N/mm² per rail (Zimmermann; docs/model.md "
             f"\"The track\"), L = {num(structure.length_mm, 0)} mm, sleepers every "
             f"{num(structure.spacing_mm)} mm, dynamic factor {num(structure.dynamic_factor)};"
             f" each rail's value is the larger under its two wheels.")
    strokes = ", ".join(f"{num(c)}" for c in big["strokes_mm"])
    return [
        FigureSpec("fig9a", "field", (f"rail_{side}_stress_{fibre}_MPa",), slew,
                   f"Rail stress at the {fibre}, rail {big['rail']}, at φ2 = "
                   f"{_fmt_angle(slew)}",
                   f"Fig. 9a (beyond the paper). Bending stress at the {fibre} of the "
                   f"{big['rail']} rail, the larger of its two wheels', over the arm-tip "
                   f"coordinates (X6, Y6) at φ2 = {_fmt_angle(slew)}, where the largest rail "
                   f"stress of the sweep occurs ({num(big['value'], 1)} MPa). {about} "
                   f"{cells} {estimated}"),
        FigureSpec("fig9b", "rail-lines", (), slew,
                   f"Deflection and moment along the rails at φ2 = {_fmt_angle(slew)}",
                   f"Fig. 9b (beyond the paper). Deflection w and bending moment M along both "
                   f"rails (z along the track, the wheels at z = ±b1) at the configuration "
                   f"of the largest rail stress: φ2 = {_fmt_angle(slew)}, strokes {strokes} "
                   f"mm, at the load of the wheel loads (the allowable load, or the payload). "
                   f"{about} Sagging moment (foot in tension) and downward deflection are "
                   f"positive. {estimated}"),
    ]


#: The track's figures, after :data:`FIGURE_NAMES`, where the track has a structure.
TRACK_FIGURE_NAMES = ("fig9a", "fig9b")


def _rail_lines_figure(result: SweepResult, spec: FigureSpec) -> Figure:
    """Fig. 9b: w and M along both rails at the configuration of the largest rail stress."""
    from railspectrum.engine import evaluate_point
    from railspectrum.track import rail_lines

    structure = result.engine.structure
    assert structure is not None
    track = result.summary["results"]["track"]["largest"]
    head, foot = track["stress_head_MPa"], track["stress_foot_MPa"]
    big = head if head["value"] >= foot["value"] else foot
    machine = result.machine.with_default_duty(result.engine.duty.name)
    payload = None if result.load_kg is None else result.load_kg - machine.tool.mass_kg
    res = evaluate_point(machine, float(big["slew_deg"]), big["strokes_mm"],
                         support=result.settings.support, payload_kg=payload)
    b1 = result.machine.track.half_wheelbase_mm
    length = structure.length_mm
    z = np.union1d(np.linspace(-b1 - 4 * length, b1 + 4 * length, 801), [-b1, b1])
    fig = Figure(figsize=(_SPECTRUM_SIZE[0], 5.0), layout="constrained")
    ax_w, ax_m = fig.subplots(2, 1, sharex=True)
    wheels = res.wheel_loads_kN
    for rail, names, colour in (("+x", ("O11", "O12"), "#1f77b4"),
                                ("−x", ("O13", "O14"), "#d62728")):
        q = [structure.dynamic_factor * wheels[n] * 1e3 for n in names]
        w, m = rail_lines(z, q, [b1, -b1], structure.ei_nmm2, structure.modulus_n_mm2)
        label = f"rail {rail} ({names[0]} {num(wheels[names[0]], 1)} kN at z = +b1, " \
                f"{names[1]} {num(wheels[names[1]], 1)} kN at z = −b1)"
        ax_w.plot(z, w, color=colour, label=label, gid=f"w_{rail}")
        ax_m.plot(z, m / 1e6, color=colour, gid=f"M_{rail}")
    for ax in (ax_w, ax_m):
        ax.axhline(0.0, color="#888888", linewidth=0.6)
        for zw in (b1, -b1):
            ax.axvline(zw, color="#888888", linewidth=0.6, linestyle=":")
        ax.grid(True, linewidth=0.3)
    ax_w.invert_yaxis()
    ax_w.set_ylabel("deflection w (mm), down")
    ax_m.set_ylabel("bending moment M (kNm)")
    ax_m.set_xlabel("z along the track (mm)")
    ax_w.set_title(spec.title)
    fig.legend(loc="outside lower center", ncol=1, frameon=False, fontsize=7.5)
    return fig


#: Font size of the stamp of a figure, points.
STAMP_FONTSIZE = 6.5


def figure_stamp(result: SweepResult) -> str:
    """The stamp of every figure of a sweep (:func:`railspectrum.render.stamp.stamp_text`):
    the machine and its sha256, the duty and its axle, the track, the support model and
    the payload if one is given, broken to the width of the narrower figure."""
    from railspectrum.render.stamp import MARGIN_PT, stamp_text

    width = min(_SPECTRUM_SIZE[0], FIELD_SIZE[0]) * 72.0 - 4.0 * MARGIN_PT
    return stamp_text(result.machine, width_pt=width, fontsize=STAMP_FONTSIZE,
                      duty=result.engine.duty, support=result.settings.support,
                      payload_kg=result.settings.payload_kg)


# --------------------------------------------------------------------------------------
# Drawing

_LABELS = {
    "Gt": ("G_t", "allowable load weight"),
    "Fo": ("F_o", "reduced force"),
    "Mo": ("|M_o|", "reduced moment"),
    "Mox": ("M_ox", "moment component"),
    "mt": ("m_t", "allowable total mass"),
}
_COLOURS = {"Gt": "#1f77b4", "Fo": "#d62728", "Mo": "#2ca02c", "Mox": "#9467bd",
            "F11": "#1f77b4", "F12": "#ff7f0e", "F13": "#2ca02c", "F14": "#d62728"}
_FIELD_UNITS = {"Fo_kN": ("F_o", "kN"), "Mo_kNm": ("|M_o|", "kNm"), "mt_kg": ("m_t", "kg")}


def _slew_axis(ax: Axes, slews: FloatArray) -> None:
    ax.set_xlabel("slew angle φ2 (°), from +x (across the track) toward +z (along it)")
    if slews.size:
        lo, hi = float(slews.min()), float(slews.max())
        span = hi - lo
        step = next((s for s in (1, 2, 5, 10, 15, 30, 45, 60, 90) if span / s <= 12), 90)
        ax.xaxis.set_major_locator(MultipleLocator(step))
        pad = max(span * 0.01, 0.5)
        ax.set_xlim(lo - pad, hi + pad)
    ax.grid(True, color="#e6e6e6", linewidth=0.6)


def _spectrum_lines(ax: Axes, result: SweepResult, heads: tuple[str, ...], unit: str,
                    names: dict[str, str]) -> None:
    slews = _slews(result)
    order = np.argsort(slews, kind="stable")
    x = slews[order]
    marker = "o" if x.size <= 24 else None
    for head in heads:
        lo = _col(result, f"{head}_min_{unit}")[order]
        hi = _col(result, f"{head}_max_{unit}")[order]
        colour = _COLOURS.get(head, "#333333")
        ax.fill_between(x, lo, hi, color=colour, alpha=0.12, linewidth=0)
        (line,) = ax.plot(x, hi, color=colour, linestyle="-", marker=marker, markersize=3,
                          label=f"{names[head]}, maximum")
        line.set_gid(f"{head}_max_{unit}")
        (line,) = ax.plot(x, lo, color=colour, linestyle="--", marker=marker, markersize=3,
                          label=f"{names[head]}, minimum")
        line.set_gid(f"{head}_min_{unit}")


def _spectrum_figure(result: SweepResult, spec: FigureSpec,
                     wheel_ylim: tuple[float, float] | None) -> Figure:
    fig = Figure(figsize=_SPECTRUM_SIZE, layout="constrained")
    ax = fig.add_subplot()
    slews = _slews(result)
    heads = tuple(dict.fromkeys(c.split("_")[0] for c in spec.columns))
    unit = spec.columns[0].split("_")[-1]
    if spec.name == "fig3a":
        names = {"Gt": "G_t = g·m_t", "Fo": "F_o"}
        ax.set_ylabel("force (kN)")
    elif spec.name == "fig3b":
        names = {"Mo": "|M_o|", "Mox": "M_ox"}
        ax.set_ylabel("moment (kNm)")
    else:
        wheel = f"O{heads[0][1:]}"
        names = {heads[0]: f"{wheel}"}
        ax.set_ylabel(f"wheel load on {wheel} (kN, compressive)")
    _spectrum_lines(ax, result, heads, unit, names)
    if spec.name.startswith("fig6"):
        ax.axhline(0.0, color="#555555", linewidth=0.7)
        if wheel_ylim is not None:
            ax.set_ylim(*wheel_ylim)
        support, wslew, wvalue = _largest_wheel(result)
        if support == f"O{heads[0][1:]}" and wslew is not None and wvalue is not None:
            ax.plot([wslew], [wvalue], marker="*", markersize=11, color="black",
                    linestyle="none", label=f"largest wheel load, {num(wvalue, 1)} kN at "
                                            f"φ2 = {num(wslew)}°", gid="largest")
        limit = result.machine.track.max_wheel_load_kN
        if limit is not None:
            ax.axhline(limit, color="#c62828", linewidth=1.2, linestyle="-.", gid="limit",
                       label=f"wheel-load limit {num(limit)} kN (track.max_wheel_load_kN)")
            if wheel_ylim is not None:
                ax.set_ylim(wheel_ylim[0], max(wheel_ylim[1], 1.05 * limit))
        if result.settings.support == "linear":
            ax.text(0.01, 0.02, "below 0: the wheel lifts (tension it cannot carry)",
                    transform=ax.transAxes, fontsize=7, color="#555555")
    _slew_axis(ax, slews)
    ax.set_title(spec.title)
    ax.legend(loc="best", framealpha=0.9)
    return fig


def outside_patch(outline: list[FloatArray], x_lo: float, x_hi: float, y_lo: float,
                  y_hi: float) -> PathPatch:
    """A white patch over the rectangle minus the regions inside ``outline``."""
    outer = np.array([[x_lo, y_lo], [x_hi, y_lo], [x_hi, y_hi], [x_lo, y_hi], [x_lo, y_lo]])
    paths = [MplPath(outer, closed=True)]
    for line in outline:
        x, y = line[:, 0], line[:, 1]
        area = 0.5 * float(np.dot(x[:-1], y[1:]) - np.dot(x[1:], y[:-1]))
        hole = line if area < 0 else line[::-1]  # clockwise: a hole under the nonzero rule
        paths.append(MplPath(hole, closed=True))
    patch = PathPatch(MplPath.make_compound_path(*paths), facecolor="white",
                      edgecolor="none", zorder=1.5)
    patch.set_gid("outside_mask")
    return patch


def field_limits(grid: CellGrid, outline: list[FloatArray]) -> tuple[float, float, float,
                                                                     float]:
    """Axes limits of a field over (X6, Y6), mm: the cells, the support plane and the
    envelope of the working field, with a margin of 4 % of the larger extent.

    Returns
    -------
    tuple of float
        x_lo, x_hi, y_lo, y_hi, mm.
    """
    xs = [grid.x_edges[[0, -1]]] + [line[:, 0] for line in outline]
    ys = [grid.y_edges[[0, -1]], np.zeros(1)] + [line[:, 1] for line in outline]
    x_lo, x_hi = float(np.min(np.concatenate(xs))), float(np.max(np.concatenate(xs)))
    y_lo, y_hi = float(np.min(np.concatenate(ys))), float(np.max(np.concatenate(ys)))
    margin = 0.04 * max(x_hi - x_lo, y_hi - y_lo, 1.0)
    return x_lo - margin, x_hi + margin, y_lo - margin, y_hi + margin


def field_frame(ax: Axes, outline: list[FloatArray],
                limits: tuple[float, float, float, float], title: str) -> None:
    """What every field over (X6, Y6) draws around its cells: the envelope of the working
    field (dashed), the support plane Y6 = 0, equal scales within ``limits`` (mm, as
    :func:`field_limits`), the axis labels, ``title`` and the grid."""
    for k, line in enumerate(outline):
        ax.plot(line[:, 0], line[:, 1], color="#222222", linestyle="--", linewidth=0.8,
                label="envelope of the working field" if k == 0 else None, gid="envelope",
                zorder=3)
    ax.axhline(0.0, color="#8b4513", linewidth=1.2, label="support plane Y6 = 0", zorder=3)
    x_lo, x_hi, y_lo, y_hi = limits
    ax.set_xlim(x_lo, x_hi)
    ax.set_ylim(y_lo, y_hi)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("X6, horizontal reach of the arm tip from the slew axis (mm)")
    ax.set_ylabel("Y6, height of the arm tip above the support plane (mm)")
    ax.set_title(title)
    ax.grid(True, color="#d9d9d9", linewidth=0.4)
    ax.set_axisbelow(False)


def _field_figure(spec: FigureSpec, cols: dict[str, NDArray[Any]], row: int, grid: CellGrid,
                  outline: list[FloatArray], clim: tuple[float, float] | None) -> Figure:
    column = spec.columns[0]
    values = np.asarray(cols[column][row], dtype=float)
    field = grid.reduce_max(values)
    # The figure's height follows the field's aspect so that the field fills the width.
    x_lo, x_hi, y_lo, y_hi = field_limits(grid, outline)
    aspect = (y_hi - y_lo) / max(x_hi - x_lo, 1.0)
    axes_w = FIELD_SIZE[0] - 1.9
    height = min(max(axes_w * aspect + 1.9, 4.0), 9.0)
    fig = Figure(figsize=(FIELD_SIZE[0], height), layout="constrained")
    ax = fig.add_subplot()
    if column in _FIELD_UNITS:
        symbol, unit = _FIELD_UNITS[column]
    elif column.startswith("rail_"):
        fibre = "head" if "head" in column else "foot"
        symbol, unit = f"σ_{fibre}, rail {'+x' if 'plus_x' in column else '−x'}", "MPa"
    else:
        symbol, unit = f"F{column[1:3]} on O{column[1:3]}", "kN"
    vmin, vmax = clim if clim is not None else (None, None)
    mesh = ax.pcolormesh(grid.x_edges, grid.y_edges, field, cmap="viridis", vmin=vmin,
                         vmax=vmax, shading="flat", linewidth=0, antialiased=False)
    mesh.set_gid("field")
    if outline:
        # Cells are square, the working field is not: cover what lies outside its envelope.
        # (A mask, not a clip path: a clipped mesh costs a clip per cell in SVG.)
        # add_artist, not add_patch: the limits are set below, and add_patch would walk
        # every Bézier segment of the envelope for the data limits (a third of the build).
        ax.add_artist(outside_patch(outline, x_lo, x_hi, y_lo, y_hi))
    bar = fig.colorbar(mesh, ax=ax, shrink=0.85, pad=0.02)
    bar.set_label(f"{symbol} ({unit}), cell maximum")
    if "permitted" in cols:
        # Payload mode: hatch the cells where no configuration permits the payload.
        allowed = grid.reduce_any(np.asarray(cols["permitted"][row], dtype=bool))
        blocked = grid.occupied() & ~allowed
        if blocked.any():
            rows_, cols_ = np.nonzero(blocked)
            xe, ye = grid.x_edges, grid.y_edges
            squares = [[(xe[c], ye[r]), (xe[c + 1], ye[r]), (xe[c + 1], ye[r + 1]),
                        (xe[c], ye[r + 1])] for r, c in zip(rows_, cols_, strict=True)]
            hatch = PolyCollection(squares, facecolors="none", edgecolors="#333333",
                                   linewidths=0.0, hatch="////", zorder=1.2,
                                   label="hatched: payload permitted nowhere in the cell")
            hatch.set_gid("not_permitted")
            ax.add_collection(hatch)
    field_frame(ax, outline, (x_lo, x_hi, y_lo, y_hi), spec.title)
    if not field.mask.all():
        best = np.unravel_index(int(np.argmax(field.filled(-np.inf))), field.shape)
        xc = 0.5 * (grid.x_edges[best[1]] + grid.x_edges[best[1] + 1])
        yc = 0.5 * (grid.y_edges[best[0]] + grid.y_edges[best[0] + 1])
        ax.plot([xc], [yc], marker="P", markersize=9, markerfacecolor="white",
                markeredgecolor="black", markeredgewidth=0.8, linestyle="none", zorder=4,
                label=f"largest: {num(float(field.max()), 1)} {unit}", gid="field_max")
    legend = fig.legend(loc="outside lower center", ncol=2, frameon=False, fontsize=7.5,
                        title=f"each {num(grid.cell_mm)} mm × {num(grid.cell_mm)} mm cell: "
                              f"the maximum "
                              f"over the configurations whose tip is in it\n"
                              f"({num(values.size)} configurations in all); white: not reached")
    legend.get_title().set_fontsize(7.5)
    return fig


def _field_columns(result: SweepResult, slews: list[float]) -> dict[float, dict[str, Any]]:
    """Position columns at each slew angle of ``slews`` (one engine evaluation)."""
    unique = sorted(set(slews))
    cols = result.columns(unique)
    return {s: {"cols": cols, "row": i} for i, s in enumerate(unique)}


@dataclass(frozen=True)
class _Plan:
    """What every figure of a sweep needs, computed once: the specs, the field columns at
    their slew angles, the cells, the envelope and the shared colour and wheel-load
    limits. Each figure is then built from it alone (:func:`_build`), in this process or
    in a forked worker."""

    result: SweepResult
    specs: tuple[FigureSpec, ...]
    at: dict[float, dict[str, Any]]
    grid: CellGrid
    outline: list[FloatArray]
    clims: dict[str, tuple[float, float]]
    wheel_ylim: tuple[float, float] | None

    def spec(self, name: str) -> FigureSpec:
        return next(s for s in self.specs if s.name == name)


def _plan(result: SweepResult, field_slew_deg: float | None) -> _Plan:
    specs = figure_specs(result, field_slew_deg)
    field_specs = [s for s in specs if s.kind == "field"]
    at = _field_columns(result, [float(s.slew_deg) for s in field_specs
                                 if s.slew_deg is not None])
    pose = result.engine.pose
    grid = cell_grid(pose.u["O6"], pose.v["O6"])
    outline = working_field_outline(result.machine)
    # Shared colour limits for the pairs the paper compares (4a/4b, 5a/5b).
    clims: dict[str, tuple[float, float]] = {}
    for column in ("Fo_kN", "Mo_kNm"):
        vals = [np.asarray(at[float(s.slew_deg)]["cols"][column]  # type: ignore[arg-type]
                           [at[float(s.slew_deg)]["row"]])  # type: ignore[arg-type]
                for s in field_specs if s.columns[0] == column]
        if vals and np.concatenate(vals).size and np.isfinite(np.concatenate(vals)).any():
            joined = np.concatenate(vals)
            clims[column] = (float(np.nanmin(joined)), float(np.nanmax(joined)))
    wheel_cols = [c for s in specs if s.name.startswith("fig6") for c in s.columns]
    wvals = np.concatenate([_col(result, c) for c in wheel_cols])
    wvals = wvals[np.isfinite(wvals)]
    wheel_ylim = None
    if wvals.size:
        lo, hi = min(0.0, float(wvals.min())), float(wvals.max())
        pad = 0.05 * max(hi - lo, 1.0)
        wheel_ylim = (lo - (pad if lo < 0 else 0.0), hi + pad)
    return _Plan(result, tuple(specs), at, grid, outline, clims, wheel_ylim)


def _build(plan: _Plan, spec: FigureSpec) -> Figure:
    """One figure of ``plan``, stamped (under :func:`figure_style`)."""
    if spec.kind == "spectrum":
        fig = _spectrum_figure(plan.result, spec, plan.wheel_ylim)
    elif spec.kind == "rail-lines":
        fig = _rail_lines_figure(plan.result, spec)
    else:
        entry = plan.at[float(spec.slew_deg)]  # type: ignore[arg-type]
        fig = _field_figure(spec, entry["cols"], entry["row"], plan.grid, plan.outline,
                            plan.clims.get(spec.columns[0]))
    add_stamp(fig, spec.stamp, fontsize=STAMP_FONTSIZE)
    return fig


def build_figures(result: SweepResult, field_slew_deg: float | None = None
                  ) -> dict[str, tuple[FigureSpec, Figure]]:
    """Every figure of :data:`FIGURE_NAMES`, built but not saved.

    Parameters
    ----------
    result
        A sweep (:func:`railspectrum.sweep.run_sweep`).
    field_slew_deg
        Slew angle of Figs. 7a and 7b, degrees (default: where the largest wheel load
        occurs).

    Returns
    -------
    dict
        Name → (its :class:`FigureSpec`, the matplotlib figure). Lines carry a ``gid``
        naming the spectrum column they plot; a field's mesh has ``gid`` ``"field"``.
    """
    plan = _plan(result, field_slew_deg)
    with figure_style():
        return {spec.name: (spec, _build(plan, spec)) for spec in plan.specs}


def _save(fig: Figure, spec: FigureSpec, path: Path, fmt: str) -> None:
    from railspectrum.io import atomic_path

    with figure_style(), atomic_path(path) as tmp:
        if fmt == "png":
            fig.savefig(tmp, format="png", dpi=DPI, pil_kwargs={"compress_level": 4},
                        metadata={"Software": "railspectrum (matplotlib Agg)",
                                  "Title": spec.title, "Description": spec.caption,
                                  PNG_KEY: one_line(spec.stamp)})
        else:
            fig.savefig(tmp, format="svg",
                        metadata={"Date": None, "Creator": "railspectrum (matplotlib)",
                                  "Title": spec.title, "Description": spec.caption,
                                  SVG_KEY: one_line(spec.stamp)})


def write_figures(result: SweepResult, out_dir: Path, field_slew_deg: float | None = None,
                  *, svg: bool = False) -> list[Path]:
    """Write every figure as ``out_dir/figures/NAME.png`` (and ``NAME.svg`` with ``svg``).

    Parameters
    ----------
    result
        A sweep (:func:`railspectrum.sweep.run_sweep`); ``result.positions`` is not needed.
    out_dir
        The run's output folder; the figures go into its ``figures/`` subfolder.
    field_slew_deg
        Slew angle of Figs. 7a and 7b, degrees (default: where the largest wheel load
        occurs, ``summary["results"]["largest_wheel_load_kN"]["slew_deg"]``).
    svg
        Also write each figure as SVG (``railspectrum run --svg``), from the same layout.

    Returns
    -------
    list of pathlib.Path
        The files written, for each figure in :data:`FIGURE_NAMES` order its PNG (then its
        SVG).
    """
    with figures_in_background(result, out_dir, field_slew_deg, svg=svg) as job:
        pass
    return job.files


#: The formats of the figures: PNG always, SVG on request.
Format = Literal["png", "svg"]


def lay_out_once(fig: Figure, dpi: float) -> None:
    """Lay ``fig`` out at ``dpi`` (its layout engine, without drawing it) and fix the layout
    (:func:`railspectrum.render.stamp.keep_layout`).

    ``savefig`` of a figure with a layout engine draws the whole figure once without output
    to lay it out, then again for the file; laid out here, each file is one drawing pass,
    with the same bytes, from the same positions for every format. Save at ``dpi``.
    """
    fig.set_dpi(dpi)
    keep_layout(fig)


def render_figure(spec: FigureSpec, fig: Figure, folder: Path, rc: dict[str, Any],
                  formats: tuple[Format, ...] = ("png",)) -> list[Path]:
    """Lay out one figure once and save it as ``folder/NAME.png`` (and ``NAME.svg``).

    The function the figure workers run (:func:`figures_in_background`); everything it
    needs comes in its arguments. The layout (constrained, :mod:`railspectrum.render.stamp`)
    is computed once, at :data:`DPI`, without drawing the figure, and then fixed: each file
    is one drawing pass from the same positions, and the PNG's bytes do not depend on
    whether an SVG follows.

    Parameters
    ----------
    spec
        What the figure is (its name, title and caption go into the files).
    fig
        The built figure (:func:`build_figures`); its layout engine is spent afterwards.
    folder
        The folder of the files (made if missing).
    rc
        The matplotlib settings of the caller (``matplotlib.rcParams`` without
        ``backend``); :func:`rc_params` is applied over them. A worker that did not fork
        from the caller draws as the caller would.
    formats
        The files to write, in this order (default PNG only).

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of ``formats``.
    """
    with matplotlib.rc_context(cast(Any, rc)):
        readable_ticks(fig)
        with figure_style():
            lay_out_once(fig, DPI)
        paths = []
        for fmt in formats:
            path = folder / f"{spec.name}.{fmt}"
            _save(fig, spec, path, fmt)
            paths.append(path)
    return paths


#: What a forked figure worker was handed as it started (:func:`_start_forked`): the plan of
#: its figures and the tasks beside them. Set in a worker process only, never in the caller.
#: Module-level because the pool calls a worker's functions by name, with arguments it
#: pickles: what was handed to the worker at its start (inherited with the fork, neither
#: pickled nor built again) can be found there only.
_HANDED: tuple[_Plan, Mapping[str, Callable[[], Any]]] | None = None


def _start_forked(parent_pid: int | None, plan: _Plan,
                  tasks: Mapping[str, Callable[[], Any]]) -> None:
    """Initialiser of a forked figure worker: it starts as every worker does
    (:func:`railspectrum.process.start_worker`) and keeps the plan and the tasks it was
    handed, so that neither the building nor the pickling of figures costs the caller."""
    global _HANDED
    start_worker(parent_pid)
    _HANDED = (plan, tasks)


def _handed() -> tuple[_Plan, Mapping[str, Callable[[], Any]]]:
    assert _HANDED is not None, "not a forked figure worker"
    return _HANDED


def _render_planned(name: str, folder: Path, rc: dict[str, Any],
                    formats: tuple[Format, ...]) -> list[Path]:
    """Build figure ``name`` of the plan this forked worker was handed, and render it."""
    plan = _handed()[0]
    spec = plan.spec(name)
    with matplotlib.rc_context(cast(Any, rc)), figure_style():
        fig = _build(plan, spec)
    return render_figure(spec, fig, folder, rc, formats)


class FigureJob:
    """Figures being rendered by :func:`figures_in_background`; ``files`` once it is done,
    and ``results`` the value of each of its ``tasks`` by name."""

    def __init__(self) -> None:
        self.files: list[Path] = []
        self.results: dict[str, Any] = {}


def _run_task(name: str) -> Any:
    """Run task ``name`` of those this forked worker was handed."""
    return _handed()[1][name]()


def caller_rc() -> dict[str, Any]:
    """The caller's matplotlib settings, as :func:`render_figure` takes them."""
    rc: dict[str, Any] = dict(cast(Any, matplotlib.rcParams.copy()))
    # Not the backend: the figures are saved by format, and a backend not yet chosen is a
    # placeholder object that a spawned worker could not match.
    rc.pop("backend", None)
    return rc


@contextmanager
def figures_in_background(result: SweepResult, out_dir: Path,
                          field_slew_deg: float | None = None, *, svg: bool = False,
                          tasks: Mapping[str, Callable[[], Any]] | None = None,
                          start_method: StartMethod | None = None) -> Iterator[FigureJob]:
    """Build the figures, render them in the background, and wait for them on exit.

    What every figure needs is computed here (:func:`_plan`: the field columns, the cells,
    the shared limits); building and rendering each figure (the slow part, each figure
    independent) happens in :func:`figure_workers` worker processes
    (:class:`concurrent.futures.ProcessPoolExecutor`) while the caller's block runs, or
    after the block in this process where forking is not safe
    (:func:`figure_start_method`). A forked worker builds its figures from the plan it
    was handed as it started (inherited with the fork, not pickled); a spawned one is sent
    the built figure (:func:`render_figure`). The workers die with the caller
    (:func:`railspectrum.process.start_worker`). The bytes are
    the same as rendering them in turn, whichever way the workers start. On leaving the
    block the figures are waited for; if the block (or the wait) raises, figures not yet
    started are cancelled, the ones being drawn are finished, and the workers leave quietly
    before the exception goes on (a worker ignores SIGINT: the parent handles it).

    Parameters
    ----------
    result, out_dir, field_slew_deg, svg
        As :func:`write_figures`.
    tasks
        Other work for the workers, name → a function of no arguments (started before the
        figures, in this order: the longest first); its value goes to ``job.results``.
        A forked worker inherits the function; a spawned one is sent it (it must pickle);
        serially it runs after the block, before the figures. The functions must not
        depend on which process runs them.
    start_method
        How to start the workers (:data:`StartMethod`); default
        :func:`figure_start_method`: forked if no other thread runs, else serial.
        ``"serial"`` renders in this process after the block; ``"spawn"`` and
        ``"forkserver"`` need a main module that is safe to import again.

    Yields
    ------
    FigureJob
        ``job.files`` holds the files after the block, for each figure in
        :data:`FIGURE_NAMES` order its PNG (then its SVG).
    """
    folder = Path(out_dir) / "figures"
    formats: tuple[Format, ...] = ("png", "svg") if svg else ("png",)
    plan = _plan(result, field_slew_deg)
    rc = caller_rc()
    job = FigureJob()
    method = figure_start_method() if start_method is None else start_method
    todo = dict(tasks or {})
    if method == "serial":
        yield job
        job.results = {name: fun() for name, fun in todo.items()}
        with figure_style():
            built = [(spec, _build(plan, spec)) for spec in plan.specs]
        job.files = [path for spec, fig in built
                     for path in render_figure(spec, fig, folder, rc, formats)]
        return
    main = threading.current_thread() is threading.main_thread()
    parent = os.getpid() if main else None
    # A forked worker is handed the plan and the tasks as it starts (the pool forks its
    # workers at the first submit, below, and a fork copies them: nothing is pickled).
    start: tuple[Callable[..., None], tuple[Any, ...]] = (
        (_start_forked, (parent, plan, todo)) if method == "fork" else (start_worker, (parent,)))
    pool = ProcessPoolExecutor(max_workers=figure_workers(),
                               mp_context=multiprocessing.get_context(method),
                               initializer=start[0], initargs=start[1])
    try:
        with signals_held():
            if method == "fork":
                started = {name: pool.submit(_run_task, name) for name in todo}
                pending = [pool.submit(_render_planned, spec.name, folder, rc, formats)
                           for spec in plan.specs]
            else:
                started = {name: pool.submit(fun) for name, fun in todo.items()}
                with figure_style():
                    pending = [pool.submit(render_figure, spec, _build(plan, spec), folder,
                                           rc, formats) for spec in plan.specs]
        yield job
        job.results = {name: done.result() for name, done in started.items()}
        job.files = [path for done in pending for path in done.result()]
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
