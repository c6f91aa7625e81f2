"""report.html: self-contained, names the machine file's hash, marks estimates, escapes text."""

from __future__ import annotations

import base64
import csv
import html
import io
import json
import os
import stat
import tomllib
from dataclasses import replace
from html.parser import HTMLParser
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from duty_machines import duty_machine
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from railspectrum import load_machine
from railspectrum.chart import lift_chart
from railspectrum.machine import STRUCTURE_KEYS, validate_machine
from railspectrum.render.chart import chart_html
from railspectrum.render.figures import FIGURE_NAMES, figure_specs, write_figures
from railspectrum.render.report import (
    DutyHeadline,
    charts_html,
    report_html,
    table1_rows,
    write_report,
)
from railspectrum.render.words import factor_words
from railspectrum.run import write_run
from railspectrum.sweep import SweepResult, SweepSettings, run_sweep

SMALL = SweepSettings(slew_deg=(0.0, 30.0, 60.0, 90.0), per_cylinder=7)


class _Page(HTMLParser):
    """Collects what a self-containment check needs."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.rows: list[tuple[str | None, list[str]]] = []
        self._row: list[str] | None = None
        self._row_class: str | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))
        if tag == "tr":
            self._row, self._row_class = [], dict(attrs).get("class")
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._row is not None and self._cell is not None:
            self._row.append("".join(self._cell))
            self._cell = None
        elif tag == "tr" and self._row is not None:
            self.rows.append((self._row_class, self._row))
            self._row = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)


def _parse(text: str) -> _Page:
    page = _Page()
    page.feed(text)
    return page


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SweepResult, list[Path]]:
    out = tmp_path_factory.mktemp("run")
    result, _ = write_run(load_machine(), SMALL, out)
    figures = write_figures(result, out)
    write_report(result, out, figures)
    return out, result, figures


@pytest.mark.slow
def test_report_names_the_machine_files_hash(run_dir: Any) -> None:
    out, _, _ = run_dir
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    text = (out / "report.html").read_text(encoding="utf-8")
    assert len(summary["machine"]["sha256"]) == 64
    assert summary["machine"]["sha256"] in text
    assert summary["machine"]["file"] in text


@pytest.mark.slow
def test_report_is_self_contained(run_dir: Any) -> None:
    out, _, figures = run_dir
    text = (out / "report.html").read_text(encoding="utf-8")
    assert "http://" not in text and "https://" not in text
    page = _parse(text)
    for tag, attrs in page.tags:
        assert tag not in ("link", "iframe", "object", "embed", "script"), tag
        for name in ("src", "href", "data"):
            value = attrs.get(name)
            if value is not None:
                assert value.startswith("data:image/png;base64,"), (tag, name, value[:60])
    assert "url(" not in text and "@import" not in text
    # Every figure's PNG is embedded, byte for byte, plus the drawing of the machine.
    images = [attrs["src"] for tag, attrs in page.tags if tag == "img"]
    pngs = [p for p in figures if p.suffix == ".png"]
    assert len(images) == len(pngs) + 1
    embedded = {base64.b64decode(src.split(",", 1)[1]) for src in images if src}
    for p in pngs:
        assert p.read_bytes() in embedded, p.name
    for data in embedded:
        with Image.open(io.BytesIO(data)) as img:
            img.load()
            assert img.width > 0


@pytest.mark.slow
def test_report_has_every_caption_and_the_headline_results(run_dir: Any) -> None:
    out, result, _ = run_dir
    text = (out / "report.html").read_text(encoding="utf-8")
    from html import escape

    for spec in figure_specs(result):
        assert escape(spec.caption) in text, spec.name
    assert [f'id="{n}"' in text for n in FIGURE_NAMES] == [True] * len(FIGURE_NAMES)
    wheel = result.summary["results"]["largest_wheel_load_kN"]
    assert f"{wheel['value']:.1f} kN on {wheel['support']}" in text
    low = result.summary["results"]["smallest_allowable_mass_kg"]
    assert f"{low['value']:,.0f} kg (tool included), limited by {low['limited_by']}" in text
    for section in ("Assumptions and errata", "arctan(b1/a1)", "d_3l", "a_i × e_ci",
                    "no-tension", "linear", "unlimited", "−F of the paper"):
        assert escape(section) in text, section
    assert "Lift-capacity chart" not in text


@pytest.mark.slow
def test_table1_marks_exactly_the_estimated_values(run_dir: Any) -> None:
    out, result, _ = run_dir
    machine = result.machine
    page = _parse((out / "report.html").read_text(encoding="utf-8"))
    table = [(cls, cells) for cls, cells in page.rows if len(cells) == 6 and cells[0] !=
             "Parameter name"]
    rows = table1_rows(machine)
    assert len(table) == len(rows)
    marked_keys: set[str] = set()
    for (cls, cells), row in zip(table, rows, strict=True):
        keys = cells[5].split(", ")
        assert tuple(keys) == row.keys
        is_estimate = any(k in machine.estimated_keys for k in keys)
        assert (cls == "estimated") == is_estimate, cells
        assert ("estimate" in cells[4]) == is_estimate, cells
        if is_estimate:
            marked_keys.update(k for k in keys if k in machine.estimated_keys)
    # Every estimated key of the machine file has its row, and the paper's values are
    # unmarked: a1 = 717, b1 = 2400 (Table 1). The duties and the oscillating axle are
    # beyond the paper's Table 1, as are the wind areas: their estimates are not rows of it.
    beyond_table1 = {k for k in machine.estimated_keys
                     if k.startswith("duties[") or k == "track.oscillating_axle"
                     or ".wind_" in k
                     or k.removeprefix("track.") in STRUCTURE_KEYS}
    assert marked_keys == set(machine.estimated_keys) - beyond_table1
    gauge = next(cells for cls, cells in table if cells[5] == "track.half_gauge_mm")
    assert gauge[2] == "2×717" and gauge[3] == "mm"
    assert next(cls for cls, cells in table if cells[5] == "track.half_gauge_mm") is None


def _hostile_machine() -> Any:
    data = resources.files("railspectrum.machines").joinpath("default-22t.toml").read_bytes()
    raw = tomllib.loads(data.decode("utf-8"))
    raw["name"] = "<script>alert('x')</script> & <b>Co</b>"
    raw["notes"] = "<img src=http://example.invalid/x.png>"
    raw["links"][0]["name"] = "<i>boom</i>"
    return validate_machine(raw, "<evil>.toml", "f" * 64)


def test_report_escapes_all_text(tmp_path: Path) -> None:
    machine = _hostile_machine()
    result = run_sweep(machine, SweepSettings(slew_deg=(0.0, 90.0), per_cylinder=5),
                       keep_positions=False)
    chart = lift_chart(machine, [0.0], [4500.0], all_round_step_deg=45.0)
    text = report_html(result, [], chart, with_drawing=False)
    assert "<script" not in text
    assert "<img" not in text
    assert "<i>boom" not in text and "<b>Co" not in text
    assert "&lt;script&gt;alert(&#x27;x&#x27;)&lt;/script&gt; &amp; &lt;b&gt;Co&lt;/b&gt;" in text
    assert "&lt;evil&gt;.toml" in text


def test_the_chart_section_is_the_charts_own_html() -> None:
    """One renderer of a chart's HTML: the report shows chart_html's fragment of each duty's
    chart, under the duty's name, axle and factors (charts_html)."""
    machine = load_machine()  # the built-in machine: three duties, the paper's first
    result = run_sweep(machine, SweepSettings(slew_deg=(0.0, 90.0), per_cylinder=5),
                       keep_positions=False)
    charts = [lift_chart(machine, [0.0, 1500.0], [3000.0, 4500.0], all_round_step_deg=45.0,
                         duty=duty) for duty in machine.duties[:2]]
    one = report_html(result, [], charts[0], with_drawing=False)
    assert f"<h2>Lift-capacity chart</h2>\n{charts_html(charts[0])}\n" in one
    assert charts_html(charts[0]) == (
        f"<h3>Duty paper</h3><p>Axle locked; {factor_words(charts[0].duty)}.</p>"
        f"{chart_html(charts[0])}")
    assert factor_words(charts[0].duty) == "k_s 1.333, k_h 1.149"
    both = report_html(result, [], charts, with_drawing=False, duties=[
        DutyHeadline(c.duty, result.summary) for c in charts])
    assert f"<h2>Lift-capacity charts</h2>\n{charts_html(charts)}\n" in both
    assert charts_html(charts) == charts_html(charts[0]) + charts_html(charts[1])
    assert "<h3>Duty rail static, axle locked</h3><p>Axle locked; k_s 1.333, k_1 1.111, " \
        "k_h 1.149.</p><table class=\"lift-chart\">" in both
    assert "<h2>Lift-capacity chart" not in report_html(result, [], with_drawing=False)


