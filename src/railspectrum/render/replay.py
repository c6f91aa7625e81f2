"""A replay, written: replay.parquet, rainflow.csv, equivalent_loads.csv, collectives.csv
(the rows' load collectives weighted by time, in the format of ``run``'s), the figures
(the time history of the wheel loads and the utilisation, the rainflow matrix per rail,
the exceedance curves of the log beside the geometric spectrum of ``run``) and
report.html with the shift's summary.

The computing is :mod:`railspectrum.replay`; this module only renders its results.
"""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from railspectrum.collectives import COLLECTIVES_COLUMNS, Collectives
from railspectrum.io import atomic_path, rows_csv_text
from railspectrum.readable import num
from railspectrum.render.collectives import Layer, draw_exceedance
from railspectrum.render.stamp import PNG_KEY, one_line
from railspectrum.replay import Cycles, Replay

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["EQUIVALENT_COLUMNS", "RAINFLOW_COLUMNS", "summary_document", "write_replay"]

#: Columns of ``rainflow.csv``.
RAINFLOW_COLUMNS = ("item", "range_kN", "mean_kN", "count")
#: Columns of ``equivalent_loads.csv``.
EQUIVALENT_COLUMNS = ("item", "exponent", "reference_cycles", "equivalent_range_kN",
                      "mean_kN", "largest_kN")
#: A synthetic log's mark.
SYNTHETIC = "SYNTHETIC log (made by railspectrum replay --example, not logged by a machine)"


def _table(result: Replay) -> Any:
    import pyarrow as pa

    log = result.log
    cols: dict[str, Any] = {"row": pa.array(log.rows)}
    if log.time_text is not None:
        cols["time"] = pa.array(log.time_text, type=pa.string())
    cols["time_s"] = pa.array(log.time_s)
    cols["load_kg"] = pa.array(log.load_kg)
    cols["radius_mm"] = pa.array(log.radius_mm)
    cols["height_mm"] = pa.array(log.height_mm)
    cols["slew_deg"] = pa.array(log.slew_deg)
    cols["duty"] = pa.array(log.duty, type=pa.string()).dictionary_encode()
    cols["cant_mm"] = pa.array(log.cant_mm)
    cols["gradient_permille"] = pa.array(log.gradient_permille)
    for k, name in enumerate(("c3_mm", "c4_mm", "c5_mm")):
        cols[name] = pa.array(log.strokes_mm[k], from_pandas=True)
    for name, values in result.columns.items():
        cols[name] = pa.array(values, from_pandas=values.dtype != bool)
    return pa.table(cols)


