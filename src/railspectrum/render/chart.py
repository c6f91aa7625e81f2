"""The lift-capacity chart, written: ``chart.csv``, an HTML table and ``chart.png``.

The chart itself — the inverse kinematics over the redundancy and the capacity of each
cell — is computed by :mod:`railspectrum.chart`; this module only renders a
:class:`railspectrum.chart.LiftChart`: the long CSV table (columns
:data:`railspectrum.chart.CHART_COLUMNS`), the HTML fragment of the report (an asterisk
where the hydraulics limit) and the PNG of ``railspectrum chart`` (the table and the
capacity curves). A chart's long form read back (``chart.csv``) is a chart again with
:func:`chart_from_table`, so the one HTML renderer, :func:`chart_html`, serves both.
"""

from __future__ import annotations

import html
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from railspectrum.chart import ALL_ROUND, CHART_COLUMNS, ChartMode, LiftChart, chart_modes
from railspectrum.engine import LIMITS
from railspectrum.io import atomic_path, format_number
from railspectrum.machine import Machine

if TYPE_CHECKING:
    import pyarrow as pa
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

FloatArray = NDArray[np.float64]

__all__ = ["CHART_TABLE_COLUMNS", "Quantity", "chart_csv_text", "chart_from_table", "chart_html",
           "write_chart"]


def chart_csv_text(chart: LiftChart) -> str:
    """``chart.csv``: the long form (:data:`CHART_COLUMNS`), empty fields where empty."""
    out = io.StringIO()
    out.write(",".join(CHART_COLUMNS) + "\n")
    table = chart.table
    cols = {name: table[name].to_pylist() for name in CHART_COLUMNS}
    for i in range(table.num_rows):
        fields = []
        for name in CHART_COLUMNS:
            v = cols[name][i]
            fields.append("" if v is None else (v if isinstance(v, str) else format_number(v)))
        out.write(",".join(fields) + "\n")
    return out.getvalue()


Quantity = Literal["payload", "mass"]


def _cell_text(chart: LiftChart, quantity: Quantity, m: int, h: int, r: int) -> str:
    code = int(chart.limit[m, h, r])
    if code < 0:
        return ""
    value = chart.payload_kg[m, h, r] if quantity == "payload" else chart.mass_kg[m, h, r]
    if not math.isfinite(value):
        return "—"
    mark = "*" if code > 0 else ""
    return f"{value:,.0f}{mark}".replace(",", "\u2009")


def _quantity_words(chart: LiftChart, quantity: Quantity) -> str:
    tool = chart.machine.tool
    if quantity == "payload":
        return (f"payload in kg: allowable total mass minus the tool "
                f"({tool.name}, {tool.mass_kg:g} kg)")
    return f"allowable total mass in kg, tool ({tool.name}, {tool.mass_kg:g} kg) included"


def _legend(chart: LiftChart, quantity: Quantity) -> str:
    s = chart.machine.safety
    return (f"{_quantity_words(chart, quantity)}. Rated as in ISO 10567: the smaller of "
            f"{100 / s.stability_factor:.0f} % of the tipping load and "
            f"{100 / s.hydraulic_factor:.0f} % of the hydraulic capacity. "
            f"* limited by the hydraulics, not by stability. Empty: out of reach. "
            f"Height of the load point above the rails, radius from the slew axis.")


def _mode_heading(mode: ChartMode) -> str:
    if mode.key == ALL_ROUND:
        return "all round"
    if mode.title == mode.key:  # a slew column that is not an angle (chart_from_table)
        return mode.title
    return f"{mode.title} ({mode.key}°)"


#: The columns a long-form table needs to be read as a chart (:func:`chart_from_table`).
CHART_TABLE_COLUMNS = frozenset({"slew", "height_mm", "radius_mm", "payload_kg"})


def _slew_key(value: Any) -> str:
    """A ``slew`` value as a slew column's key: numbers as ``"0"``, ``"90"``."""
    if isinstance(value, int | float) and not isinstance(value, bool):
        return f"{value:g}"
    return str(value)


def _number(value: Any) -> float:
    return math.nan if value is None else float(value)


