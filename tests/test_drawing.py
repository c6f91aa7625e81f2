"""The drawing of the machine shows the machine file's geometry and the engine's loads."""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import strategies as S
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from matplotlib import patches
from matplotlib.path import Path as MplPath
from PIL import Image

from railspectrum.engine import evaluate_point
from railspectrum.field import nominal_strokes, outline_of_points, working_field_outline
from railspectrum.kinematics import arm_pose
from railspectrum.machine import Machine, validate_machine
from railspectrum.render.drawing import draw_machine, machine_figure
from railspectrum.support import WHEEL_SIGNS, WHEELS
from railspectrum.sweep import field_mask, stroke_grid


def test_nominal_strokes_are_mid_stroke(default_machine: Machine) -> None:
    mid = nominal_strokes(default_machine)
    for c, cyl in zip(mid, default_machine.cylinders, strict=True):
        assert c == pytest.approx(0.5 * (cyl.length_min_mm + cyl.length_max_mm))
        assert cyl.length_min_mm < c < cyl.length_max_mm


def _first(line: Any) -> tuple[float, float]:
    """The first (x, y) point of a plotted line."""
    return float(np.asarray(line.get_xdata())[0]), float(np.asarray(line.get_ydata())[0])


def _circle_centres(ax: Any) -> list[tuple[float, float]]:
    return [tuple(p.center) for p in ax.patches if isinstance(p, patches.Circle)]


@pytest.mark.parametrize("slew", [0.0, 38.0, 90.0, 215.0])
def test_side_view_pins_are_the_kinematics(default_machine: Machine, slew: float) -> None:
    strokes = (1000.0, 1700.0, 2300.0)
    fig, res = machine_figure(default_machine, slew, strokes)
    side = fig.axes[0]
    pose = arm_pose(default_machine, np.array(strokes)[:, None])
    centres = _circle_centres(side)
    for name in ("O3", "O4", "O5", "O6", "A3", "B3", "A4", "B4", "A5", "B5"):
        u, v = float(pose.u[name][0]), float(pose.v[name][0])
        assert any(math.isclose(cu, u, abs_tol=1e-6) and math.isclose(cv, v, abs_tol=1e-6)
                   for cu, cv in centres), name
    # The load point carries the engine's allowable total mass.
    texts = " ".join(t.get_text() for t in side.texts)
    assert f"m_t = {res.mt_kg:,.0f} kg" in texts
    assert f"limited by {res.limited_by}" in texts
    # The support plane is the line v = 0.
    assert any(np.allclose(ln.get_ydata(), 0.0) for ln in side.get_lines())


@pytest.mark.parametrize("support", ["no-tension", "linear"])
def test_plan_view_shows_the_engines_wheel_loads(default_machine: Machine, support: Any) -> None:
    slew, strokes = 52.0, (930.0, 1604.0, 1767.25)
    fig, res = machine_figure(default_machine, slew, strokes, support)
    expected = evaluate_point(default_machine, slew, strokes, support=support)
    assert res == expected
    plan = fig.axes[1]
    texts = [t.get_text() for t in plan.texts]
    a1, b1 = default_machine.track.half_gauge_mm, default_machine.track.half_wheelbase_mm
    for name, (sx, sz) in zip(WHEELS, WHEEL_SIGNS, strict=True):
        load = expected.wheel_loads_kN[name]
        label = [t for t in texts if t.startswith(name + "\n")]
        assert len(label) == 1
        if load > 0:
            assert label[0] == f"{name}\n{load:.1f} kN"
        else:
            assert "lifts" in label[0]
        # Wheel O1k is drawn at page (z, x) = (sz·b1, sx·a1): z to the right, x up.
        text: Any = next(t for t in plan.texts if t.get_text().startswith(name + "\n"))
        assert text.xy == (sz * b1, sx * a1)
    # The resultant point is where the engine says: page (z, x) = (e_z, e_x).
    ex, ez = expected.resultant_mm
    marks = [ln for ln in plan.get_lines() if ln.get_marker() == "X"]
    assert len(marks) == 1
    assert _first(marks[0]) == pytest.approx((ez, ex))
    # The boom points from the slew axis toward the load point at φ2 from +x toward +z.
    lx, _, lz = expected.load_point_mm
    phi = math.radians(slew)
    assert lz == pytest.approx(expected.tip_reach_mm * math.sin(phi))
    assert lx == pytest.approx(default_machine.undercarriage.slew_joint_mm[0]
                               + expected.tip_reach_mm * math.cos(phi))
    loads = [ln for ln in plan.get_lines()
             if ln.get_marker() == "o" and ln.get_color() == "#c62828"]
    assert loads and _first(loads[0]) == pytest.approx((lz, lx))


