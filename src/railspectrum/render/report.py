"""``report.html``: one self-contained page that documents a sweep.

:func:`write_report` writes a single HTML file with everything inline (images as base64
PNG data URIs, styles in the page, no scripts, no external resources), so that it can be
mailed, archived and opened offline:

1. the machine: its name, the machine file and its sha256 (from ``summary.json``), and its
   parameters in the form of the paper's Table 1 (parameter, label, value, unit), with the
   values that are estimates rather than data (the machine file's ``estimated_keys``)
   marked;
2. a drawing of the machine at the configuration of the largest wheel load
   (:func:`railspectrum.render.drawing.machine_figure`);
3. the sweep's settings and support model, and the headline results, with the share of
   the configurations where a wheel is fully unloaded at the rated load
   (:func:`unloaded_wheel_share`) and the duties that prevent it; the duties table
   (:func:`duties_html`: for each duty of the machine the least and greatest rated mass,
   the governing shares and the largest wheel load);
4. every figure (:mod:`railspectrum.render.figures`) with its caption: what it shows and where
   it differs from the paper's;
5. the lift-capacity chart of every duty (:func:`charts_html`: each rendered by
   :func:`railspectrum.render.chart.chart_html`, the one renderer of a chart's HTML);
6. with a tool catalogue (``run --tools``), the Tools section (:func:`tools_html`): the
   tools sorted by their permitted share, and each tool's permitted zone;
7. the model's assumptions and the errata of the paper it corrects.

All text from the machine file, the summary and the chart is escaped.
"""

from __future__ import annotations

import base64
import html
import io
import math
import zlib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import numpy as np

from railspectrum.chart import LiftChart
from railspectrum.machine import Duty, Machine
from railspectrum.readable import num
from railspectrum.render.assets import static_text
from railspectrum.render.chart import chart_html
from railspectrum.render.words import factor_words, load_case_words

if TYPE_CHECKING:
    from railspectrum.sweep import SweepResult

__all__ = [
    "REPORT_DRAWING_DPI",
    "REPORT_WIDTH_PX",
    "DutyHeadline",
    "Table1Row",
    "charts_html",
    "drawing_html",
    "duties_html",
    "report_html",
    "table1_rows",
    "tools_html",
    "unloaded_wheel_share",
    "write_report",
]

#: The widest the report shows a picture, CSS pixels: its column (``body { max-width:
#: 60em }`` in ``static/report.css``) at the browsers' default font of 16 px; the pictures
#: are ``max-width: 100%`` of it.
REPORT_WIDTH_PX = 60 * 16
#: Resolution of the report's drawing of the machine, dots per inch: its PNG is about as
#: wide as the report shows it (:data:`railspectrum.render.drawing.FIGSIZE_IN`).
REPORT_DRAWING_DPI = 100


# --------------------------------------------------------------------------------------
# Table 1


@dataclass(frozen=True)
class Table1Row:
    """One row of the machine's parameter table.

    Attributes
    ----------
    name
        Parameter name, in the words of the paper's Table 1 where it has the parameter.
    label
        The paper's symbol.
    value
        The value as text (several values separated by ``/``, as in the paper).
    unit
        Unit (``-`` for none).
    keys
        The machine-file keys the value comes from.
    estimated
        The keys among ``keys`` whose values are estimates (``estimated_keys``).
    """

    name: str
    label: str
    value: str
    unit: str
    keys: tuple[str, ...]
    estimated: tuple[str, ...]


def _num(x: float) -> str:
    return num(x)


def _vec(v: Sequence[float]) -> str:
    return "/".join(_num(x) for x in v)