@pytest.mark.slow
def test_report_is_deterministic(run_dir: Any, tmp_path: Path) -> None:
    out, result, figures = run_dir
    again = write_report(result, tmp_path, figures)
    assert again == tmp_path / "report.html"
    assert again.read_bytes() == (out / "report.html").read_bytes()
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(again.stat().st_mode) == 0o666 & ~umask  # shareable, not 0600


# --------------------------------------------------------------------------------------
# The duties


@pytest.fixture(scope="module")
def duty_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, SweepResult]:
    folder = tmp_path_factory.mktemp("duties")
    machine, _ = duty_machine(folder)
    result, _ = write_run(machine, SMALL, folder / "out")
    return folder / "out", result


@pytest.mark.slow
def test_report_compares_the_duties(duty_run: Any) -> None:
    out, result = duty_run
    machine = result.machine
    text = (out / "report.html").read_text(encoding="utf-8")
    page = _parse(text)
    head = ["duty", "axle", "factors", "least rated mass", "greatest rated mass",
            "governing limits (share of the working space)", "largest wheel load"]
    start = next(i for i, (_, cells) in enumerate(page.rows) if cells == head)
    rows = [cells for _, cells in page.rows[start + 1:start + 1 + len(machine.duties)]]
    assert [r[0] for r in rows] == ["paper (this report)", "rail static, axle locked",
                                    "rail lift-and-carry, axle free"]
    assert [r[1] for r in rows] == ["locked", "locked", "free"]
    assert rows[1][2] == "k_s 1.333, k_1 1.111, k_h 1.149"
    assert rows[2][2] == "k_s 1.5, k_h 1.149, least wheel load 10 kN"
    for duty, row in zip(machine.duties, rows, strict=True):
        summary = run_sweep(machine, replace(SMALL, duty=duty.name),
                            keep_positions=False).summary["results"]
        low, high = summary["smallest_allowable_mass_kg"], summary["largest_allowable_mass_kg"]
        assert row[3] == f"{low['value']:,.0f} kg, {low['limited_by']}, φ2 = {low['slew_deg']:g}°"
        assert row[4] == (f"{high['value']:,.0f} kg, {high['limited_by']}, "
                          f"φ2 = {high['slew_deg']:g}°")
        shares = [f"{k} {100 * v:.1f} %" for k, v in summary["limited_by_share"].items()
                  if v > 0]
        assert row[5] == ", ".join(shares)
        wheel = summary["largest_wheel_load_kN"]
        assert row[6] == (f"{wheel['value']:.1f} kN on {wheel['support']}, "
                          f"φ2 = {wheel['slew_deg']:g}°")


