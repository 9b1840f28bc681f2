"""Viewpoint Feature Histogram (VFH) of one cluster, with PCL's layout and semantics.

The descriptor has 308 float32 bins, laid out as pcl::VFHSignature308:

    F1        bins   0- 44  angle f1 = atan2(w·n2, u·n2) in the Darboux frame
    F2        bins  45- 89  f2 = v·n2
    F3        bins  90-134  f3 = u·d/|d| (the angle between the source normal and d)
    F4        bins 135-179  distance |d| (all zero unless ``size_component``)
    VIEWPOINT bins 180-307  cosine between each normal and the direction to the viewpoint

Each pair joins the cluster's reference point (centroid c, plain mean normal n_c, not
re-normalised) to one point (p_i, n_i). With normalised bins every valid pair adds
100/(N-1) to each f-block and every point adds 100/N to the viewpoint block.

Two binnings are offered. The default is the correct one: f2 and f3, which lie in
[-1, 1], are binned as floor(45·(f+1)/2), and the viewpoint direction is the true unit
vector from the centroid to the viewpoint. ``pcl_compat=True`` reproduces
pcl::VFHEstimation of PCL 1.13 bin for bin, including its two quirks (f2/f3 binned with
the f1 formula, so only bins 15..29 of those blocks are reached; the viewpoint direction
normalised as a homogeneous 4-vector with last component -1), in float32 arithmetic with
the summation orders of PCL's Eigen code, so that results agree with PCL up to rare ties
at bin edges.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError

N_BINS_F = 45
N_BINS_VP = 128
N_BINS = 4 * N_BINS_F + N_BINS_VP  # 308

F1 = slice(0, 45)
F2 = slice(45, 90)
F3 = slice(90, 135)
F4 = slice(135, 180)
VIEWPOINT = slice(180, 308)

# PCL keeps 1/(2π) as a float (VFHEstimation::d_pi_) and multiplies it in double.
_PCL_D_PI = float(np.float32(1.0) / (np.float32(2.0) * np.float32(np.pi)))


class VFHInputError(InputError, ValueError):
    """Points or normals that cannot give a VFH (empty, mismatched, non-finite)."""


def _validate(points, normals, viewpoint) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    p = np.asarray(points)
    n = np.asarray(normals)
    vp = np.asarray(viewpoint, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise VFHInputError(f"vfh: points must have shape (N, 3), got {p.shape}")
    if n.shape != p.shape:
        raise VFHInputError(f"vfh: normals shape {n.shape} does not match points shape {p.shape}")
    if len(p) < 2:
        raise VFHInputError(f"vfh: a cluster needs at least 2 points, got {len(p)}")
    if vp.shape != (3,) or not np.isfinite(vp).all():
        raise VFHInputError(f"vfh: viewpoint must be 3 finite numbers, got {viewpoint!r}")
    if not np.isfinite(p).all():
        raise VFHInputError("vfh: points contain NaN or inf")
    if not np.isfinite(n).all():
        raise VFHInputError("vfh: normals contain NaN or inf; drop those points first")
    return p, n, vp


def _dot4(ax, ay, az, bx, by, bz):
    """x·y of Eigen's Vector4f with w = 0: SSE sums lanes as (x + z) + (y + w)."""
    return (ax * bx + az * bz) + ay * by


