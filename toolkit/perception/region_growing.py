"""Colour-based region growing with pcl::RegionGrowingRGB semantics (PCL 1.13), plus a fast
organised-image variant.

Colours are (N, 3) uint8 RGB; colour distances are Euclidean in 0-255 RGB. Points are (N, 3)
metres in any frame (usually the camera optical frame). The three steps, as in PCL:
1. Growing. Every point has its k nearest neighbours (the point itself included, as PCL's
   nearestKSearch returns it). Seeds are taken in index order; a neighbour of a frontier
   point joins when it is unlabelled and its colour distance to the frontier point is
   <= point_color_threshold. No spatial radius is applied here.
2. Merging. Each segment's neighbouring segments are the (at most region_neighbor_number)
   nearest other segments, the distance between two segments being the smallest distance
   of a point to one of its region_neighbor_number nearest neighbours lying in the other
   segment. In segment order, an unlabelled neighbour at distance <= distance_threshold
   whose mean colour (integer-truncated, as PCL) differs by < region_color_threshold takes
   the current segment's region.
3. Absorption. In region order, a region with fewer than min_cluster_size points is moved
   whole into the region of its nearest neighbouring segment (any distance, no colour
   test). Finally regions outside [min_cluster_size, max_cluster_size] are dropped and the
   region list is compacted the way PCL's assembleRegions does.
Growing is computed without a queue: a point ends in the segment of the smallest index from
which it can be reached along accepted neighbour links (that is what index-ordered
breadth-first growing yields), found with strongly connected components.
"""
from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import InputError
from ..geometry.vectors import finite_points
from .clustering import _HALF_4, _HALF_8, grid_connected_components, organized_features

# Regions left under the smallest cluster size after merging, beyond which colours are taken
# not to segment an organised scan: a door scene's colour grid leaves a few thousand (at most
# ~3 900 seen on the standard set's grids of 160 x 120 cells); noise-only colours leave one per
# cell or two.
MAX_SMALL_REGIONS = 8192


