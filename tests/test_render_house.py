"""The rendering layer's house: static assets, the pages' structure, the figure workers."""

from __future__ import annotations

from html.parser import HTMLParser
from importlib.resources import files
from pathlib import Path

import pytest

from railspectrum.render.assets import STATIC_FILES, static_text
from railspectrum.render.explorer import write_explorer
from railspectrum.render.report import report_html
from railspectrum.sweep import SweepResult

# --------------------------------------------------------------------------------------
# Static assets


def test_every_static_file_is_package_data() -> None:
    folder = files("railspectrum.render") / "static"
    assert sorted(p.name for p in folder.iterdir() if p.is_file()) == sorted(STATIC_FILES)
    for name in STATIC_FILES:
        text = static_text(name)
        assert text.strip() and text.endswith("\n") and not text.startswith("\n"), name
        assert "\r" not in text


def test_static_text_is_read_once() -> None:
    assert static_text("explorer.js") is static_text("explorer.js")


def test_an_unknown_static_file_is_refused() -> None:
    with pytest.raises(ValueError, match=r"no static file 'x\.js'"):
        static_text("x.js")


class _Tags(HTMLParser):
    """Start tags with their attributes, and the text of each <style>/<script> element."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.text: dict[str, list[str]] = {"style": [], "script": []}
        self._open: str | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))
        if tag in self.text:
            self._open = tag
            self.text[tag].append("")

    def handle_endtag(self, tag: str) -> None:
        if tag == self._open:
            self._open = None

    def handle_data(self, data: str) -> None:
        if self._open is not None:
            self.text[self._open][-1] += data


def _parse(text: str) -> _Tags:
    parser = _Tags()
    parser.feed(text)
    parser.close()
    return parser


def test_the_report_embeds_its_style_sheet(small_result: SweepResult) -> None:
    page = _parse(report_html(small_result, [], with_drawing=False))
    assert page.text["style"] == ["\n" + static_text("report.css")]
    assert page.text["script"] == []


# --------------------------------------------------------------------------------------
# The explorer page


def test_the_explorer_embeds_its_assets_and_has_one_plot_row(small_result: SweepResult,
                                                              tmp_path: Path) -> None:
    text = write_explorer(small_result, tmp_path).read_text(encoding="utf-8")
    page = _parse(text)
    assert page.text["style"] == ["\n" + static_text("explorer.css")]
    assert page.text["script"][-1] == "\n" + static_text("explorer.js")
    plots = [attrs for tag, attrs in page.tags if tag == "div" and attrs.get("class") == "plots"]
    assert len(plots) == 1
    assert text.count('<div class="plots"><div id="field"></div>\n<div id="spectrum"></div>'
                      "</div>\n") == 1
    assert static_text("explorer.css").count(".plots {") == 1