def _pair_features(c, nc, p, n, dot):
    """f1, f2, f3, f4 and the validity mask of the pairs (c, nc) -> (p_i, n_i).

    c, nc: (3,) centroid and mean normal; p, n: (N, 3). All arrays share one dtype and
    every product keeps it; ``dot`` fixes the summation order of 3-vector dot products.
    Follows pcl::computePairFeatures: the source of the Darboux frame is the end whose
    normal makes the smaller angle with the line joining the two points.
    """
    dx, dy, dz = (p - c).T
    f4 = np.sqrt(dot(dx, dy, dz, dx, dy, dz))
    ok = f4 != 0
    safe_f4 = np.where(ok, f4, 1)
    nx, ny, nz = n.T
    cx, cy, cz = nc
    a1 = dot(cx, cy, cz, dx, dy, dz) / safe_f4
    a2 = dot(nx, ny, nz, dx, dy, dz) / safe_f4
    swap = np.arccos(np.abs(a1)) > np.arccos(np.abs(a2))
    # u = n1 (source normal), n2 = target normal, d from source to target.
    ux, uy, uz = np.where(swap, nx, cx), np.where(swap, ny, cy), np.where(swap, nz, cz)
    tx, ty, tz = np.where(swap, cx, nx), np.where(swap, cy, ny), np.where(swap, cz, nz)
    sign = np.where(swap, -1, 1).astype(dx.dtype)
    dx, dy, dz = dx * sign, dy * sign, dz * sign
    f3 = np.where(swap, -a2, a1)
    vx, vy, vz = dy * uz - dz * uy, dz * ux - dx * uz, dx * uy - dy * ux
    v_norm = np.sqrt(dot(vx, vy, vz, vx, vy, vz))
    ok &= v_norm != 0
    safe_v = np.where(v_norm != 0, v_norm, 1)
    vx, vy, vz = vx / safe_v, vy / safe_v, vz / safe_v
    wx, wy, wz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    f2 = dot(vx, vy, vz, tx, ty, tz)
    f1 = np.arctan2(dot(wx, wy, wz, tx, ty, tz), dot(ux, uy, uz, tx, ty, tz))
    return f1, f2, f3, f4, ok


def _bin(values: np.ndarray, n_bins: int) -> np.ndarray:
    return np.clip(np.floor(values), 0, n_bins - 1).astype(np.intp)


def _float32_sums(counts: np.ndarray, incr: np.float32) -> np.ndarray:
    """What PCL's float histogram holds after adding ``incr`` to a bin ``counts`` times."""
    top = int(counts.max(initial=0))
    table = np.concatenate([[0], np.cumsum(np.full(top, incr, dtype=np.float32), dtype=np.float32)])
    return table[counts].astype(np.float32)


def vfh(
    points: np.ndarray,
    normals: np.ndarray,
    viewpoint=(0.0, 0.0, 0.0),
    *,
    pcl_compat: bool = False,
    size_component: bool = False,
    normalize_distances: bool = False,
) -> np.ndarray:
    """The 308-bin Viewpoint Feature Histogram of one cluster.

    points: (N, 3), N >= 2, metres, camera optical frame.
    normals: (N, 3) unit normals, finite, oriented towards the sensor (normals facing the
        viewpoint fall in viewpoint bins 64-127).
    viewpoint: (3,) sensor position in the same frame, metres.
    pcl_compat: reproduce PCL 1.13's pcl::VFHEstimation bin for bin (see module doc).
    size_component: fill the F4 block with the point-to-centroid distance, as
        round(100·d) (centimetres), or floor(45·d/d_max) with ``normalize_distances``.
        (PCL 1.13's d_max also carries its homogeneous w: sqrt(d_max² + 1); reproduced in
        pcl_compat mode.)
    Returns (308,) float32: each f-block sums to 100·M/(N-1) for M valid pairs (M = N for
    a cluster with no point on the centroid), the viewpoint block sums to 100.
    Raises VFHInputError (a ValueError) on empty, mismatched or non-finite input.
    """
    p, n, vp = _validate(points, normals, viewpoint)
    count = len(p)
    if pcl_compat:
        return _vfh_pcl(p, n, vp, size_component, normalize_distances)

    p = p.astype(np.float64, copy=False)
    n = n.astype(np.float64, copy=False)
    c = p.mean(axis=0)
    nc = n.mean(axis=0)
    f1, f2, f3, f4, ok = _pair_features(c, nc, p, n, lambda ax, ay, az, bx, by, bz: ax * bx + ay * by + az * bz)
    hist = np.zeros(N_BINS, dtype=np.float64)
    incr = 100.0 / (count - 1)
    blocks = [
        _bin(N_BINS_F * (f1[ok] + np.pi) / (2 * np.pi), N_BINS_F),
        _bin(N_BINS_F * (f2[ok] + 1.0) / 2.0, N_BINS_F),
        _bin(N_BINS_F * (f3[ok] + 1.0) / 2.0, N_BINS_F),
    ]
    if size_component:
        d = f4[ok]
        if normalize_distances:
            blocks.append(_bin(N_BINS_F * d / f4.max(), N_BINS_F))
        else:
            blocks.append(_bin(d * 100.0 + 0.5, N_BINS_F))
    for k, idx in enumerate(blocks):
        hist[k * N_BINS_F:(k + 1) * N_BINS_F] = np.bincount(idx, minlength=N_BINS_F) * incr

    to_vp = vp - c
    norm = np.linalg.norm(to_vp)
    # A viewpoint on the centroid has no direction: every cosine is taken as 0, as PCL does.
    unit = to_vp / norm if norm > 0 else to_vp
    alpha = (n @ unit + 1.0) * 0.5
    hist[VIEWPOINT] = np.bincount(_bin(alpha * N_BINS_VP, N_BINS_VP), minlength=N_BINS_VP) * (100.0 / count)
    return hist.astype(np.float32)


