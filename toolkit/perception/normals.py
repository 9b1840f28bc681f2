"""Surface normals: PCA over k-nearest or radius neighbourhoods (pcl::NormalEstimation) and
a fast organised-image variant. Points are metres in the camera optical frame (x right,
y down, z forward); normals are unit vectors oriented towards the viewpoint (the sensor is at
the origin by default), NaN where they cannot be estimated."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from ..geometry.vectors import cross, finite_points
from .filters import knn_with_copies, query_workers

_CHUNK = 50000  # points per batch of 3x3 eigen-problems, bounds the gathered (chunk, k, 3) array


def _orient(normals: np.ndarray, points: np.ndarray, viewpoint) -> np.ndarray:
    # pcl::flipNormalTowardsViewpoint: flip when n.(vp - p) < 0.
    flip = np.einsum("ij,ij->i", normals, np.asarray(viewpoint, dtype=np.float64) - points) < 0
    normals[flip] *= -1.0
    return normals


def _eig_normals(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    vals, vecs = np.linalg.eigh(cov)
    total = vals.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        curvature = np.where(total > 0, vals[:, 0] / total, 0.0)
    return vecs[:, :, 0], curvature


def estimate_normals(points: np.ndarray, k: int | None = 30, radius: float | None = None,
                     viewpoint=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """PCA normals: eigenvector of the smallest eigenvalue of each neighbourhood's covariance.

    points: (N, 3) metres. Neighbourhood (the point itself included, as PCL's search returns
    it): the k nearest (setKSearch) when radius is None; all points within radius metres
    (setRadiusSearch) when k is None; both given = the k nearest within radius (Open3D's
    hybrid search). viewpoint: (3,) the normals are flipped to face (sensor at the origin).
    Returns (normals (N, 3) unit, NaN where fewer than 3 neighbours;
    curvature (N,) = lambda0 / (lambda0 + lambda1 + lambda2), PCL's surface variation).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"points must have shape (N, 3), got {points.shape}")
    if k is None and radius is None:
        raise InputError("estimate_normals needs k or radius")
    n = len(points)
    normals = np.full((n, 3), np.nan)
    curvature = np.full(n, np.nan)
    if n < 3:
        return normals, curvature
    if k is not None:
        # Copies of a point count as neighbours (as in PCL) without a k-d tree over them.
        _, idx, weight = knn_with_copies(points, min(int(k), n), np.inf if radius is None else float(radius))
        for s in range(0, n, _CHUNK):
            sl = slice(s, s + _CHUNK)
            nb, w = points[idx[sl]], weight[sl].astype(np.float64)
            cnt = w.sum(axis=1)
            mean = np.einsum("ij,ijk->ik", w, nb) / cnt[:, None]
            q = (nb - mean[:, None]) * np.sqrt(w)[..., None]  # weights: copies of a neighbour
            nrm, curv = _eig_normals(np.einsum("ijk,ijl->ikl", q, q) / cnt[:, None, None])
            ok = cnt >= 3
            normals[sl][ok], curvature[sl][ok] = nrm[ok], curv[ok]
    else:
        lists = cKDTree(points).query_ball_point(points, r=float(radius), workers=query_workers(n), return_sorted=False)
        counts = np.fromiter((len(lst) for lst in lists), dtype=np.int64, count=n)
        flat = np.fromiter((j for lst in lists for j in lst), dtype=np.int64, count=int(counts.sum()))
        starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
        owner = np.repeat(np.arange(n), counts)
        nb = points[flat]
        mean = np.add.reduceat(nb, starts, axis=0) / counts[:, None]
        q = nb - mean[owner]
        cov = np.add.reduceat(q[:, :, None] * q[:, None, :], starts, axis=0) / counts[:, None, None]
        nrm, curv = _eig_normals(cov)
        ok = counts >= 3
        normals[ok], curvature[ok] = nrm[ok], curv[ok]
    ok = np.isfinite(normals[:, 0])
    normals[ok] = _orient(normals[ok], points[ok], viewpoint)
    return normals, curvature


def _shift(a: np.ndarray, dr: int, dc: int, fill) -> np.ndarray:
    """out[r, c] = a[r + dr, c + dc], `fill` outside the image."""
    out = np.full_like(a, fill)
    h, w = a.shape[:2]
    rs, re = max(0, -dr), min(h, h - dr)
    cs, ce = max(0, -dc), min(w, w - dc)
    out[rs:re, cs:ce] = a[rs + dr:re + dr, cs + dc:ce + dc]
    return out


def _difference(points_img, valid, axis_r, axis_c, step, max_depth_change):
    # Central difference where both neighbours exist, else one-sided; a neighbour across a
    # depth jump larger than max_depth_change counts as missing.
    fwd_p = _shift(points_img, step * axis_r, step * axis_c, np.nan)
    bwd_p = _shift(points_img, -step * axis_r, -step * axis_c, np.nan)
    fwd_ok = _shift(valid, step * axis_r, step * axis_c, False)
    bwd_ok = _shift(valid, -step * axis_r, -step * axis_c, False)
    if max_depth_change is not None:
        z = points_img[..., 2]
        fwd_ok &= np.abs(fwd_p[..., 2] - z) <= max_depth_change
        bwd_ok &= np.abs(bwd_p[..., 2] - z) <= max_depth_change
    diff = np.where((fwd_ok & bwd_ok)[..., None], fwd_p - bwd_p,
                    np.where(fwd_ok[..., None], fwd_p - points_img, points_img - bwd_p))
    return diff, (fwd_ok | bwd_ok) & valid


def organized_normals(points_img: np.ndarray, valid: np.ndarray, step: int = 1,
                      max_depth_change: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Normals of an organised scan from pixel-neighbour differences.

    points_img: (H, W, 3) metres, camera optical frame. valid: (H, W) bool, pixels with a
    return. step: pixel offset of the differences (larger = smoother). max_depth_change:
    metres; neighbours whose depth differs more are not used (like PCL's
    IntegralImageNormalEstimation max depth change factor), None = no gate.
    n = (P[r, c+s] - P[r, c-s]) x (P[r+s, c] - P[r-s, c]), one-sided at borders and holes,
    normalised and oriented towards the sensor at the origin.
    Returns (normals (H, W, 3), NaN where invalid; ok (H, W) bool).
    """
    points_img = np.asarray(points_img, dtype=np.float64)
    valid = np.asarray(valid, dtype=bool)
    if points_img.ndim != 3 or points_img.shape[2] != 3 or valid.shape != points_img.shape[:2]:
        raise InputError("organized_normals needs points_img (H, W, 3) and valid (H, W)")
    valid = valid & finite_points(points_img)
    du, ok_u = _difference(points_img, valid, 0, 1, step, max_depth_change)
    dv, ok_v = _difference(points_img, valid, 1, 0, step, max_depth_change)
    n = cross(du, dv)
    norm = np.linalg.norm(n, axis=2)
    ok = ok_u & ok_v & (norm > 0)
    n = n / np.where(ok, norm, 1.0)[..., None]
    # Towards the sensor: n.(0 - p) > 0.
    flip = np.einsum("hwk,hwk->hw", n, points_img) > 0
    n[flip] *= -1.0
    n[~ok] = np.nan
    return n, ok
