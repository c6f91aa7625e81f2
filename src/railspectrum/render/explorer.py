"""``explorer.html``: the sweep to explore in a browser, offline, in one file.

The page shows

* a field over the arm-tip coordinates (X6, Y6) of a quantity chosen from a list (m_t,
  |F_o|, |M_o|, the four wheel loads), at the slew angle chosen with a slider; each square
  cell shows the **maximum** over the configurations whose tip lies in it (the cells of the
  figures, :func:`railspectrum.field.cell_grid`), and hovering a cell reads out the
  configuration that gives that maximum: its tip position, strokes, m_t and the limit that
  governs it, and the four wheel loads;
* the spectrum of the same quantity against φ2 (minimum and maximum over the working
  field, the columns of ``spectrum.csv``), with a hover read-out and a line at the slider's
  slew angle.

Everything is in the file: plotly.js (inline, from the installed ``plotly`` package), the
per-configuration values and a little script that reduces them per cell when the slider or
the quantity changes. No server, no network.

Size. Per-configuration values are stored as 16-bit integers, each quantity scaled to its
range (resolution: range / 65534, e.g. 0.2 kg on m_t and 0.003 kN on a wheel load for the
default machine), base64-encoded: about 20 bytes per configuration, 3.9 MB for the default
sweep (46 slew angles × 3985 positions), plus 4.8 MB of plotly.js: 8.7 MB in all. A sweep
of more than :data:`MAX_CONFIGURATIONS` configurations is thinned to evenly spaced slew angles (the
slew angle of the largest wheel load always kept), and the page says so.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from railspectrum.engine import LIMITS
from railspectrum.support import WHEELS
from railspectrum.sweep import SweepResult, block_columns, iter_blocks

__all__ = ["MAX_CONFIGURATIONS", "QUANTITIES", "explorer_data", "write_explorer"]

#: At most this many (slew angle, position) configurations go into the page.
MAX_CONFIGURATIONS = 200_000

#: The quantities offered: (position column, spectrum column stem, label, unit, digits).
QUANTITIES: tuple[tuple[str, str, str, str, int], ...] = (
    ("mt_kg", "mt", "allowable total mass m_t", "kg", 0),
    ("Fo_kN", "Fo", "reduced force F_o", "kN", 1),
    ("Mo_kNm", "Mo", "reduced moment |M_o|", "kNm", 1),
    *((f"F{w[1:]}_kN", f"F{w[1:]}", f"wheel load on {w}", "kN", 1) for w in WHEELS),
)

_MISSING = 65535
_LEVELS = 65534


def _kept_slews(result: SweepResult) -> NDArray[np.intp]:
    """Indices of the slew angles (rows of the spectrum) that go into the page."""
    slews = np.asarray(result.spectrum["slew_deg"].to_numpy(zero_copy_only=False), dtype=float)
    n = slews.size
    per = max(result.engine.size, 1)
    keep = max(1, min(n, MAX_CONFIGURATIONS // per))
    if keep >= n:
        return np.arange(n, dtype=np.intp)
    idx = set(np.unique(np.round(np.linspace(0, n - 1, keep)).astype(np.intp)).tolist())
    wheel = (result.summary.get("results", {}).get("largest_wheel_load_kN") or {})
    if wheel.get("slew_deg") is not None:
        idx.add(int(np.argmin(np.abs(slews - float(wheel["slew_deg"])))))
    return np.array(sorted(idx), dtype=np.intp)


def _encode(values: NDArray[Any], lo: float, hi: float) -> str:
    """Values as little-endian uint16 of ``lo + k·(hi − lo)/65534`` (65535: none), base64."""
    scale = (hi - lo) / _LEVELS if hi > lo else 1.0
    finite = np.isfinite(values)
    q = np.full(values.shape, _MISSING, dtype="<u2")
    q[finite] = np.clip(np.rint((values[finite] - lo) / scale), 0, _LEVELS).astype("<u2")
    return base64.b64encode(q.tobytes()).decode("ascii")


def _round_list(a: NDArray[Any], digits: int) -> list[float]:
    return [float(x) for x in np.round(np.asarray(a, dtype=float), digits)]


def explorer_data(result: SweepResult) -> dict[str, Any]:
    """The data the page embeds (JSON-ready): grid, positions, quantities, spectra, notes."""
    from railspectrum.field import cell_grid, working_field_outline

    engine = result.engine
    pose = engine.pose
    slews_all = np.asarray(result.spectrum["slew_deg"].to_numpy(zero_copy_only=False),
                           dtype=float)
    kept = _kept_slews(result)
    slews = slews_all[kept]
    grid = cell_grid(pose.u["O6"], pose.v["O6"])
    rows, cols_n = grid.shape

    # Evaluate the kept slew angles, a block at a time, into (S, P) arrays per quantity.
    per_q: dict[str, list[NDArray[Any]]] = {q[0]: [] for q in QUANTITIES}
    limited: list[NDArray[Any]] = []
    permitted: list[NDArray[Any]] = []
    for block in iter_blocks(engine, slews, result.load_kg):
        cols = block_columns(engine, block)
        for q in QUANTITIES:
            per_q[q[0]].append(np.asarray(cols[q[0]], dtype=float))
        limited.append(np.asarray(cols["limited_by"], dtype=np.uint8))
        if "permitted" in cols:
            permitted.append(np.asarray(cols["permitted"], dtype=np.uint8))
    quantities = []
    for column, stem, label, unit, digits in QUANTITIES:
        values = np.concatenate(per_q[column], axis=0) if per_q[column] else np.zeros((0, 0))
        finite = values[np.isfinite(values)]
        lo = float(finite.min()) if finite.size else 0.0
        hi = float(finite.max()) if finite.size else 1.0
        lo_col = np.asarray(result.spectrum[f"{stem}_min_{unit}"].to_numpy(
            zero_copy_only=False), dtype=float)
        hi_col = np.asarray(result.spectrum[f"{stem}_max_{unit}"].to_numpy(
            zero_copy_only=False), dtype=float)
        quantities.append({
            "column": column, "label": label, "unit": unit, "digits": digits,
            "lo": lo, "hi": hi, "scale": (hi - lo) / _LEVELS if hi > lo else 1.0,
            "data": _encode(values.ravel(), lo, hi),
            "spectrum_min": [None if not np.isfinite(x) else float(x) for x in lo_col],
            "spectrum_max": [None if not np.isfinite(x) else float(x) for x in hi_col],
        })
    lim = np.concatenate(limited, axis=0) if limited else np.zeros((0, 0), np.uint8)
    outline = working_field_outline(result.machine)
    summary = result.summary
    load = result.load_kg
    allowed = (base64.b64encode(np.concatenate(permitted, axis=0).astype(np.uint8).tobytes())
               .decode("ascii") if load is not None and permitted else None)
    return {
        "machine": summary.get("machine", {}),
        "support_model": result.settings.support,
        "slews_all": [float(s) for s in slews_all],
        "slews": [float(s) for s in slews],
        "thinned": bool(kept.size < slews_all.size),
        "positions": int(engine.size),
        "cell_mm": grid.cell_mm,
        "x_centres": _round_list(0.5 * (grid.x_edges[1:] + grid.x_edges[:-1]), 3),
        "y_centres": _round_list(0.5 * (grid.y_edges[1:] + grid.y_edges[:-1]), 3),
        "rows": rows,
        "cols": cols_n,
        "cell": [int(x) for x in (grid.iy * cols_n + grid.ix)],
        "x6": _round_list(pose.u["O6"], 1),
        "y6": _round_list(pose.v["O6"], 1),
        "strokes": [_round_list(pose.strokes_mm[k], 1) for k in range(3)],
        "limits": list(LIMITS),
        "limited_by": base64.b64encode(lim.astype(np.uint8).tobytes()).decode("ascii"),
        "quantities": quantities,
        "wheel_columns": [f"F{w[1:]}_kN" for w in WHEELS],
        "wheels": list(WHEELS),
        "outline": [[_round_list(line[:, 0], 1), _round_list(line[:, 1], 1)]
                    for line in outline],
        "largest_wheel": summary.get("results", {}).get("largest_wheel_load_kN"),
        "payload_kg": None if load is None else load - result.machine.tool.mass_kg,
        "permitted": allowed,
        "max_wheel_load_kN": result.machine.track.max_wheel_load_kN,
    }


def _script_json(obj: Any) -> str:
    """JSON safe inside a <script> element."""
    text = json.dumps(obj, ensure_ascii=True, allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", Roboto, sans-serif; margin: 1.2em;
       color: #222; max-width: 1400px; }
h1 { font-size: 1.35em; margin: 0 0 0.2em 0; }
.meta { color: #555; font-size: 0.9em; margin-bottom: 0.8em; }
.controls { display: flex; flex-wrap: wrap; gap: 1.5em; align-items: center;
            margin: 0.6em 0; padding: 0.6em 0.8em; background: #f5f5f5; border-radius: 6px; }
.controls label { font-weight: 600; }
#slew { width: 28em; }
.plots { display: flex; flex-wrap: wrap; gap: 1em; }
.plots { display: flex; flex-wrap: wrap; gap: 1em; align-items: flex-start; }
#field { width: 640px; height: 760px; }
#spectrum { width: 680px; height: 460px; }
.note { color: #555; font-size: 0.85em; max-width: 1300px; }
code { font-size: 0.95em; }
"""