def table1_rows(machine: Machine) -> list[Table1Row]:
    """The machine's parameters in the form of the paper's Table 1, with estimates marked."""
    est = set(machine.estimated_keys)
    rows: list[Table1Row] = []

    def add(name: str, label: str, value: str, unit: str, *keys: str) -> None:
        rows.append(Table1Row(name, label, value, unit, keys,
                              tuple(k for k in keys if k in est)))

    u, p, t = machine.undercarriage, machine.platform, machine.track
    add("Coordinates of the kinematic length s1 of the member L1", "s1x/s1y",
        _vec(u.slew_joint_mm), "mm", "undercarriage.slew_joint_mm")
    add("Track width", "2×a1", f"2×{_num(t.half_gauge_mm)}", "mm", "track.half_gauge_mm")
    add("Railway wheel span", "2×b1", f"2×{_num(t.half_wheelbase_mm)}", "mm",
        "track.half_wheelbase_mm")
    cant = getattr(t, "cant_mm", None)
    if cant is not None:
        add("Cant of the track (positive raises the rail at +x)", "h", _num(cant), "mm",
            "track.cant_mm")
        if cant:
            add("Cant base (distance of the rails' running surfaces)", "-",
                _num(getattr(t, "cant_base_mm", 0.0)), "mm", "track.cant_base_mm")
    gradient = getattr(t, "gradient_permille", None)
    if gradient is not None:
        add("Gradient of the track (positive rises toward +z)", "p", _num(gradient), "‰",
            "track.gradient_permille")
    limit = getattr(t, "max_wheel_load_kN", None)
    if limit is not None:
        add("Largest wheel load the track may take", "-", _num(limit), "kN",
            "track.max_wheel_load_kN")
    add("Member mass L1", "m1", _num(u.mass_kg), "kg", "undercarriage.mass_kg")
    add("Centre of mass of L1 (absolute x across, y up, z along the track)", "t1x/t1y/t1z",
        _vec(u.com_mm), "mm", "undercarriage.com_mm")
    add("Coordinates of the kinematic length s2 of the member L2", "s2x/s2y",
        _vec(p.boom_joint_mm), "mm", "platform.boom_joint_mm")
    add("Member mass L2", "m2", _num(p.mass_kg), "kg", "platform.mass_kg")
    add("Centre of mass of L2 (platform frame)", "t2x/t2y", _vec(p.com_mm), "mm",
        "platform.com_mm")
    for k, link in enumerate(machine.links):
        i, key = k + 3, f"links[{k + 1}]"
        add(f"Kinematic length s{i} of the member L{i} ({link.name})", f"s{i}",
            _num(link.length_mm), "mm", f"{key}.length_mm")
        add(f"Member mass L{i}", f"m{i}", _num(link.mass_kg), "kg", f"{key}.mass_kg")
        add(f"Centre of mass of L{i} (link frame)", f"t{i}x/t{i}y", _vec(link.com_mm), "mm",
            f"{key}.com_mm")
    for k, cyl in enumerate(machine.cylinders):
        i, key = k + 3, f"cylinders[{k + 1}]"
        count = f"{cyl.count}×" if cyl.count > 1 else ""
        add(f"Diameter of hydraulic cylinder piston/rod C{i} ({cyl.name})",
            f"{count}d{i}1/d{i}2", f"{count}{_num(cyl.bore_mm)}/{_num(cyl.rod_mm)}", "mm",
            f"{key}.count", f"{key}.bore_mm", f"{key}.rod_mm")
        add(f"Mass of one cylinder C{i} (half at each pin)", f"mc{i}", _num(cyl.mass_kg),
            "kg", f"{key}.mass_kg")
        add(f"Pin B of C{i} on the preceding member (its frame, from O{i})", f"b{i}x/b{i}y",
            _vec(cyl.base_pin_mm), "mm", f"{key}.base_pin_mm")
        add(f"Pin A of C{i} on L{i} (its frame, from O{i})", f"a{i}x/a{i}y",
            _vec(cyl.rod_pin_mm), "mm", f"{key}.rod_pin_mm")
        add(f"Length of C{i}, retracted/extended (pin to pin)", f"c{i}p/c{i}k",
            f"{_num(cyl.length_min_mm)}/{_num(cyl.length_max_mm)}", "mm",
            f"{key}.length_min_mm", f"{key}.length_max_mm")
        add(f"Assembly of C{i} (mirror solution of the cylinder triangle)", "-",
            f"{cyl.assembly:+d}", "-", f"{key}.assembly")
    cyls = machine.cylinders
    same_eta = len({c.efficiency for c in cyls}) == 1
    same_p = len({(c.supply_pressure_mpa, c.return_pressure_mpa) for c in cyls}) == 1
    if same_eta:
        add("Mechanical efficiency of hydraulic cylinders", "η_cm", _num(cyls[0].efficiency),
            "-", *(f"cylinders[{k + 1}].efficiency" for k in range(3)))
    else:
        for k, c in enumerate(cyls):
            add(f"Mechanical efficiency of C{k + 3}", f"η_cm{k + 3}", _num(c.efficiency), "-",
                f"cylinders[{k + 1}].efficiency")
    if same_p:
        add("Pressure in the supply/return lines of hydraulic cylinders", "p_i1/p_i2",
            f"{_num(cyls[0].supply_pressure_mpa)}/{_num(cyls[0].return_pressure_mpa)}", "MPa",
            *(f"cylinders[{k + 1}].{n}" for k in range(3)
              for n in ("supply_pressure_mpa", "return_pressure_mpa")))
    else:
        for k, c in enumerate(cyls):
            add(f"Pressure in the supply/return lines of C{k + 3}", f"p{k + 3}1/p{k + 3}2",
                f"{_num(c.supply_pressure_mpa)}/{_num(c.return_pressure_mpa)}", "MPa",
                f"cylinders[{k + 1}].supply_pressure_mpa",
                f"cylinders[{k + 1}].return_pressure_mpa")
    tool = machine.tool
    add(f"Mass of the tool L6 ({tool.name}), part of m_t", "m6", _num(tool.mass_kg), "kg",
        "tool.mass_kg")
    add("Load point below the arm tip O6", "-", _num(tool.load_offset_mm), "mm",
        "tool.load_offset_mm")
    s = machine.safety
    add("Coefficient of static stability (eq. 20)", "k_s", _num(s.stability_factor), "-",
        "safety.stability_factor")
    add("Hydraulic safety factor (eq. 22)", "k_h", _num(s.hydraulic_factor), "-",
        "safety.hydraulic_factor")
    wf = machine.working_field
    add("Working field: smallest reach of the arm tip", "-", _num(wf.min_reach_mm), "mm",
        "working_field.min_reach_mm")
    for attr, name, unit in (("max_reach_mm", "largest reach of the arm tip", "mm"),
                             ("min_height_mm", "lowest arm tip", "mm"),
                             ("max_height_mm", "highest arm tip", "mm"),
                             ("slew_min_deg", "smallest slew angle", "°"),
                             ("slew_max_deg", "largest slew angle", "°")):
        value = getattr(wf, attr)
        if value is not None:
            add(f"Working field: {name}", "-", _num(value), unit, f"working_field.{attr}")
    return rows


# --------------------------------------------------------------------------------------
# HTML pieces

_E = html.escape

