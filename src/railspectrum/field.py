"""The working field: which poses and slew angles it holds, its envelope, and fields over it.

The computing side of the (X6, Y6) pictures, with no drawing in it:

* :func:`stroke_grid` — the sweep's grid of cylinder strokes (n per cylinder, inclusive);
* :func:`field_mask`, :func:`tip_limits_violated`, :func:`slew_mask` — the
  ``[working_field]`` limits of the machine file on tip reach and height (and which of
  them a pose violates), and on the slew angle;
* :func:`working_field_outline` — the envelope of every arm-tip position the strokes reach
  (drawn on the machine drawing and on every field figure);
* :func:`cell_grid` — square cells over the arm-tip coordinates and the per-cell
  reductions by which a field over (X6, Y6) is shown (many configurations reach nearly
  the same tip point, so a field needs a stated reduction: the maximum per cell);
* :func:`nominal_strokes` — the mid-stroke configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from railspectrum.kinematics import ArmPose, arm_pose
from railspectrum.machine import Machine

#: Arm positions per slew angle asked for by default (``--positions``, a study's ``[sweep]
#: positions``): the paper's "5,000 positions", a count, not strokes (the sweep's
#: default, :mod:`railspectrum.sweep`; here, where the command line reads it without the
#: sweep).
DEFAULT_POSITIONS = 5000

__all__ = [
    "DEFAULT_POSITIONS",
    "NICE_CELLS_MM",
    "CellGrid",
    "cell_grid",
    "field_mask",
    "nominal_strokes",
    "outline_of_points",
    "sampling_gaps",
    "slew_mask",
    "stroke_grid",
    "tip_limits_violated",
    "working_field_outline",
]

FloatArray = NDArray[np.float64]


# --------------------------------------------------------------------------------------
# Strokes, working-field and slew limits


def stroke_grid(machine: Machine, n: int) -> FloatArray:
    """All combinations of n strokes per cylinder, shape ``(3, n³)``, mm (C5 fastest)."""
    axes = [np.linspace(c.length_min_mm, c.length_max_mm, n) if n > 1
            else np.array([0.5 * (c.length_min_mm + c.length_max_mm)])
            for c in machine.cylinders]
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh])


def tip_limits_violated(machine: Machine, reach_mm: ArrayLike, height_mm: ArrayLike
                        ) -> dict[str, NDArray[np.bool_]]:
    """Where an arm tip violates each limit of ``[working_field]`` on its reach and height.

    Parameters
    ----------
    machine
        The machine; its ``working_field`` holds the limits.
    reach_mm, height_mm
        The arm tip O6: horizontal distance from the slew axis and height above the support
        plane, mm (arrays of one shape, or numbers).

    Returns
    -------
    dict of str to numpy.ndarray
        For each limit that is set, in the order ``min_reach_mm``, ``max_reach_mm``,
        ``min_height_mm``, ``max_height_mm``: True where the tip lies beyond it (nearer,
        farther, below, above; a NaN coordinate violates every limit on it).
    """
    wf = machine.working_field
    reach, height = np.asarray(reach_mm, dtype=float), np.asarray(height_mm, dtype=float)
    out: dict[str, NDArray[np.bool_]] = {"min_reach_mm": ~(reach >= wf.min_reach_mm)}
    if wf.max_reach_mm is not None:
        out["max_reach_mm"] = ~(reach <= wf.max_reach_mm)
    if wf.min_height_mm is not None:
        out["min_height_mm"] = ~(height >= wf.min_height_mm)
    if wf.max_height_mm is not None:
        out["max_height_mm"] = ~(height <= wf.max_height_mm)
    return out


def field_mask(machine: Machine, pose: ArmPose) -> NDArray[np.bool_]:
    """True for the poses inside the machine's working field (``[working_field]``).

    The arm tip O6 must be at least ``min_reach_mm`` and at most ``max_reach_mm`` from the
    slew axis, and between ``min_height_mm`` and ``max_height_mm`` above the support plane
    (limits that are not set do not apply; :func:`tip_limits_violated` says which a pose
    violates).
    """
    violated = iter(tip_limits_violated(machine, pose.u["O6"], pose.v["O6"]).values())
    inside: NDArray[np.bool_] = ~next(violated)
    for beyond in violated:
        inside &= ~beyond
    return inside


def slew_mask(machine: Machine, slew_deg: NDArray[np.float64]) -> NDArray[np.bool_]:
    """True for the slew angles inside ``[working_field]`` ``slew_min_deg``…``slew_max_deg``.

    Angles are compared on the circle: with the range −30°…30°, 350° is inside. A range
    with only one end set bounds that side only: ``slew_min_deg = 40`` leaves out the
    angles below 40° (compared as numbers, not on the circle).
    """
    wf = machine.working_field
    lo, hi = wf.slew_min_deg, wf.slew_max_deg
    angles = np.asarray(slew_deg, dtype=float)
    if lo is None and hi is None:
        return np.ones(angles.shape, dtype=bool)
    if lo is None or hi is None:
        one: NDArray[np.bool_] = (angles >= lo - 1e-9 if lo is not None
                                  else angles <= hi + 1e-9)  # type: ignore[operator]
        return one
    if hi - lo >= 360.0:
        return np.ones(angles.shape, dtype=bool)
    inside: NDArray[np.bool_] = np.mod(angles - lo + 1e-9, 360.0) <= (hi - lo) + 2e-9
    return inside


def nominal_strokes(machine: Machine) -> tuple[float, float, float]:
    """Mid-stroke cylinder lengths (c3, c4, c5), mm: halfway between each cylinder's limits."""
    c = [0.5 * (cyl.length_min_mm + cyl.length_max_mm) for cyl in machine.cylinders]
    return c[0], c[1], c[2]