_SCRIPT = r"""
(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("explorer-data").textContent);
  function bytes(b64) {
    const bin = atob(b64);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  const P = D.positions, S = D.slews.length;
  const Q = D.quantities.map(function (q) {
    const raw = bytes(q.data);
    const dv = new DataView(raw.buffer);
    const n = raw.length / 2;
    const v = new Float64Array(n);
    for (let i = 0; i < n; i++) {
      const k = dv.getUint16(2 * i, true);
      v[i] = k === 65535 ? NaN : q.lo + k * q.scale;
    }
    return Object.assign({}, q, {values: v});
  });
  const limited = bytes(D.limited_by);
  const permitted = D.permitted === null ? null : bytes(D.permitted);
  const byColumn = {};
  Q.forEach(function (q) { byColumn[q.column] = q; });
  const wheelQ = D.wheel_columns.map(function (c) { return byColumn[c]; });
  const mtQ = byColumn["mt_kg"];

  const select = document.getElementById("quantity");
  Q.forEach(function (q, i) {
    const o = document.createElement("option");
    o.value = String(i);
    o.textContent = q.label + " (" + q.unit + ")";
    select.appendChild(o);
  });
  const slider = document.getElementById("slew");
  slider.min = "0";
  slider.max = String(S - 1);
  slider.step = "1";
  let start = 0;
  if (D.largest_wheel && D.largest_wheel.slew_deg !== null &&
      D.largest_wheel.slew_deg !== undefined) {
    let best = Infinity;
    D.slews.forEach(function (s, i) {
      const d = Math.abs(s - D.largest_wheel.slew_deg);
      if (d < best) { best = d; start = i; }
    });
  }
  slider.value = String(start);
  const slewLabel = document.getElementById("slew-value");

  function fmt(x, digits) {
    return (x === null || Number.isNaN(x)) ? "\u2014" : x.toFixed(digits);
  }

  function fieldAt(qi, si) {
    const q = Q[qi];
    const n = D.rows * D.cols;
    const best = new Float64Array(n).fill(-Infinity);
    const arg = new Int32Array(n).fill(-1);
    const base = si * P;
    for (let p = 0; p < P; p++) {
      const v = q.values[base + p];
      if (Number.isNaN(v)) continue;
      const c = D.cell[p];
      if (v > best[c]) { best[c] = v; arg[c] = p; }
    }
    const z = [], custom = [];
    for (let r = 0; r < D.rows; r++) {
      const zr = [], cr = [];
      for (let c = 0; c < D.cols; c++) {
        const k = r * D.cols + c, p = arg[k];
        if (p < 0) { zr.push(null); cr.push(null); continue; }
        zr.push(best[k]);
        const i = base + p;
        cr.push([D.x6[p], D.y6[p], D.strokes[0][p], D.strokes[1][p], D.strokes[2][p],
                 fmt(mtQ.values[i], 0), D.limits[limited[i]],
                 fmt(wheelQ[0].values[i], 1), fmt(wheelQ[1].values[i], 1),
                 fmt(wheelQ[2].values[i], 1), fmt(wheelQ[3].values[i], 1),
                 permitted === null ? "" : (permitted[i] ? "yes" : "no"),
                 D.max_wheel_load_kN === null ? "" :
                   (Math.max(wheelQ[0].values[i], wheelQ[1].values[i], wheelQ[2].values[i],
                             wheelQ[3].values[i]) <= D.max_wheel_load_kN
                    ? "within" : "EXCEEDED")]);
      }
      z.push(zr); custom.push(cr);
    }
    return {z: z, customdata: custom};
  }

  const fieldDiv = document.getElementById("field");
  const spectrumDiv = document.getElementById("spectrum");

  function drawField() {
    const qi = Number(select.value), si = Number(slider.value);
    const q = Q[qi];
    const f = fieldAt(qi, si);
    const w = D.wheels;
    const hover =
      "<b>cell maximum: %{z:." + q.digits + "f} " + q.unit + "</b><br>" +
      "tip X6 %{customdata[0]:.0f} mm, Y6 %{customdata[1]:.0f} mm<br>" +
      "strokes C3 %{customdata[2]:.0f}, C4 %{customdata[3]:.0f}, C5 %{customdata[4]:.0f} mm<br>" +
      "m_t %{customdata[5]} kg, limited by %{customdata[6]}<br>" +
      "wheel loads (kN): " + w[0] + " %{customdata[7]}, " + w[1] + " %{customdata[8]}, " +
      w[2] + " %{customdata[9]}, " + w[3] + " %{customdata[10]}" +
      (permitted === null ? "" : "<br>payload " + D.payload_kg + " kg permitted: " +
       "%{customdata[11]}") +
      (D.max_wheel_load_kN === null ? "" : "<br>wheel-load limit " + D.max_wheel_load_kN +
       " kN: %{customdata[12]}") + "<extra></extra>";
    const traces = [{
      type: "heatmap", x: D.x_centres, y: D.y_centres, z: f.z, customdata: f.customdata,
      zmin: q.lo, zmax: q.hi, colorscale: "Viridis", hoverongaps: false,
      hovertemplate: hover, xgap: 0, ygap: 0,
      colorbar: {title: {text: q.unit + ", cell max", side: "right"}}
    }];
    D.outline.forEach(function (line, k) {
      traces.push({type: "scatter", mode: "lines", x: line[0], y: line[1],
                   line: {color: "#222", width: 1, dash: "dash"}, hoverinfo: "skip",
                   name: "envelope of the working field", showlegend: k === 0});
    });
    traces.push({type: "scatter", mode: "lines",
                 x: [D.x_centres[0] - D.cell_mm, D.x_centres[D.x_centres.length - 1] + D.cell_mm],
                 y: [0, 0], line: {color: "#8b4513", width: 2}, hoverinfo: "skip",
                 name: "support plane Y6 = 0"});
    const layout = {
      title: {text: q.label + " at \u03c62 = " + D.slews[si] + "\u00b0"},
      xaxis: {title: {text: "X6, reach from the slew axis (mm)"}, constrain: "domain"},
      yaxis: {title: {text: "Y6, height above the support plane (mm)"},
              scaleanchor: "x", scaleratio: 1},
      legend: {orientation: "h", y: -0.12},
      margin: {l: 70, r: 20, t: 50, b: 90},
      uirevision: "field"
    };
    Plotly.react(fieldDiv, traces, layout, {responsive: true, displaylogo: false});
    slewLabel.textContent = "\u03c62 = " + D.slews[si] + "\u00b0 (" + (si + 1) + " of " + S + ")";
    drawMarker();
  }

  function drawSpectrum() {
    const q = Q[Number(select.value)];
    const traces = [
      {type: "scatter", mode: "lines", x: D.slews_all, y: q.spectrum_max, name: "maximum",
       line: {color: "#1f77b4", width: 2},
       hovertemplate: "max %{y:." + q.digits + "f} " + q.unit + "<extra></extra>"},
      {type: "scatter", mode: "lines", x: D.slews_all, y: q.spectrum_min, name: "minimum",
       line: {color: "#1f77b4", width: 2, dash: "dash"}, fill: "tonexty",
       fillcolor: "rgba(31,119,180,0.12)",
       hovertemplate: "min %{y:." + q.digits + "f} " + q.unit + "<extra></extra>"}
    ];
    const layout = {
      title: {text: q.label + ": minimum and maximum over the working field"},
      xaxis: {title: {text: "slew angle \u03c62 (\u00b0)"}},
      yaxis: {title: {text: q.label + " (" + q.unit + ")"}},
      hovermode: "x unified", margin: {l: 70, r: 20, t: 50, b: 60},
      legend: {orientation: "h", y: -0.2}
    };
    Plotly.react(spectrumDiv, traces, layout, {responsive: true, displaylogo: false});
    drawMarker();
  }

  function drawMarker() {
    if (!spectrumDiv.layout) return;
    const s = D.slews[Number(slider.value)];
    Plotly.relayout(spectrumDiv, {shapes: [{type: "line", xref: "x", yref: "paper",
      x0: s, x1: s, y0: 0, y1: 1, line: {color: "#c62828", width: 1.5, dash: "dot"}}]});
  }

  slider.addEventListener("input", drawField);
  select.addEventListener("change", function () { drawSpectrum(); drawField(); });
  drawSpectrum();
  drawField();
  document.body.setAttribute("data-ready", "1");
})();
"""


