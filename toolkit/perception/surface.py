"""Projection onto a plane and 2-D hulls in it (pcl::ProjectInliers, ConvexHull, ConcaveHull).

Planes are coefficients (a, b, c, d) of n.p + d = 0 (n need not be unit length); points are
(N, 3) metres in the plane's frame. Hull vertices are returned as (M, 3) points on the
plane, counter-clockwise about the unit normal.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, Delaunay

from ..errors import InputError
from ..geometry.vectors import cross, finite_points


def _unit_plane(coefficients) -> tuple[np.ndarray, float]:
    c = np.asarray(coefficients, dtype=np.float64)
    norm = np.linalg.norm(c[:3])
    if norm == 0:
        raise InputError("plane coefficients have a zero normal")
    return c[:3] / norm, float(c[3] / norm)


def project_to_plane(points: np.ndarray, coefficients) -> np.ndarray:
    """Orthogonal projection p' = p - (n.p + d) n (unit n) of (N, 3) points onto the plane. (N, 3)."""
    n, d = _unit_plane(coefficients)
    p = np.asarray(points, dtype=np.float64)
    return p - np.outer(p @ n + d, n)


def plane_basis(normal) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal in-plane axes (u (3,), v (3,)) with u x v = n (unit normal).

    u is +x projected onto the plane (for a wall seen by the camera: right), or +y when the
    normal is within ~8 degrees of x; v = n x u (for a wall whose normal points at the
    camera: up, so (u, v) is right-handed as seen from the camera).
    """
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.99 else np.array([0.0, 1.0, 0.0])
    u = ref - (ref @ n) * n
    u /= np.linalg.norm(u)
    return u, cross(n, u)


def plane_frame(coefficients) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(origin, u, v) of the plane's 2-D frame (to_plane_coordinates): origin (3,) the foot of
    the perpendicular from the frame origin, u, v (3,) plane_basis."""
    n, d = _unit_plane(coefficients)
    u, v = plane_basis(n)
    return -d * n, u, v


def to_plane_coordinates(points: np.ndarray, coefficients, frame=None
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """2-D coordinates (N, 2) of points in the plane frame, plus (origin, u, v) to go back:
    p = origin + x u + y v. origin is the foot of the perpendicular from the frame origin.
    frame: plane_frame(coefficients) when the caller keeps it (it is computed otherwise)."""
    origin, u, v = plane_frame(coefficients) if frame is None else frame
    q = np.asarray(points, dtype=np.float64) - origin
    return np.column_stack([q @ u, q @ v]), origin, u, v


def convex_hull_2d(points_on_plane: np.ndarray, coefficients, return_indices: bool = False):
    """pcl::ConvexHull (dimension 2): hull polygon of the points projected onto the plane.

    Returns vertices (M, 3) on the plane, counter-clockwise about the unit normal, and with
    return_indices also their indices (M,) into points_on_plane.
    """
    uv, origin, u, v = to_plane_coordinates(points_on_plane, coefficients)
    if len(uv) < 3:
        raise InputError("convex_hull_2d needs at least 3 points")
    idx = ConvexHull(uv).vertices  # counter-clockwise for 2-D input
    verts = origin + np.outer(uv[idx, 0], u) + np.outer(uv[idx, 1], v)
    return (verts, idx) if return_indices else verts


def _circumradii(tri: np.ndarray) -> np.ndarray:
    a = np.linalg.norm(tri[:, 1] - tri[:, 2], axis=1)
    b = np.linalg.norm(tri[:, 0] - tri[:, 2], axis=1)
    c = np.linalg.norm(tri[:, 0] - tri[:, 1], axis=1)
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    area2 = np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])  # twice the area
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(area2 > 0, a * b * c / (2.0 * area2), np.inf)


def _boundary_loops(simplices: np.ndarray, uv: np.ndarray) -> list[np.ndarray]:
    # Orient every triangle counter-clockwise; a directed edge whose reverse is not in the
    # kept set lies on the boundary, and the boundary edges chain head to tail.
    t = simplices.copy()
    e1, e2 = uv[t[:, 1]] - uv[t[:, 0]], uv[t[:, 2]] - uv[t[:, 0]]
    cw = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] < 0
    t[cw, 1], t[cw, 2] = simplices[cw, 2], simplices[cw, 1]
    edges = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    n = len(uv)
    key = edges[:, 0] * n + edges[:, 1]
    rev = edges[:, 1] * n + edges[:, 0]
    boundary = edges[~np.isin(key, rev)]
    nexts: dict[int, list[int]] = {}
    for a, b in boundary.tolist():
        nexts.setdefault(a, []).append(b)
    loops = []
    while nexts:
        start = next(iter(nexts))
        loop, cur = [start], start
        while True:
            outs = nexts.get(cur)
            if not outs:
                break
            nxt = outs.pop()
            if not outs:
                del nexts[cur]
            if nxt == start:
                break
            loop.append(nxt)
            cur = nxt
        loops.append(np.asarray(loop))
    return loops


def _signed_area(uv: np.ndarray) -> float:
    x, y = uv[:, 0], uv[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def concave_hull(points_on_plane: np.ndarray, coefficients, alpha: float = 0.1,
                 return_indices: bool = False):
    """pcl::ConcaveHull (dimension 2): keep the Delaunay triangles of the projected points whose
    circumradius is <= alpha (metres, setAlpha) and chain their boundary edges.

    Returns the vertices (M, 3) of the boundary loop enclosing the largest area (the outer
    boundary; holes and detached pieces are dropped), counter-clockwise about the unit
    normal, and with return_indices their indices (M,) into points_on_plane.
    """
    uv, origin, u, v = to_plane_coordinates(points_on_plane, coefficients)
    if len(uv) < 3:
        raise InputError("concave_hull needs at least 3 points")
    tri = Delaunay(uv).simplices
    kept = tri[_circumradii(uv[tri]) <= alpha]
    if len(kept) == 0:
        raise InputError(f"concave_hull: no Delaunay triangle has circumradius <= alpha={alpha}")
    loops = _boundary_loops(kept, uv)
    idx = max(loops, key=lambda loop: abs(_signed_area(uv[loop])))
    if _signed_area(uv[idx]) < 0:
        idx = idx[::-1]
    verts = origin + np.outer(uv[idx, 0], u) + np.outer(uv[idx, 1], v)
    return (verts, idx) if return_indices else verts


def strip_width(points: np.ndarray) -> float:
    """Width (m) across a flat region's points (N, 3): the 2-98 % spread along the second
    principal axis (robust to a few stray cells); inf for fewer than 3 points."""
    p = np.asarray(points, dtype=np.float64)
    ok = finite_points(p)  # no copy below when every point is finite (the usual case)
    if not ok.all():
        p = p[ok]
    if len(p) < 3:
        return float("inf")
    q = p - p.mean(axis=0)
    _, _, vt = np.linalg.svd(q[:: max(1, len(q) // 4000)], full_matrices=False)
    lo, hi = np.percentile(q @ vt[1], [2.0, 98.0])
    return float(hi - lo)
