"""The drawing of the machine shows the machine file's geometry and the engine's loads."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib import patches
from matplotlib.path import Path as MplPath
from PIL import Image

from railspectrum.engine import evaluate_point
from railspectrum.field import nominal_strokes, outline_of_points, working_field_outline
from railspectrum.kinematics import arm_pose
from railspectrum.machine import Machine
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
        load = expected.wheel_loads_kn[name]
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
