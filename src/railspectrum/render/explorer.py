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
from railspectrum.render.assets import static_text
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
<style>
{static_text('explorer.css')}</style>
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
<div class="plots"><div id="field"></div>
<div id="spectrum"></div></div>
<p class="note">The field: square cells of {data['cell_mm']:g} mm over the arm-tip
coordinates X6 (reach from the slew axis) and Y6 (height above the support plane); each
cell shows the largest value over the arm configurations whose tip lies in it, and its
read-out is that configuration. White: no configuration reaches the cell. The spectrum:
minimum and maximum over the working field at each slew angle (<code>spectrum.csv</code>);
the dotted line marks the slider's angle. Wheel loads are compressive, positive (the
paper's F11…F14 with the sign flipped). Values are stored to 1/65534 of each quantity's
range.{html.escape(thinned)}</p>
<script type="application/json" id="explorer-data">{_script_json(data)}</script>
<script>
{static_text('explorer.js')}</script>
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