def _episodes(result: Replay) -> list[dict[str, Any]]:
    """The overloads: runs of consecutive rows over the rated mass."""
    over = np.asarray(result.columns["over_rated"], dtype=bool)
    log = result.log
    out: list[dict[str, Any]] = []
    edges = np.diff(np.concatenate([[0], over.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    util = result.columns["utilisation"]
    dwell = log.dwell_s
    for a, b in zip(starts, ends, strict=True):
        j = a + int(np.nanargmax(np.where(np.isfinite(util[a:b]), util[a:b], -1.0)))
        out.append({
            "from_row": int(log.rows[a]), "to_row": int(log.rows[b - 1]),
            "from": log.time_text[a] if log.time_text is not None else float(log.time_s[a]),
            "duration_s": float(np.sum(dwell[a:b])),
            "largest_utilisation": float(util[j]),
            "load_kg": float(log.load_kg[j]), "rated_kg": float(result.columns["rated_kg"][j]),
            "radius_mm": float(log.radius_mm[j]), "height_mm": float(log.height_mm[j]),
            "slew_deg": float(log.slew_deg[j]), "duty": log.duty[j]})
    return out


def summary_document(result: Replay, cycles: Cycles, program: str,
                     settings: dict[str, Any]) -> dict[str, Any]:
    """``summary.json``'s document (the caller adds the manifest)."""
    log = result.log
    dwell = log.dwell_s
    at_duty: dict[str, float] = {}
    for d, t in zip(log.duty, dwell, strict=True):
        at_duty[d] = at_duty.get(d, 0.0) + float(t)
    largest = {}
    for item in ("O11_kN", "O12_kN", "O13_kN", "O14_kN", "rail_+x_kN", "rail_-x_kN",
                 "axle_front_kN", "axle_rear_kN"):
        v = result.columns[item]
        fin = np.isfinite(v)
        if fin.any():
            j = int(np.argmax(np.where(fin, v, -np.inf)))
            largest[item] = {"kN": float(v[j]), "row": int(log.rows[j])}
    c = result.columns
    return {
        "program": program, "kind": "replay", "synthetic": log.synthetic,
        "log": {"file": log.source, "rows": log.size, "bad_rows_skipped": log.skipped,
                "strokes_logged_rows": int(np.sum(c["strokes_logged"])),
                "duration_s": float(np.sum(dwell))},
        "settings": settings,
        "time_at_duty_s": dict(sorted(at_duty.items())),
        "flags": {name: int(np.sum(c[name])) for name in (
            "over_rated", "over_max_wheel_load", "under_min_wheel_load", "pose_mismatch")}
        | {"not_reached": int(np.sum(~c["reached"]))},
        "overloads": _episodes(result),
        "largest": largest,
        "cycles": cycles.total_cycles,
        "equivalent_loads": cycles.equivalent_rows,
    } | ({} if result.collectives is None else {"collectives": {
        "settings": result.collectives.summary_settings(),
        "results": result.collectives.summary_results()}})


#: A time history longer than this is drawn as its envelope: the least and the largest
#: value of each of :data:`ENVELOPE_BINS` equal spans of rows (a figure 1,100 px wide
#: shows no more; every peak and trough is kept).
ENVELOPE_ROWS = 20_000
ENVELOPE_BINS = 4_000


def _envelope(t: NDArray[np.float64], *series: NDArray[np.float64]
              ) -> tuple[NDArray[np.float64], list[NDArray[np.float64]]]:
    """The time axis and the series as drawn: as they are up to :data:`ENVELOPE_ROWS`
    rows, else each span's least then largest value (NaN ignored; a span of NaN only
    stays NaN), at the span's first and last time."""
    if t.size <= ENVELOPE_ROWS:
        return t, list(series)
    edges = np.linspace(0, t.size, ENVELOPE_BINS + 1).astype(np.intp)[:-1]
    last = np.append(edges[1:], t.size) - 1
    times = np.stack([t[edges], t[last]], axis=1).ravel()
    out = []
    for y in series:
        with np.errstate(invalid="ignore"):
            lo = np.fmin.reduceat(y, edges)
            hi = np.fmax.reduceat(y, edges)
        out.append(np.stack([lo, hi], axis=1).ravel())
    return times, out


def _time_history(result: Replay, title: str) -> Figure:
    from matplotlib.figure import Figure

    log = result.log
    fig = Figure(figsize=(11.0, 6.5), dpi=100, layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for k, name in enumerate(("O11", "O12", "O13", "O14")):
        t, (y,) = _envelope(log.time_s / 3600.0, result.columns[f"{name}_kN"])
        ax1.plot(t, y, linewidth=0.6, color=f"C{k}", label=name)
        if f"{name}_min_kN" in result.columns:
            tb, (lo, hi) = _envelope(log.time_s / 3600.0, result.columns[f"{name}_min_kN"],
                                     result.columns[f"{name}_max_kN"])
            if tb.size != log.size:  # the band's envelope: its least and largest per span
                lo, hi = np.repeat(lo[0::2], 2), np.repeat(hi[1::2], 2)
            ax1.fill_between(tb, lo, hi, color=f"C{k}", alpha=0.15, linewidth=0)
    if result.max_wheel_load_kN is not None:
        ax1.axhline(result.max_wheel_load_kN, color="black", linestyle="--", linewidth=0.8)
    ax1.set_ylabel("wheel load, kN")
    ax1.legend(fontsize=8, ncol=4, loc="upper right")
    ax1.grid(alpha=0.3)
    t, (u,) = _envelope(log.time_s / 3600.0, result.columns["utilisation"])
    ax2.plot(t, u, linewidth=0.6, color="C3")
    ax2.axhline(1.0, color="black", linewidth=0.8)
    ax2.set_ylabel("utilisation (load and tool / rated)")
    ax2.set_xlabel("time, h")
    ax2.grid(alpha=0.3)
    fig.suptitle(title, fontsize=11)
    return fig


def _matrix(cycles: Cycles, title: str) -> Figure:
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.6), dpi=100, layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, item in zip(axes, ("rail_+x_kN", "rail_-x_kN"), strict=True):
        rows = [r for r in cycles.rainflow_rows if r["item"] == item]
        if rows:
            rng = np.array([r["range_kN"] for r in rows])
            mean = np.array([r["mean_kN"] for r in rows])
            cnt = np.array([r["count"] for r in rows])
            h, xe, ye = np.histogram2d(mean, rng, bins=(24, 24), weights=cnt)
            img = ax.pcolormesh(xe, ye, np.where(h > 0, h, np.nan).T, cmap="viridis")
            fig.colorbar(img, ax=ax, label="cycles")
        ax.set_title(f"rainflow matrix, {item.removesuffix('_kN')}", fontsize=10)
        ax.set_xlabel("mean, kN")
        ax.set_ylabel("range, kN")
    fig.suptitle(title, fontsize=11)
    return fig


def _exceedance(log: Collectives, run: Collectives | None, title: str) -> Figure:
    """The log's exceedance curves (by time) beside the geometric spectrum of ``run``
    (every configuration of the working field once, at the allowable load)."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.6), dpi=100, layout="constrained")
    axes = fig.subplots(1, 2, sharey=True)
    layers: list[Layer] = [(log, " (log, by time)", None, None)]
    if run is not None:
        layers.append((run, " (run, at m_t)", ":", "#555555"))
    draw_exceedance(axes, layers, "share of the time (log), of the configurations (run)")
    fig.suptitle(f"{title}: exceedance, {num(log.settings.class_width_kN)} kN classes",
                 fontsize=11)
    return fig


def _png(fig: Figure, stamp: str) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None, PNG_KEY: one_line(stamp)})
    return buf.getvalue()


def _html(doc: dict[str, Any], pngs: dict[str, bytes]) -> str:
    e = html.escape
    parts = ["<!doctype html><html><head><meta charset='utf-8'><title>railspectrum replay"
             "</title><style>body{font-family:sans-serif;max-width:1100px;margin:auto}"
             "td,th{padding:2px 8px;text-align:right}</style></head><body>"]
    if doc["synthetic"]:
        parts.append(f"<p style='color:#b00;font-weight:bold'>{e(SYNTHETIC)}</p>")
    log = doc["log"]
    parts.append(f"<h1>Replay of {e(str(log['file']))}</h1><p>{log['rows']} rows, "
                 f"{log['duration_s'] / 3600:.2f} h; {log['bad_rows_skipped']} bad rows "
                 f"skipped; strokes logged in {log['strokes_logged_rows']} rows.</p>")
    parts.append("<h2>Time at each duty</h2><table>")
    for d, s in doc["time_at_duty_s"].items():
        parts.append(f"<tr><th>{e(d)}</th><td>{s / 3600:.2f} h</td></tr>")
    parts.append("</table><h2>Overloads</h2>")
    if doc["overloads"]:
        parts.append("<table><tr><th>from</th><th>s</th><th>largest utilisation</th>"
                     "<th>load kg</th><th>rated kg</th><th>radius mm</th><th>height mm</th>"
                     "<th>slew °</th><th>duty</th></tr>")
        for o in doc["overloads"]:
            parts.append(f"<tr><td>{e(str(o['from']))}</td><td>{o['duration_s']:g}</td>"
                         f"<td>{o['largest_utilisation']:.3f}</td><td>{o['load_kg']:g}</td>"
                         f"<td>{o['rated_kg']:.0f}</td><td>{o['radius_mm']:g}</td>"
                         f"<td>{o['height_mm']:g}</td><td>{o['slew_deg']:g}</td>"
                         f"<td>{e(o['duty'])}</td></tr>")
        parts.append("</table>")
    else:
        parts.append("<p>None.</p>")
    parts.append("<h2>Largest loads</h2><table>")
    for item, v in doc["largest"].items():
        parts.append(f"<tr><th>{e(item)}</th><td>{v['kN']:.1f} kN</td>"
                     f"<td>row {v['row']}</td></tr>")
    parts.append("</table><h2>Cycles and equivalent loads</h2><table><tr><th>item</th>"
                 "<th>cycles</th><th>m</th><th>ΔF_eq kN</th></tr>")
    for r in doc["equivalent_loads"]:
        parts.append(f"<tr><th>{e(r['item'])}</th><td>{doc['cycles'][r['item']]:g}</td>"
                     f"<td>{r['exponent']}</td><td>{r['equivalent_range_kN']:.2f}</td></tr>")
    parts.append("</table>")
    if "collectives" in doc:
        c = doc["collectives"]
        eq = c["results"]["equivalent_load_kN"]
        parts.append("<h2>Collectives by time</h2><p>collectives.csv: the rows' loads in "
                     f"classes of {num(c['settings']['class_width_kN'])} kN, each row "
                     f"weighted by its time; {num(c['results']['counted_share'] * 100, 1)} % "
                     "of the log's time counted (rows with a static solution). F_eq(m) = "
                     "(Σ t·F^m / Σ t)^(1/m):</p><table><tr><th>item</th>"
                     + "".join(f"<th>m = {m}</th>" for m in c["settings"]["wohler_exponents"])
                     + "</tr>")
        for item, values in eq.items():
            parts.append(f"<tr><th>{e(item)}</th>" + "".join(
                f"<td>{'' if v is None else f'{v:.1f}'}</td>" for v in values.values())
                + "</tr>")
        parts.append("</table>")
    for name, png in pngs.items():
        parts.append(f"<h2>{e(name)}</h2><img style='max-width:100%' alt='{e(name)}' "
                     f"src='data:image/png;base64,{base64.b64encode(png).decode()}'>")
    parts.append("</body></html>\n")
    return "".join(parts)


def write_replay(result: Replay, cycles: Cycles, folder: Path, program: str,
                 settings: dict[str, Any], *, figures: bool = True,
                 geometric: Collectives | None = None) -> dict[str, Any]:
    """Write every file of a replay into ``folder`` but the manifest; returns the
    ``summary.json`` document to which the caller adds it. ``geometric``: the collectives
    of ``run``'s sweep (:func:`railspectrum.replay.geometric_collectives`), drawn beside
    the log's in ``figures/exceedance.png``."""
    import pyarrow.parquet as pq

    with atomic_path(folder / "replay.parquet") as tmp:
        pq.write_table(_table(result), tmp, compression="zstd")
    tables = [("rainflow.csv", RAINFLOW_COLUMNS, cycles.rainflow_rows),
              ("equivalent_loads.csv", EQUIVALENT_COLUMNS, cycles.equivalent_rows)]
    if result.collectives is not None:
        tables.append(("collectives.csv", COLLECTIVES_COLUMNS,
                       result.collectives.table_rows()))
    for name, columns, rows in tables:
        with atomic_path(folder / name) as tmp:
            tmp.write_text(rows_csv_text(columns, rows), encoding="utf-8")
    doc = summary_document(result, cycles, program, settings)
    if figures:
        mark = f" — {SYNTHETIC}" if result.log.synthetic else ""
        title = f"replay of {result.log.source}{mark}"
        stamp = f"{program}; {title}"
        pngs = {"time history": _png(_time_history(result, title), stamp),
                "rainflow matrix": _png(_matrix(cycles, title), stamp)}
        if result.collectives is not None:
            pngs["exceedance"] = _png(_exceedance(result.collectives, geometric, title),
                                      stamp)
        (folder / "figures").mkdir(exist_ok=True)
        for name, png in pngs.items():
            with atomic_path(folder / "figures" / f"{name.replace(' ', '_')}.png") as tmp:
                tmp.write_bytes(png)
        with atomic_path(folder / "report.html") as tmp:
            tmp.write_text(_html(doc, pngs), encoding="utf-8")
    return doc
