"""Depth-only surface regions of an organised scan: connected pieces of its dominant planes.

Without colours, the door leaf is told from the wall around it by geometry alone: a leaf set
into its wall lies on a plane of its own, a flush one is cut off from the wall by its casing
standing 1-2 cm proud and by the gap around it. Regions are taken in turn, each from the
cells the earlier ones left: a RANSAC plane, the largest 4-connected piece of its cells
after an opening (so that lone noisy cells of a casing do not bridge leaf and wall), the
plane refitted to that piece and the piece taken again.

Frame: any; the images are an organised scan's points (H, W, 3), metres.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from .ransac import segment_plane


def plane_regions(points: np.ndarray, valid: np.ndarray, distance_threshold: float = 0.01,
                  max_regions: int = 6, min_size: int = 50, max_iterations: int = 100,
                  opening: int = 1, refits: int = 2, tolerance: np.ndarray | None = None) -> np.ndarray:
    """Region labels (H, W) int64 of an organised grid, -1 where no region.

    points: (H, W, 3) metres (NaN where invalid); valid: (H, W) bool.
    distance_threshold: RANSAC threshold (m) and the distance under which a cell is on a
        plane. max_regions: regions taken in turn, each from the cells no earlier region
        holds: a RANSAC plane, its largest connected piece of on-plane cells, the plane
        refitted (least squares) to that piece `refits` times, so that a plane first cut
        across two surfaces settles on one of them. min_size: cells of the smallest region.
    opening: iterations of the binary opening of the on-plane cells (0: none).
    tolerance: (H, W) metres, per cell, the distance under which it is on a plane, in place
        of distance_threshold (e.g. widened with the sensor's depth noise at each cell).
    """
    h, w = valid.shape
    flat = points.reshape(-1, 3).astype(np.float64)
    remaining = valid.reshape(-1).copy()
    labels = np.full(h * w, -1, dtype=np.int64)
    tol = np.full(h * w, distance_threshold) if tolerance is None else np.asarray(tolerance, np.float64).reshape(-1)
    for k in range(max_regions):
        idx = np.flatnonzero(remaining)
        if len(idx) < max(min_size, 3):
            break
        model, inliers = segment_plane(flat[idx], distance_threshold, max_iterations, rng=k)
        if len(inliers) < min_size:
            break
        piece = None
        for _ in range(refits + 1):
            piece = _largest_piece(flat, remaining, model, tol, (h, w), opening)
            if piece is None:
                break
            model = _fit(flat[piece])
        if piece is None or len(piece) < min_size:
            # No connected surface on this plane: drop its cells and try the next.
            with np.errstate(invalid="ignore"):
                remaining &= ~(np.abs(flat @ model[:3] + model[3]) < tol)
            continue
        labels[piece] = k
        remaining[piece] = False
    return labels.reshape(h, w)


def _largest_piece(flat, remaining, model, threshold, shape, opening):
    """Flat indices of the largest 4-connected piece of remaining cells within threshold
    (per cell) of the plane model (4,), after `opening`; None when there is none."""
    with np.errstate(invalid="ignore"):
        mask = (remaining & (np.abs(flat @ model[:3] + model[3]) < threshold)).reshape(shape)
    if opening > 0:
        mask = ndimage.binary_opening(mask, iterations=opening)
    comp, n = ndimage.label(mask)
    if n == 0:
        return None
    sizes = np.bincount(comp.reshape(-1), minlength=n + 1)
    sizes[0] = 0
    return np.flatnonzero(comp.reshape(-1) == int(np.argmax(sizes)))


def _fit(pts: np.ndarray) -> np.ndarray:
    """Least-squares plane (4,) of points (N, 3): the normal is the smallest principal axis."""
    c = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - c, full_matrices=False)
    n = vt[2]
    return np.r_[n, -n @ c]
