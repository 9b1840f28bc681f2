"""The hinge axis re-estimated from the hand's own poses while it holds the handle of a
swinging door: the hand turns with the leaf about the true hinge, whatever axis was planned.

Frame: the world (z up); poses 4x4, points metres, angles radians.
"""
from __future__ import annotations

import math

import numpy as np

from . import arcs

# Turned less than this (rad) about the vertical, the two poses do not fix a centre well.
MIN_TURN = math.radians(8.0)
# A credible hinge lies this far (m) from the hand at least and at most (door widths).
RADIUS_RANGE = (0.25, 1.6)


def turn_about_vertical(T0: np.ndarray, T1: np.ndarray) -> float:
    """Signed angle (rad, about world +z) by which the pose T0 turns into T1 (world 4x4)."""
    R = np.asarray(T1, float)[:3, :3] @ np.asarray(T0, float)[:3, :3].T
    return math.atan2(R[1, 0], R[0, 0])


def refit_hinge(T0: np.ndarray, T1: np.ndarray, axis_point, axis, max_shift: float):
    """The vertical hinge axis through which the hand pose T0 turns into T1 (world 4x4).

    axis_point, axis (3,): the planned hinge axis; max_shift (m): the largest credible
    horizontal correction of it. Returns (axis point (3,) on the vertical through the
    fitted centre at axis_point's height, angle turned so far (rad, >= 0)), or
    (axis_point, None) when the fit is not credible (too small a turn, a radius no door
    has, or a centre too far from the planned axis).
    """
    c = np.asarray(axis_point, float)
    turned = turn_about_vertical(T0, T1)
    if abs(turned) < MIN_TURN:
        return c, None
    ct, st = math.cos(turned), math.sin(turned)
    Rz = np.array([[ct, -st], [st, ct]])
    p0, p1 = np.asarray(T0, float)[:2, 3], np.asarray(T1, float)[:2, 3]
    # p1 - centre = Rz (p0 - centre)
    centre = np.linalg.solve(np.eye(2) - Rz, p1 - Rz @ p0)
    radius = float(np.linalg.norm(p0 - centre))
    planned = arcs.foot_on_axis(np.asarray(T0, float)[:3, 3], c, axis)[:2]
    if not (RADIUS_RANGE[0] < radius < RADIUS_RANGE[1]) or np.linalg.norm(centre - planned) > max_shift:
        return c, None
    return np.array([centre[0], centre[1], c[2]]), abs(turned)
