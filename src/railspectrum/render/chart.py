"""The lift-capacity chart, written: ``chart.csv``, an HTML table and ``chart.png``.

The chart itself — the inverse kinematics over the redundancy and the capacity of each
cell — is computed by :mod:`railspectrum.chart`; this module only renders a
:class:`railspectrum.chart.LiftChart`: the long CSV table (columns
:data:`railspectrum.chart.CHART_COLUMNS`), the HTML fragment of the report (an asterisk
where the hydraulics limit) and the PNG of ``railspectrum chart`` (the table and the
capacity curves).
"""

from __future__ import annotations

import html
import io
import math
from pathlib import Path
from typing import Literal

import numpy as np

from railspectrum.chart import ALL_ROUND, CHART_COLUMNS, ChartMode, LiftChart
from railspectrum.io import atomic_path, format_number

__all__ = ["Quantity", "chart_csv_text", "chart_html", "write_chart"]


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
    return f"{mode.title} ({mode.key}°)"


def chart_html(chart: LiftChart, quantity: Quantity = "payload") -> str:
    """The chart as an HTML fragment (a ``<table class="lift-chart">`` and a note).

    Rows are heights (highest first), columns radii, each split into the slew columns; a
    hydraulically limited value carries an asterisk. All text is escaped.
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


def _render_png(chart: LiftChart, curves: LiftChart, quantity: Quantity, path: Path) -> None:
    """Draw the chart as a table (top) and as capacity curves (bottom) into a PNG file."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle

    n_m = len(chart.modes)
    n_h, n_r = chart.heights_mm.size, chart.radii_mm.size
    n_cols = 1 + n_r * n_m
    width = max(10.0, 1.0 + 0.95 * n_r * n_m)
    row_h = 0.3
    # Layout from the top, inches: title, table, note, gap, curves, axis labels.
    title_h, table_h, note_h, gap_h, curves_h, foot_h = (
        0.45, row_h * (n_h + 2), 0.55, 0.35, 3.4, 0.55)
    total = title_h + table_h + note_h + gap_h + curves_h + foot_h
    fig = Figure(figsize=(width, total), dpi=110)
    FigureCanvasAgg(fig)

    def y_of(inches_from_top: float) -> float:
        return 1.0 - inches_from_top / total

    fig.text(0.5, y_of(0.12), f"Rated lift capacity — {chart.machine.name}", ha="center",
             va="top", fontsize=12)

    # --- the table: rows heights (highest first), columns radii × slew columns
    rows = n_h + 2
    margin = 0.25 / width
    ax = fig.add_axes((margin, y_of(title_h + table_h), 1 - 2 * margin, table_h / total))
    ax.set_axis_off()
    ax.set_xlim(-0.01, n_cols + 0.01)
    ax.set_ylim(rows + 0.02, -0.02)

    def box(x: float, y: float, w: float, text: str, *, bold: bool = False,
            face: str = "white", size: float = 8.5) -> None:
        ax.add_patch(Rectangle((x, y), w, 1, facecolor=face, edgecolor="0.55", lw=0.6,
                               clip_on=False))
        ax.text(x + w / 2, y + 0.5, text, ha="center", va="center", fontsize=size,
                fontweight="bold" if bold else "normal")

    box(0, 0, 1, "height", bold=True, face="0.88")
    box(0, 1, 1, "m", bold=True, face="0.88")
    for r in range(n_r):
        x0 = 1 + r * n_m
        box(x0, 0, n_m, f"radius {chart.radii_mm[r] / 1000:g} m", bold=True, face="0.88")
        for m, mode in enumerate(chart.modes):
            box(x0 + m, 1, 1, _mode_heading(mode), face="0.94", size=7.5)
    for row, h in enumerate(range(n_h - 1, -1, -1)):
        y = 2 + row
        box(0, y, 1, f"{chart.heights_mm[h] / 1000:g}", bold=True, face="0.94")
        for r in range(n_r):
            for m in range(n_m):
                hyd = int(chart.limit[m, h, r]) > 0
                box(1 + r * n_m + m, y, 1, _cell_text(chart, quantity, m, h, r),
                    face="#fff3d6" if hyd else "white")
    fig.text(margin, y_of(title_h + table_h + 0.08),
             _legend(chart, quantity) + " Curves: filled markers stability, open markers "
             "hydraulics.", fontsize=7.5, va="top", wrap=True)

    # --- the curves: capacity against radius, one line per height
    values = curves.payload_kg if quantity == "payload" else curves.mass_kg
    ylabel = "payload, kg" if quantity == "payload" else "allowable total mass, kg"
    finite = values[np.isfinite(values)]
    top = float(finite.max()) * 1.05 if finite.size else 1.0
    bottom = y_of(total - foot_h)
    left0, span = 0.7 / width, 1.0 - 0.9 / width
    panel = span / n_m
    for m, mode in enumerate(curves.modes):
        axc = fig.add_axes((left0 + m * panel, bottom, panel - 0.45 / width, curves_h / total))
        x = curves.radii_mm / 1000.0
        for h in range(curves.heights_mm.size):
            y = values[m, h]
            shown = np.isfinite(y)
            if not shown.any():
                continue
            color = f"C{h % 10}"
            axc.plot(x, y, "-", color=color, lw=1.4, label=f"{curves.heights_mm[h] / 1000:g} m")
            hyd = (curves.limit[m, h] > 0) & shown
            axc.plot(x[hyd], y[hyd], "o", color=color, ms=3.2, mfc="white", mew=1.0)
            axc.plot(x[shown & ~hyd], y[shown & ~hyd], "o", color=color, ms=3.2)
        axc.set_title(_mode_heading(mode), fontsize=9.5)
        axc.set_xlabel("radius of the load point, m", fontsize=8.5)
        if m == 0:
            axc.set_ylabel(ylabel, fontsize=8.5)
        axc.set_ylim(0, top)
        if x.size:
            axc.set_xlim(0, float(x.max()) * 1.04 + 0.1)
        axc.grid(True, lw=0.4, color="0.85")
        axc.tick_params(labelsize=7.5)
        if m == n_m - 1:
            axc.legend(title="height", fontsize=7, title_fontsize=7.5, loc="upper right",
                       frameon=False)
    fig.savefig(path, format="png", metadata={"Software": None})