def chart_from_table(table: pa.Table, machine: Machine) -> LiftChart:
    """A chart from its long form: ``chart.csv`` read back, or any table like it.

    The inverse of :attr:`railspectrum.chart.LiftChart.table`, so that one renderer
    (:func:`chart_html`) serves a computed chart and a table alike:
    ``chart_html(chart_from_table(chart.table, chart.machine)) == chart_html(chart)``.

    Parameters
    ----------
    table
        Rows of a chart with at least the columns :data:`CHART_TABLE_COLUMNS`; the others
        of :data:`railspectrum.chart.CHART_COLUMNS` are read where present. Rows without a
        height or a radius are left out; of two rows for one cell the last counts. A
        ``slew`` that is a number is the key of that angle (``0.0`` is ``"0"``).
    machine
        The machine the chart is for (its name, tool and safety factors go into the
        chart's caption and note; its slew columns name the table's).

    Returns
    -------
    railspectrum.chart.LiftChart
        Heights and radii are the table's, ascending; slew columns in the order they first
        appear (named as :func:`railspectrum.chart.chart_modes` names them, other keys as
        they are). A cell the table does not have is empty; so is a row without a limit
        and a payload (an empty string is no limit). A row with a payload but no limit (or
        no ``limit`` column), or a limit that is not one of
        :data:`railspectrum.engine.LIMITS`, counts as limited by stability (no asterisk).
        ``mass_kg`` defaults to the payload plus the tool.

    Raises
    ------
    ValueError
        If a column of :data:`CHART_TABLE_COLUMNS` is missing.
    """
    names = set(table.column_names)
    missing = sorted(CHART_TABLE_COLUMNS - names)
    if missing:
        raise ValueError(f"not a chart table: no column {', '.join(missing)}")
    rows = [row for row in table.to_pylist()
            if row["height_mm"] is not None and row["radius_mm"] is not None]
    keys = list(dict.fromkeys(_slew_key(row["slew"]) for row in rows))
    known = {mode.key: mode for mode in chart_modes(machine)}
    modes = tuple(known.get(key) or ChartMode(key, "slew" if _is_angle(key) else key,
                                              np.zeros(0)) for key in keys)
    heights = np.array(sorted({float(row["height_mm"]) for row in rows}), dtype=float)
    radii = np.array(sorted({float(row["radius_mm"]) for row in rows}), dtype=float)
    shape = (len(modes), heights.size, radii.size)
    mass, payload, governing = (np.full(shape, math.nan) for _ in range(3))
    strokes = np.full((3, *shape), math.nan)
    limit = np.full(shape, -1, dtype=np.int8)
    binding = np.zeros(shape, dtype=np.int8)
    at_mode = {key: i for i, key in enumerate(keys)}
    at_height = {h: i for i, h in enumerate(heights.tolist())}
    at_radius = {r: i for i, r in enumerate(radii.tolist())}
    tool = float(machine.tool.mass_kg)
    for row in rows:
        cell = (at_mode[_slew_key(row["slew"])], at_height[float(row["height_mm"])],
                at_radius[float(row["radius_mm"])])
        pay = _number(row["payload_kg"])
        name = row.get("limit") or None  # chart.csv read back: "" where empty
        if name is None and not math.isfinite(pay):
            continue
        code = LIMITS.index(name) if name in LIMITS else 0
        payload[cell] = pay
        mass[cell] = _number(row["mass_kg"]) if "mass_kg" in names else pay + tool
        limit[cell] = code
        bound = str(row.get("binding") or LIMITS[code]).split("+")
        binding[cell] = sum(1 << k for k, n in enumerate(LIMITS) if n in bound)
        governing[cell] = _number(row.get("governing_slew_deg"))
        for k in range(3):
            strokes[(k, *cell)] = _number(row.get(f"c{k + 3}_mm"))
    return LiftChart(machine=machine, heights_mm=heights, radii_mm=radii, modes=modes,
                     mass_kg=mass, payload_kg=payload, limit=limit, binding=binding,
                     governing_slew_deg=governing, strokes_mm=strokes, table=table,
                     settings={})


def _is_angle(key: str) -> bool:
    try:
        return math.isfinite(float(key))
    except ValueError:
        return False