@pytest.mark.slow
def test_report_shows_the_chart_of_every_duty(duty_run: Any) -> None:
    out, result = duty_run
    text = (out / "report.html").read_text(encoding="utf-8")
    assert "<h2>Lift-capacity charts</h2>" in text
    for duty in result.machine.duties:
        assert f"<h3>Duty {html.escape(duty.name)}</h3>" in text
        assert f"<caption>Rated lift capacity, {html.escape(result.machine.name)}, duty " \
               f"{html.escape(duty.name)}</caption>" in text
    assert text.count('<table class="lift-chart">') == 3
    assert "over the front end (80° to 100°)" in text  # the locked duty's own sector
    rows = list(csv.DictReader(io.StringIO((out / "chart.csv").read_text(encoding="utf-8"))))
    assert [d for d in dict.fromkeys(r["duty"] for r in rows)] == [
        d.name for d in result.machine.duties]


@pytest.mark.slow
def test_report_of_one_duty_has_a_one_row_duties_table(run_dir: Any, tmp_path: Path) -> None:
    _, result, figures = run_dir
    text = report_html(result, figures, with_drawing=False,
                       duties=[DutyHeadline(result.engine.duty, result.summary)])
    assert text.count("(this report)") == 1 and "<h3>The duties</h3>" in text


_KEYS = st.text(alphabet=st.characters(min_codepoint=0x21, max_codepoint=0x7e), min_size=1,
                max_size=12)
