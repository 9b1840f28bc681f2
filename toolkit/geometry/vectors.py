"""Small vector helpers shared by every layer (pure functions on arrays)."""
from __future__ import annotations

import numpy as np

ZERO_LENGTH = 1e-12  # norms below this have no direction


def unit(v) -> np.ndarray:
    """v (..., 3) or any 1-D vector as float64, scaled to length 1 (same frame as v).
    Raises ValueError for a vector shorter than ZERO_LENGTH, which has no direction."""
    v = np.asarray(v, dtype=np.float64)
    n = float(np.linalg.norm(v))
    if n < ZERO_LENGTH:
        raise ValueError("zero-length direction")
    return v / n


def finite_points(points: np.ndarray) -> np.ndarray:
    """(...,) bool: every coordinate of points (..., 3) finite. The three coordinate planes are
    tested one by one, several times faster than np.isfinite(points).all(axis=-1) on images
    and clouds (no (..., 3) temporary), and the same mask."""
    p = np.asarray(points)
    return np.isfinite(p[..., 0]) & np.isfinite(p[..., 1]) & np.isfinite(p[..., 2])


def cross(a, b) -> np.ndarray:
    """a x b of 3-vectors a, b (..., 3) (broadcast), the same numbers as np.cross (the same
    products and differences, in its dtype) at a third of its cost on single vectors, where
    np.cross's axis handling is most of the time: the pipeline takes a few dozen per scan."""
    a, b = np.asarray(a), np.asarray(b)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)
