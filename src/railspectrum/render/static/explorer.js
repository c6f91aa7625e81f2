(function () {
  "use strict";
  const D = JSON.parse(document.getElementById("explorer-data").textContent);
  function bytes(b64) {
    const bin = atob(b64);
    const out = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
    return out;
  }
  function u16(enc) {
    const raw = bytes(enc.data);
    const dv = new DataView(raw.buffer);
    const n = raw.length / 2;
    const v = new Float64Array(n);
    for (let i = 0; i < n; i++) {
      const k = dv.getUint16(2 * i, true);
      v[i] = k === 65535 ? NaN : enc.lo + k * enc.scale;
    }
    return v;
  }
  function ints(b64, width) {
    const raw = bytes(b64);
    const dv = new DataView(raw.buffer);
    const n = raw.length / width;
    const v = new Uint32Array(n);
    for (let i = 0; i < n; i++) {
      v[i] = width === 2 ? dv.getUint16(width * i, true) : dv.getUint32(width * i, true);
    }
    return v;
  }
  const S = D.slews.length, C = D.cells.length;
  const Q = D.quantities.map(function (q) {
    return Object.assign({}, q, {values: u16(q), ranks: ints(q.rank, D.rank_bytes),
                                 flags: bytes(q.flags), mts: q.mt === null ? null : u16(q.mt)});
  });
  const tipX = u16(D.tip[0]), tipY = u16(D.tip[1]);
  const strokes = D.strokes.map(u16);
  const wheelsAtMt = D.wheels_at_mt.map(u16);
  const hasPayload = D.payload_kg !== null;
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
    const z = [], custom = [];
    for (let r = 0; r < D.rows; r++) {
      z.push(new Array(D.cols).fill(null));
      custom.push(new Array(D.cols).fill(null));
    }
    for (let c = 0; c < C; c++) {
      const i = si * C + c, v = q.values[i];
      if (Number.isNaN(v)) continue;
      const cell = D.cells[c], r = Math.floor(cell / D.cols), col = cell % D.cols;
      const p = D.start[c] + q.ranks[i], f = q.flags[i];
      const mt = q.mts === null ? v : q.mts[i];
      const w = q.mts === null ? wheelsAtMt.map(function (a) { return fmt(a[i], 1); })
        : ["", "", "", ""];
      z[r][col] = v;
      custom[r][col] = [tipX[p], tipY[p], strokes[0][p], strokes[1][p], strokes[2][p],
                        fmt(mt, 0), D.limits[f & 15], w[0], w[1], w[2], w[3],
                        hasPayload ? ((f & 16) ? "yes" : "no") : "",
                        D.max_wheel_load_kN === null ? "" : ((f & 32) ? "within" : "EXCEEDED")];
    }
    return {z: z, customdata: custom};
  }

  function slewText(si) {
    const same = D.same_pose[si];
    return "\u03c62 = " + D.slews[si] + "\u00b0 (" + (si + 1) + " of " + S + ")" +
      (same === null ? "" : ", the same pose as " + D.slews[same] + "\u00b0");
  }

  const fieldDiv = document.getElementById("field");
  const spectrumDiv = document.getElementById("spectrum");
  const fieldTitle = document.getElementById("field-title");
  const spectrumTitle = document.getElementById("spectrum-title");
  // The titles are HTML above the plots, so plotly's toolbar (top right) covers none.
  const CONFIG = {responsive: true, displaylogo: false};

  function drawField() {
    const qi = Number(select.value), si = Number(slider.value);
    const q = Q[qi];
    const f = fieldAt(qi, si);
    const w = D.wheels;
    const hover =
      "<b>cell maximum: %{z:." + q.digits + "f} " + q.unit + "</b><br>" +
      "tip X6 %{customdata[0]:.0f} mm, Y6 %{customdata[1]:.0f} mm<br>" +
      "strokes C3 %{customdata[2]:.0f}, C4 %{customdata[3]:.0f}, C5 %{customdata[4]:.0f} mm<br>" +
      "m_t %{customdata[5]} kg, limited by %{customdata[6]}" +
      (q.mt !== null ? "" : "<br>wheel loads (kN): " + w[0] + " %{customdata[7]}, " + w[1] +
       " %{customdata[8]}, " + w[2] + " %{customdata[9]}, " + w[3] + " %{customdata[10]}") +
      (!hasPayload ? "" : "<br>payload " + D.payload_kg + " kg permitted: " +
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
    fieldTitle.textContent = q.label + " at \u03c62 = " + D.slews[si] + "\u00b0";
    const layout = {
      xaxis: {title: {text: "X6, reach from the slew axis (mm)"}, constrain: "domain"},
      yaxis: {title: {text: "Y6, height above the support plane (mm)"},
              scaleanchor: "x", scaleratio: 1},
      legend: {orientation: "h", y: -0.12},
      margin: {l: 70, r: 20, t: 40, b: 90},
      uirevision: "field"
    };
    Plotly.react(fieldDiv, traces, layout, CONFIG);
    slewLabel.textContent = slewText(si);
    drawMarker();
  }

  function drawSpectrum() {
    const q = Q[Number(select.value)];
    const traces = [
      {type: "scatter", mode: "lines", x: D.slews, y: q.spectrum_max, name: "maximum",
       line: {color: "#1f77b4", width: 2},
       hovertemplate: "max %{y:." + q.digits + "f} " + q.unit + "<extra></extra>"},
      {type: "scatter", mode: "lines", x: D.slews, y: q.spectrum_min, name: "minimum",
       line: {color: "#1f77b4", width: 2, dash: "dash"}, fill: "tonexty",
       fillcolor: "rgba(31,119,180,0.12)",
       hovertemplate: "min %{y:." + q.digits + "f} " + q.unit + "<extra></extra>"}
    ];
    spectrumTitle.textContent = q.label + ": minimum and maximum over the working field";
    const layout = {
      xaxis: {title: {text: "slew angle \u03c62 (\u00b0)"}},
      yaxis: {title: {text: q.label + " (" + q.unit + ")"}},
      hovermode: "x unified", margin: {l: 70, r: 20, t: 40, b: 60},
      legend: {orientation: "h", y: -0.2}
    };
    Plotly.react(spectrumDiv, traces, layout, CONFIG);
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