@pytest.mark.slow
def test_draw_machine_writes_a_deterministic_png(default_machine: Machine,
                                                 tmp_path: Path) -> None:
    strokes = nominal_strokes(default_machine)
    a = draw_machine(default_machine, 38.0, strokes, tmp_path / "sub" / "a.png")
    b = draw_machine(default_machine, 38.0, strokes, tmp_path / "b.png")
    assert a == tmp_path / "sub" / "a.png"
    with Image.open(a) as img:
        img.load()
        assert img.format == "PNG" and img.width > 1000 and img.height > 500
    assert a.read_bytes() == b.read_bytes()
    assert not list(tmp_path.rglob("*.part"))


def test_draw_machine_refuses_strokes_out_of_range(default_machine: Machine,
                                                   tmp_path: Path) -> None:
    cyl = default_machine.cylinders[0]
    with pytest.raises(ValueError, match="outside its range"):
        draw_machine(default_machine, 0.0, (cyl.length_max_mm + 1.0, 1500.0, 2000.0),
                     tmp_path / "x.png")
    assert not (tmp_path / "x.png").exists()


def test_envelope_holds_every_tip_point_and_is_tight(default_machine: Machine) -> None:
    outline = working_field_outline(default_machine)
    assert len(outline) == 1
    line = outline[0]
    assert np.array_equal(line[0], line[-1])
    path = MplPath(line)
    pose = arm_pose(default_machine, stroke_grid(default_machine, 21))
    inside = field_mask(default_machine, pose)
    u, v = pose.u["O6"][inside], pose.v["O6"][inside]
    assert path.contains_points(np.c_[u, v]).all()
    # Tight: every outline vertex is near a tip point the strokes reach.
    dense = arm_pose(default_machine, stroke_grid(default_machine, 41))
    keep = field_mask(default_machine, dense)
    du, dv = dense.u["O6"][keep], dense.v["O6"][keep]
    extent = max(np.ptp(du), np.ptp(dv))
    for x, y in line[::10]:
        assert np.min(np.hypot(du - x, dv - y)) < 0.03 * extent
    # The working field's smallest reach cuts the envelope.
    assert line[:, 0].min() == pytest.approx(default_machine.working_field.min_reach_mm,
                                             abs=0.02 * extent)


def test_outline_of_points_square() -> None:
    g = np.linspace(0.0, 1000.0, 101)
    x, y = np.meshgrid(g, g)
    (line,) = outline_of_points(x, y, resolution=10.0)
    assert line[:, 0].min() == pytest.approx(0.0, abs=25.0)
    assert line[:, 0].max() == pytest.approx(1000.0, abs=25.0)
    area = 0.5 * abs(np.dot(line[:-1, 0], line[1:, 1]) - np.dot(line[1:, 0], line[:-1, 1]))
    # The outline lies about a pixel or two outside the points, never inside them.
    assert (1000.0 + 2 * 10.0) ** 2 <= area <= (1000.0 + 2 * 25.0) ** 2
    assert outline_of_points([], [], 10.0) == []


# --------------------------------------------------------------------------------------
# Labels: legible where the report shows them, and clear of each other and of the key
# lines (issue 10.9). Checked on the renderer's text extents.


