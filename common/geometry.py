"""Plane geometry shared by the factory, its tools and the evaluator (numpy only)."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def polyline_length_m(xy_m: ArrayLike) -> float:
    """Length of a polyline: the sum of its segments' lengths.

    Args:
        xy_m: (N, 2) vertices in order, metres.

    Returns:
        Metres (0 for fewer than two vertices).
    """
    xy = np.asarray(xy_m, dtype=np.float64).reshape(-1, 2)
    return float(np.hypot(*np.diff(xy, axis=0).T).sum()) if len(xy) > 1 else 0.0