def chart_html(chart: LiftChart, quantity: Quantity = "payload") -> str:
    """The chart as an HTML fragment (a ``<table class="lift-chart">`` and a note).

    Rows are heights (highest first), columns radii, each split into the slew columns; a
    hydraulically limited value carries an asterisk. All text is escaped. The one HTML
    form of a chart: the report shows it too, and a chart's long form goes through
    :func:`chart_from_table`.

    Parameters
    ----------
    chart
        The chart (:func:`railspectrum.chart.lift_chart`, or :func:`chart_from_table`).
    quantity
        What the cells show: ``"payload"`` (default) or ``"mass"`` (tool included).

    Returns
    -------
    str
        The fragment, lines joined by newlines, with a final newline.
    """
    esc = html.escape
    n_m = len(chart.modes)
    lines = ['<table class="lift-chart">',
             f"<caption>Rated lift capacity, {esc(chart.machine.name)}</caption>",
             "<thead>",
             '<tr><th rowspan="2" scope="col">height<br>m</th>'
             + "".join(f'<th colspan="{n_m}" scope="colgroup">{r / 1000:g} m</th>'
                       for r in chart.radii_mm)
             + "</tr>",
             "<tr>" + "".join(f'<th scope="col">{esc(_mode_heading(m))}</th>'
                              for _ in chart.radii_mm for m in chart.modes) + "</tr>",
             "</thead>", "<tbody>"]
    for h in range(chart.heights_mm.size - 1, -1, -1):
        cells = []
        for r in range(chart.radii_mm.size):
            for m in range(n_m):
                text = _cell_text(chart, quantity, m, h, r)
                cls = ' class="hydraulic"' if int(chart.limit[m, h, r]) > 0 else ""
                cells.append(f"<td{cls}>{esc(text)}</td>")
        lines.append(f'<tr><th scope="row">{chart.heights_mm[h] / 1000:g}</th>'
                     + "".join(cells) + "</tr>")
    lines += ["</tbody>", "</table>",
              f'<p class="lift-chart-note">{esc(_legend(chart, quantity))}</p>']
    return "\n".join(lines) + "\n"


def write_chart(chart: LiftChart, out_dir: str | Path, *, curves: LiftChart | None = None,
                quantity: Quantity = "payload") -> list[Path]:
    """Write ``chart.csv`` and ``chart.png`` into ``out_dir`` (each atomically).

    Parameters
    ----------
    chart
        The chart (:func:`lift_chart`).
    out_dir
        The output folder (created if missing).
    curves
        The same chart at finer radii for the capacity curves (:func:`curve_chart`);
        without it the curves join the chart's own cells.
    quantity
        What the PNG shows: ``"payload"`` (default, as manuals print it) or ``"mass"``.

    Returns
    -------
    list of Path
        The files written.
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise NotADirectoryError(f"{out}: exists and is not a folder")
    csv_path = out / "chart.csv"
    with atomic_path(csv_path) as tmp:
        tmp.write_text(chart_csv_text(chart), encoding="utf-8")
    png_path = out / "chart.png"
    with atomic_path(png_path) as tmp:
        _render_png(chart, curves if curves is not None else chart, quantity, tmp)
    return [csv_path, png_path]


@dataclass(frozen=True)
class _PngLayout:
    """The bands of ``chart.png`` from the top, inches, and the figure's width.

    Bands: the title, the table, its note, a gap, the curves, the curves' axis labels.
    """

    width: float
    title_h: float
    table_h: float
    note_h: float
    gap_h: float
    curves_h: float
    foot_h: float

    @property
    def total(self) -> float:
        """The figure's height, inches."""
        return (self.title_h + self.table_h + self.note_h + self.gap_h + self.curves_h
                + self.foot_h)

    def y(self, inches_from_top: float) -> float:
        """A height given from the top of the figure, inches, in figure coordinates."""
        return 1.0 - inches_from_top / self.total


#: Height of a table row of ``chart.png``, inches.
_ROW_IN = 0.3


def _png_layout(chart: LiftChart) -> _PngLayout:
    """The layout of ``chart.png``: a column per (radius, slew column), a row per height."""
    n_m = len(chart.modes)
    n_h, n_r = chart.heights_mm.size, chart.radii_mm.size
    return _PngLayout(width=max(10.0, 1.0 + 0.95 * n_r * n_m), title_h=0.45,
                      table_h=_ROW_IN * (n_h + 2), note_h=0.55, gap_h=0.35, curves_h=3.4,
                      foot_h=0.55)


def _box(ax: Axes, x: float, y: float, w: float, text: str, *, bold: bool = False,
         face: str = "white", size: float = 8.5) -> None:
    """One cell of the table: a framed box ``w`` columns wide, one row high, with its text."""
    from matplotlib.patches import Rectangle

    ax.add_patch(Rectangle((x, y), w, 1, facecolor=face, edgecolor="0.55", lw=0.6,
                           clip_on=False))
    ax.text(x + w / 2, y + 0.5, text, ha="center", va="center", fontsize=size,
            fontweight="bold" if bold else "normal")