def vfh_with_size(points: np.ndarray, normals: np.ndarray, viewpoint=(0.0, 0.0, 0.0), *,
                  pcl_compat: bool = False, normalize_distances: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(vfh(...) (308,) float32, its F4 block with size_component (45,) float32) from one pass
    over the pairs: the other blocks do not depend on size_component, and the descriptor
    without it holds zeros in F4. Arguments as in vfh."""
    full = vfh(points, normals, viewpoint, pcl_compat=pcl_compat, size_component=True,
               normalize_distances=normalize_distances)
    desc = full.copy()
    desc[F4] = 0.0
    return desc, full[F4].copy()


def _vfh_pcl(p, n, vp, size_component, normalize_distances) -> np.ndarray:
    """PCL 1.13's arithmetic: float32 Vector4f maths, double only where PCL uses double."""
    f32 = np.float32
    p = p.astype(f32)
    n = n.astype(f32)
    count = len(p)
    # compute3DCentroid and the normal centroid accumulate point by point in float.
    c = np.cumsum(p, axis=0, dtype=f32)[-1] / f32(count)
    nc = np.cumsum(n, axis=0, dtype=f32)[-1] / f32(count)
    f1, f2, f3, f4, ok = _pair_features(c, nc, p, n, _dot4)

    hist = np.zeros(N_BINS, dtype=f32)
    incr = f32(100.0) / f32(count - 1)
    for k, f in enumerate((f1, f2, f3)):
        # PCL 1.13 bins f2 and f3 with the angle formula too.
        idx = _bin(N_BINS_F * ((f[ok].astype(np.float64) + np.pi) * _PCL_D_PI), N_BINS_F)
        hist[k * N_BINS_F:(k + 1) * N_BINS_F] = _float32_sums(np.bincount(idx, minlength=N_BINS_F), incr)
    if size_component:
        d = f4[ok]
        if normalize_distances:
            far = p[np.argmax(f4)]
            # (centroid with w = 1) - (farthest point with w = 0): the norm includes w = 1.
            ex, ey, ez = c - far
            factor = float(np.sqrt((ex * ex + ez * ez) + (ey * ey + f32(1))))
            idx = _bin(N_BINS_F * (d.astype(np.float64) / factor), N_BINS_F)
        else:
            idx = _bin(np.floor(d * f32(100) + f32(0.5)), N_BINS_F)
        hist[F4] = _float32_sums(np.bincount(idx, minlength=N_BINS_F), incr)

    # viewpoint (w = 0) minus centroid (w = 1): PCL normalises the 4-vector (v, -1).
    ex, ey, ez = vp.astype(f32) - c
    ew = f32(-1)
    sq = (ex * ex + ez * ez) + (ey * ey + ew * ew)
    if sq > 0:
        root = np.sqrt(sq)
        ex, ey, ez = ex / root, ey / root, ez / root
    cos = _dot4(n[:, 0], n[:, 1], n[:, 2], ex, ey, ez)
    alpha = (cos.astype(np.float64) + 1.0) * 0.5
    idx = _bin(alpha * N_BINS_VP, N_BINS_VP)
    hist[VIEWPOINT] = _float32_sums(np.bincount(idx, minlength=N_BINS_VP), f32(100.0 / count))
    return hist
