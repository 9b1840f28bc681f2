"""Point filters with PCL's semantics: PassThrough, VoxelGrid, StatisticalOutlierRemoval, and
the removal of duplicate points; and the image filters the organised stages use (a row median,
the block-mean colour of a grid).

All functions take points (N, 3) float in metres, in whatever frame the caller uses
(usually the camera optical frame: x right, y down, z forward) and return masks or
arrays; nothing here reads or writes files.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from ..errors import InputError

_FIELDS = {"x": 0, "y": 1, "z": 2}


PARALLEL_QUERY_MIN = 20000


def query_workers(n_points: int) -> int:
    """cKDTree `workers` for n_points queries: threads only pay off on large sets (starting
    them costs more than a query of a few thousand points)."""
    return -1 if n_points > PARALLEL_QUERY_MIN else 1


def duplicates(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Exact duplicate rows of points (N, D): (keep (N,) bool, True at the first occurrence of
    each distinct row; first (N,) int64, the index of that first occurrence for every row).

    Neighbour searches need this: a k-d tree cannot split coincident points, so a query over
    m copies of one point costs m**2 (300 k copies of one point took minutes). Rows are
    grouped by a hash of their bits in O(N log N); only rows sharing a hash are compared,
    exactly (-0.0 equals 0.0; rows holding NaN are never duplicates).
    """
    p = np.ascontiguousarray(points, dtype=np.float64) + 0.0  # + 0.0 turns -0.0 into 0.0
    n = len(p)
    first = np.arange(n, dtype=np.int64)
    if n < 2:
        return np.ones(n, dtype=bool), first
    bits = p.view(np.uint64)
    h = np.zeros(n, dtype=np.uint64)
    for j in range(p.shape[1]):
        h = (h ^ bits[:, j]) * np.uint64(0x9E3779B97F4A7C15)  # wraps: a hash, not arithmetic
    order = np.argsort(h, kind="stable")
    hs = h[order]
    same = np.r_[False, hs[1:] == hs[:-1]]
    shared = order[same | np.r_[same[1:], False]]
    if len(shared):
        # Sorted by the row's values then by index, so the first of a run is the first occurrence.
        sub = shared[np.lexsort((shared,) + tuple(p[shared, j] for j in reversed(range(p.shape[1]))))]
        rows = p[sub]
        new = np.r_[True, (rows[1:] != rows[:-1]).any(axis=1)]
        first[sub] = sub[np.flatnonzero(new)][np.cumsum(new) - 1]
    return first == np.arange(n), first