def _min_ancestor(n: int, src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """(n,) smallest node index from which each node is reachable in the directed graph."""
    graph = coo_matrix((np.ones(len(src), dtype=np.int8), (src, dst)), shape=(n, n)).tocsr()
    ncomp, comp = connected_components(graph, directed=True, connection="strong")
    cmin = np.full(ncomp, n, dtype=np.int64)
    np.minimum.at(cmin, comp, np.arange(n))
    cs, cd = comp[src], comp[dst]
    cross = cs != cd
    cs, cd = cs[cross], cd[cross]
    # Propagate minima along the condensation DAG; the number of passes is its depth,
    # small in practice because accepted neighbour links are nearly symmetric.
    while len(cs):
        new = cmin.copy()
        np.minimum.at(new, cd, cmin[cs])
        if np.array_equal(new, cmin):
            break
        cmin = new
    return cmin[comp]


def _segment_sums(seg: np.ndarray, n_seg: int, colors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(sizes (S,), colour sums (S, 3)) of the segments seg (N,) in 0..S-1, -1 = none."""
    shifted = seg + 1  # -1 (no segment) goes to bin 0, dropped below
    sizes = np.bincount(shifted, minlength=n_seg + 1)[1:]
    sums = np.column_stack([np.bincount(shifted, weights=colors[:, i], minlength=n_seg + 1)[1:]
                            for i in range(3)])
    return sizes, sums


def _lexsort2(minor: np.ndarray, major: np.ndarray) -> np.ndarray:
    """np.lexsort((minor, major)) (stable: ties keep their order) as two stable argsorts,
    the second on integers, several times faster than lexsort on these arrays."""
    order = np.argsort(minor, kind="stable")
    return order[np.argsort(major[order], kind="stable")]


def _segment_neighbors(n_seg: int, src: np.ndarray, dst: np.ndarray, dist: np.ndarray,
                       max_neighbors: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """From point-pair candidates (segment of a, segment of b, |a - b|), each segment's
    nearest neighbouring segments: arrays (src, dst, distance), at most max_neighbors per src."""
    other = src != dst
    src, dst, dist = src[other], dst[other], dist[other]
    if len(src) == 0:
        return src, dst, dist.astype(np.float64)
    # One integer key per (src, dst): the same order as sorting by src then dst, one sort key fewer.
    pair = src.astype(np.int64) * n_seg + dst
    order = np.argsort(pair)
    starts = np.flatnonzero(np.r_[True, pair[order[1:]] != pair[order[:-1]]])
    # min distance per (src, dst), NaN only when all are (as a sort puts NaN last)
    dist = np.fmin.reduceat(dist[order], starts)
    src, dst = src[order[starts]], dst[order[starts]]
    order = _lexsort2(dist, src)
    src, dst, dist = src[order], dst[order], dist[order]
    start = np.r_[0, np.flatnonzero(src[1:] != src[:-1]) + 1]
    rank = np.arange(len(src)) - np.repeat(start, np.diff(np.r_[start, len(src)]))
    keep = rank < max_neighbors
    return src[keep], dst[keep], dist[keep].astype(np.float64)


def _merge(n_seg, seg_colors, nb_src, nb_dst, nb_dist, distance_threshold, region_color_threshold):
    """Step 2: region label (n_seg,) of each segment, regions numbered in segment order."""
    diff = seg_colors[nb_src] - seg_colors[nb_dst]
    ok = ((nb_dist <= distance_threshold) & (nb_src < nb_dst)
          & ((diff * diff).sum(axis=1) < region_color_threshold ** 2))
    # A later segment j takes the region of the first earlier segment that accepts it.
    parent = np.arange(n_seg)
    np.minimum.at(parent, nb_dst[ok], nb_src[ok])
    while True:
        nxt = parent[parent]
        if np.array_equal(nxt, parent):
            break
        parent = nxt
    roots, region = np.unique(parent, return_inverse=True)
    return region, len(roots)


class _Absorption:
    """The regions of step 3 as they absorb each other. owner[g]: the live region that now holds
    step-2 region g; members[r]: the step-2 regions a live region r holds, in PCL's candidate-list
    order (itself first, then those it absorbed, each followed by its own absorbed ones, in the
    order of absorption), so that a set's candidate list is its members' own lists concatenated in
    that order. Each region's own entries are sorted by (distance, position) once, with numpy, and
    each keeps a pointer to its first entry not inside the set that holds it: entries only ever
    fall inside (regions only merge), so the pointers only move forward and a nearest search
    looks at one entry per member. Plain Python lists: the loop is sequential by definition and
    its steps are too small for numpy."""

    def __init__(self, region, n_reg, nb_src, nb_dst, nb_dist):
        own = region[nb_src]
        seg_region = region[nb_dst]
        # lexsort is stable: within a region, equal distances keep PCL's order (the entries'
        # order from _segment_neighbors, in which the candidate lists are scanned).
        order = _lexsort2(nb_dist, own)
        own, seg_region = own[order], seg_region[order]
        self.reg = seg_region.tolist()
        self.dist = nb_dist[order].tolist()
        self.stop = np.searchsorted(own, np.arange(1, n_reg + 1)).tolist()
        # The first entry of each region's own list outside the region itself.
        start = np.searchsorted(own, np.arange(n_reg))
        outside = np.flatnonzero(seg_region != own)
        at = np.searchsorted(outside, start)
        ends = np.append(outside, len(own))  # no entry outside: the pointer past the end
        self.ptr = ends[at].tolist()
        self.owner = list(range(n_reg))
        self.members: dict[int, list] = {}

    def nearest(self, r: int) -> int | None:
        """The live region holding r's nearest candidate segment outside r (the first such in
        PCL's order among equally near ones), or None."""
        owner, ptr, stop, reg, dist = self.owner, self.ptr, self.stop, self.reg, self.dist
        best, best_d = -1, 0.0
        for m in self.members.get(r, (r,)):
            p, end = ptr[m], stop[m]
            while p < end and owner[reg[p]] == r:
                p += 1
            ptr[m] = p
            if p < end and (best < 0 or dist[p] < best_d):
                best, best_d = p, dist[p]
        return None if best < 0 else owner[reg[best]]

    def absorb(self, r: int, target: int) -> None:
        """Region r moves whole into the live region target."""
        moved = self.members.pop(r, [r])
        owner = self.owner
        for g in moved:
            owner[g] = target
        self.members.setdefault(target, [target]).extend(moved)

    def current(self, region) -> np.ndarray:
        """(S,) live region id of every segment, from its step-2 region (S,)."""
        return np.asarray(self.owner, dtype=np.int64)[region]


def _absorb_and_assemble(region, n_reg, seg_sizes, nb_src, nb_dst, nb_dist,
                         min_cluster_size, max_cluster_size):
    """Step 3 and PCL's final compaction: final cluster id (n_seg,) of each segment, -1 = dropped.
    One pass over the small regions in order (sequential by definition, see _Absorption)."""
    reg_sizes = np.bincount(region, weights=seg_sizes, minlength=n_reg).astype(np.int64)
    small = np.flatnonzero(reg_sizes < min_cluster_size)
    if len(small):
        state = _Absorption(region, n_reg, nb_src, nb_dst, nb_dist)
        sizes = reg_sizes.tolist()
        _absorb_small(state, small.tolist(), sizes, min_cluster_size)
        reg_sizes = np.asarray(sizes, dtype=np.int64)
        region = state.current(region)
    return _assemble(reg_sizes, min_cluster_size, max_cluster_size)[region]


def _absorb_small(state: _Absorption, small: list, sizes: list, min_cluster_size: int) -> None:
    """Step 3's pass over the small regions in order: each still under min_cluster_size moves
    into the region of its nearest candidate (state.nearest, then state.absorb, sizes (R,)
    updated in place). The two methods' steps written out in one loop: most regions are a
    single segment that never absorbed another, and the calls would cost more than the steps."""
    owner, ptr, stop, reg, members = state.owner, state.ptr, state.stop, state.reg, state.members
    for r in small:
        if sizes[r] >= min_cluster_size:
            continue
        own = members.get(r)
        if own is None:  # r holds itself alone: its own list, up to the first entry outside
            p, end = ptr[r], stop[r]
            while p < end and owner[reg[p]] == r:
                p += 1
            ptr[r] = p
            if p == end:
                continue
            target = owner[reg[p]]
            owner[r] = target
            held = members.get(target)
            if held is None:
                members[target] = [target, r]
            else:
                held.append(r)
        else:
            target = state.nearest(r)
            if target is None:
                continue
            state.absorb(r, target)
        sizes[target] += sizes[r]
        sizes[r] = 0


def _assemble(reg_sizes, min_cluster_size, max_cluster_size) -> np.ndarray:
    """PCL's assembleRegions then extract(): (n_reg,) final cluster id of each region (-1 =
    dropped) from the regions' sizes after absorption (0 for the absorbed ones)."""
    n_reg = len(reg_sizes)
    # Empty regions are swapped with the last non-empty ones (the k-th empty slot from the front
    # with the k-th non-empty one from the back), then trailing empties are erased; extract()
    # then drops clusters outside the size limits.
    filled = reg_sizes > 0
    k = int(np.count_nonzero(filled))
    slots = np.arange(n_reg)
    holes = np.flatnonzero(~filled[:k])
    slots[holes] = (np.flatnonzero(filled[k:]) + k)[::-1]
    kept = slots[:k][(reg_sizes[slots[:k]] >= min_cluster_size) & (reg_sizes[slots[:k]] <= max_cluster_size)]
    final = np.full(n_reg, -1, dtype=np.int64)
    final[kept] = np.arange(len(kept))
    return final


def _merge_absorb(seg_sizes, seg_color_sums, pair_src, pair_dst, pair_dist, distance_threshold,
                  region_color_threshold, min_cluster_size, max_cluster_size, region_neighbor_number,
                  max_small_regions=None):
    """Steps 2 and 3 from segment sizes (S,), colour sums (S, 3) and candidate point pairs given
    by their segments (src, dst) and distance (each direction listed that should count).
    Returns the final cluster id (S,) of every segment, -1 = dropped (every segment when more
    than max_small_regions regions are left below min_cluster_size after merging)."""
    n_seg = len(seg_sizes)
    nb_src, nb_dst, nb_dist = _segment_neighbors(n_seg, pair_src, pair_dst, pair_dist,
                                                 region_neighbor_number)
    # PCL: unsigned sums, float division, truncation to unsigned int.
    seg_colors = np.floor(np.asarray(seg_color_sums, dtype=np.float32)
                          / np.asarray(seg_sizes, dtype=np.float32)[:, None]).astype(np.int64)
    region, n_reg = _merge(n_seg, seg_colors, nb_src, nb_dst, nb_dist,
                           distance_threshold, region_color_threshold)
    if max_small_regions is not None:
        reg_sizes = np.bincount(region, weights=seg_sizes, minlength=n_reg)
        if np.count_nonzero(reg_sizes < min_cluster_size) > max_small_regions:
            return np.full(n_seg, -1, dtype=np.int64)
    return _absorb_and_assemble(region, n_reg, seg_sizes, nb_src, nb_dst, nb_dist,
                                min_cluster_size, max_cluster_size)


def _color_sq_dist(colors: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    diff = colors[a].astype(np.int32) - colors[b].astype(np.int32)
    return np.einsum("ij,ij->i", diff, diff)


def region_growing_rgb(points: np.ndarray, colors: np.ndarray, distance_threshold: float,
                       point_color_threshold: float, region_color_threshold: float,
                       min_cluster_size: int, k: int = 30, neighbors: np.ndarray | None = None,
                       max_cluster_size: int = 2**31 - 1, region_neighbor_number: int = 100
                       ) -> np.ndarray:
    """pcl::RegionGrowingRGB (see the module docstring for the three steps).

    points: (N, 3) metres. colors: (N, 3) uint8 RGB.
    distance_threshold: metres (setDistanceThreshold). point_color_threshold,
    region_color_threshold: RGB units (setPointColorThreshold, setRegionColorThreshold).
    min_cluster_size, max_cluster_size: points (setMinClusterSize, setMaxClusterSize).
    k: neighbours examined per frontier point in growing (setNumberOfNeighbours, PCL 30).
    region_neighbor_number: neighbours per point and neighbouring segments per segment used
        in merging and absorption (setNumberOfRegionNeighbours, PCL 100).
    neighbors: optional precomputed (N, K) nearest-neighbour indices sorted by distance,
        the point itself first, K >= k; the first k feed growing, all K feed merging.
    Returns labels (N,) int64: cluster id in PCL's output order, -1 for points of dropped
    clusters. Memory is O(N * region_neighbor_number); for full organised frames use
    region_growing_rgb_organized.
    """
    points = np.asarray(points, dtype=np.float64)
    colors = np.asarray(colors)
    n = len(points)
    if points.ndim != 2 or points.shape[1] != 3 or colors.shape != points.shape:
        raise InputError("region_growing_rgb needs points (N, 3) and colors (N, 3)")
    if n == 0:
        return np.empty(0, dtype=np.int64)
    if neighbors is None:
        kk = min(max(k, region_neighbor_number), n)
        _, neighbors = cKDTree(points).query(points, k=kk, workers=-1)
        neighbors = neighbors.reshape(n, kk)
    neighbors = np.asarray(neighbors, dtype=np.int64)
    rows = np.repeat(np.arange(n), neighbors.shape[1]).reshape(neighbors.shape)

    # Step 1: directed links frontier -> neighbour accepted by the colour test.
    src, dst = rows[:, :k].ravel(), neighbors[:, :k].ravel()
    ok = (src != dst) & (_color_sq_dist(colors, src, dst) <= point_color_threshold ** 2)
    _, seg = np.unique(_min_ancestor(n, src[ok], dst[ok]), return_inverse=True)

    # Steps 2-3 from the region_neighbor_number nearest neighbours of every point.
    a, b = rows[:, :region_neighbor_number].ravel(), neighbors[:, :region_neighbor_number].ravel()
    dist = np.linalg.norm(points[a] - points[b], axis=1)
    n_seg = int(seg.max()) + 1
    sizes, sums = _segment_sums(seg, n_seg, colors)
    final = _merge_absorb(sizes, sums, seg[a], seg[b], dist, distance_threshold,
                          region_color_threshold, min_cluster_size, max_cluster_size,
                          region_neighbor_number)
    return final[seg]


def region_growing_rgb_organized(colors_img: np.ndarray, valid: np.ndarray, points_img: np.ndarray,
                                 distance_threshold: float, point_color_threshold: float,
                                 region_color_threshold: float, min_cluster_size: int,
                                 max_cluster_size: int = 2**31 - 1,
                                 neighbor_distance_gate: float | None = None,
                                 connectivity: int = 8, region_neighbor_number: int = 100,
                                 max_small_regions: int | None = MAX_SMALL_REGIONS) -> np.ndarray:
    """RegionGrowingRGB on an organised scan, using image adjacency instead of a k-d tree.

    colors_img: (H, W, 3) uint8 RGB. valid: (H, W) bool pixels with a return.
    points_img: (H, W, 3) metres, camera optical frame. Thresholds as in region_growing_rgb.
    neighbor_distance_gate: metres; two adjacent pixels are linked only if their 3-D points
        are at most this far apart (default: distance_threshold).
    Deviations from PCL, all on purpose:
    - growing links a pixel to its 8 (or 4) image neighbours instead of its k = 30 nearest
      3-D neighbours, and only when their points are within neighbor_distance_gate:
      without a spatial gate, adjacent pixels on either side of a depth jump (a handle in
      front of a door) would join on colour alone;
    - the links are symmetric, so growing is plain connected components (same result as
      PCL's index-ordered growing on a symmetric neighbourhood; seeds in row-major order),
      computed by row runs of the links (see clustering.grid_connected_components);
    - the colour and gate tests are evaluated in float32;
    - segment-to-segment distances (merging, absorption) come from adjacent pixel pairs,
      not from 100 nearest neighbours, so segments touch only through the image;
    - when more than max_small_regions regions are left under min_cluster_size after merging,
      the colours do not segment the scan (noise, or texture finer than the colour threshold):
      every pixel is returned as dropped, and the caller takes a path that does not rely on
      colour. This bounds the cost of absorption, the one sequential step (None: no bound).
    Returns labels (H, W) int64: cluster id, -1 for invalid pixels and dropped clusters.
    """
    colors_img = np.asarray(colors_img)
    # Its own dtype: the tests run on organized_features' float32 copy, not a float64 one.
    points_img = np.asarray(points_img)
    valid = np.asarray(valid, dtype=bool)
    h, w = valid.shape
    if colors_img.shape != (h, w, 3) or points_img.shape != (h, w, 3):
        raise InputError("region_growing_rgb_organized needs colors_img, points_img (H, W, 3), valid (H, W)")
    valid = valid & finite_points(points_img)
    gate = distance_threshold if neighbor_distance_gate is None else neighbor_distance_gate
    features = organized_features(points_img, colors_img)
    seg_img, n_seg = grid_connected_components(
        valid, features, [(slice(3, 6), float(point_color_threshold) ** 2), (slice(0, 3), float(gate) ** 2)],
        connectivity)
    if n_seg == 0:
        return seg_img
    # Point pairs between different segments, both directions, for merging and absorption.
    src, dst, dist = [], [], []
    xyz = features[:3].reshape(3, -1)
    for dr, dc in (_HALF_8 if connectivity == 8 else _HALF_4):
        c0, c1 = max(0, -dc), min(w, w - dc)
        la, lb = seg_img[:h - dr, c0:c1], seg_img[dr:, c0 + dc:c1 + dc]
        # valid is where seg_img >= 0: its bytes are cheaper to combine than the labels.
        r, c = np.nonzero(valid[:h - dr, c0:c1] & valid[dr:, c0 + dc:c1 + dc] & (la != lb))
        at = r * w + c + c0
        d = np.take(xyz, at, axis=1) - np.take(xyz, at + dr * w + dc, axis=1)
        d = np.sqrt((d * d).sum(axis=0)).astype(np.float64)
        src += [la[r, c], lb[r, c]]
        dst += [lb[r, c], la[r, c]]
        dist += [d, d]
    flat = seg_img.ravel()
    sizes, sums = _segment_sums(flat, n_seg, colors_img.reshape(-1, 3))
    final = _merge_absorb(sizes, sums, np.concatenate(src), np.concatenate(dst), np.concatenate(dist),
                          distance_threshold, region_color_threshold, min_cluster_size,
                          max_cluster_size, region_neighbor_number, max_small_regions)
    # One gather: the label -1 of invalid pixels picks the -1 appended at the end.
    return np.append(final, -1).astype(np.int64)[seg_img]
