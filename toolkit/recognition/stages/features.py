"""The features stage: the handle's frame (cuboid), its VFH and the combined features
(FEATURE_SCHEMA), with the mounting cues at the handle's two ends (recognition.relief)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...cloud import PointCloud
from ...geometry.vectors import unit
from ...perception.cuboid import Cuboid
from ...perception.door import Door
from ...perception.handle import HandleCluster
from ...perception.vfh import vfh_with_size
from .. import relief
from ..config import FeaturesConfig
from ..feature_schema import combined_features
from ..parameters import handle_frame

IMAGE_MARGIN_PX = 3  # pixels past the relief regions' reach the image window also takes
# Two lines run along one another when within 45 deg: nearer the other's perpendicular, they cannot
# both be upright sides of one leaf (its edges and casings are parallel).
UPRIGHT_COS = 0.7071


@dataclass
class Features:
    """What the recogniser reads (camera optical frame, metres). up: (3,) unit world up;
    cuboid: the handle frame (axis 1 toward image-right or up); descriptor: (308,) float32
    VFH of the handle (of at most max_vfh_points of its points); vector: (FEATURE_SCHEMA.width,)
    float32 combined features; mount_ends: (2, 2) mount_ends of the cuboid."""

    up: np.ndarray
    cuboid: Cuboid
    descriptor: np.ndarray
    vector: np.ndarray
    mount_ends: np.ndarray


def door_up(door: Door) -> np.ndarray:
    """World up seen by the camera (3,): the mean of the two edges' directions when found (the
    edges not clipped when there are some), else the image's up (-y) made parallel to the door
    plane. Two edges more than 45 deg apart (UPRIGHT_COS) cannot both be the leaf's upright
    sides: one is a run along something else (the leaf's top or bottom, a shadow's edge), and
    averaged with the other it would tilt up by half their angle, turning an upright pull bar
    into a push bar. Only the one more of the casings' sides run along is kept (on a tie, the
    one nearer the image's up, the fallback's own guess)."""
    n = door.normal
    image_up = unit(np.array([0.0, -1.0, 0.0]) - (-n[1]) * n)
    edges = [e for e in (door.left, door.right) if e is not None]
    if len(edges) == 2 and abs(float(edges[0].direction @ edges[1].direction)) < UPRIGHT_COS:
        sides = [side.direction for casing in door.casings for side in casing]

        def support(e) -> tuple[int, float]:
            along = sum(abs(float(e.direction @ d)) >= UPRIGHT_COS for d in sides)
            return along, abs(float(e.direction @ image_up))
        edges = [max(edges, key=support)]
    dirs = [e.direction for e in edges if not e.clipped] or [e.direction for e in edges]
    if dirs:
        return unit(np.sum(dirs, axis=0))
    return image_up


def rows_in(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(len(a),) bool: the row of a (N, 3) is one of the rows of b (M, 3), exactly."""
    def rows(x):
        x = np.ascontiguousarray(x, dtype=np.float64)
        return x.view(np.dtype((np.void, x.dtype.itemsize * x.shape[1]))).ravel()
    return np.isin(rows(a), rows(b))


def edges_hold(door: Door, handle: HandleCluster, edge_margin: float) -> bool:
    """Whether the handle cluster's centre lies edge_margin (m) inside the door's edges.
    The handle stage keeps a cluster whose centre lies outside them when nothing inside
    passes (perception.handle: the edges can be wrong); the edges are then misplaced across
    the leaf, and cutting the handle's surroundings at them would leave its ends without
    points (NaN shares, read as a bare door: a lever's free end)."""
    return bool(door.between_edges(handle.points.mean(axis=0, keepdims=True), edge_margin)[0])