_VALUES = st.text(alphabet=st.characters(blacklist_categories=("Cs",),
                                         blacklist_characters="\0"), max_size=40)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(_KEYS, _VALUES, st.sampled_from(["plain", "zip", "itxt",
                                                           "itxt-zip"])), max_size=5),
       st.booleans())
def test_png_text_reads_the_chunks_as_pil_does(entries: list[tuple[str, str, str]],
                                              after_image: bool) -> None:
    """The report reads a figure's Title and Description from the PNG's chunks without
    decoding it; the same dictionary as PIL's Image.text, for tEXt, zTXt and iTXt chunks
    (compressed or not), before or after the image data."""
    from PIL import PngImagePlugin

    from railspectrum.render.report import _png_text

    info = PngImagePlugin.PngInfo()
    for key, value, how in entries:
        if how in ("plain", "zip"):
            try:
                value.encode("latin-1")
            except UnicodeEncodeError:
                how = "itxt"
        if how == "plain":
            info.add_text(key, value)
        elif how == "zip":
            info.add_text(key, value, zip=True)
        else:
            info.add_itxt(key, value, lang="en", tkey=key, zip=how == "itxt-zip")
    buf = io.BytesIO()
    Image.new("RGBA", (3, 2), (10, 20, 30, 255)).save(buf, format="png", pnginfo=info)
    data = buf.getvalue()
    if after_image:  # move the text chunks after IDAT, as matplotlib's PNGs have them
        chunks, at = [], 8
        while at < len(data):
            n = int.from_bytes(data[at:at + 4], "big")
            chunks.append(data[at:at + 12 + n])
            at += 12 + n
        text = [c for c in chunks if c[4:8] in (b"tEXt", b"zTXt", b"iTXt")]
        rest = [c for c in chunks if c not in text]
        data = data[:8] + b"".join(rest[:-1] + text + rest[-1:])
    with Image.open(io.BytesIO(data)) as img:
        want = {str(k): str(v) for k, v in img.text.items()}
    assert _png_text(data) == want
    cut = _png_text(data[:-20])  # cut short: what its whole chunks say, never an error
    assert set(cut) <= set(want)
    assert _png_text(b"GIF89a") == {}


# --------------------------------------------------------------------------------------
# A wheel fully unloaded at the rated load


@pytest.mark.slow
def test_the_report_says_where_a_wheel_is_fully_unloaded(run_dir: Any) -> None:
    from railspectrum.render.report import unloaded_wheel_share

    out, result, _ = run_dir
    block = result.engine.evaluate(np.asarray(result.settings.slew_deg))
    least = block.wheel_n.min(axis=0)
    expected = float(np.mean(least <= 1e-9 * block.wheel_n.sum(axis=0)))
    share = unloaded_wheel_share(result)
    assert share == expected and 0.05 < share < 0.5
    text = (out / "report.html").read_text(encoding="utf-8")
    assert (f"<li><b>A wheel fully unloaded at the rated load:</b> in {100 * share:.1f} % of "
            "the configurations the least wheel load is 0 at the allowable total mass m_t: a "
            "wheel lifts off its rail. The duty &#x27;paper&#x27; rates so: it has no "
            "wheel-lift rule: eq. (25) limits tipping, where two wheels are unloaded, and a "
            "wheel may lift before. The machine's duties that prevent it: &#x27;rail static, "
            "axle locked&#x27; (wheel-lift factor k_1 1.111).</li>") in text


def test_the_default_working_space_has_a_wheel_unloaded_in_13_percent() -> None:
    from railspectrum.render.report import unloaded_wheel_share

    share = unloaded_wheel_share(run_sweep(load_machine(), keep_positions=False))
    assert share is not None and f"{100 * share:.1f}" == "13.3"


def test_a_duty_with_a_wheel_lift_rule_unloads_no_wheel() -> None:
    from railspectrum.render.report import _unloaded_html

    machine = load_machine()
    result = run_sweep(machine, replace(SMALL, duty="rail static, axle locked"),
                       keep_positions=False)
    assert _unloaded_html(result) == (
        "<li><b>A wheel fully unloaded at the rated load:</b> nowhere: at the allowable total "
        "mass m_t every wheel keeps a load in every configuration (duty &#x27;rail static, "
        "axle locked&#x27;).</li>")