def knn_with_copies(points: np.ndarray, k: int, distance_upper_bound: float = np.inf
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The k nearest neighbours of every point of points (N, 3) (metres), the point itself
    included, counting each copy of a point as a neighbour, as a k-d tree over all points
    would, at the cost of a tree over the distinct points.

    Returns (dist (N, k'), idx (N, k'), weight (N, k')), k' = min(k, distinct points):
    the distances (inf past distance_upper_bound), the index of each neighbour's first
    occurrence, and how many of its copies are among the k (0 for a missing neighbour).
    """
    points = _as_points(points)
    n = len(points)
    keep, first = duplicates(points)
    unique = np.flatnonzero(keep)
    kk = min(int(k), len(unique))
    dist, j = cKDTree(points[unique]).query(points[unique], k=kk, distance_upper_bound=distance_upper_bound,
                                            workers=query_workers(len(unique)))
    dist, j = dist.reshape(len(unique), kk), j.reshape(len(unique), kk)
    valid = np.isfinite(dist)
    j = np.where(valid, j, 0)
    copies = np.where(valid, np.bincount(first, minlength=n)[unique][j], 0)
    weight = np.clip(int(k) - (np.cumsum(copies, axis=1) - copies), 0, copies)
    row = (np.cumsum(keep) - 1)[first]  # each point's row: that of its first occurrence
    return dist[row], unique[j][row], weight[row]


def _as_points(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"points must have shape (N, 3), got {points.shape}")
    return points


# Depths at or below this are no measurement (the sensor's own origin, a zero written for "no
# return"); the smallest working range of a depth sensor is several centimetres.
MIN_DEPTH = 1e-3  # m


def working_range(z_min: float | None, z_max: float | None, sensor: dict | None = None) -> tuple[float, float]:
    """(lo, hi) depth limits (m) of the pass-through: each configured limit where given,
    else the sensor record's working range (min_range, max_range: the depths it measures),
    else what the data holds (every depth above MIN_DEPTH). sensor: a PointCloud's sensor
    record or None. Raises InputError when lo is not below hi."""
    record = sensor or {}

    def limit(given, key, default):
        if given is not None:
            return float(given)
        v = record.get(key)
        return float(v) if isinstance(v, (int, float)) and np.isfinite(v) and v > 0 else default

    lo, hi = max(limit(z_min, "min_range", MIN_DEPTH), MIN_DEPTH), limit(z_max, "max_range", np.inf)
    if not lo < hi:
        raise InputError(f"the depth range {lo:g}-{hi:g} m is empty")
    return lo, hi


def pass_through(points: np.ndarray, field: str = "z", limits: tuple[float, float] = (0.0, 1.0),
                 negative: bool = False) -> np.ndarray:
    """pcl::PassThrough: keep points whose `field` lies in [limits[0], limits[1]] (inclusive).

    points: (N, 3) metres, or an organised image of points (H, W, 3) (NaN where empty),
    for which the mask keeps the image's shape (PCL's setKeepOrganized). field: "x", "y"
    or "z" (setFilterFieldName). limits: (min, max) in metres (setFilterLimits). negative:
    keep the points outside instead (setFilterLimitsNegative). Points with a non-finite
    coordinate are always dropped, as PCL drops NaN points.
    Returns a boolean mask (N,) or (H, W).
    """
    points = np.asarray(points)
    if points.ndim not in (2, 3) or points.shape[-1] != 3:
        raise InputError(f"points must have shape (N, 3) or (H, W, 3), got {points.shape}")
    if field not in _FIELDS:
        raise InputError(f"field must be one of x, y, z, got {field!r}")
    lo, hi = float(limits[0]), float(limits[1])
    # One contiguous copy of the field: two comparisons on it cost less than on the strided view.
    value = np.ascontiguousarray(points[..., _FIELDS[field]])
    inside = (value >= lo) & (value <= hi)
    # The sum of coordinates (metres, far from overflow) is finite iff each is; strided adds are far cheaper than a
    # reduction over an axis of length 3, and adding in place saves a temporary of the image's size.
    with np.errstate(invalid="ignore", over="ignore"):
        total = points[..., 0] + points[..., 1]
        total += points[..., 2]
        finite = np.isfinite(total)
    finite &= ~inside if negative else inside
    return finite


def _median3(a, b, c):
    return np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))


def row_median_filter(image: np.ndarray, size: int) -> np.ndarray:
    """Median over `size` horizontal neighbours of every pixel of a (H, W) finite image,
    edges repeated (scipy.ndimage.median_filter with size (1, size), mode "nearest").
    Sizes 3, 4 and 5 use a comparison network, other sizes a sorting network of its shifted copies,
    several times faster than the generic rank filter on images of this kind."""
    image = np.asarray(image)
    if size <= 1:
        return ndimage.median_filter(image, size=(1, size), mode="nearest")
    r = size // 2
    p = np.pad(image, ((0, 0), (r, size - 1 - r)), mode="edge")
    w = image.shape[1]
    v = [p[:, i:i + w] for i in range(size)]
    if size == 4:
        # Element 2 of the sorted four, the second largest: the larger of the two pairs'
        # minima and the smaller of their maxima.
        lo = np.maximum(np.minimum(v[0], v[1]), np.minimum(v[2], v[3]))
        return np.maximum(lo, np.minimum(np.maximum(v[0], v[1]), np.maximum(v[2], v[3])))
    if size not in (3, 5):
        # ndimage's rank filter, element size // 2 of each window in order, by an odd-even
        # transposition sort of the shifted copies (exact: minima and maxima, no arithmetic).
        for rnd in range(size):
            for i in range(rnd % 2, size - 1, 2):
                v[i], v[i + 1] = np.minimum(v[i], v[i + 1]), np.maximum(v[i], v[i + 1])
        return v[r]
    if size == 3:
        return _median3(*v)
    # Median of five: the larger of the two pairs' minima, the smaller of their maxima and
    # the middle value hold the median as their own median.
    lo = np.maximum(np.minimum(v[0], v[1]), np.minimum(v[3], v[4]))
    hi = np.minimum(np.maximum(v[0], v[1]), np.maximum(v[3], v[4]))
    return _median3(lo, hi, v[2])


def voxel_grid(points: np.ndarray, leaf_size: float | tuple[float, float, float],
               colors: np.ndarray | None = None, min_points_per_voxel: int = 1
               ) -> tuple[np.ndarray, np.ndarray | None]:
    """pcl::VoxelGrid: replace the points of each occupied voxel by their centroid.

    points: (N, 3) metres. leaf_size: voxel edge in metres, scalar or (lx, ly, lz).
    colors: optional (N, 3) uint8, averaged per voxel like PCL averages RGB (rounded).
    min_points_per_voxel: voxels with fewer points are dropped
    (setMinimumPointsNumberPerVoxel).
    Voxel (i, j, k) = floor(p / leaf) as in PCL; output voxels are in PCL's order, by linear
    voxel index with x varying fastest.
    Returns (centroids (M, 3) float64, colours (M, 3) uint8 or None).
    """
    points = _as_points(points)
    leaf = np.broadcast_to(np.asarray(leaf_size, dtype=np.float64), (3,))
    if np.any(leaf <= 0):
        raise InputError(f"leaf_size must be positive, got {leaf_size}")
    finite = np.isfinite(points).all(axis=1)
    pts = points[finite]
    if len(pts) == 0:
        return np.empty((0, 3)), (None if colors is None else np.empty((0, 3), np.uint8))
    ijk = np.floor(pts / leaf).astype(np.int64)
    ijk -= ijk.min(axis=0)
    dims = ijk.max(axis=0) + 1
    linear = ijk[:, 0] + ijk[:, 1] * dims[0] + ijk[:, 2] * (dims[0] * dims[1])
    _, inverse, counts = np.unique(linear, return_inverse=True, return_counts=True)
    sums = np.zeros((len(counts), 3))
    np.add.at(sums, inverse, pts)
    keep = counts >= min_points_per_voxel
    centroids = sums[keep] / counts[keep, None]
    out_colors = None
    if colors is not None:
        cols = np.asarray(colors)[finite].astype(np.float64)
        csum = np.zeros((len(counts), 3))
        np.add.at(csum, inverse, cols)
        out_colors = np.clip(np.rint(csum[keep] / counts[keep, None]), 0, 255).astype(np.uint8)
    return centroids, out_colors


def mean_neighbor_distances(points: np.ndarray, mean_k: int) -> np.ndarray:
    """Mean Euclidean distance (metres) of each point to its mean_k nearest neighbours,
    the point itself excluded (the quantity StatisticalOutlierRemoval thresholds). (N,)."""
    points = _as_points(points)
    n = len(points)
    if n < 2:
        return np.zeros(n)
    k = min(int(mean_k), n - 1)
    # k + 1 because the nearest hit of a point is the point itself (distance 0); PCL
    # likewise asks for meanK + 1 neighbours and skips the first.
    # Threads pay off only on large clouds; on a handle's few thousand points starting
    # them costs more than the queries.
    if duplicates(points)[0].all():
        dist, _ = cKDTree(points).query(points, k=k + 1, workers=query_workers(len(points)))
        return dist[:, 1:].mean(axis=1)
    # Copies of a point are neighbours at distance 0 (as in PCL), found without the cost
    # of a k-d tree over them; the point itself is one of its own copies.
    dist, _, weight = knn_with_copies(points, k + 1)
    return (weight * dist).sum(axis=1) / k


def statistical_outlier_removal(points: np.ndarray, mean_k: int = 50, stddev_mul_thresh: float = 1.0,
                                negative: bool = False) -> np.ndarray:
    """pcl::StatisticalOutlierRemoval (setMeanK, setStddevMulThresh).

    points: (N, 3) metres. For each point d_i = mean distance to its mean_k nearest
    neighbours excluding itself; mu, sigma = mean and SAMPLE standard deviation (n - 1) of
    the d_i; a point is an outlier when d_i > mu + stddev_mul_thresh * sigma.
    Open3D's remove_statistical_outlier counts the point itself as a neighbour, so PCL
    meanK = k is Open3D nb_neighbors = k + 1 with the same std_ratio.
    negative: return the outliers instead (setNegative).
    Returns the boolean inlier mask (N,).
    """
    d = mean_neighbor_distances(points, mean_k)
    if len(d) < 2:
        return np.ones(len(d), dtype=bool) ^ negative
    threshold = d.mean() + stddev_mul_thresh * d.std(ddof=1)
    inlier = d <= threshold
    return ~inlier if negative else inlier


def grid_colours(colors: np.ndarray, valid: np.ndarray, stride: int, window: int) -> np.ndarray:
    """(ceil(H/stride), ceil(W/stride), 3) uint8: at each grid sample (row i·stride, col
    j·stride) the mean colour of the valid pixels of the window x window block starting
    there (the sample pixel's own colour where none is valid). colors (H, W, 3) uint8,
    valid (H, W) bool."""
    base = colors[::stride, ::stride]
    if window <= 1:
        return base
    h, w = valid.shape
    total = np.zeros(base.shape, np.float32)
    count = np.zeros(base.shape[:2], np.float32)
    for dr in range(window):
        for dc in range(window):
            blk_c = colors[dr::stride, dc::stride][: base.shape[0], : base.shape[1]]
            blk_v = valid[dr::stride, dc::stride][: base.shape[0], : base.shape[1]]
            r, c = blk_v.shape
            total[:r, :c] += blk_c * blk_v[..., None]
            count[:r, :c] += blk_v
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.rint(total / count[..., None])
    return np.where(count[..., None] > 0, mean, base).astype(np.uint8)