def _renderer(fig: Any) -> Any:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    fig.draw_without_rendering()
    return canvas.get_renderer()


def _text_only_box(text: Any, renderer: Any) -> tuple[float, float, float, float]:
    """The extent of the text alone (an annotation's leader line left out), pixels."""
    from matplotlib.text import Annotation, Text

    if isinstance(text, Annotation):
        text.update_positions(renderer)
    b = Text.get_window_extent(text, renderer)
    return (b.x0, b.y0, b.x1, b.y1)


def _labels(fig: Any, renderer: Any) -> list[tuple[Any, str, tuple[float, float, float, float]]]:
    from railspectrum.render.labels import LABEL_GID

    return [(ax, t.get_text(), _text_only_box(t, renderer))
            for ax in fig.axes for t in ax.texts if t.get_gid() == LABEL_GID]


def _key_lines(fig: Any) -> list[tuple[Any, str, np.ndarray, float]]:
    """The lines no label may cover, in pixels: the envelope, the support plane, the
    cylinders (barrel and rod), the rails; with their axes and half width, pixels."""
    side, plan = fig.axes[0], fig.axes[1]
    px = fig.dpi / 72.0
    out = []
    for ax, name in ((side, "side"), (plan, "plan")):
        for ln in ax.get_lines():
            xy = np.column_stack([np.asarray(ln.get_xdata(), dtype=float),
                                  np.asarray(ln.get_ydata(), dtype=float)])
            what = None
            if ln.get_gid() == "envelope":
                what = "envelope"
            elif name == "side" and ln.get_linewidth() in (5.0, 2.2):
                what = "cylinder"
            elif name == "side" and np.allclose(xy[:, 1], 0.0) and len(xy) == 2:
                what = "support plane"
                xy = np.array([[ax.get_xlim()[0], 0.0], [ax.get_xlim()[1], 0.0]])
            elif name == "plan" and ln.get_linewidth() == 3.0:
                what = "rail"
            if what is not None:
                out.append((ax, what, ax.transData.transform(xy),
                            0.5 * ln.get_linewidth() * px))
    return out


def _segment_meets_box(p: np.ndarray, q: np.ndarray, box: tuple[float, ...],
                       grow: float) -> bool:
    """Sampled densely (every 0.25 px): does the segment p–q come within the box?"""
    n = max(2, int(np.hypot(*(q - p)) / 0.25) + 2)
    t = np.linspace(0.0, 1.0, n)[:, None]
    pts = p + t * (q - p)
    x0, y0, x1, y1 = box
    inside = ((pts[:, 0] >= x0 - grow) & (pts[:, 0] <= x1 + grow)
              & (pts[:, 1] >= y0 - grow) & (pts[:, 1] <= y1 + grow))
    return bool(inside.any())


def assert_labels_clear(fig: Any) -> None:
    """No two labels' text extents intersect; no label covers a key line; every label
    lies inside its axes."""
    renderer = _renderer(fig)
    labels = _labels(fig, renderer)
    assert labels
    for i, (_, ta, a) in enumerate(labels):
        for _, tb, b in labels[i + 1:]:
            apart = a[2] < b[0] or b[2] < a[0] or a[3] < b[1] or b[3] < a[1]
            assert apart, f"label {ta!r} overlaps label {tb!r}"
    lines = _key_lines(fig)
    assert {w for _, w, _, _ in lines} >= {"cylinder", "support plane", "rail"}
    for ax, text, box in labels:
        frame = ax.get_window_extent(renderer)
        assert frame.x0 <= box[0] and box[2] <= frame.x1, f"{text!r} leaves its axes"
        assert frame.y0 <= box[1] and box[3] <= frame.y1, f"{text!r} leaves its axes"
        for line_ax, what, xy, half in lines:
            if line_ax is not ax:
                continue
            # Only the segments near the box need the dense test.
            for p, q in itertools.pairwise(xy):
                if (max(p[0], q[0]) < box[0] - half or min(p[0], q[0]) > box[2] + half
                        or max(p[1], q[1]) < box[1] - half or min(p[1], q[1]) > box[3] + half):
                    continue
                assert not _segment_meets_box(p, q, box, half), f"{text!r} covers the {what}"


