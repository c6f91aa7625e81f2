"""Fig. 8 (beyond the paper): the exceedance curves of the load collectives of the track.

From ``result.collectives`` (:mod:`railspectrum.collectives`, the same numbers as
``collectives.csv``): for each wheel O11…O14 (left) and each rail (right), the share of
the working space whose load is at or above a load, at the lower bound of each load class,
on a logarithmic share axis. :func:`write_collectives_figure` writes ``figures/fig8.png``
and ``figures/fig8.svg`` with the caption and the stamp as the paper's figures carry them
(:func:`railspectrum.render.figures.render_figure`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, cast

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from railspectrum.collectives import Collectives, ItemCollective
from railspectrum.readable import num
from railspectrum.render.figures import (
    STAMP_FONTSIZE,
    FigureSpec,
    figure_stamp,
    rc_params,
    render_figure,
)
from railspectrum.render.stamp import add_stamp
from railspectrum.sweep import SweepResult

__all__ = ["COLLECTIVES_FIGURE", "EXCEEDANCE_PANELS", "Layer", "build_collectives_figure",
           "collectives_caption", "collectives_spec", "draw_exceedance",
           "write_collectives_figure"]

#: The figure's name (``figures/fig8.png``, ``.svg``).
COLLECTIVES_FIGURE = "fig8"

_SIZE = (6.3, 4.0)
_COLOURS = {"O11": "#1f77b4", "O12": "#ff7f0e", "O13": "#2ca02c", "O14": "#d62728",
            "rail +x": "#1f77b4", "rail -x": "#d62728"}
_STYLES = {"rail +x": "-", "rail -x": "--"}
#: The panels of an exceedance figure: the wheels (left), the rails (right).
EXCEEDANCE_PANELS = (("wheels", ("O11", "O12", "O13", "O14")), ("rails", ("rail +x", "rail -x")))
_WEIGHTING_TEXT = {
    "positions": "every configuration of the sweep counts once (weighting positions, as the "
                 "paper's sweep samples them)",
    "area": "the reached area of the (X6, Y6) field counts uniformly at each slew angle "
            "(weighting area: each {cell} mm × {cell} mm cell of the fields weighs the same, "
            "divided over the configurations whose tip is in it)",
    "table": "the configurations are weighted by the duty cycle of {file} (weighting table: "
             "each row's weight divided over the configurations in its slew sector and "
             "tip-height band)",
    "log": "the configurations are weighted by the time of the log {log} (weighting log: "
           "each row's time at the sweep's nearest slew angle, divided over the "
           "configurations whose load point is in its {cell} mm × {cell} mm cell)",
}


def collectives_caption(result: SweepResult, collectives: Collectives) -> str:
    """The caption of Fig. 8: what is counted, the weighting, the class width, the mode."""
    s = collectives.settings
    weighting = _WEIGHTING_TEXT[s.weighting].format(
        cell=num(collectives.cell_mm) if collectives.cell_mm is not None else "",
        file=s.table.source if s.table is not None else "",
        log=s.log.source if s.log is not None else "")
    load = result.load_kg
    mode = ("at the allowable load m_t of each configuration, as the spectra" if load is None
            else f"with the tool and a payload of {num(load - result.machine.tool.mass_kg)} kg "
                 f"({num(load)} kg at the load point), counted only where it is permitted "
                 f"(tool plus payload ≤ m_t), the shares over those configurations")
    counted = (f"{num(collectives.counted_configurations)} of "
               f"{num(collectives.configurations)} "
               f"configurations counted ({num(collectives.counted_share * 100, 1)} % of the "
               f"weight); a configuration where a wheel load has no static solution is not "
               f"counted.")
    rail = collectives.item("rail +x")
    eq = rail.equivalent_load_kN.get(3)
    eq_text = (f" Damage-equivalent load F_eq(3) of rail +x: {num(eq, 1)} kN "
               f"(equivalent_loads.csv)." if eq is not None and np.isfinite(eq) else "")
    return " ".join(
        f"Fig. 8 (beyond the paper). Load collectives of the track: exceedance share of the "
        f"load of each wheel (left) and of each rail (right: rail +x = O11 + O12 on x = +a1, "
        f"rail -x = O13 + O14), the share of the working space whose load is at or above "
        f"the load on the axis, at the lower bound of each class of "
        f"{num(s.class_width_kN)} kN (collectives.csv; log share axis). Loads {mode}; "
        f"{weighting}. {counted}{eq_text}".split())


def collectives_spec(result: SweepResult, collectives: Collectives) -> FigureSpec:
    """The :class:`~railspectrum.render.figures.FigureSpec` of Fig. 8."""
    return FigureSpec(COLLECTIVES_FIGURE, "collectives", (), None,
                      f"Load collectives: exceedance of wheel and rail loads "
                      f"({num(collectives.settings.class_width_kN)} kN classes, weighting "
                      f"{collectives.settings.weighting})",
                      collectives_caption(result, collectives), figure_stamp(result))


def _curve(ax: Axes, c: ItemCollective, lowest: float, label: str,
           linestyle: str | None, colour: str | None) -> None:
    if c.share.size == 0:
        return
    x = np.append(c.class_low_kN, c.class_high_kN[-1])
    y = np.append(c.exceedance_share, c.exceedance_share[-1])
    (line,) = ax.plot(x, np.maximum(y, lowest), drawstyle="steps-post",
                      color=colour or _COLOURS.get(c.item, "#333333"),
                      linestyle=linestyle or _STYLES.get(c.item, "-"), label=label)
    line.set_gid(label)


#: A layer of an exceedance figure: the collectives, the suffix of its curves' labels, and
#: their line style and colour (``None``: each item's own).
Layer = tuple[Collectives, str, str | None, str | None]


def draw_exceedance(axes: Any, layers: list[Layer], ylabel: str) -> None:
    """Draw the exceedance curves of :data:`EXCEEDANCE_PANELS` on two axes, a
    :data:`Layer` after another, on a log share axis down to half the least positive
    share of any layer.
    Fig. 8 has one layer; ``railspectrum replay`` the log's beside ``run``'s."""
    positive = [float(e[e > 0].min()) for collectives, *_ in layers
                for c in collectives.items
                for e in (c.exceedance_share,) if (e > 0).any()]
    lowest = 0.5 * min(positive) if positive else 1e-6
    for ax, (what, names) in zip(axes, EXCEEDANCE_PANELS, strict=True):
        for collectives, suffix, style, colour in layers:
            for name in names:
                _curve(ax, collectives.item(name), lowest, name + suffix, style, colour)
        ax.set_yscale("log")
        ax.set_ylim(lowest, 1.5)
        ax.set_xlabel(f"{'wheel' if what == 'wheels' else 'rail'} load (kN, compressive)")
        ax.grid(True, which="both", color="#e6e6e6", linewidth=0.6)
        if not layers[0][0].counted_configurations:
            ax.text(0.5, 0.5, "nothing counted", transform=ax.transAxes, ha="center")
        else:
            ax.legend(loc="lower left", framealpha=0.9)
        ax.set_title(what, fontsize=9.0)
    axes[0].set_ylabel(ylabel)


def build_collectives_figure(result: SweepResult) -> tuple[FigureSpec, Figure]:
    """Fig. 8 of a sweep that counted its collectives (``result.collectives``), not saved.

    Raises
    ------
    ValueError
        If the sweep did not count them.
    """
    collectives = result.collectives
    if collectives is None:
        raise ValueError("the sweep did not count its load collectives "
                         "(run_sweep(..., collectives=CollectiveSettings()))")
    spec = collectives_spec(result, collectives)
    with matplotlib.rc_context(cast(Any, rc_params())):
        fig = Figure(figsize=_SIZE, layout="constrained")
        axes = fig.subplots(1, 2, sharey=True)
        draw_exceedance(axes, [(collectives, "", None, None)],
                        "share of the working space at or above the load")
        fig.suptitle(spec.title, fontsize=10.0)
        add_stamp(fig, spec.stamp, fontsize=STAMP_FONTSIZE)
    return spec, fig


def write_collectives_figure(result: SweepResult, out_dir: Path, *,
                             svg: bool = False) -> list[Path]:
    """Write ``out_dir/figures/fig8.png`` (and with ``svg`` ``fig8.svg``, ``--svg``)
    (:func:`build_collectives_figure`).

    Returns
    -------
    list of pathlib.Path
        The PNG (then the SVG).
    """
    spec, fig = build_collectives_figure(result)
    rc: dict[str, Any] = dict(cast(Any, matplotlib.rcParams.copy()))
    rc.pop("backend", None)
    return render_figure(spec, fig, Path(out_dir) / "figures", rc,
                         ("png", "svg") if svg else ("png",))