def _page(data: dict[str, Any], plotly_js: str) -> str:
    machine = data.get("machine", {})
    name = html.escape(str(machine.get("name", "")))
    file = html.escape(str(machine.get("file", "")))
    sha = html.escape(str(machine.get("sha256", "")))
    slews = data["slews_all"]
    span = (f"{slews[0]:g}° to {slews[-1]:g}°, {len(slews)} angles" if slews else "no angles")
    thinned = (f" The page shows {len(data['slews'])} of the {len(slews)} slew angles (evenly "
               f"spaced, with the slew angle of the largest wheel load), to keep it small."
               if data["thinned"] else "")
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>railspectrum explorer: {name}</title>
<style>{_STYLE}</style>
<script>{plotly_js}</script>
</head>
<body>
<h1>Working-space explorer: {name}</h1>
<div class="meta">Machine file <code>{file}</code>, sha256 <code>{sha}</code>.
Sweep: slew angles {html.escape(span)}, {data['positions']} positions of the working field,
support model {html.escape(str(data['support_model']))}.</div>
<div class="controls">
<div><label for="quantity">Quantity</label>
<select id="quantity"></select></div>
<div><label for="slew">Slew angle</label>
<input type="range" id="slew" aria-label="slew angle">
<span id="slew-value"></span></div>
</div>
<div class="plots">
<div class="plots"><div id="field"></div>
<div id="spectrum"></div></div>
</div>
<p class="note">The field: square cells of {data['cell_mm']:g} mm over the arm-tip
coordinates X6 (reach from the slew axis) and Y6 (height above the support plane); each
cell shows the largest value over the arm configurations whose tip lies in it, and its
read-out is that configuration. White: no configuration reaches the cell. The spectrum:
minimum and maximum over the working field at each slew angle (<code>spectrum.csv</code>);
the dotted line marks the slider's angle. Wheel loads are compressive, positive (the
paper's F11…F14 with the sign flipped). Values are stored to 1/65534 of each quantity's
range.{html.escape(thinned)}</p>
<script type="application/json" id="explorer-data">{_script_json(data)}</script>
<script>{_SCRIPT}</script>
</body>
</html>
"""


def write_explorer(result: SweepResult, out_dir: Path) -> Path:
    """Write ``out_dir/explorer.html``, the interactive, self-contained view of a sweep.

    Parameters
    ----------
    result
        A sweep (:func:`railspectrum.sweep.run_sweep`); ``result.positions`` is not needed
        (the engine is evaluated again).
    out_dir
        The run's output folder.

    Returns
    -------
    pathlib.Path
        The file written (atomically).
    """
    from plotly.offline import get_plotlyjs  # type: ignore[import-untyped]

    from railspectrum.io import atomic_path

    data = explorer_data(result)
    text = _page(data, get_plotlyjs())
    target = Path(out_dir) / "explorer.html"
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return target
