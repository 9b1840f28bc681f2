"""The hinge stage: which vertical edge of the door carries the hinges
(recognition.hinge_side), for the recognised handle type."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ...perception.config import HandleStageConfig
from ...perception.door import Edge
from ...perception.handle import HandleExtractor
from .. import hinge_side as hs
from ..records import Observation
from .features import UPRIGHT_COS

BORDER_PX = 3  # points this close to the image's border may belong to a housing out of view


@dataclass
class Hinge:
    """side: 'left' | 'right' of the image, None when neither the door's edges nor the
    handle's shape tell; edge: the door's Edge on that side (camera optical frame), None when
    the door stage did not find it or it is clipped by the end of the data; reason: why side
    is None when the scan shows more than that no edge is in view (hinge_side.missing_hinge)."""

    side: str | None
    edge: Edge | None
    reason: str | None = None


class HingeStage:
    """run(observation, handle_type) -> Hinge. The door's edges are first corrected from its
    casing strips (hinge_side.leaf_within_casings: a leaf merged with a wall of its colour);
    a handle cluster beyond both casings of a leaf gives no side (hinge_side.handle_off_leaf).
    The hinge is the vertical edge away from the handle; for push bars (centred on the door)
    the side of the shorter end housing, the latch housing being the long one, measured along
    the bar's line in all the points proud of the door, else in the handle cluster; for
    levers without a door edge in view, when their rosette shows in colour at one end or they
    have a clear neck, the side their free end points to."""

    name = "hinge"

    def __init__(self, config: HandleStageConfig):
        # Built from the handle section: what stands proud of the door is the handle stage's rule.
        self.config = config
        self.proud = HandleExtractor(config)

    def run(self, obs: Observation, handle_type: str) -> Hinge:
        cub = obs.cuboid
        strips = hs.casing_offsets(obs.door, cub.center, obs.handle.points)
        if hs.handle_off_leaf(strips):
            return Hinge(None, None, hs.OFF_LEAF)
        found = obs.door
        # Only upright edges are the leaf's sides (as features.door_up tells them apart).
        door = hs.leaf_within_casings(hs.upright_edges(obs.door, obs.up, UPRIGHT_COS), cub.center, strips)
        if door is not obs.door:
            obs = replace(obs, door=door)
        side = None
        if handle_type == "push_bar":
            if obs.cloud is not None:
                side = hs.push_bar_hinge(door, obs.up, cub, obs.handle.points, *self.proud_near(obs))
            if side is None:
                side = hs.push_bar_hinge_in_cluster(cub, obs.handle.points)
        elif handle_type == "lever":
            # A lever stands at the latch as a knob does (a 6-10 cm backset), so the door's
            # edges, when in view, tell its hinge; its own cues (a rosette's colour at one end
            # of the grip, the neck) read the handle's shape, and on a knob's rosette or a pull
            # handle's post taken for a lever they point either way. They decide only when no
            # edge is in view.
            side = hs.side_from_edges(door, cub.center)
            if side is None and obs.mount_ends is not None:
                side = hs.lever_hinge_from_mounting(cub, obs.mount_ends[1])
            if side is None:
                side = hs.lever_hinge(cub, obs.handle.points, obs.handle.heights)
        if side is None:
            side = hs.side_from_edges(door, cub.center)
        edge = {"left": door.left, "right": door.right}.get(side)
        # A clipped edge is where the data ends, not the door's: it gives no hinge axis.
        seen = any(e is not None and not e.clipped for e in (found.left, found.right))
        return Hinge(side, None if edge is None or edge.clipped else edge,
                     hs.NO_LEAF_EDGE if side is None and seen else None)

    def proud_near(self, obs: Observation) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """The points of obs.cloud within BAND_REACH of the handle cluster's box (camera x, y)
        that stand proud of the door by the handle stage's rule (above the sensor's noise
        floor, at most max_height, inside the door's edges): (M, 3) points, (M,) heights and
        (M,) bool on the image border (None for an unorganised cloud)."""
        c, cloud, door = self.proud, obs.cloud, obs.door
        hp = obs.handle.points
        lo, hi = hp.min(axis=0) - hs.BAND_REACH, hp.max(axis=0) + hs.BAND_REACH
        p = cloud.points
        # x first, then y on the few points left: the same box, a fraction of the passes.
        x = p[:, 0]
        idx = np.flatnonzero((x > lo[0]) & (x < hi[0]))
        y = p[idx, 1]
        idx = idx[(y > lo[1]) & (y < hi[1])]
        q = p[idx].astype(np.float64, copy=False)
        h = door.heights(q)
        keep = (h >= c.min_height) & (h <= c.max_height)
        # Door.inside's two tests apart, the cheap one first: the box holds the wall and
        # casings beside the leaf, which the edges drop before the outline's polygon test.
        keep[keep] = door.between_edges(q[keep], c.edge_margin)
        keep[keep] = h[keep] >= c.noise_floor(q[keep, 2], obs.noise)
        keep[keep] = door.within_outline(q[keep])
        idx, q, h = idx[keep], q[keep], h[keep]
        border = None
        if cloud.is_organized:
            rows, cols = np.divmod(cloud.pixels[idx], cloud.image_shape[1])
            hh, ww = cloud.image_shape
            border = ((rows < BORDER_PX) | (cols < BORDER_PX) | (rows > hh - 1 - BORDER_PX)
                      | (cols > ww - 1 - BORDER_PX))
        return q, h, border

