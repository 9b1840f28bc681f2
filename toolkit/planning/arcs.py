"""Arcs about an axis: the handle turn and the door swing, as waypoints of the hand.

Pure geometry on numpy arrays. Every point is (3,) in metres, every axis a (3,) direction,
all in one frame (the planner's: the robot's base frame, z up); angles are radians and
positive by the right-hand rule about the axis as given.

Sign conventions, for a robot facing the door (door normal n toward the robot, up u, the
robot's right r = u × n):
- Handle turn, about the spindle axis through the rotation centre, radius = grasp point to
  the spindle axis. A lever points from its spindle toward the hinge, so pressing it down
  is counter-clockwise as the robot sees it on a left-hinged door and clockwise on a
  right-hinged one: the unlatching axis is +n for a left hinge and -n for a right hinge, a
  positive angle. A knob turns the same way (its top moves toward the hinge), which is the
  spindle joint's sign in the generated doors (toolkit.geometry.spindle.handle_turn_axis,
  which the recognition result's spindle_axis follows too).
- Door swing, about the hinge axis, radius = grasp point to the hinge axis. Pushing moves
  the leaf away from the robot (-n), pulling toward it (+n). With the hinge on the left,
  push is a positive turn about +u and pull about -u; with the hinge on the right, push is
  about -u and pull about +u.
"""
from __future__ import annotations

import numpy as np

from ..geometry.spindle import handle_turn_axis  # noqa: F401 (re-exported for the planner)
from ..geometry.vectors import unit as _unit


def rotation_matrix(axis, angle: float) -> np.ndarray:
    """(3, 3) rotation by `angle` (rad) about the unit direction of `axis` (Rodrigues)."""
    k = _unit(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def foot_on_axis(point, axis_point, axis_dir) -> np.ndarray:
    """The point of the axis (through axis_point along axis_dir) nearest to `point`: the
    centre of the circle that `point` travels when turned about the axis."""
    k = _unit(axis_dir)
    a = np.asarray(axis_point, float)
    return a + np.dot(np.asarray(point, float) - a, k) * k


def radius(point, axis_point, axis_dir) -> float:
    """Distance (m) of `point` from the axis through axis_point along axis_dir."""
    return float(np.linalg.norm(np.asarray(point, float) - foot_on_axis(point, axis_point, axis_dir)))


def arc_waypoints(center, axis, start_point, angle: float, n: int,
                  orientation_start=None) -> tuple[np.ndarray, np.ndarray]:
    """Turn start_point (and a tool orientation) about the axis through `center`.

    Returns positions (n, 3), from start_point (angle 0) to the end (angle `angle`) in
    equal steps, and rotations (n, 3, 3): each step's rotation applied to
    orientation_start (3, 3) when given, else the rotation itself (the identity first).
    n >= 2.
    """
    if n < 2:
        raise ValueError("an arc needs at least 2 waypoints")
    c = np.asarray(center, float)
    p0 = np.asarray(start_point, float) - c
    Rs = np.stack([rotation_matrix(axis, t) for t in np.linspace(0.0, float(angle), n)])
    positions = c + Rs @ p0
    if orientation_start is not None:
        Rs = Rs @ np.asarray(orientation_start, float)
    return positions, Rs


def door_open_axis(up, hinge_side: str, opening: str) -> np.ndarray:
    """Unit hinge axis along which a positive turn opens the door (module docstring table)."""
    u = _unit(up)
    if hinge_side not in ("left", "right") or opening not in ("push", "pull"):
        raise ValueError(f"bad hinge_side/opening {hinge_side!r}/{opening!r}")
    return u if (hinge_side == "left") == (opening == "push") else -u


def swing_axis_from_geometry(axis_point, axis_dir, grasp_point, door_normal, opening: str) -> np.ndarray:
    """The hinge axis signed so that a positive turn moves the grasp point away from the
    robot (push) or toward it (pull), from the points alone (no hinge side needed)."""
    k = _unit(axis_dir)
    lever = np.asarray(grasp_point, float) - foot_on_axis(grasp_point, axis_point, k)
    velocity = np.cross(k, lever)  # of the grasp point for a positive turn about k
    away = np.dot(velocity, _unit(door_normal)) < 0
    return k if away == (opening == "push") else -k


def handle_turn_arc(rotation_center, spindle_axis, grasp_point, angle: float, n: int,
                    orientation_start=None) -> tuple[np.ndarray, np.ndarray, float]:
    """The hand's arc while turning a lever or knob by `angle` (rad, positive unlatches
    with spindle_axis signed as in the module docstring) about the spindle axis through
    the rotation centre. Returns (positions, rotations, radius)."""
    c = foot_on_axis(grasp_point, rotation_center, spindle_axis)
    pos, rot = arc_waypoints(c, spindle_axis, grasp_point, angle, n, orientation_start)
    return pos, rot, radius(grasp_point, rotation_center, spindle_axis)


def door_swing_arc(axis_point, open_axis, hand_point, start_angle: float, end_angle: float,
                   n: int, orientation_start=None) -> tuple[np.ndarray, np.ndarray, float]:
    """The hand's arc while the door turns from start_angle to end_angle (rad, about
    open_axis signed by `door_open_axis`) about the hinge axis. hand_point and
    orientation_start are the hand's pose at start_angle. Returns (positions, rotations,
    radius = hand point to hinge axis)."""
    c = foot_on_axis(hand_point, axis_point, open_axis)
    pos, rot = arc_waypoints(c, open_axis, hand_point, end_angle - start_angle, n, orientation_start)
    return pos, rot, radius(hand_point, axis_point, open_axis)