def mount_ends(cloud: PointCloud, door: Door, handle: HandleCluster, cub: Cuboid, edge_margin: float,
               images=None) -> np.ndarray:
    """(2, 2): relief.raised_shares (row 0) and relief.colour_shares (row 1) at the -axis-1
    and +axis-1 ends of the cuboid, of the points around the handle cluster (the cluster's
    box grown by the relief regions' reach, edge_margin (m) inside the door's edges (inside
    the outline alone when the edges do not hold the handle: edges_hold), the cluster left
    out); NaN where an end has too few points, and the colour row for a cloud
    without colours. For an organised cloud (images: PointCloud.organized_images) the box is
    a window of the image."""
    reach = relief.END_OUTSIDE + relief.HALF_WIDTH
    rgb = None
    if images is not None and handle.pixels is not None:
        h, w = images[1].shape
        rows, cols = np.divmod(handle.pixels, w)
        # Pixels per metre at the handle, from its own extent in both.
        hp = handle.points
        scale = max((np.ptp(cols) + 1) / max(np.ptp(hp[:, 0]), 1e-3), (np.ptp(rows) + 1) / max(np.ptp(hp[:, 1]), 1e-3))
        pad = int(np.ceil(reach * scale)) + IMAGE_MARGIN_PX
        r0, r1 = max(rows.min() - pad, 0), min(rows.max() + pad + 1, h)
        c0, c1 = max(cols.min() - pad, 0), min(cols.max() + pad + 1, w)
        ok = images[1][r0:r1, c0:c1].copy()
        ok[rows - r0, cols - c0] = False
        q = images[0][r0:r1, c0:c1][ok].astype(np.float64)
        if images[2] is not None:
            rgb = images[2][r0:r1, c0:c1][ok]
    else:
        lo, hi = handle.points.min(axis=0) - reach, handle.points.max(axis=0) + reach
        p = cloud.points
        idx = np.flatnonzero((p[:, 0] > lo[0]) & (p[:, 0] < hi[0]) & (p[:, 1] > lo[1]) & (p[:, 1] < hi[1]))
        idx = idx[~rows_in(p[idx], handle.points)]
        q = p[idx].astype(np.float64)
        if cloud.colors is not None:
            rgb = cloud.colors[idx]
    inside = door.inside(q, edge_margin) if edges_hold(door, handle, edge_margin) else door.within_outline(q)
    q = q[inside]
    local, heights, length = cub.to_local(q), door.heights(q), float(cub.extents[0])
    colour = np.full(2, np.nan) if rgb is None else relief.colour_shares(local, heights, rgb[inside], length)
    return np.vstack([relief.raised_shares(local, heights, length), colour])


class FeatureStage:
    """run(cloud, door, handle, images) -> Features. cloud: the scan in the depth range;
    images: its organized_images() or None."""

    name = "features"

    def __init__(self, config: FeaturesConfig):
        self.config = config

    def run(self, cloud: PointCloud, door: Door, handle: HandleCluster, images=None) -> Features:
        c = self.config
        up = door_up(door)
        cub = handle_frame(handle.points, door.normal, up, None, c.cuboid, c.front_percentile)
        pts, nrm = vfh_points(handle, c.max_vfh_points)
        desc, size = vfh_with_size(pts, nrm)
        ends = mount_ends(cloud, door, handle, cub, c.edge_margin, images)
        vector = combined_features(desc, size, cub.extents, handle.heights, abs(cub.rotation[:, 0] @ up),
                                   np.concatenate([relief.sorted_ends(ends[0]), relief.sorted_ends(ends[1])]))
        return Features(up, cub, desc, vector, ends)


def vfh_points(handle: HandleCluster, max_points: int) -> tuple[np.ndarray, np.ndarray]:
    """The handle's points and normals (N, 3) the VFH is computed on: at most max_points of
    them, evenly spaced in cluster order."""
    pts, nrm = handle.points, handle.normals
    if len(pts) > max_points:
        sel = np.linspace(0, len(pts) - 1, max_points).astype(np.int64)
        pts, nrm = pts[sel], nrm[sel]
    return pts, nrm
