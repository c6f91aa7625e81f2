"""Every picture says what it shows: the stamp of figures, drawings and charts (issue 10.8).

The stamp (railspectrum.render.stamp) names the machine and its sha256, the duty, the track,
the support model and the payload where one is given. It is read here from the matplotlib
Text objects before saving, from the PNG metadata and from the SVG; it must sit inside the
figure and overlap no other text, axes or legend (checked on the text extents).
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import pytest
from duty_machines import duty_machine
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.transforms import Bbox
from PIL import Image

from railspectrum import load_machine
from railspectrum.chart import lift_chart
from railspectrum.field import nominal_strokes
from railspectrum.machine import Machine, with_overrides
from railspectrum.render.chart import chart_figure, chart_stamp, write_chart
from railspectrum.render.drawing import draw_machine, machine_figure
from railspectrum.render.figures import build_figures, write_figures
from railspectrum.render.stamp import (
    SEPARATOR,
    STAMP_GID,
    one_line,
    stamp_parts,
    stamp_text,
)
from railspectrum.sweep import SweepResult, SweepSettings, run_sweep

SMALL = SweepSettings(slew_deg=(0.0, 45.0, 90.0), per_cylinder=5, payload_kg=1200.0)


@pytest.fixture(scope="module")
def machine() -> Machine:
    return load_machine()


@pytest.fixture(scope="module")
def canted(machine: Machine) -> Machine:
    return with_overrides(machine, {"track.cant_mm": 150.0, "track.gradient_permille": 10.0})


@pytest.fixture(scope="module")
def result(canted: Machine) -> SweepResult:
    return run_sweep(canted, SMALL, keep_positions=False)


def _stamp(fig: Figure) -> Any:
    (stamp,) = [t for t in fig.texts if t.get_gid() == STAMP_GID]
    return stamp


def _clear_of_everything(fig: Figure) -> None:
    """The stamp lies inside the figure and overlaps no axes (labels, ticks, titles and
    legends included), no other figure text and no figure legend."""
    canvas = FigureCanvasAgg(fig)
    fig.draw_without_rendering()
    renderer = canvas.get_renderer()
    stamp = _stamp(fig)
    box = stamp.get_window_extent(renderer)
    assert box.width > 0 and box.height > 0
    page = Bbox.from_bounds(0, 0, *fig.bbox.size)
    assert page.containsx(box.x0) and page.containsx(box.x1)
    assert page.containsy(box.y0) and page.containsy(box.y1)
    others: list[tuple[str, Bbox]] = []
    for ax in fig.axes:
        others.append((f"axes {ax.get_title() or ax.get_label()!r}", ax.get_tightbbox(renderer)))
    for text in fig.texts:
        if text is not stamp and text.get_text():
            others.append((f"text {text.get_text()[:30]!r}", text.get_window_extent(renderer)))
    for legend in fig.legends:
        others.append(("figure legend", legend.get_window_extent(renderer)))
    assert others
    for what, other in others:
        assert other is not None
        assert not box.overlaps(other), f"the stamp overlaps {what}"


def test_stamp_text_names_everything(machine: Machine, canted: Machine) -> None:
    parts = stamp_parts(canted, duty="rail static, axle locked", axle="locked",
                        support="no-tension", payload_kg=1200.0)
    assert parts == [f"{machine.name} (sha256 {machine.sha256[:12]})",
                     "duty rail static, axle locked",
                     "cant 150 mm, gradient 10 ‰", "support no-tension", "payload 1,200 kg"]
    assert stamp_parts(machine) == [f"{machine.name} (sha256 {machine.sha256[:12]})",
                                    "cant 0 mm, gradient 0 ‰"]
    memory = machine.model_copy(update={"sha256": ""})
    assert "(sha256 not from a file)" in stamp_parts(memory)[0]
    assert stamp_parts(machine, gravity_m_s2=(0.5, -9.79, 0.0))[1] == \
        "gravity (0.5, -9.79, 0) m/s²"
    # Broken between parts only; one line again for the metadata.
    free = stamp_parts(machine, duty=machine.duty(), support="no-tension")
    assert free[1:] == ["duty paper (axle locked)", "cant 0 mm, gradient 0 ‰",
                        "support no-tension"]
    assert stamp_parts(machine, duty="x", axle="free", support="no-tension")[1:] == [
        "duty x (axle free)", "cant 0 mm, gradient 0 ‰", "support three-point"]
    text = stamp_text(canted, width_pt=250.0, support="linear")
    assert "\n" in text
    assert one_line(text) == SEPARATOR.join(["railspectrum", *stamp_parts(canted,
                                                                          support="linear")])


def test_every_figure_is_stamped(result: SweepResult, canted: Machine) -> None:
    figures = build_figures(result)
    for name, (spec, fig) in figures.items():
        text = one_line(_stamp(fig).get_text())
        assert text == one_line(spec.stamp), name
        assert f"sha256 {canted.sha256[:12]}" in text and canted.name in text
        assert "cant 150 mm, gradient 10 ‰" in text
        assert "support no-tension" in text and "payload 1,200 kg" in text


@pytest.mark.parametrize("name", ["fig3a", "fig6a", "fig4a", "fig7a"])
def test_figure_stamp_is_clear_of_the_rest(result: SweepResult, name: str) -> None:
    _, fig = build_figures(result)[name]
    _clear_of_everything(fig)


@pytest.mark.slow
def test_figure_files_carry_the_stamp(result: SweepResult, tmp_path: Path) -> None:
    files = write_figures(result, tmp_path, svg=True)
    assert {p.suffix for p in files} == {".png", ".svg"}
    stamp = one_line(build_figures(result)["fig3a"][0].stamp)
    for path in files:
        if path.suffix == ".png":
            with Image.open(path) as img:
                meta: Any = img
                assert meta.text["Comment"] == stamp, path.name
        else:
            svg = path.read_text(encoding="utf-8")
            assert f'id="{STAMP_GID}"' in svg, path.name
            source = re.search(r"<dc:source>(.*?)</dc:source>", svg, re.S)
            assert source is not None and source.group(1) == stamp.replace("&", "&amp;")


@pytest.mark.parametrize("payload", [None, 1500.0])
def test_the_drawing_is_stamped(canted: Machine, tmp_path: Path, payload: float | None) -> None:
    fig, res = machine_figure(canted, 38.0, nominal_strokes(canted), "linear",
                              payload_kg=payload)
    text = one_line(_stamp(fig).get_text())
    assert f"sha256 {canted.sha256[:12]}" in text
    assert "cant 150 mm, gradient 10 ‰" in text and "support linear" in text
    assert ("payload 1,500 kg" in text) == (payload is not None)
    assert res.given_payload_kg == payload
    _clear_of_everything(fig)
    path = draw_machine(canted, 38.0, nominal_strokes(canted), tmp_path / "m.png", "linear",
                        payload_kg=payload)
    with Image.open(path) as img:
        meta: Any = img
        assert meta.text["Comment"] == text


def test_a_canted_chart_says_so(machine: Machine, canted: Machine, tmp_path: Path) -> None:
    """Tried by a new user: a chart at cant 150 mm looked like the level one and named
    neither. Its stamp says 150 mm; the level one's says 0 mm."""
    heights, radii = [0.0, 3000.0], [4500.0]
    level = lift_chart(machine, heights, radii, all_round_step_deg=30.0)
    tilted = lift_chart(with_overrides(machine, {"track.cant_mm": 150.0}), heights, radii,
                        all_round_step_deg=30.0)
    assert "cant 150 mm, gradient 0 ‰" in chart_stamp(tilted)
    assert "cant 0 mm, gradient 0 ‰" in chart_stamp(level)
    for chart in (level, tilted):
        fig = chart_figure(chart)
        text = one_line(_stamp(fig).get_text())
        assert text == one_line(chart_stamp(chart))
        assert f"duty {chart.duty.name} (axle locked)" in text
        assert f"sha256 {machine.sha256[:12]}" in text
        _clear_of_everything(fig)
    (_, png) = write_chart(tilted, tmp_path)
    with Image.open(png) as img:
        meta: Any = img
        assert "cant 150 mm" in meta.text["Comment"]
    assert canted.track.cant_mm == 150.0


