"""Euclidean cluster extraction (pcl::EuclideanClusterExtraction) and an organised variant.

Points are (N, 3) metres in any frame (usually the camera optical frame). Clusters are
returned as index arrays, largest first, as PCL sorts them.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import InputError
from ..geometry.vectors import finite_points
from .filters import duplicates

# Pixel offsets (drow, dcol) that visit each undirected 8-neighbour pair once.
_HALF_8 = ((0, 1), (1, -1), (1, 0), (1, 1))
_HALF_4 = ((0, 1), (1, 0))


def components_from_pairs(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) connected-component label of each node of the undirected graph with edges (a, b)."""
    graph = coo_matrix((np.ones(len(a), dtype=np.int8), (a, b)), shape=(n, n)).tocsr()
    return connected_components(graph, directed=False)[1]


def _pairs_within(features: np.ndarray, groups, a, b) -> np.ndarray:
    """Bool mask: for every (channel slice, squared threshold) in groups, the squared
    Euclidean difference of features[group][a] and features[group][b] is <= the threshold."""
    ok = None
    for channels, thr2 in groups:
        d = features[channels][(slice(None),) + a] - features[channels][(slice(None),) + b]
        np.multiply(d, d, out=d)
        s = d.sum(axis=0)
        m = s <= thr2
        ok = m if ok is None else ok & m
    return ok


def pixel_pairs_within(features: np.ndarray, groups, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """_pairs_within for pixel pairs given by flat indices a, b (M,) into the (H, W) image of
    features (C, H, W): np.take of the flattened channels, a few times faster than indexing
    with (row, column) arrays."""
    flat = features.reshape(features.shape[0], -1)
    ok = None
    for channels, thr2 in groups:
        sub = flat[channels]
        d = np.take(sub, a, axis=1) - np.take(sub, b, axis=1)
        np.multiply(d, d, out=d)
        m = d.sum(axis=0) <= thr2
        ok = m if ok is None else ok & m
    return ok


def grid_connected_components(valid: np.ndarray, features: np.ndarray, groups,
                              connectivity: int = 8) -> tuple[np.ndarray, int]:
    """Connected components of the valid pixels of an image, two neighbouring pixels being
    linked when their features pass every (channels, squared threshold) test of `groups`.

    valid: (H, W) bool. features: (C, H, W) float32, channel first. connectivity: 4 or 8.
    Returns (labels (H, W) int32, -1 on invalid pixels, components numbered 0.. in
    row-major order of their first pixel; number of components).
    The 4-neighbour links are labelled by their row runs (_linked_runs: exact, and much faster
    than a sparse graph); diagonal links are then only tested between pixels whose
    4-components differ and joined with a small graph.
    """
    h, w = valid.shape
    right = valid[:, :-1] & valid[:, 1:]
    right &= _pairs_within(features, groups, (slice(None), slice(0, w - 1)), (slice(None), slice(1, w)))
    down = valid[:-1] & valid[1:]
    down &= _pairs_within(features, groups, (slice(0, h - 1), slice(None)), (slice(1, h), slice(None)))
    lab, n4 = _linked_runs(valid, right, down)
    if connectivity == 8 and n4 > 1:
        src, dst = [], []
        for dc in (1, -1):
            c0, c1 = max(0, -dc), min(w, w - dc)
            la, lb = lab[:-1, c0:c1], lab[1:, c0 + dc:c1 + dc]
            # valid is where lab >= 0: its bytes are cheaper to combine than the labels.
            r, c = np.nonzero(valid[:-1, c0:c1] & valid[1:, c0 + dc:c1 + dc] & (la != lb))
            at = r * w + c + c0
            keep = pixel_pairs_within(features, groups, at, at + w + dc)
            src.append(la[r[keep], c[keep]])
            dst.append(lb[r[keep], c[keep]])
        src, dst = np.concatenate(src), np.concatenate(dst)
        if len(src):
            # Renumber by the smallest 4-component label, i.e. by first pixel: the components'
            # smallest members are their roots, in increasing order.
            smallest = smallest_members(n4, src, dst)
            root = smallest == np.arange(n4)
            table = (np.cumsum(root) - 1)[smallest]
            # One gather: the label -1 of invalid pixels picks the -1 appended at the end.
            lab = np.append(table, -1).astype(np.int32)[lab]
            return lab, int(np.count_nonzero(root))
    return lab, n4


def _linked_runs(valid: np.ndarray, right: np.ndarray, down: np.ndarray) -> tuple[np.ndarray, int]:
    """4-connected components of the valid pixels (H, W) bool joined by the links right
    (H, W - 1) (pixel to the next in its row) and down (H - 1, W) (to the one below): (labels
    (H, W) int32, -1 on invalid pixels, numbered 0.. in row-major order of their first pixel;
    their number). The same labels as scipy.ndimage.label on a grid with a cell per pixel and
    per link, at a quarter of the cells: the row runs of right links are numbered by a running
    count of their starts, and the down links join runs (one link per pair of runs that lie
    over each other along a stretch: the next ones join nothing new). A component's smallest
    run holds its first pixel, so numbering the components by it is the raster order."""
    h, w = valid.shape
    if not valid.any():
        return np.full((h, w), -1, np.int32), 0
    start = valid.copy()
    start[:, 1:] &= ~right
    run = np.cumsum(start.ravel(), dtype=np.int32).reshape(h, w)
    run -= 1  # each valid pixel's run; invalid pixels get their predecessor's, masked below
    n_runs = int(run[-1, -1]) + 1
    link = down.copy()
    link[:, 1:] &= ~(down[:, :-1] & right[:-1] & right[1:])
    at = np.flatnonzero(link)
    flat = run.ravel()
    smallest = smallest_members(n_runs, flat[at], flat[at + w]) if len(at) else np.arange(n_runs)
    root = smallest == np.arange(n_runs)
    table = (np.cumsum(root) - 1).astype(np.int32)[smallest]
    lab = table[run]
    lab[~valid] = -1
    return lab, int(np.count_nonzero(root))


def smallest_members(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(n,) the smallest node of each node's connected component in the undirected graph
    with edges (a, b) (M,): union by the smaller root and pointer jumping, all edges at once.
    On the few hundred edges between an image's 4-components this is a fraction of the
    cost of a sparse graph's connected_components."""
    parent = np.arange(n)
    a, b = np.asarray(a, dtype=np.int64), np.asarray(b, dtype=np.int64)
    while True:
        ra, rb = parent[a], parent[b]
        differ = ra != rb
        if not differ.any():
            return parent
        ra, rb = ra[differ], rb[differ]
        low = np.minimum(ra, rb)
        # Hook each root reached onto the smallest root it is joined with (parents only
        # decrease and stay in the component), then point every node at its root.
        np.minimum.at(parent, ra, low)
        np.minimum.at(parent, rb, low)
        while True:
            nxt = parent[parent]
            if np.array_equal(nxt, parent):
                break
            parent = nxt


def organized_features(points_img: np.ndarray, colors_img: np.ndarray | None = None) -> np.ndarray:
    """Channel-first float32 features (3 or 6, H, W): x, y, z (metres) then R, G, B if given.
    Non-finite points stay NaN: every comparison with them fails, so they never link."""
    h, w = points_img.shape[:2]
    out = np.empty((3 if colors_img is None else 6, h, w), dtype=np.float32)
    out[:3] = np.moveaxis(np.asarray(points_img), 2, 0)
    if colors_img is not None:
        out[3:] = np.moveaxis(np.asarray(colors_img), 2, 0)
    return out


def clusters_from_labels(labels: np.ndarray, min_cluster_size: int, max_cluster_size: int,
                         members: np.ndarray | None = None) -> list[np.ndarray]:
    """Index arrays of the labels (>= 0) whose size is within [min, max], largest first
    (ties by label). members maps positions to the returned indices (default identity)."""
    labels = np.asarray(labels)
    pos = np.flatnonzero(labels >= 0)
    lab = labels[pos]
    order = np.argsort(lab, kind="stable")
    pos, lab = pos[order], lab[order]
    # lab is sorted: its runs are the labels (np.unique would sort it again).
    starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]]) if len(lab) else np.empty(0, np.int64)
    counts = np.diff(np.r_[starts, len(lab)])
    keep = np.flatnonzero((counts >= min_cluster_size) & (counts <= max_cluster_size))
    keep = keep[np.argsort(-counts[keep], kind="stable")]
    ids = pos if members is None else np.asarray(members)[pos]
    return [ids[starts[i]:starts[i] + counts[i]] for i in keep]


