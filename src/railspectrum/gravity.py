"""Gravity in the machine's frame.

The engine never assumes gravity is −g·j: it takes a gravity vector in the machine's own
frame OXYZ (x across the track, y normal to the support plane, z along the track), so that
the moment of every weight uses every mass centre's height. On level track the vector is
``(0, −g, 0)``, which is the paper's assumption ("a horizontal track base").
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["STANDARD_GRAVITY", "level_gravity"]

#: Standard acceleration of gravity, m/s² (ISO 80000-3). The paper does not state its g.
STANDARD_GRAVITY = 9.80665


def level_gravity(g: float = STANDARD_GRAVITY) -> NDArray[np.float64]:
    """Gravity on level track, m/s²: ``(0, −g, 0)`` in the machine frame."""
    return np.array([0.0, -g, 0.0])
