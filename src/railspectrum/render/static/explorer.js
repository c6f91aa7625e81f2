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
