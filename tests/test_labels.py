"""The label placer's geometry: the pruned segment–box test is the plain one, bit for bit."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import ArrayLike, NDArray

from railspectrum.render import labels
from railspectrum.render.labels import segments_hit_box, segments_hit_boxes


def reference_hits(segments: ArrayLike, boxes: ArrayLike, grow: ArrayLike = 0.0
                   ) -> NDArray[np.bool_]:
    """The Liang–Barsky test of every segment against every box, all pairs clipped (the
    placer's test before it left out the far pairs), shape (K, N)."""
    seg = np.asarray(segments, dtype=float).reshape(1, -1, 4)
    box = np.asarray(boxes, dtype=float).reshape(-1, 1, 4)
    g = np.broadcast_to(np.asarray(grow, dtype=float), seg.shape[1:2])[None, :]
    x0, y0 = seg[..., 0], seg[..., 1]
    dx, dy = seg[..., 2] - x0, seg[..., 3] - y0
    bx0, by0 = box[..., 0] - g, box[..., 1] - g
    bx1, by1 = box[..., 2] + g, box[..., 3] + g
    shape = np.broadcast_shapes(x0.shape, bx0.shape)
    t0 = np.zeros(shape)
    t1 = np.ones(shape)
    inside = np.ones(shape, dtype=bool)
    for p, q in ((-dx, x0 - bx0), (dx, bx1 - x0), (-dy, y0 - by0), (dy, by1 - y0)):
        p = np.broadcast_to(p, shape)
        flat = p == 0.0
        inside &= ~(flat & (q < 0.0))
        r = q / np.where(flat, 1.0, p)
        t0 = np.where(~flat & (p < 0.0), np.maximum(t0, r), t0)
        t1 = np.where(~flat & (p > 0.0), np.minimum(t1, r), t1)
    return np.asarray(inside & (t0 <= t1), dtype=bool)


def _same(segments: Any, boxes: Any, grow: Any = 0.0) -> None:
    # Subnormal and huge coordinates overflow in the clipping's divisions (in the plain
    # test as much: the pruned one divides for a subset of its pairs); the answers agree.
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        got = segments_hit_boxes(segments, boxes, grow)
        want = reference_hits(segments, boxes, grow)
    assert got.shape == want.shape and got.dtype == want.dtype
    assert np.array_equal(got, want), np.argwhere(got != want)[:5]


# Coordinates on a coarse grid make touching boxes, segments along an edge, collinear
# and zero-length segments common; the fine and the huge ones the rounding.
_GRID = st.integers(-6, 6).map(float)
_FINE = st.floats(-50.0, 50.0, allow_nan=False, allow_infinity=False)
_HUGE = st.sampled_from([-1e7, -5e5, -1.0e-300, 0.0, 1.0e-300, 0.1, 0.3, 5e5, 1e7])
_COORD = st.one_of(_GRID, _FINE, _HUGE, _GRID.map(lambda v: v + 1e-12))


@st.composite
def _boxes(draw: st.DrawFn) -> list[tuple[float, float, float, float]]:
    out = []
    for _ in range(draw(st.integers(1, 6))):
        xa, xb = sorted((draw(_COORD), draw(_COORD)))
        ya, yb = sorted((draw(_COORD), draw(_COORD)))
        out.append((xa, ya, xb, yb))
    return out


@st.composite
def _segments(draw: st.DrawFn, boxes: list[tuple[float, float, float, float]]
              ) -> list[tuple[float, float, float, float]]:
    """Random segments, and segments along, through, from and just beside the boxes'
    edges and corners."""
    out = []
    corners = [(b[i], b[j]) for b in boxes for i in (0, 2) for j in (1, 3)]
    point = st.one_of(st.tuples(_COORD, _COORD), st.sampled_from(corners))
    for _ in range(draw(st.integers(1, 40))):
        (ax, ay), (bx, by) = draw(point), draw(point)
        kind = draw(st.sampled_from(["free", "point", "horizontal", "vertical", "nudged"]))
        if kind == "point":
            bx, by = ax, ay
        elif kind == "horizontal":
            by = ay
        elif kind == "vertical":
            bx = ax
        elif kind == "nudged":
            ax, bx = np.nextafter(ax, np.inf), np.nextafter(bx, -np.inf)
        out.append((float(ax), float(ay), float(bx), float(by)))
    return out


@settings(max_examples=400, deadline=None)
@given(data=st.data())
@pytest.mark.slow
def test_pruned_test_is_the_plain_one(data: st.DataObject) -> None:
    boxes = data.draw(_boxes())
    segs = data.draw(_segments(boxes))
    grow = data.draw(st.one_of(
        st.just(0.0), st.sampled_from([0.5, 1.5, 1e-9]),
        st.lists(st.one_of(st.just(0.0), st.floats(0.0, 4.0)), min_size=len(segs),
                 max_size=len(segs))))
    # Small chunks, so that the coarse pass over chunks runs on these few segments too.
    chunk = data.draw(st.sampled_from([1, 2, 3, labels._CHUNK]))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(labels, "_CHUNK", chunk)
        _same(segs, boxes, grow)


def test_pruned_test_on_edge_cases() -> None:
    box = (0.0, 0.0, 2.0, 1.0)
    segs = [
        (-1.0, 0.5, 0.0, 0.5),    # ends on the left edge: touches
        (-1.0, 0.5, -1e-12, 0.5),  # ends just short of it
        (2.0, -1.0, 2.0, 3.0),    # along the right edge
        (0.0, 1.0, 2.0, 1.0),     # along the top edge
        (-3.0, 1.0, -1.0, 1.0),   # collinear with the top edge, beside the box
        (3.0, -2.0, 3.0, -2.0),   # a point outside
        (1.0, 0.5, 1.0, 0.5),     # a point inside
        (2.0, 1.0, 2.0, 1.0),     # a point on a corner
        (-1.0, 2.0, 3.0, -2.0),   # across the corner (2, ... ) diagonally
        (-1.0, -1.0, 0.0, 0.0),   # ends on a corner
        (-1e7, 0.0, 1e7, 0.0),    # the support plane
        (-1e7, -1e-9, 1e7, -1e-9),
        (np.nextafter(2.0, 3.0), 0.0, 5.0, 0.0),
    ]
    for grow in (0.0, 0.5, 1e-12, [0.0] * 12 + [1e-15]):
        _same(segs, [box, (0.0, 0.0, 0.0, 0.0), (-1.0, -1.0, 1.0, 1.0)], grow)
        _same(segs * 4, [box, (0.0, 0.0, 0.0, 0.0)], grow if np.isscalar(grow) else grow * 4)
    assert segments_hit_box(segs, box).tolist() == reference_hits(segs, [box])[0].tolist()
    assert segments_hit_box(segs[:2], box).tolist() == [True, False]


def test_pruned_test_on_empty_and_odd_input() -> None:
    _same(np.zeros((0, 4)), [(0.0, 0.0, 1.0, 1.0)])
    _same([(0.0, 0.0, 1.0, 1.0)], np.zeros((0, 4)))
    # NaN and infinite coordinates: no pair is left out, so the answers agree too.
    _same([(np.nan, 0.0, 1.0, 1.0), (0.0, 0.0, np.inf, 0.0), (5.0, 5.0, 6.0, 6.0)],
          [(0.0, 0.0, 1.0, 1.0), (-np.inf, -1.0, np.inf, 1.0)])
    _same([(0.0, 0.0, 1.0, 1.0), (50.0, 0.0, 60.0, 0.0)], [(0.0, 0.0, 1.0, 1.0)],
          [0.5, np.nan])


def test_pruned_test_warns_of_nothing_on_a_drawing() -> None:
    """On finite pixels the pruned test divides only where the plain one would: no
    RuntimeWarning (each is an error in the tests)."""
    segs = [(0.0, 0.0, 100.0, 0.0), (3.0, -1e6, 3.0, 1e6), (7.0, 7.0, 7.0, 7.0)] * 20
    hits = segments_hit_boxes(segs, [(0.0, 0.0, 2.0, 2.0), (500.0, 500.0, 510.0, 520.0)],
                              1.5)
    assert hits[0].tolist() == [True, True, False] * 20  # x = 3 within 1.5 of the box
    assert not hits[1].any()
    assert np.array_equal(hits, reference_hits(segs, [(0.0, 0.0, 2.0, 2.0),
                                                      (500.0, 500.0, 510.0, 520.0)], 1.5))


def test_pruned_test_on_a_drawing_sized_case() -> None:
    """Thousands of segments of a polyline against a fan of candidate boxes (pixels)."""
    rng = np.random.default_rng(7)
    pts = np.cumsum(rng.normal(0.0, 3.0, (1500, 2)), axis=0) + 400.0
    segs = np.hstack([pts[:-1], pts[1:]])
    centres = rng.uniform(0.0, 800.0, (336, 2))
    size = rng.uniform(5.0, 60.0, (336, 2))
    boxes = np.hstack([centres - size, centres + size])
    _same(segs, boxes, rng.uniform(0.0, 3.0, len(segs)))
    _same(segs, np.round(boxes), 1.0)