def test_label_overlap_check_sees_an_overlap(default_machine: Machine) -> None:
    """The check above fails for a label moved onto another and onto the envelope."""
    fig, _ = machine_figure(default_machine, 52.0, (930.0, 1604.0, 1767.25))
    renderer = _renderer(fig)
    (first, _, _), _ = _labels(fig, renderer)[:2]
    texts = [t for t in first.texts if t.get_gid() == "label"]
    texts[0].xyann = texts[1].xyann
    texts[0].xy = texts[1].xy
    with pytest.raises(AssertionError, match="overlaps label"):
        assert_labels_clear(fig)


@pytest.mark.parametrize(("slew", "strokes"), [
    (52.0, (930.0, 1604.0, 1767.25)),   # the report's pose: the largest wheel load
    (0.0, None), (38.0, (1200.0, 1500.0, 2000.0)), (90.0, (1000.0, 1700.0, 2300.0)),
    (215.0, (1400.0, 1200.0, 1500.0))])
def test_labels_clear_of_each_other_and_the_lines(default_machine: Machine, slew: float,
                                                  strokes: Any) -> None:
    lengths = nominal_strokes(default_machine) if strokes is None else strokes
    lo = [c.length_min_mm for c in default_machine.cylinders]
    hi = [c.length_max_mm for c in default_machine.cylinders]
    lengths = tuple(min(max(s, a), b) for s, a, b in zip(lengths, lo, hi, strict=True))
    fig, _ = machine_figure(default_machine, slew, lengths)
    assert_labels_clear(fig)


@pytest.mark.parametrize("duty", ["paper", "rail static, axle locked",
                                  "rail lift-and-carry, axle free"])
def test_labels_clear_for_each_duty(default_machine: Machine, duty: str) -> None:
    fig, _ = machine_figure(default_machine, 52.0, (930.0, 1604.0, 1767.25), duty=duty,
                            payload_kg=500.0 if "free" in duty else None)
    assert_labels_clear(fig)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["compact-offaxis", "long-reach", "fragile"])
def test_labels_clear_for_other_machines(name: str) -> None:
    machine = S.named(name)
    rng = np.random.default_rng(10)
    for slew, strokes in S.random_configurations(machine, rng, 3):
        fig, _ = machine_figure(machine, slew, strokes)
        assert_labels_clear(fig)