def euclidean_cluster_extraction(points: np.ndarray, cluster_tolerance: float,
                                 min_cluster_size: int = 1, max_cluster_size: int = 2**31 - 1
                                 ) -> list[np.ndarray]:
    """pcl::EuclideanClusterExtraction: connected components of the graph linking points
    closer than cluster_tolerance (metres, setClusterTolerance); clusters with a size
    outside [min_cluster_size, max_cluster_size] are dropped.

    points: (N, 3) metres. Returns a list of index arrays (ascending within a cluster),
    largest cluster first. Pairs at exactly the tolerance are linked (scipy's query_pairs
    is inclusive); memory grows with the number of pairs, so for a dense full frame prefer
    the organised variant or a voxel grid first.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise InputError(f"points must have shape (N, 3), got {points.shape}")
    if len(points) == 0:
        return []
    # Copies of a point are always linked: clustering one of each gives the same clusters,
    # while m copies would give query_pairs m**2 / 2 pairs.
    keep, first = duplicates(points)
    unique = np.flatnonzero(keep)
    pairs = cKDTree(points[unique]).query_pairs(r=float(cluster_tolerance), output_type="ndarray")
    labels = components_from_pairs(len(unique), pairs[:, 0], pairs[:, 1])
    slot = np.cumsum(keep) - 1  # position of each first occurrence among the unique points
    return clusters_from_labels(labels[slot[first]], min_cluster_size, max_cluster_size)


def euclidean_cluster_extraction_organized(points_img: np.ndarray, mask: np.ndarray,
                                           cluster_tolerance: float, min_cluster_size: int = 1,
                                           max_cluster_size: int = 2**31 - 1,
                                           connectivity: int = 8) -> list[np.ndarray]:
    """Euclidean clusters of an organised scan: connected components of the masked pixels
    under 8- (or 4-) pixel adjacency, an edge kept only where the two 3-D points are at most
    cluster_tolerance metres apart (the gate keeps depth jumps apart).

    Deviation from PCL's EuclideanClusterExtraction: only image neighbours are linked, so two
    pieces close in 3-D but separated in the image by a gap of pixels stay apart (this is
    what pcl::OrganizedConnectedComponentSegmentation with a Euclidean comparator does).
    points_img: (H, W, 3) metres. mask: (H, W) bool pixels to cluster.
    Returns a list of linear pixel index arrays (row * W + col), largest first.
    """
    mask = np.asarray(mask, dtype=bool) & finite_points(points_img)
    labels, _ = grid_connected_components(mask, organized_features(points_img),
                                          [(slice(0, 3), float(cluster_tolerance) ** 2)], connectivity)
    return clusters_from_labels(labels.ravel(), min_cluster_size, max_cluster_size)
