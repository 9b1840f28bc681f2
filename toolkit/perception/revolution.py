"""The axis of a surface of revolution (a knob) from its visible points.

Seen from the sensor, a knob shows about half of its surface. All points of a surface of
revolution at one height above the door lie on a circle about the spindle axis, so the
axis is the common centre of the circles of thin height slices: one linear least-squares
problem (Kasa's algebraic circle fit with a shared centre and one radius per slice). The
visible half arc fixes the centre better than the mean or bounding box of the points,
which lean toward the side the sensor sees.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError


def revolution_axis(uv: np.ndarray, heights: np.ndarray, slice_width: float = 0.006,
                    min_slice_points: int = 8) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centre of a surface of revolution whose axis is normal to the (u, v) plane.

    uv: (N, 2) in-plane coordinates of the points, metres. heights: (N,) their heights
    along the axis, metres. slice_width: metres per height slice; slices with fewer than
    min_slice_points points are ignored.
    Returns (centre (2,) in the uv frame, slice radii (S,) m, slice mean heights (S,) m).
    Raises InputError when fewer than 3 points remain in usable slices.
    """
    uv = np.asarray(uv, dtype=np.float64)
    heights = np.asarray(heights, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2 or heights.shape != (len(uv),):
        raise InputError(f"revolution_axis needs uv (N, 2) and heights (N,), got {uv.shape}, {heights.shape}")
    k = np.floor((heights - heights.min(initial=0.0)) / slice_width).astype(np.int64)
    keep = np.bincount(k, minlength=1)[k] >= min_slice_points
    if keep.sum() < 3:
        raise InputError("revolution_axis: fewer than 3 points in slices of enough points")
    uv, heights = uv[keep], heights[keep]
    _, k = np.unique(k[keep], return_inverse=True)
    n_slices = int(k.max()) + 1
    # |p|² = 2 c.p + (r_k² - |c|²): linear in c and one constant per slice. Centred on the
    # points' mean for conditioning.
    mean = uv.mean(axis=0)
    q = uv - mean
    A = np.zeros((len(q), 2 + n_slices))
    A[:, :2] = 2.0 * q
    A[np.arange(len(q)), 2 + k] = 1.0
    x, *_ = np.linalg.lstsq(A, np.einsum("ij,ij->i", q, q), rcond=None)
    c = x[:2]
    radii = np.sqrt(np.maximum(x[2:] + c @ c, 0.0))
    slice_heights = np.bincount(k, weights=heights) / np.bincount(k)
    return c + mean, radii, slice_heights


def widest_height(radii: np.ndarray, slice_heights: np.ndarray) -> float:
    """Height (m) of the widest slice of a revolution_axis fit standing at least half as
    high as the highest slice: where a knob's grip is widest, which is where its centre is
    defined (the lower half can hold the rosette, as wide as the grip). Biased by how the
    sensor sees the slice; the library stores that bias per entry."""
    radii, h = np.asarray(radii, dtype=np.float64), np.asarray(slice_heights, dtype=np.float64)
    upper = h >= 0.5 * h.max()
    return float(h[upper][int(np.argmax(radii[upper]))])
