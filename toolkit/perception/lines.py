"""3-D lines: least-squares and RANSAC fits, intersections with coordinate planes, distances
and angles. A line is (point (3,), unit direction (3,)) in the frame of its points (metres)."""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..geometry.vectors import cross
from .ransac import adaptive_ransac, as_generator

_AXES = {"x": 0, "y": 1, "z": 2}


def _canonical_sign(direction: np.ndarray) -> np.ndarray:
    # A line has no sign; fix one so results are reproducible: largest |component| positive.
    return direction if direction[np.argmax(np.abs(direction))] >= 0 else -direction


def fit_line_3d(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total-least-squares line through (N >= 2, 3) points (PCA / SVD).

    Returns (centroid (3,), unit direction (3,)); the direction is the first principal axis,
    signed so that its largest-magnitude component is positive.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
        raise InputError(f"fit_line_3d needs (N >= 2, 3) points, got {points.shape}")
    centroid = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centroid, full_matrices=False)
    return centroid, _canonical_sign(vt[0])


def point_line_distances(points: np.ndarray, point: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(N,) distances in metres from points (N, 3) to the line (point, direction)."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    q = np.asarray(points, dtype=np.float64) - point
    return np.linalg.norm(q - np.outer(q @ d, d), axis=1)


def fit_line_3d_ransac(points: np.ndarray, distance_threshold: float, max_iterations: int = 1000,
                       probability: float = 0.99, rng: np.random.Generator | int | None = None
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """RANSAC line (pcl SACMODEL_LINE semantics): 2-point hypotheses, inliers strictly closer
    than distance_threshold (metres), PCL's adaptive stop, then a PCA refit on the inliers and
    re-selection. Returns (point (3,), unit direction (3,), inlier indices (M,))."""
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 2:
        raise InputError(f"fit_line_3d_ransac needs (N >= 2, 3) points, got {points.shape}")

    def hypothesize(idx):
        p0, p1 = points[idx[:, 0]], points[idx[:, 1]]
        d = p1 - p0
        n = np.linalg.norm(d, axis=1)
        ok = n > 0
        return np.concatenate([p0, d / np.where(ok, n, 1.0)[:, None]], axis=1), ok

    thr2 = distance_threshold * distance_threshold
    sq = np.einsum("ij,ij->i", points, points)

    def count(models):
        # All hypotheses of the batch at once: |q|² - (q.d)² with q = x - p and unit d,
        # expanded so that only (B, N) arrays are formed.
        p, d = models[:, :3], models[:, 3:]
        pd = np.einsum("ij,ij->i", p, d)
        t = points @ d.T - pd                          # (N, B): q.d
        qq = sq[:, None] - 2.0 * (points @ p.T) + np.einsum("ij,ij->i", p, p)
        return np.count_nonzero(qq - t * t < thr2, axis=0)

    model, _, _ = adaptive_ransac(len(points), 2, hypothesize, count, max_iterations,
                                  probability, as_generator(rng))
    if model is None:
        raise InputError("fit_line_3d_ransac: all samples were degenerate (coincident points)")
    inliers = np.flatnonzero(point_line_distances(points, model[:3], model[3:]) < distance_threshold)
    if len(inliers) >= 2:
        point, direction = fit_line_3d(points[inliers])
        inliers = np.flatnonzero(point_line_distances(points, point, direction) < distance_threshold)
    else:
        point, direction = model[:3], _canonical_sign(model[3:])
    return point, direction, inliers


def line_point_at(point: np.ndarray, direction: np.ndarray, coordinate_value: float,
                  axis: int | str = "y") -> np.ndarray:
    """The point (3,) of the line where coordinate `axis` (0/1/2 or "x"/"y"/"z") equals
    coordinate_value (metres). Raises InputError if the line is parallel to that plane."""
    a = _AXES[axis] if isinstance(axis, str) else int(axis)
    p = np.asarray(point, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    if abs(d[a]) < 1e-12 * np.linalg.norm(d):
        raise InputError(f"line is parallel to the plane {'xyz'[a]} = const")
    return p + (coordinate_value - p[a]) / d[a] * d


def line_to_line_distance(p1: np.ndarray, d1: np.ndarray, p2: np.ndarray, d2: np.ndarray) -> float:
    """Shortest distance (metres) between two infinite lines; parallel lines give the distance
    from p2 to line 1."""
    p1, d1, p2, d2 = (np.asarray(v, dtype=np.float64) for v in (p1, d1, p2, d2))
    c = cross(d1, d2)
    nc = np.linalg.norm(c)
    if nc < 1e-12 * np.linalg.norm(d1) * np.linalg.norm(d2):
        return float(point_line_distances(p2[None], p1, d1)[0])
    return float(abs((p2 - p1) @ c) / nc)


def angle_between_lines(d1: np.ndarray, d2: np.ndarray) -> float:
    """Angle in radians in [0, pi/2] between two line directions, insensitive to their signs."""
    d1, d2 = np.asarray(d1, dtype=np.float64), np.asarray(d2, dtype=np.float64)
    # atan2 of |cross| and |dot| stays accurate near 0 and pi/2, unlike arccos.
    return float(np.arctan2(np.linalg.norm(cross(d1, d2)), abs(d1 @ d2)))
