"""Gravity in the machine's frame: level track, cant and gradient.

The engine never assumes gravity is −g·j: it takes a gravity vector in the machine's own
frame OXYZ (x across the track, y normal to the support plane — the plane of the rail
heads —, z along the track), so that the moment of every weight uses every mass centre's
height. On level track the vector is ``(0, −g, 0)``, the paper's assumption ("a horizontal
track base").

Sign convention (stated once, shown on the drawing):

* **cant** ``h`` (mm) over ``base`` (mm, the distance between the rail-head centres,
  :data:`DEFAULT_CANT_BASE_MM` = 1500 mm for standard gauge): positive cant means the rail
  on the **+x side** (wheels O11, O12) is the **high rail**, by ``h`` over ``base``;
  negative cant raises the −x rail (O13, O14).
* **gradient** ``p`` (‰): positive means the track **rises toward +z** (the O11, O13 end is
  higher) and falls toward −z.

The world's "up" seen in the machine frame then has the components

    up·x = h / base,    up·z = p / √(1000² + p²),    up·y = √(1 − up·x² − up·z²),

(the first is the definition of cant — the height difference of the rail heads over their
distance —, the second the sine of the slope angle whose tangent is p/1000), and gravity is
``−g·up``: on canted track it pulls toward the low rail, on a gradient downhill. What each
part of the model does with the vector: docs/model.md, "Tilted gravity: cant and gradient".
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from railspectrum.errors import InputError

__all__ = [
    "DEFAULT_CANT_BASE_MM",
    "MAX_GRADIENT_PERMILLE",
    "STANDARD_GRAVITY",
    "gravity_vector",
    "level_gravity",
]

#: Standard acceleration of gravity, m/s² (ISO 80000-3). The paper does not state its g.
STANDARD_GRAVITY = 9.80665

#: Distance between the rail-head centres of standard-gauge track, mm.
DEFAULT_CANT_BASE_MM = 1500.0

#: Steeper than any adhesion railway (the steepest are about 116–135 ‰), ‰.
MAX_GRADIENT_PERMILLE = 150.0


def level_gravity(g: float = STANDARD_GRAVITY) -> NDArray[np.float64]:
    """Gravity on level track, m/s²: ``(0, −g, 0)`` in the machine frame."""
    return np.array([0.0, -g, 0.0])


def gravity_vector(
    cant_mm: float = 0.0,
    gradient_permille: float = 0.0,
    cant_base_mm: float = DEFAULT_CANT_BASE_MM,
    g: float = STANDARD_GRAVITY,
) -> NDArray[np.float64]:
    """Gravity in the machine frame on canted track on a gradient, m/s² (module docstring).

    Parameters
    ----------
    cant_mm
        Cant h, mm; positive: the +x rail (O11, O12) is the high one.
    gradient_permille
        Gradient p, ‰; positive: the track rises toward +z.
    cant_base_mm
        Distance between the rail-head centres over which cant is measured, mm.
    g
        Acceleration of gravity, m/s².

    Raises
    ------
    InputError
        If |cant| is not smaller than its base or the gradient is steeper than
        :data:`MAX_GRADIENT_PERMILLE`.
    """
    if cant_base_mm <= 0:
        raise InputError(f"cant base must be positive, got {cant_base_mm:g} mm")
    if abs(cant_mm) >= cant_base_mm:
        raise InputError(f"cant {cant_mm:g} mm must be smaller than its base "
                         f"{cant_base_mm:g} mm")
    if abs(gradient_permille) > MAX_GRADIENT_PERMILLE:
        raise InputError(f"gradient {gradient_permille:g} ‰ is steeper than any track "
                         f"(at most {MAX_GRADIENT_PERMILLE:g} ‰)")
    if cant_mm == 0.0 and gradient_permille == 0.0:
        return level_gravity(g)
    ux = cant_mm / cant_base_mm
    uz = gradient_permille / math.hypot(1000.0, gradient_permille)
    if ux * ux + uz * uz >= 1.0:
        raise InputError(f"cant {cant_mm:g} mm with gradient {gradient_permille:g} ‰ tilts the "
                         f"track past vertical")
    uy = math.sqrt(1.0 - ux * ux - uz * uz)
    return np.array([-g * ux, -g * uy, -g * uz])