def _draw_table(fig: Figure, chart: LiftChart, quantity: Quantity, layout: _PngLayout
                ) -> None:
    """The table of ``chart.png`` and its note: rows heights (highest first), columns radii
    × slew columns; hydraulically limited cells shaded."""
    n_m = len(chart.modes)
    n_h, n_r = chart.heights_mm.size, chart.radii_mm.size
    rows, n_cols = n_h + 2, 1 + n_r * n_m
    margin = 0.25 / layout.width
    ax = fig.add_axes((margin, layout.y(layout.title_h + layout.table_h), 1 - 2 * margin,
                       layout.table_h / layout.total))
    ax.set_axis_off()
    ax.set_xlim(-0.01, n_cols + 0.01)
    ax.set_ylim(rows + 0.02, -0.02)
    _box(ax, 0, 0, 1, "height", bold=True, face="0.88")
    _box(ax, 0, 1, 1, "m", bold=True, face="0.88")
    for r in range(n_r):
        x0 = 1 + r * n_m
        _box(ax, x0, 0, n_m, f"radius {chart.radii_mm[r] / 1000:g} m", bold=True, face="0.88")
        for m, mode in enumerate(chart.modes):
            _box(ax, x0 + m, 1, 1, _mode_heading(mode), face="0.94", size=7.5)
    for row, h in enumerate(range(n_h - 1, -1, -1)):
        y = 2 + row
        _box(ax, 0, y, 1, f"{chart.heights_mm[h] / 1000:g}", bold=True, face="0.94")
        for r in range(n_r):
            for m in range(n_m):
                hyd = int(chart.limit[m, h, r]) > 0
                _box(ax, 1 + r * n_m + m, y, 1, _cell_text(chart, quantity, m, h, r),
                     face="#fff3d6" if hyd else "white")
    fig.text(margin, layout.y(layout.title_h + layout.table_h + 0.08),
             _legend(chart, quantity) + " Curves: filled markers stability, open markers "
             "hydraulics.", fontsize=7.5, va="top", wrap=True)


def _draw_curve(axc: Axes, x: FloatArray, y: FloatArray, hydraulic: NDArray[np.bool_],
                color: str, label: str) -> None:
    """One height's capacity against the radius: a line, open markers where the hydraulics
    limit, filled ones where stability does; nothing where the arm cannot reach."""
    shown = np.isfinite(y)
    if not shown.any():
        return
    axc.plot(x, y, "-", color=color, lw=1.4, label=label)
    hyd = hydraulic & shown
    axc.plot(x[hyd], y[hyd], "o", color=color, ms=3.2, mfc="white", mew=1.0)
    axc.plot(x[shown & ~hyd], y[shown & ~hyd], "o", color=color, ms=3.2)


def _draw_curves(fig: Figure, curves: LiftChart, quantity: Quantity, layout: _PngLayout,
                 n_panels: int) -> None:
    """The curves of ``chart.png``: a panel per slew column (``n_panels`` side by side),
    capacity against radius, a line per height, on one capacity scale."""
    values = curves.payload_kg if quantity == "payload" else curves.mass_kg
    ylabel = "payload, kg" if quantity == "payload" else "allowable total mass, kg"
    finite = values[np.isfinite(values)]
    top = float(finite.max()) * 1.05 if finite.size else 1.0
    width = layout.width
    bottom = layout.y(layout.total - layout.foot_h)
    left0, span = 0.7 / width, 1.0 - 0.9 / width
    panel = span / n_panels
    x = curves.radii_mm / 1000.0
    for m, mode in enumerate(curves.modes):
        axc = fig.add_axes((left0 + m * panel, bottom, panel - 0.45 / width,
                            layout.curves_h / layout.total))
        for h in range(curves.heights_mm.size):
            _draw_curve(axc, x, values[m, h], curves.limit[m, h] > 0, f"C{h % 10}",
                        f"{curves.heights_mm[h] / 1000:g} m")
        axc.set_title(_mode_heading(mode), fontsize=9.5)
        axc.set_xlabel("radius of the load point, m", fontsize=8.5)
        if m == 0:
            axc.set_ylabel(ylabel, fontsize=8.5)
        axc.set_ylim(0, top)
        if x.size:
            axc.set_xlim(0, float(x.max()) * 1.04 + 0.1)
        axc.grid(True, lw=0.4, color="0.85")
        axc.tick_params(labelsize=7.5)
        if m == n_panels - 1:
            axc.legend(title="height", fontsize=7, title_fontsize=7.5, loc="upper right",
                       frameon=False)


def _render_png(chart: LiftChart, curves: LiftChart, quantity: Quantity, path: Path) -> None:
    """Draw the chart as a table (top) and as capacity curves (bottom) into a PNG file."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    layout = _png_layout(chart)
    fig = Figure(figsize=(layout.width, layout.total), dpi=110)
    FigureCanvasAgg(fig)
    fig.text(0.5, layout.y(0.12), f"Rated lift capacity — {chart.machine.name}", ha="center",
             va="top", fontsize=12)
    _draw_table(fig, chart, quantity, layout)
    _draw_curves(fig, curves, quantity, layout, len(chart.modes))
    fig.savefig(path, format="png", metadata={"Software": None})
