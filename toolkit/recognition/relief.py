"""Low relief at a handle's two ends: what it is mounted on.

A lever turns on a spindle in a rosette or back plate (6-12 mm proud) at one end of its grip,
its free end over the bare door; a pull bar stands on two posts, on a thin plate (2-5 mm) or
on the door itself; a knob sits in a rosette all round. From the front the posts and the neck
hide behind the grip, but the mounting around them shows: below the handle stage's height
floor (1-2 cm, the sensor's noise at range), yet as a raised share of the door's points.

Points are given in the handle's cuboid frame (axis 1 along its length, axis 2 across it in
the door plane, axis 3 the door normal), metres, with their heights above the door plane.
"""
from __future__ import annotations

import numpy as np

END_OUTSIDE = 0.02  # m beyond each end of the cuboid along axis 1
END_INSIDE = 0.03  # m inside each end: a rosette is centred on the spindle, under the grip
HALF_WIDTH = 0.025  # m either side of axis 1: rosettes are 2.5-3.2 cm in radius
RAISED = 0.004  # m: a point this far proud counts as on a mounting
MAX_HEIGHT = 0.03  # m: higher is the handle itself, not its mounting
MIN_POINTS = 10


def end_relief(local: np.ndarray, heights: np.ndarray, length: float) -> np.ndarray:
    """(2,) the larger and the smaller of the two ends' shares of raised door points.

    local: (M, 3) points around the handle (not the handle cluster), in the cuboid frame
    centred on the cuboid; heights: (M,) metres above the door; length: the cuboid's extent
    along axis 1 (m). An end with fewer than MIN_POINTS points (out of view, off the door)
    has share 0. Sorted, so that the value does not depend on which way axis 1 points."""
    t, s = local[:, 0], local[:, 1]
    low = np.abs(heights) < MAX_HEIGHT  # below: seen through a gap, behind the door
    near = low & (np.abs(s) < HALF_WIDTH)
    shares = []
    for sign in (-1.0, 1.0):
        d = sign * (t - sign * 0.5 * length)  # distance beyond this end, negative inside
        m = near & (d > -END_INSIDE) & (d < END_OUTSIDE)
        n = np.count_nonzero(m)
        shares.append(np.count_nonzero(heights[m] > RAISED) / n if n >= MIN_POINTS else 0.0)
    return np.array([max(shares), min(shares)])