#: A random machine whose wheel label O13 was once placed over the support plane (at
#: φ2 ≈ 164°, every usual place clear of the key lines crossed a label or a leader).
CROWDED_WHEELS = {'name': 'random test machine',
                  'track': {'half_gauge_mm': 500.0, 'half_wheelbase_mm': 1200.0},
                  'safety': {'stability_factor': 1.0, 'hydraulic_factor': 1.0},
                  'undercarriage': {'mass_kg': 3000.0,
                                    'com_mm': [-529.0, 200.0, 0.0],
                                    'slew_joint_mm': [-529.0, 700.0]},
                  'platform': {'mass_kg': 2000.0,
                               'com_mm': [0.0, 200.0],
                               'boom_joint_mm': [0.0, 300.0]},
                  'links': [{'name': 'lower boom',
                             'length_mm': 800.0,
                             'mass_kg': 50.0,
                             'com_mm': [400.0, 0.0]},
                            {'name': 'upper boom',
                             'length_mm': 800.0,
                             'mass_kg': 50.0,
                             'com_mm': [400.0, 0.0]},
                            {'name': 'arm',
                             'length_mm': 800.0,
                             'mass_kg': 50.0,
                             'com_mm': [400.0, 0.0]}],
                  'cylinders': [{'name': 'C3',
                                 'count': 1,
                                 'bore_mm': 80.0,
                                 'rod_mm': 40.0,
                                 'mass_kg': 0.0,
                                 'base_pin_mm': [250.0, 0.0],
                                 'rod_pin_mm': [250.0, 0.0],
                                 'length_min_mm': 52.26423163382668,
                                 'length_max_mm': 116.72268192795269,
                                 'assembly': 1,
                                 'efficiency': 1.0,
                                 'supply_pressure_mpa': 20.0,
                                 'return_pressure_mpa': 0.0},
                                {'name': 'C4',
                                 'count': 1,
                                 'bore_mm': 80.0,
                                 'rod_mm': 40.0,
                                 'mass_kg': 0.0,
                                 'base_pin_mm': [250.0, 0.0],
                                 'rod_pin_mm': [250.0, 0.0],
                                 'length_min_mm': 52.26423163382668,
                                 'length_max_mm': 116.72268192795269,
                                 'assembly': 1,
                                 'efficiency': 1.0,
                                 'supply_pressure_mpa': 20.0,
                                 'return_pressure_mpa': 0.0},
                                {'name': 'C5',
                                 'count': 1,
                                 'bore_mm': 80.0,
                                 'rod_mm': 40.0,
                                 'mass_kg': 0.0,
                                 'base_pin_mm': [250.0, 0.0],
                                 'rod_pin_mm': [250.0, 0.0],
                                 'length_min_mm': 52.26423163382668,
                                 'length_max_mm': 116.72268192795269,
                                 'assembly': 1,
                                 'efficiency': 1.0,
                                 'supply_pressure_mpa': 20.0,
                                 'return_pressure_mpa': 0.0}],
                  'tool': {'name': 'tool', 'mass_kg': 0.0, 'load_offset_mm': 0.0}}


@pytest.mark.slow
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(machine=S.machines(), seed=st.integers(0, 2**16))
@example(machine=validate_machine(CROWDED_WHEELS, "<random machine>"), seed=0)
def test_labels_clear_for_random_machines(machine: Machine, seed: int) -> None:
    ((slew, strokes),) = S.random_configurations(machine, np.random.default_rng(seed), 1)
    fig, _ = machine_figure(machine, slew, strokes)
    assert_labels_clear(fig)


def test_every_text_is_legible_at_the_reports_width(default_machine: Machine) -> None:
    """Every text of the report's drawing is at least MIN_DISPLAYED_PX high where the
    report shows it: the PNG is figure width × REPORT_DRAWING_DPI pixels wide, shown at
    most REPORT_WIDTH_PX wide (report.css: body max-width 60em of 16 px)."""
    from matplotlib.text import Text

    from railspectrum.render import report
    from railspectrum.render.drawing import MIN_DISPLAYED_PX, displayed_px

    css = (Path(report.__file__).parent / "static" / "report.css").read_text(encoding="utf-8")
    assert "max-width: 60em" in css and report.REPORT_WIDTH_PX == 60 * 16
    fig, _ = machine_figure(default_machine, 52.0, (930.0, 1604.0, 1767.25))
    renderer = _renderer(fig)
    width_in = float(fig.get_size_inches()[0])
    texts = [t for t in fig.findobj(Text) if t.get_text().strip() and t.get_visible()
             and t.get_window_extent(renderer).width > 0]
    assert len(texts) > 30
    for t in texts:
        px = displayed_px(t.get_fontsize(), width_in, report.REPORT_DRAWING_DPI,
                          report.REPORT_WIDTH_PX)
        assert px >= MIN_DISPLAYED_PX, f"{t.get_text()[:30]!r}: {px:.1f} px"
    # Before issue 10.9 the labels were 7 pt on a 13 in figure: 7.2 px there.
    assert displayed_px(7.0, 13.0, 100.0, report.REPORT_WIDTH_PX) < MIN_DISPLAYED_PX


