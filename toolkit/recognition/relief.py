"""Low relief at a handle's two ends: what it is mounted on.

A lever turns on a spindle in a rosette or back plate (6-12 mm proud) at one end of its grip,
its free end over the bare door; a pull bar stands on two posts, on a thin plate (2-5 mm) or
on the door itself; a knob sits in a rosette all round. From the front the posts and the neck
hide behind the grip, but the mounting around them shows: below the handle stage's height
floor (1-2 cm, the sensor's noise at range), yet as a raised share of the door's points.

The mounting also shows in colour, where the depth noise hides its few millimetres: a
metal rosette or plate on a painted or wooden leaf (end_colour).

Points are given in the handle's cuboid frame (axis 1 along its length, axis 2 across it in
the door plane, axis 3 the door normal), metres, with their heights above the door plane.
"""
from __future__ import annotations

import numpy as np

from ..priors import prior

END_OUTSIDE = 0.02  # m beyond each end of the cuboid along axis 1
END_INSIDE = prior("rose.end_inside")  # m inside each end (toolkit/priors.py)
HALF_WIDTH = prior("rose.half_width")  # m either side of axis 1 (toolkit/priors.py)
RAISED = 0.004  # m: a point this far proud counts as on a mounting
MAX_HEIGHT = 0.03  # m: higher is the handle itself, not its mounting
MIN_POINTS = 10
COLOUR_DISTANCE = 30.0  # RGB (0-255) distance from the door's own colour that marks a mounting
REFERENCE_GAP = 0.01  # m beyond HALF_WIDTH where the door's own colour is sampled


def _end_masks(local: np.ndarray, heights: np.ndarray, length: float) -> list[np.ndarray]:
    """Masks of the points in the regions of the -axis-1 end and the +axis-1 end."""
    t, s = local[:, 0], local[:, 1]
    low = np.abs(heights) < MAX_HEIGHT  # below: seen through a gap, behind the door
    near = low & (np.abs(s) < HALF_WIDTH)
    masks = []
    for sign in (-1.0, 1.0):
        d = sign * (t - sign * 0.5 * length)  # distance beyond this end, negative inside
        masks.append(near & (d > -END_INSIDE) & (d < END_OUTSIDE))
    return masks


def _shares(flag: np.ndarray, masks: list[np.ndarray]) -> np.ndarray:
    out = np.full(len(masks), np.nan)
    for i, m in enumerate(masks):
        n = np.count_nonzero(m)
        if n >= MIN_POINTS:
            out[i] = np.count_nonzero(flag[m]) / n
    return out


def raised_shares(local: np.ndarray, heights: np.ndarray, length: float) -> np.ndarray:
    """(2,) shares of raised door points at the -axis-1 and the +axis-1 end.

    local: (M, 3) points around the handle (not the handle cluster), in the cuboid frame
    centred on the cuboid; heights: (M,) metres above the door; length: the cuboid's extent
    along axis 1 (m). NaN for an end with fewer than MIN_POINTS points (out of view, off
    the door)."""
    return _shares(heights > RAISED, _end_masks(local, heights, length))


def colour_shares(local: np.ndarray, heights: np.ndarray, colors: np.ndarray, length: float) -> np.ndarray:
    """(2,) shares of points whose colour is not the door's, at the -axis-1 and the +axis-1
    end (NaN as in raised_shares). colors: (M, 3) RGB 0-255 of the points. The door's
    colour is the median of the low points beyond HALF_WIDTH + REFERENCE_GAP across the
    handle; without MIN_POINTS of them both shares are NaN."""
    colors = np.asarray(colors)
    ref = (np.abs(heights) < MAX_HEIGHT) & (np.abs(local[:, 1]) > HALF_WIDTH + REFERENCE_GAP)
    if np.count_nonzero(ref) < MIN_POINTS:
        return np.full(2, np.nan)
    door = np.median(colors[ref].astype(np.float64), axis=0)
    masks = _end_masks(local, heights, length)
    # The colour distance only where an end's share reads it: the ends are a few percent of
    # the points around the handle.
    at = masks[0] | masks[1]
    off = np.zeros(len(colors), dtype=bool)
    off[at] = np.linalg.norm(colors[at].astype(np.float64) - door, axis=1) > COLOUR_DISTANCE
    return _shares(off, masks)


def sorted_ends(shares: np.ndarray) -> np.ndarray:
    """(2,) the larger and the smaller of two ends' shares, NaN as 0: a value that does not
    depend on which way axis 1 points."""
    v = np.nan_to_num(np.asarray(shares, dtype=np.float64), nan=0.0)
    return np.array([v.max(), v.min()])


def end_relief(local: np.ndarray, heights: np.ndarray, length: float) -> np.ndarray:
    """(2,) the larger and the smaller of the two ends' shares of raised door points
    (raised_shares, sorted_ends)."""
    return sorted_ends(raised_shares(local, heights, length))


def end_colour(local: np.ndarray, heights: np.ndarray, colors: np.ndarray, length: float) -> np.ndarray:
    """(2,) the larger and the smaller of the two ends' shares of points off the door's
    colour (colour_shares, sorted_ends)."""
    return sorted_ends(colour_shares(local, heights, colors, length))