def _b64_png(data: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(data).decode("ascii")


def _png_text(data: bytes) -> dict[str, str]:
    """Text metadata of a PNG (tEXt, zTXt, iTXt chunks): the figures' Title and Description.

    Read from the chunks themselves, as PIL's ``Image.text`` reads them (keys latin-1;
    tEXt and zTXt values latin-1, iTXt values UTF-8; a later chunk of the same key wins),
    without decoding the image, which ``Image.text`` does to reach the chunks after the
    image data (0.6 s for a run's figures). A PNG that cannot be read gives
    ``{}`` (it still goes in, without a caption).
    """
    if not data.startswith(b"\x89PNG\r\n\x1a\n"):
        return {}
    text: dict[str, str] = {}
    at = 8
    try:
        while at + 8 <= len(data):
            length = int.from_bytes(data[at:at + 4], "big")
            kind, body = data[at + 4:at + 8], data[at + 8:at + 8 + length]
            if len(body) < length:
                return {}
            at += 12 + length
            if kind == b"IEND":
                break
            if kind == b"tEXt":
                key, _, value = body.partition(b"\0")
                text[key.decode("latin-1")] = value.decode("latin-1", "replace")
            elif kind == b"zTXt":
                key, _, value = body.partition(b"\0")
                text[key.decode("latin-1")] = zlib.decompress(value[1:]).decode("latin-1",
                                                                                  "replace")
            elif kind == b"iTXt":
                key, _, rest = body.partition(b"\0")
                compressed, method, rest = rest[0], rest[1], rest[2:]
                _language, _, rest = rest.partition(b"\0")
                _translated, _, value = rest.partition(b"\0")
                if compressed:
                    if method != 0:
                        continue
                    value = zlib.decompress(value)
                text[key.decode("latin-1")] = value.decode("utf-8")
    except (IndexError, UnicodeDecodeError, zlib.error):
        return {}
    return text


def _fmt(value: Any) -> str:
    if value is None:
        return "—"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return num(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "—"
        if value.is_integer() and abs(value) < 1e15:
            return num(value, 0)
        return num(value)
    if isinstance(value, list | tuple):  # not ", ": the thousands have commas
        return " / ".join(_fmt(v) for v in value)
    if isinstance(value, dict):
        return "; ".join(f"{k} {_fmt(v)}" for k, v in value.items())
    return str(value)


def _flatten(d: dict[str, Any], prefix: str = "") -> Iterable[tuple[str, Any]]:
    for key, value in d.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and key != "tip_mm":
            yield from _flatten(value, f"{name}.")
        else:
            yield name, value


def _kv_table(pairs: Iterable[tuple[str, Any]]) -> str:
    rows = "".join(f"<tr><th>{_E(k)}</th><td>{_E(_fmt(v))}</td></tr>" for k, v in pairs)
    return f"<table>{rows}</table>"


def _table1(machine: Machine) -> str:
    rows = []
    for r in table1_rows(machine):
        mark = ""
        cls = ""
        if r.estimated:
            cls = ' class="estimated"'
            which = "" if len(r.estimated) == len(r.keys) else \
                " (" + ", ".join(r.estimated) + ")"
            mark = f'<span class="badge">estimate</span>{_E(which)}'
        keys = ", ".join(r.keys)
        rows.append(f"<tr{cls}><td>{_E(r.name)}</td><td>{_E(r.label)}</td>"
                    f'<td class="num">{_E(r.value)}</td><td>{_E(r.unit)}</td>'
                    f'<td>{mark}</td><td><code>{_E(keys)}</code></td></tr>')
    n_est = sum(1 for r in table1_rows(machine) if r.estimated)
    return (f"<p>{n_est} of {len(rows)} rows hold values that the machine file marks as "
            f"estimates (<code>estimated_keys</code>), shaded and labelled "
            f'<span class="badge">estimate</span>; the others are data (for the built-in '
            f"machine: the paper's Table 1).</p>"
            "<table><tr><th>Parameter name</th><th>Label</th><th>Value</th><th>Unit</th>"
            "<th>Source</th><th>Machine-file key</th></tr>" + "".join(rows) + "</table>")


def _fixed(value: Any, digits: int) -> str:
    """A number to ``digits`` decimals ("—" if missing); a list of them, separated by " / "
    (not ", ": the thousands have commas)."""
    if isinstance(value, list | tuple):
        return " / ".join(_fixed(v, digits) for v in value)
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        return num(value, digits)
    return "—"


def _where(m: dict[str, Any]) -> str:
    tip = m.get("tip_mm") or {}
    return (f"at φ2 = {_E(_fmt(m.get('slew_deg')))}°, strokes C3, C4, C5 = "
            f"{_E(_fixed(m.get('strokes_mm'), 1))} mm, arm tip at reach "
            f"{_E(_fixed(tip.get('reach'), 0))} mm, height {_E(_fixed(tip.get('height'), 0))} mm")


#: The track's quantities in the report: key of ``results.track.largest`` → (name, unit,
#: decimals, the key of its limit in ``settings.track.structure``).
_TRACK_ROWS = (("deflection_mm", "rail deflection w", "mm", 2, None),
               ("moment_kNm", "bending moment M", "kNm", 1, None),
               ("stress_foot_MPa", "rail stress at the foot (tension)", "MPa", 1,
                "max_rail_stress_MPa"),
               ("stress_head_MPa", "rail stress at the head (compression)", "MPa", 1,
                "max_rail_stress_MPa"),
               ("seat_load_kN", "rail-seat load F_s = u·a·w", "kN", 1, "max_rail_seat_load_kN"),
               ("ballast_pressure_kPa", "ballast pressure p = F_s/(b·l)", "kPa", 0,
                "max_ballast_pressure_kPa"))


def track_html(summary: dict[str, Any]) -> str:
    """The report's section "The track": the structure, the largest of each quantity and
    where, and each limit given with the share of the working space above it."""
    track = summary["results"]["track"]
    st = summary["settings"]["track"]["structure"]
    rail = st.get("rail") or f"E·I {num(st['EI_kNm2'])} kN·m²"
    intro = (f"<p>Each rail is a beam on an elastic foundation (Zimmermann's method; "
             f"docs/model.md, \"The track\"): rail <b>{_E(rail)}</b> (W foot "
             f"{_E(num(st['W_foot_cm3'], 1))} cm³, head {_E(num(st['W_head_cm3'], 1))} cm³), "
             f"foundation modulus u = {_E(num(st['track_modulus_N_mm2']))} N/mm² per rail, "
             f"sleepers every {_E(num(st['sleeper_spacing_mm']))} mm with a bearing of "
             f"{_E(' × '.join(num(v) for v in st['sleeper_bearing_mm']))} mm under each rail "
             f"seat, dynamic "
             f"factor {_E(num(st['dynamic_factor']))}; characteristic length L = "
             f"{_E(num(st['characteristic_length_mm'], 0))} mm. The values are each rail's "
             f"largest, under its heavier wheel, at the load of the wheel loads, over the "
             f"configurations that permit it. Linear foundation, no uplift, static.</p>")
    rows = []
    for key, name, unit, digits, limit_key in _TRACK_ROWS:
        big = track["largest"].get(key, {})
        limit = st.get(limit_key) if limit_key else None
        rows.append(f"<tr><td>{_E(name)}</td><td>{_E(_fixed(big.get('value'), digits))} "
                    f"{_E(unit)}</td><td>{_E('rail ' + str(big['rail'])) if 'rail' in big else ''}"
                    f"</td><td>{_where(big) if 'slew_deg' in big else ''}</td><td>"
                    f"{'' if limit is None else _E(num(limit) + ' ' + unit)}</td></tr>")
    table = ("<table><tr><th>quantity</th><th>largest</th><th>rail</th><th>where</th>"
             "<th>limit</th></tr>" + "".join(rows) + "</table>")
    shares = track.get("above_limit_share", {})
    limits = "".join(f"<li><code>{_E(k)}</code> = {_E(num(st[k]))}: "
                     f"{_E(num(v * 100, 1))} % of the working space above it at the load "
                     f"evaluated (a limit of the rating: at the allowable load, 0)</li>"
                     for k, v in shares.items())
    figures = ("<p>Figs. 9a and 9b (below, with the figures): the rail stress over the "
               "working field at the slew angle of its largest value, and the deflection and "
               "moment lines along both rails at that configuration.</p>")
    return intro + table + (f"<ul>{limits}</ul>" if limits else "") + figures


#: Configurations evaluated at once by :func:`unloaded_wheel_share`.
_UNLOADED_CHUNK = 400_000


def unloaded_wheel_share(result: SweepResult) -> float | None:
    """The share of the sweep's configurations where a wheel is fully unloaded at the rated
    load: the least of the four wheel loads is 0 (within the edge tolerance of
    :data:`railspectrum.support.EDGE_TOLERANCE` of the normal load W) with the allowable
    total mass m_t at the load point (docs/model.md "Duties: wheel lift, the oscillating
    axle (beyond the paper)"). The sweep's engine evaluated again at its slew angles at
    m_t (whatever payload the run asked for), in chunks; ``None`` without configurations.
    """
    from railspectrum.support import EDGE_TOLERANCE

    counted = result.summary.get("results", {}).get("unloaded_wheel_share")
    if counted is not None:  # counted by the sweep itself, at m_t
        return float(counted)
    engine = result.engine
    slews = np.asarray(result.settings.slew_deg, dtype=float)
    if engine.size == 0 or slews.size == 0:
        return None
    step = max(1, _UNLOADED_CHUNK // engine.size)
    unloaded = 0
    for k in range(0, slews.size, step):
        wheels = engine.evaluate(slews[k:k + step]).wheel_n
        least = np.min(wheels, axis=0)
        unloaded += int(np.count_nonzero(least <= EDGE_TOLERANCE * np.sum(wheels, axis=0)))
    return unloaded / (slews.size * engine.size)


def _unloaded_html(result: SweepResult) -> str:
    """The results' item on a wheel fully unloaded at the rated load, and the machine's
    duties that prevent it (a wheel-lift factor or a least wheel load)."""
    share = unloaded_wheel_share(result)
    if share is None:
        return ""
    duty = result.engine.duty
    head = "<li><b>A wheel fully unloaded at the rated load:</b> "
    if share == 0.0:
        return (f"{head}nowhere: at the allowable total mass m_t every wheel keeps a load in "
                f"every configuration (duty {_E(repr(duty.name))}).</li>")
    rule = ("it has a wheel-lift rule" if duty.wheel_lift_factor is not None
            or duty.min_wheel_load_kN is not None else
            "it has no wheel-lift rule: eq. (25) limits tipping, where two wheels are "
            "unloaded, and a wheel may lift before")
    preventing = []
    for d in result.machine.duties:
        rules = ([f"wheel-lift factor k_1 {num(d.wheel_lift_factor, 3)}"]
                 if d.wheel_lift_factor is not None else []) + (
            [f"least wheel load {num(d.min_wheel_load_kN)} kN"]
            if d.min_wheel_load_kN is not None else [])
        if rules:
            preventing.append(f"{_E(repr(d.name))} ({'; '.join(rules)})")
    prevent = (f"The machine's duties that prevent it: {', '.join(preventing)}." if preventing
               else "No duty of this machine prevents it: a duty with "
               "<code>wheel_lift_factor</code> or <code>min_wheel_load_kN</code> "
               "(<code>[[duties]]</code>, docs/model.md \"Duties\") does.")
    return (f"{head}in {num(100.0 * share, 1)} % of the configurations the least wheel load "
            f"is 0 at the allowable total mass m_t: a wheel lifts off its rail. The duty "
            f"{_E(repr(duty.name))} rates so: {rule}. {prevent}</li>")


def _results(summary: dict[str, Any], extra: str = "") -> str:
    r = summary.get("results", {})
    parts = []
    w = r.get("largest_wheel_load_kN") or {}
    if w.get("value") is not None:
        parts.append(f"<li><b>Largest wheel load:</b> {_E(_fixed(w['value'], 1))} kN on "
                     f"{_E(str(w.get('support')))} {_where(w)}.</li>")
    elif (r.get("payload") or {}).get("permitted_nowhere"):
        parts.append(f"<li><b>Largest wheel load:</b> none: the payload "
                     f"{_E(_fmt(r['payload'].get('payload_kg')))} kg is permitted nowhere in "
                     f"the working space.</li>")
    else:
        parts.append("<li><b>Largest wheel load:</b> none (no position in the working "
                     "field).</li>")
    pay = r.get("payload") or {}
    big = pay.get("largest_permitted_payload_kg") or {}
    if pay.get("permitted_nowhere") and big.get("value") is not None:
        parts.append(f"<li><b>Payload:</b> {_E(_fmt(pay.get('payload_kg')))} kg (+ tool = "
                     f"{_E(_fmt(pay.get('total_mass_kg')))} kg) is <b>permitted nowhere</b> in "
                     f"the working space; " + (
                         f"the largest payload permitted anywhere is "
                         f"{_E(_fixed(big['value'], 0))} kg" if big["value"] >= 0 else
                         f"not even the tool alone is (the largest allowable total mass falls "
                         f"{_E(_fixed(-big['value'], 0))} kg short of it)") + f", limited by "
                     f"{_E(str(big.get('limited_by')))}, {_where(big)}.</li>")
    for key, what in (("smallest_allowable_mass_kg", "Smallest allowable total mass"),
                      ("largest_allowable_mass_kg", "Largest allowable total mass")):
        m = r.get(key) or {}
        if m.get("value") is None:
            continue
        parts.append(f"<li><b>{what}:</b> {_E(_fixed(m['value'], 0))} kg (tool included), "
                     f"limited by {_E(str(m.get('limited_by')))}, {_where(m)}.</li>")
    share = r.get("limited_by_share") or {}
    if share:
        text = ", ".join(f"{_E(str(k))} {num(100 * float(v), 1)} %" for k, v in share.items())
        parts.append(f"<li><b>Governing limit</b> (share of all configurations): {text}.</li>")
    if extra:
        parts.append(extra)
    shown = {"largest_wheel_load_kN", "smallest_allowable_mass_kg",
             "largest_allowable_mass_kg", "limited_by_share"}
    others = {k: v for k, v in r.items() if k not in shown}
    more = f"<p>Further results of <code>summary.json</code>:</p>{_kv_table(_flatten(others))}" \
        if others else ""
    return "<ul>" + "".join(parts) + "</ul>" + more


def _figures(figures: Sequence[Path]) -> str:
    out = []
    pngs = [Path(p) for p in figures if Path(p).suffix.lower() == ".png"]
    for path in pngs:
        data = path.read_bytes()
        text = _png_text(data)
        title = text.get("Title", path.stem)
        caption = text.get("Description", "")
        svg = path.with_suffix(".svg")
        files = f"figures/{path.name}" + (f", figures/{svg.name}" if svg in
                                          [Path(f) for f in figures] else "")
        out.append(f'<figure id="{_E(path.stem)}"><img src="{_b64_png(data)}" '
                   f'alt="{_E(title)}"><figcaption><b>{_E(path.stem)}: {_E(title)}.</b> '
                   f"{_E(caption)} <span class=\"meta\">({_E(files)})</span>"
                   f"</figcaption></figure>")
    if not out:
        return "<p>No figures were written.</p>"
    return "".join(out)


def drawing_html(result: SweepResult) -> str:
    """The report's drawing of the machine at the configuration of the largest wheel load
    (or at mid-stroke), as an HTML figure with the PNG embedded."""
    import matplotlib

    from railspectrum.field import nominal_strokes
    from railspectrum.render.drawing import drawing_metadata, machine_figure
    from railspectrum.render.figures import rc_params

    w = result.summary.get("results", {}).get("largest_wheel_load_kN") or {}
    if w.get("strokes_mm") and w.get("slew_deg") is not None:
        slew, strokes = float(w["slew_deg"]), [float(x) for x in w["strokes_mm"]]
        what = ("at the configuration of the largest wheel load of the sweep "
                f"(φ2 = {num(slew)}°)")
    else:
        slew, strokes = 0.0, list(nominal_strokes(result.machine))
        what = "at mid-stroke, φ2 = 0°"
    with matplotlib.rc_context(cast(Any, rc_params())):
        fig, _ = machine_figure(result.machine, slew, strokes, result.settings.support,
                                payload_kg=result.settings.payload_kg,
                                duty=result.engine.duty)
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=REPORT_DRAWING_DPI,
                    metadata={**drawing_metadata(fig), "Software": "railspectrum"})
    return (f'<figure id="machine"><img src="{_b64_png(buf.getvalue())}" alt="drawing of the '
            f'machine"><figcaption><b>The machine</b> {_E(what)}: side view in the boom plane '
            f"(links, cylinders, pins, mass centres, the load point with its allowable total "
            f"mass, the envelope of the working field) and plan view of the support "
            f"rectangle with the wheel loads and the point where the resultant weight meets "
            f"the support plane. Drawn from the machine file: check that it is the machine "
            f"you meant.</figcaption></figure>")


@dataclass(frozen=True)
class DutyHeadline:
    """One duty's row of the report's duties table.

    Attributes
    ----------
    duty
        The duty (:class:`railspectrum.machine.Duty`).
    summary
        The ``summary.json`` document of the sweep rated for that duty (its ``results``:
        the least and greatest rated mass, the governing shares, the largest wheel load).
    """

    duty: Duty
    summary: dict[str, Any]
    static_summary: dict[str, Any] | None = None
    """For a duty with a load case: the same sweep rated for the same duty without it (its
    hoisting, wind, slewing and braking at zero), for the rating's reduction."""


def _reduction(m: dict[str, Any], s: dict[str, Any]) -> str:
    a, b = m.get("value"), s.get("value")
    if a is None or b is None:
        return "—"
    share = f" ({num(100.0 * (a / b - 1.0), 1)} %)" if b else ""
    return f"{_fixed(a, 0)} kg against {_fixed(b, 0)} kg{share}"


def _load_case_cell(row: DutyHeadline) -> str:
    words = load_case_words(row.duty)
    if not words or row.static_summary is None:
        return "—"
    r, s = row.summary.get("results", {}), row.static_summary.get("results", {})
    return (f"{', '.join(words)}: least rated "
            + _reduction(r.get("smallest_allowable_mass_kg") or {},
                         s.get("smallest_allowable_mass_kg") or {})
            + ", greatest " + _reduction(r.get("largest_allowable_mass_kg") or {},
                                         s.get("largest_allowable_mass_kg") or {})
            + " without it")


def _mass_cell(m: dict[str, Any]) -> str:
    if m.get("value") is None:
        return "—"
    return (f"{_fixed(m['value'], 0)} kg, {m.get('limited_by')}, φ2 = "
            f"{_fmt(m.get('slew_deg'))}°")


def duties_html(rows: Sequence[DutyHeadline], current: str | None = None) -> str:
    """The report's duties table: for each duty its axle and factors, the least and the
    greatest rated total mass (with what limits it and where), the share of the working
    space each limit governs, the largest wheel load, and where a duty has a load case its
    reduction against the same duty without it. ``current`` names the duty the
    rest of the report is for. All text is escaped."""
    cases = any(row.static_summary is not None for row in rows)
    head = ("<tr><th>duty</th><th>axle</th><th>factors</th><th>least rated mass</th>"
            "<th>greatest rated mass</th><th>governing limits (share of the working space)"
            "</th><th>largest wheel load</th>"
            + ("<th>load case (against the same duty without it)</th>" if cases else "")
            + "</tr>")
    body = []
    for row in rows:
        d, r = row.duty, row.summary.get("results", {})
        share = r.get("limited_by_share") or {}
        shares = ", ".join(f"{k} {num(100.0 * float(v), 1)} %" for k, v in share.items()
                           if float(v) > 0.0) or "—"
        w = r.get("largest_wheel_load_kN") or {}
        wheel = "—" if w.get("value") is None else \
            f"{_fixed(w['value'], 1)} kN on {w.get('support')}, φ2 = {_fmt(w.get('slew_deg'))}°"
        name = d.name + (" (this report)" if d.name == current else "")
        cells = [name, d.axle, factor_words(d),
                 _mass_cell(r.get("smallest_allowable_mass_kg") or {}),
                 _mass_cell(r.get("largest_allowable_mass_kg") or {}), shares, wheel,
                 *([_load_case_cell(row)] if cases else [])]
        body.append("<tr>" + "".join(f"<td>{_E(c)}</td>" for c in cells) + "</tr>")
    return ("<p>The same sweep rated for each duty of the machine file: the rated total "
            "mass at the load point (tool included) over the working space, what governs "
            "it, and the largest wheel load at that mass (or at the payload).</p>"
            f'<table class="duties">{head}{"".join(body)}</table>')


def tools_html(rows: Sequence[dict[str, Any]], figures: Sequence[Path] = ()) -> str:
    """The report's Tools section: the rows of ``tools.csv`` (:mod:`railspectrum.tools`) as
    a table sorted by ``permitted_share``, the largest first (equal shares in the
    catalogue's order), then each tool's figure with its caption. All text is escaped."""
    head = ("<tr><th>tool</th><th>mass</th><th>load offset</th><th>rated payload</th>"
            "<th>permitted share</th><th>least share at one slew angle</th>"
            "<th>largest payload everywhere</th><th>largest wheel load</th><th>verdict</th>"
            "</tr>")
    body = []
    for row in sorted(rows, key=lambda r: -float(r["permitted_share"])):
        cells = [str(row["tool"]), f"{_fixed(row['mass_kg'], 0)} kg",
                 f"{_fixed(row['load_offset_mm'], 0)} mm",
                 f"{_fixed(row['rated_payload_kg'], 0)} kg",
                 f"{100.0 * float(row['permitted_share']):.1f} %",
                 f"{100.0 * float(row['permitted_share_min_slew']):.1f} % at φ2 = "
                 f"{_fmt(row['permitted_share_min_slew_deg'])}°",
                 "—" if row["largest_payload_everywhere_kg"] is None else
                 f"{_fixed(row['largest_payload_everywhere_kg'], 0)} kg",
                 "—" if row["largest_wheel_load_kN"] is None else
                 f"{_fixed(row['largest_wheel_load_kN'], 1)} kN", str(row["verdict"])]
        body.append("<tr>" + "".join(f"<td>{_E(c)}</td>" for c in cells) + "</tr>")
    shown = _figures(figures) if figures else ""
    return ("<p>Each tool of the catalogue in place of the machine file's [tool] (its mass "
            "and load offset), carrying its rated payload, over the same sweep: a position "
            "permits it where tool mass + rated payload ≤ m_t (as <code>--payload</code>). "
            "The permitted share counts every configuration once; the largest payload "
            "everywhere is the least m_t less the tool's mass; the largest wheel load is "
            "with the rated payload, where it is permitted (<code>tools.csv</code>).</p>"
            f'<table class="duties">{head}{"".join(body)}</table>{shown}')


def charts_html(charts: LiftChart | Sequence[LiftChart]) -> str:
    """The charts of the duties (:func:`railspectrum.render.chart.chart_html` each), one
    after the other under the duty's name, axle and factors."""
    items = [charts] if isinstance(charts, LiftChart) else list(charts)
    parts = []
    for chart in items:
        duty = chart.duty
        parts.append(f"<h3>Duty {_E(duty.name)}</h3><p>Axle {_E(duty.axle)}; "
                     f"{_E(factor_words(duty))}.</p>{chart_html(chart)}")
    return "".join(parts)


_ASSUMPTIONS = [
    ("Frames and signs",
     "Absolute frame OXYZ with its origin at the centre of the support plane (the plane of "
     "the four wheel–rail contacts): x across the track, y up, z along the track. The wheels "
     "are O11 (+a1, +b1), O12 (+a1, −b1), O13 (−a1, +b1), O14 (−a1, −b1). The slew angle φ2 "
     "is measured from +x toward +z: 0° is the boom across the track, 90° along it."),
    ("Track geometry",
     "Level track unless the machine file gives a cant or a gradient; then gravity is "
     "tilted in the machine's frame and every weight's moment uses its mass centre's height. "
     "The paper assumes a horizontal track."),
    ("Wheel loads are compressive, positive",
     "The paper's F11…F14 (eqs. 26–29) are signed components along +y, negative for a wheel "
     "pressing on its rail. This report gives the force each wheel puts on its rail, "
     "positive: −F of the paper."),
    ("Support model",
     "no-tension (default): a wheel cannot pull the rail; where the linear distribution of "
     "eqs. 26–29 would put a wheel in tension, that wheel lifts and the other three carry "
     "the machine (statically determinate). linear: eqs. 26–29 as printed, negative values "
     "kept and meaning lift-off. Both balance the total weight and moments exactly. The "
     "paper's statement that F13 = F14 = 0 over the transverse zone does not follow from its "
     "eqs. 20–29 and is not reproduced."),
    ("Stability",
     "The tipping lines are the four edges of the support rectangle; for each edge the "
     "machine's restoring moment must be at least k_s times the load's tipping moment "
     "(eq. 20), which gives the same m_ts as the paper's projection onto the boom-plane "
     "normal through S (eqs. 12, 16, 21) when all masses lie in the boom plane, and stays "
     "right when they do not. A load point inside the support rectangle cannot tip the "
     "machine: stability sets no limit there (unlimited, not a large number)."),
    ("Hydraulics",
     "The force a cylinder must give is linear in the load mass; m_ti is the largest load "
     "for which it stays between the cylinder's full pull and full push (eq. 22–24). Where a "
     "cylinder cannot hold even the empty chain the allowable load is 0. m_t = min(m_ts, "
     "m_t3, m_t4, m_t5) (eq. 25) is the total mass at the load point, tool included."),
    ("Erratum, eq. (12)",
     "The switch angle between the two branches of the point S is arctan(b1/a1) (73.4° for "
     "Table 1), not arctan(a1/b1) as printed: the ray at φ2 meets the edge x = a1 at "
     "(a1, a1·tan φ2) while a1·tan φ2 ≤ b1."),
    ("Erratum, eq. (24)",
     "In the pull force π/4·[(d_i1² − d_i2²)·p_i1 − d_i1²·p_i2]·η·n the printed d_3l is "
     "d_i1."),
    ("Erratum, eq. (22)",
     "The printed (e_ci × a_i)·e_i is the moment of a unit pull; the moment of the extending "
     "force applied at pin A is (a_i × e_ci)·e_i, which the code uses with push positive. "
     "With the printed order the terms of eq. (22) cannot balance for a boom held up by a "
     "pushing cylinder."),
    ("Estimated parameters",
     "Table 1 gives lengths, masses, cylinder sizes and pressures but no centres of mass, "
     "cylinder pins, stroke limits, cylinder masses, tool, k_s or k_h. The built-in machine "
     "completes it with engineering estimates (marked in the table above), so its numbers "
     "differ from the paper's; the paper's shapes and trends are the comparison."),
    ("The sweep",
     "The cylinder strokes over a grid of n values per cylinder (n³ positions; the paper's "
     "5,000 positions are n = 17) for each slew angle; poses with the arm tip nearer the "
     "slew axis than the working field's smallest reach are left out. Spectra are the "
     "minimum and maximum over the positions at each slew angle; fields over (X6, Y6) show "
     "the maximum per cell."),
]


def _assumptions() -> str:
    items = "".join(f"<li><b>{_E(t)}.</b> {_E(x)}</li>" for t, x in _ASSUMPTIONS)
    return f"<ul>{items}</ul>"


def _headline(value: Any, where: dict[str, Any], unit: str, digits: int) -> str:
    if value is None:
        return "—"
    at = f"{where['support']}, " if "support" in where else ""
    return f"{_fixed(value, digits)} {unit} ({at}φ2 = {_fmt(where.get('slew_deg'))}°)"


def _comparison(summary: dict[str, Any], level: dict[str, Any]) -> str:
    """Headline results on level track beside those on the track of the sweep."""
    track = summary.get("settings", {}).get("track", {})
    here = (f"cant {_fmt(track.get('cant_mm'))} mm, gradient "
            f"{_fmt(track.get('gradient_permille'))} ‰")
    rows = []
    for key, what, unit, digits in (
            ("largest_wheel_load_kN", "largest wheel load", "kN", 1),
            ("smallest_allowable_mass_kg", "smallest allowable total mass", "kg", 0),
            ("largest_allowable_mass_kg", "largest allowable total mass", "kg", 0),
            ("largest_track_force_kN", "largest force on the track in its plane", "kN", 1)):
        a = (level.get("results", {}).get(key) or {})
        b = (summary.get("results", {}).get(key) or {})
        va, vb = a.get("value"), b.get("value")
        change = ""
        if va and vb is not None:
            change = f"{num(100.0 * (vb - va) / va, 1, sign=True)} %"
        rows.append(f"<tr><th>{_E(what)}</th><td>{_E(_headline(va, a, unit, digits))}</td>"
                    f"<td>{_E(_headline(vb, b, unit, digits))}</td><td>{_E(change)}</td></tr>")
    return (f"<p>The same sweep on level track and on the track asked for ({_E(here)}).</p>"
            f"<table class=\"kv\"><tr><th></th><th>level track</th><th>{_E(here)}</th>"
            f"<th>change</th></tr>{''.join(rows)}</table>")


def _warnings_html(summary: dict[str, Any]) -> list[str]:
    """The run's warnings (``results.warnings``: slew angles that do not cover the circle,
    implausible values), first, where there are any."""
    warnings = summary.get("results", {}).get("warnings") or []
    if not warnings:
        return []
    items = "".join(f"<li>{_E(str(w))}</li>" for w in warnings)
    return [f'<div class="warnings"><p><b>Warnings</b></p><ul>{items}</ul></div>']


def report_html(result: SweepResult, figures: Sequence[Path],
                chart: LiftChart | Sequence[LiftChart] | None = None,
                with_drawing: bool = True, *, chart_png: Path | None = None,
                level_summary: dict[str, Any] | None = None,
                drawing: str | None = None,
                duties: Sequence[DutyHeadline] | None = None,
                tools: str | None = None) -> str:
    """The text of ``report.html`` (see :func:`write_report`)."""
    summary = result.summary
    mach = summary.get("machine", {})
    machine = result.machine
    name = str(mach.get("name", machine.name))
    settings = summary.get("settings", {})
    program = str(summary.get("program", "railspectrum"))
    sections = [
        f"<h1>Load spectrum of the railway track: {_E(name)}</h1>",
        f"<p class=\"meta\">{_E(program)}. Machine file <code>{_E(str(mach.get('file', '')))}"
        f"</code>, sha256 <code class=\"mono\">{_E(str(mach.get('sha256', '')))}</code>; "
        f"support model <b>{_E(str(settings.get('support_model', result.settings.support)))}"
        f"</b>.</p>",
        *_warnings_html(summary),
        "<h2>The machine</h2>",
    ]
    for label, value in (("Source", machine.source), ("Notes", machine.notes)):
        if value:
            sections.append(f"<p><b>{label}:</b> {_E(value)}</p>")
    sections.append(_table1(machine))
    if with_drawing:
        sections.append(drawing if drawing is not None else drawing_html(result))
    sections += [
        "<h2>The sweep</h2>",
        _kv_table(_flatten(settings)),
        "<h2>Results</h2>",
        _results(summary, _unloaded_html(result)),
        *(["<h3>Level track and the track asked for</h3>", _comparison(summary, level_summary)]
          if level_summary is not None else []),
        *(["<h3>The duties</h3>", duties_html(duties, result.engine.duty.name)]
          if duties is not None else []),
        *(["<h2>The track</h2>", track_html(summary)]
          if "track" in summary.get("results", {}) else []),
        "<h2>Figures</h2>",
        "<p>The figures of Section 3 of the paper (Figs. 3–7), drawn from the same numbers as "
        + ("<code>spectrum.csv</code> and <code>positions.parquet</code>.</p>"
           if settings.get("positions_file", True) else
           "<code>spectrum.csv</code> (this run did not write <code>positions.parquet</code>: "
           "<code>--no-positions</code>).</p>"),
        _figures(figures),
    ]
    if chart is not None:
        sections.append("<h2>Lift-capacity charts</h2>" if duties is not None and
                        len(duties) > 1 else "<h2>Lift-capacity chart</h2>")
        sections.append(charts_html(chart))
        if chart_png is not None and chart_png.exists():
            sections.append(f'<figure id="chart"><img src="{_b64_png(chart_png.read_bytes())}" '
                            f'alt="lift-capacity chart"><figcaption>The chart as a table and '
                            f"as capacity curves against the radius (chart.png).</figcaption>"
                            f"</figure>")
    if tools is not None:
        sections += ["<h2>Tools</h2>", tools]
    sections += ["<h2>Assumptions and errata</h2>", _assumptions()]
    body = "\n".join(sections)
    return (f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n"
            f"<title>railspectrum report: {_E(name)}</title>\n"
            f"<style>\n{static_text('report.css')}</style>\n"
            f"</head>\n<body>\n{body}\n</body>\n</html>\n")


def write_report(result: SweepResult, out_dir: Path, figures: list[Path],
                 chart: LiftChart | Sequence[LiftChart] | None = None, *,
                 chart_png: Path | None = None,
                 level_summary: dict[str, Any] | None = None,
                 drawing: str | None = None,
                 duties: Sequence[DutyHeadline] | None = None,
                 tools: str | None = None) -> Path:
    """Write ``out_dir/report.html``, one self-contained page documenting the sweep.

    Parameters
    ----------
    result
        A sweep (:func:`railspectrum.sweep.run_sweep`).
    out_dir
        The run's output folder.
    figures
        The figure files (:func:`railspectrum.render.figures.write_figures`); the PNGs are
        embedded, with the captions they carry.
    chart
        The lift-capacity chart (:func:`railspectrum.chart.lift_chart`), or one per duty
        (the machine's default duty first), shown by :func:`charts_html`; or None.
    chart_png
        ``chart.png`` to embed below the chart.
    level_summary
        The summary of the same sweep on level track, when the sweep's track has cant or
        a gradient: the report compares the headline results.
    drawing
        The machine drawing's HTML (:func:`drawing_html`) if already made.
    duties
        The headline of the sweep rated for each duty of the machine (:class:`DutyHeadline`),
        for the duties table, or None.
    tools
        The Tools section's HTML (:func:`tools_html`), or None for none.

    Returns
    -------
    pathlib.Path
        The file written (atomically).
    """
    from railspectrum.io import atomic_path

    text = report_html(result, figures, chart, chart_png=chart_png,
                       level_summary=level_summary, drawing=drawing, duties=duties,
                       tools=tools)
    target = Path(out_dir) / "report.html"
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return target
