"""Smoothing a depth scan's points along their own rays.

A depth sensor's error lies along the ray from the sensor to the point: the direction of
the ray, (x/z, y/z) in the camera optical frame, is the pixel's and carries no depth
noise. Each point's depth is replaced by a plane fitted to its neighbours' depths over
those ray directions, and the point moved along its ray to it: the noise shrinks by about
the square root of the neighbours' number while the surface stays where it is. Fits that
read the surface's shape from noisy points (the axis of revolution of a knob seen from
one side, whose slices lean toward the sensor by a share of the noise) lose their lean
with it.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def smooth_along_rays(points: np.ndarray, neighbours: int) -> np.ndarray:
    """(N, 3) points (camera optical frame, metres, the sensor at the origin) each moved
    along its ray to the depth of a plane z(x/z, y/z) fitted by least squares to its
    `neighbours` nearest points in ray direction (itself included). Returned unchanged when
    neighbours < 3 or there are fewer than neighbours points."""
    p = np.asarray(points, dtype=np.float64)
    if neighbours < 3 or len(p) < neighbours:
        return p.copy()
    z = p[:, 2]
    ab = p[:, :2] / z[:, None]
    _, idx = cKDTree(ab).query(ab, k=neighbours)
    d = ab[idx] - ab[:, None, :]  # (N, k, 2): directions relative to the point's own
    A = np.concatenate([np.ones(idx.shape + (1,)), d], axis=2)
    AtA = np.einsum("nki,nkj->nij", A, A)
    Atz = np.einsum("nki,nk->ni", A, z[idx])
    # Neighbours all on one line leave the plane's tilt across it undetermined; a tiny
    # ridge keeps the solve finite without moving a well-posed fit.
    AtA += 1e-12 * np.eye(3)
    zf = np.linalg.solve(AtA, Atz[..., None])[:, 0, 0]
    return p * (zf / z)[:, None]