# --------------------------------------------------------------------------------------
# The envelope of the working field


def _dilate(mask: NDArray[np.bool_], steps: int) -> NDArray[np.bool_]:
    out = mask.copy()
    for _ in range(steps):
        grown = out.copy()
        grown[1:, :] |= out[:-1, :]
        grown[:-1, :] |= out[1:, :]
        grown[:, 1:] |= out[:, :-1]
        grown[:, :-1] |= out[:, 1:]
        out = grown
    return out


def _fill_holes(mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``mask`` with every empty region not connected to the border filled in."""
    outside = np.zeros_like(mask)
    free = ~mask
    outside[0, :], outside[-1, :] = free[0, :], free[-1, :]
    outside[:, 0], outside[:, -1] = free[:, 0], free[:, -1]
    while True:
        grown = _dilate(outside, 8) & free
        if np.array_equal(grown, outside):
            return ~outside
        outside = grown


def outline_of_points(
    x: ArrayLike, y: ArrayLike, resolution: float, close_px: int = 2
) -> list[FloatArray]:
    """Outer outline(s) of a dense cloud of points in the plane, as closed polylines.

    The points are rasterised on square pixels of side ``resolution``, the raster is
    closed morphologically (``close_px`` pixels), holes are filled, and the boundary of
    what remains is traced at the pixel edges' midpoints.

    Parameters
    ----------
    x, y
        Point coordinates, mm.
    resolution
        Pixel side, mm: the outline is accurate to about this.
    close_px
        Gaps up to about twice this many pixels are bridged.

    Returns
    -------
    list of numpy.ndarray
        One ``(N, 2)`` array of (x, y) in mm per connected region, first point repeated
        at the end.
    """
    from contourpy import contour_generator

    px = np.asarray(x, dtype=float).ravel()
    py = np.asarray(y, dtype=float).ravel()
    keep = np.isfinite(px) & np.isfinite(py)
    px, py = px[keep], py[keep]
    if px.size == 0:
        return []
    pad = close_px + 2
    x0 = px.min() - pad * resolution
    y0 = py.min() - pad * resolution
    nx = math.ceil(float(px.max() - x0) / resolution) + pad + 1
    ny = math.ceil(float(py.max() - y0) / resolution) + pad + 1
    mask = np.zeros((ny, nx), dtype=bool)
    mask[((py - y0) / resolution).astype(int), ((px - x0) / resolution).astype(int)] = True
    closed = _dilate(mask, close_px)
    closed = _fill_holes(closed)
    # Erode one pixel less than dilated: the outline lies about a pixel outside the points.
    closed = ~_dilate(~closed, close_px - 1) if close_px > 1 else closed
    centres_x = x0 + (np.arange(nx) + 0.5) * resolution
    centres_y = y0 + (np.arange(ny) + 0.5) * resolution
    gen = contour_generator(centres_x, centres_y, closed.astype(float), name="serial")
    lines = gen.lines(0.5)
    out: list[FloatArray] = []
    for line in lines:
        arr = np.asarray(line, dtype=float)
        if np.array_equal(arr[0], arr[-1]):
            arr = arr[:-1]
        if arr.shape[0] < 4:
            continue
        # Smooth the pixel staircase (a closed three-point moving average, twice).
        for _ in range(2):
            arr = (np.roll(arr, 1, axis=0) + arr + np.roll(arr, -1, axis=0)) / 3.0
        out.append(np.vstack([arr, arr[:1]]))
    return out


def _face_strokes(machine: Machine, n: int) -> FloatArray:
    """Stroke triples on the six faces of the stroke box, n × n per face, shape (3, 6n²)."""
    axes = [np.linspace(c.length_min_mm, c.length_max_mm, n) for c in machine.cylinders]
    parts = []
    for k in range(3):
        others = [axes[j] for j in range(3) if j != k]
        a, b = np.meshgrid(*others, indexing="ij")
        for end in (axes[k][0], axes[k][-1]):
            face = np.empty((3, a.size))
            face[k] = end
            rest = [j for j in range(3) if j != k]
            face[rest[0]] = a.ravel()
            face[rest[1]] = b.ravel()
            parts.append(face)
    return np.concatenate(parts, axis=1)


def working_field_outline(machine: Machine, face_points: int = 90,
                          resolution_mm: float | None = None) -> list[FloatArray]:
    """The envelope of the arm tip O6 over the working field, in the boom plane.

    The boundary of the region the tip reaches is the image of the faces of the box of
    stroke triples (inside the box the map from strokes to the tip is a submersion away
    from a fully stretched arm), so the faces are sampled densely (``face_points`` per
    side per face), together with a coarse interior grid, the working-field limits of
    the machine file are applied (:func:`railspectrum.field.field_mask`), and the outline
    of the resulting cloud is traced (:func:`outline_of_points`).

    Parameters
    ----------
    machine
        The machine.
    face_points
        Samples per side of each face of the stroke box.
    resolution_mm
        Accuracy of the outline, mm (default: 1/250 of the larger extent).

    Returns
    -------
    list of numpy.ndarray
        Closed polylines of (u, v) = (reach X6, height Y6) in mm, one per connected part
        of the working field.
    """
    strokes = np.concatenate([_face_strokes(machine, face_points),
                              stroke_grid(machine, 9)], axis=1)
    pose = arm_pose(machine, strokes)
    inside = field_mask(machine, pose) & np.isfinite(pose.u["O6"])
    u, v = pose.u["O6"][inside], pose.v["O6"][inside]
    if u.size == 0:
        return []
    if resolution_mm is None:
        resolution_mm = max(float(np.ptp(u)), float(np.ptp(v)), 1.0) / 250.0
    return outline_of_points(u, v, resolution_mm)


# --------------------------------------------------------------------------------------
# Cells over (X6, Y6)


#: The side of a field's square cells is one of these, mm (a round number a person reads).
NICE_CELLS_MM = (25.0, 50.0, 100.0, 125.0, 150.0, 200.0, 250.0, 300.0, 400.0, 500.0,
                 750.0, 1000.0, 1500.0, 2000.0)


@dataclass(frozen=True)
class CellGrid:
    """Square cells over the arm-tip coordinates, and the cell of each position.

    Attributes
    ----------
    cell_mm
        Side of a cell, mm.
    x_edges, y_edges
        Cell edges in X6 (reach) and Y6 (height), mm, multiples of ``cell_mm``.
    ix, iy
        Column and row of each position's cell, shape ``(P,)``.
    """

    cell_mm: float
    x_edges: FloatArray
    y_edges: FloatArray
    ix: NDArray[np.intp]
    iy: NDArray[np.intp]

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns): (Y6 cells, X6 cells)."""
        return self.y_edges.size - 1, self.x_edges.size - 1

    def reduce_max(self, values: NDArray[Any]) -> np.ma.MaskedArray[Any, Any]:
        """The largest finite value of each cell, shape :attr:`shape`; empty cells masked.

        NaN values are ignored; a cell whose values are all NaN is empty.
        """
        vals = np.asarray(values, dtype=float)
        rows, cols = self.shape
        flat = self.iy * cols + self.ix
        out = np.full(rows * cols, -np.inf)
        ok = np.isfinite(vals) | (vals == np.inf)
        np.maximum.at(out, flat[ok], vals[ok])
        grid = out.reshape(rows, cols)
        return np.ma.masked_array(grid, mask=grid == -np.inf)

    def reduce_any(self, flags: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """True for the cells where any position's flag is true, shape :attr:`shape`."""
        rows, cols = self.shape
        out = np.zeros(rows * cols, dtype=bool)
        out[(self.iy * cols + self.ix)[np.asarray(flags, dtype=bool)]] = True
        return out.reshape(rows, cols)

    def occupied(self) -> NDArray[np.bool_]:
        """True for the cells some position reaches."""
        return self.reduce_any(np.ones(self.ix.size, dtype=bool))


def sampling_gaps(occupied: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """True for the empty cells whose four neighbours (left, right, below, above) are all
    reached: gaps of the sampling grid, not the edge of the working field.

    Parameters
    ----------
    occupied
        True for the cells some position reaches, shape (rows, columns).
    """
    o = np.pad(np.asarray(occupied, dtype=bool), 1)
    gaps = ~o[1:-1, 1:-1] & o[:-2, 1:-1] & o[2:, 1:-1] & o[1:-1, :-2] & o[1:-1, 2:]
    out: NDArray[np.bool_] = gaps
    return out


def cell_grid(x6_mm: NDArray[Any], y6_mm: NDArray[Any], cell_mm: float | None = None
              ) -> CellGrid:
    """Cells over the tip points (X6, Y6).

    Parameters
    ----------
    x6_mm, y6_mm
        Tip coordinates of the positions, mm.
    cell_mm
        Side of a cell, mm. Default: the smallest of a list of round sizes (25 mm … 2 m)
        that is at least 2.2 times the mean spacing of the tip points (√(area / P) with the
        area of the occupied bounding box) and leaves no sampling gap: no empty cell whose
        four neighbours are all reached (:func:`sampling_gaps`). The stroke grid maps
        unevenly onto (X6, Y6), so a size from the mean spacing alone leaves empty cells
        inside the envelope where the grid is sparse, and they would read as out of reach.
    """
    x = np.asarray(x6_mm, dtype=float)
    y = np.asarray(y6_mm, dtype=float)
    if x.size == 0:
        cell = cell_mm or 250.0
        edges = np.array([0.0, cell])
        return CellGrid(cell, edges, edges.copy(), np.zeros(0, np.intp), np.zeros(0, np.intp))
    if cell_mm is None:
        area = max(float(np.ptp(x)), 1.0) * max(float(np.ptp(y)), 1.0)
        spacing = math.sqrt(area / x.size)
        sizes = [c for c in NICE_CELLS_MM if c >= 2.2 * spacing] or [NICE_CELLS_MM[-1]]
        for size in sizes:
            if not sampling_gaps(cell_grid(x, y, size).occupied()).any():
                break
        cell_mm = size
    x0 = math.floor(float(x.min()) / cell_mm) * cell_mm
    y0 = math.floor(float(y.min()) / cell_mm) * cell_mm
    ix = np.floor((x - x0) / cell_mm).astype(np.intp)
    iy = np.floor((y - y0) / cell_mm).astype(np.intp)
    x_edges = np.asarray(x0 + cell_mm * np.arange(int(ix.max()) + 2), dtype=np.float64)
    y_edges = np.asarray(y0 + cell_mm * np.arange(int(iy.max()) + 2), dtype=np.float64)
    return CellGrid(float(cell_mm), x_edges, y_edges, ix, iy)