def test_labels_say_the_numbers_in_one_style(default_machine: Machine) -> None:
    fig, res = machine_figure(default_machine, 52.0, (930.0, 1604.0, 1767.25))
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert "G1 9,000 kg" in texts and "G2 7,800 kg" in texts
    assert any(t.startswith(f"m_t = {res.mt_kg:,.0f} kg") for t in texts)
    assert "C4 1,604 mm" in texts
    ticks = [t.get_text() for t in fig.axes[0].get_yticklabels()]
    assert "2,000" in ticks


# --------------------------------------------------------------------------------------
# The three-point support drawn as what it is


@pytest.mark.parametrize("free", ["front", "rear"])
def test_a_free_axle_duty_is_drawn_on_its_triangle(default_machine: Machine, free: str) -> None:
    from railspectrum.machine import with_overrides
    from railspectrum.render.drawing import (
        FREE_AXLE_GID,
        PIVOT_GID,
        SUPPORT_TRIANGLE_GID,
        support_polygon,
    )

    machine = with_overrides(default_machine, {"track.oscillating_axle": free})
    duty = "rail lift-and-carry, axle free"
    slew, strokes = 52.0, (930.0, 1604.0, 1767.25)
    fig, res = machine_figure(machine, slew, strokes, duty=duty)
    assert res == evaluate_point(machine, slew, strokes, duty=duty)
    assert res.support_model == "three-point"
    plan = fig.axes[1]
    assert plan.get_title() == ("Plan view from above:\nwheel loads (three-point support, "
                                f"{free} axle free)")
    a1, b1 = machine.track.half_gauge_mm, machine.track.half_wheelbase_mm
    side = 1.0 if free == "front" else -1.0
    # The triangle: the locked axle's wheels and the pivot at the centre of the free axle.
    expected = [[a1, -side * b1], [-a1, -side * b1], [0.0, side * b1]]
    assert support_polygon(a1, b1, free).tolist() == expected  # type: ignore[arg-type]
    (triangle,) = [p for p in plan.patches if p.get_gid() == SUPPORT_TRIANGLE_GID]
    corners = triangle.get_xy()[:3]  # type: ignore[attr-defined]
    assert corners.tolist() == [[z, x] for x, z in expected]  # page (z, x)
    assert "three-point support triangle" in str(triangle.get_label())
    # No rectangle as tipping edges, no diamond.
    assert not [p for p in plan.patches if isinstance(p, patches.Rectangle)]
    labels = [str(p.get_label()) for p in plan.patches]
    assert "support rectangle (tipping edges)" not in labels
    assert "no wheel lifts inside" not in labels
    (pivot,) = [ln for ln in plan.get_lines() if ln.get_gid() == PIVOT_GID]
    assert _first(pivot) == (side * b1, 0.0)
    (beam,) = [ln for ln in plan.get_lines() if ln.get_gid() == FREE_AXLE_GID]
    assert np.asarray(beam.get_xdata()).tolist() == [side * b1, side * b1]
    assert "P pivot" in [t.get_text() for t in plan.texts]
    # The wheel loads are the three-point statics'.
    texts = [t.get_text() for t in plan.texts]
    for name in WHEELS:
        load = res.wheel_loads_kN[name]
        assert f"{name}\n{load:.1f} kN" in texts if load > 0 else any(
            t.startswith(f"{name}\nlifts") for t in texts)
    assert_labels_clear(fig)


def test_a_locked_axle_duty_keeps_its_rectangle(default_machine: Machine) -> None:
    from railspectrum.render.drawing import SUPPORT_TRIANGLE_GID

    fig, res = machine_figure(default_machine, 52.0, (930.0, 1604.0, 1767.25),
                              duty="rail static, axle locked")
    plan = fig.axes[1]
    assert res.support_model == "no-tension"
    assert plan.get_title() == "Plan view from above:\nwheel loads (no-tension supports)"
    assert not [p for p in plan.patches if p.get_gid() == SUPPORT_TRIANGLE_GID]
    assert [p.get_label() for p in plan.patches if isinstance(p, patches.Rectangle)] == \
        ["support rectangle (tipping edges)"]
