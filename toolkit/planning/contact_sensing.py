"""What the hand's own sensors tell about the handle and the door: a lever's angle from
where the pads touch it, slip from the touch moving over the pads, whether the door gave to
a test pull (and how far the handle went with the hand in it), the moment of the touch
about the spindle.

Pure functions on arrays. Frame: the world (z up) unless a name says hand frame; points
metres, angles radians, forces newtons, moments newton-metres.
"""
from __future__ import annotations

import math

import numpy as np

from toolkit.geometry.vectors import unit




def lever_angle_from_contacts(p_finger_1, p_finger_2, axis_point, axis, grasp_point,
                              up=(0.0, 0.0, 1.0), min_spread: float = 0.01) -> float | None:
    """How far (rad, positive toward the grasp side's downward turn) a lever stands turned
    from level, from where two fingers lying along it touch it (an isosceles grasp spreads
    them along the grip): the line through their contacts is the lever's. Its angle about
    the spindle axis is measured from the rest direction, horizontal (levers rest level),
    pointing from the axis toward grasp_point. Directions only, so an offset of the
    perceived grasp point does not read as a turn. None when the contacts are closer than
    min_spread (m) across the axis."""
    k = unit(axis)
    a = np.cross(k, np.asarray(up, float))
    if a @ (np.asarray(grasp_point, float) - np.asarray(axis_point, float)) < 0:
        a = -a
    d = np.asarray(p_finger_1, float) - np.asarray(p_finger_2, float)
    d = d - (d @ k) * k
    if np.linalg.norm(d) < min_spread:
        return None
    if a @ d < 0:
        d = -d
    return float(math.atan2(np.cross(a, d) @ k, a @ d))


def to_hand_frame(T_world_hand: np.ndarray, points: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Finger name -> contact point, from the world into the hand's frame (T 4x4)."""
    T = np.asarray(T_world_hand, float)
    return {f: T[:3, :3].T @ (np.asarray(p, float) - T[:3, 3]) for f, p in points.items()}


def contact_slip(before: dict[str, np.ndarray], after: dict[str, np.ndarray], min_fingers: int = 1) -> float:
    """How far (m) the touch has moved over the pads between two readings (hand frame):
    the displacement that at least `min_fingers` of the fingers touching in both exceed
    (all of them when fewer touch in both); infinity when none of the fingers touching
    before touches still (the handle has left the hand). A handle slipping through the
    grip moves under every pad, whereas one finger's touch also jumps when its contact
    passes from the pad to the phalanx's edge: min_fingers=2 reads the first, not the second."""
    if not before:
        return 0.0
    both = set(before) & set(after)
    if not both:
        return math.inf
    moved = sorted((float(np.linalg.norm(after[f] - before[f])) for f in both), reverse=True)
    return moved[min(min_fingers, len(moved)) - 1]


def handle_moved(before: dict[str, np.ndarray], after: dict[str, np.ndarray], direction) -> float | None:
    """How far (m) along `direction` (world) the handle moved between two readings of where
    the pads touch it (finger -> world point, the pads' reading carried into the world by
    the arm's encoders): a touch the hand carries along moves with the hand, a touch over
    which the hand slides stays on the handle where it was. Grip and slide alike move the
    hand; only the first moves the touch. The median over the fingers touching in both
    readings, so that one finger's contact passing from its pad to the phalanx's edge does
    not decide; None where no finger touches in both."""
    both = sorted(set(before) & set(after))
    if not both:
        return None
    d = unit(direction)
    return float(np.median([(np.asarray(after[f], float) - np.asarray(before[f], float)) @ d for f in both]))


def door_gave(displacement: float, commanded: float, fraction: float = 0.5) -> bool:
    """A test pull or push of `commanded` (m) along the door's opening direction moved the
    hand by `displacement` (m, measured by its joint encoders): the door gave if the hand
    got at least `fraction` of the way. A latched door holds the hand back."""
    return commanded > 0 and displacement >= fraction * commanded


def moment_about_axis(points, forces, axis_point, axis) -> float:
    """Moment (N*m) about the axis (axis_point, axis) of forces (n, 3) applied at points
    (n, 3)."""
    k = unit(axis)
    if len(points) == 0:
        return 0.0
    r = np.asarray(points, float) - np.asarray(axis_point, float)
    return float(np.sum(np.cross(r, np.asarray(forces, float)) @ k))