def test_chart_with_a_gravity_vector_says_so(machine: Machine) -> None:
    chart = lift_chart(machine, [0.0], [4500.0], gravity=[0.5, -9.79, 0.0],
                       all_round_step_deg=45.0)
    assert "gravity (0.5, -9.79, 0) m/s²" in chart_stamp(chart)
    assert "cant" not in chart_stamp(chart)


def test_stamps_name_the_duty(tmp_path: Path) -> None:
    machine, _ = duty_machine(tmp_path)
    free = "rail lift-and-carry, axle free"
    res = run_sweep(machine, replace(SMALL, duty=free, payload_kg=None), keep_positions=False)
    for name, (_, fig) in build_figures(res).items():
        text = one_line(_stamp(fig).get_text())
        assert f"duty {free}" in text, name
        assert "support three-point" in text and "no-tension" not in text, name
    fig, _ = machine_figure(machine, 0.0, nominal_strokes(machine), duty=free)
    assert f"duty {free}" in one_line(_stamp(fig).get_text())
    fig, _ = machine_figure(machine, 0.0, nominal_strokes(machine))
    text = one_line(_stamp(fig).get_text())
    assert "duty paper (axle locked)" in text and "support no-tension" in text
    chart = lift_chart(machine, [0.0], [4500.0], all_round_step_deg=45.0,
                       duty="rail static, axle locked")
    assert "duty rail static, axle locked ·" in one_line(chart_stamp(chart))
    _clear_of_everything(chart_figure(chart))
