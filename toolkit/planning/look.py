"""A second, closer look before grasping: where the robot stands for it, whether a
perceived hinge axis is credible, and how two looks are merged into one record.

From the start pose (1.2-2.0 m from the wall) the Kinect's noise grows with the square of
the range and the leaf's vertical edges are a few pixels wide; a wrong edge fit puts the
hinge axis tens of centimetres off and tilted. A look from about LOOK_DISTANCE in front of
the door, centred on the leaf, sees both edges larger and the handle at a third of the
noise. The robot knows two things without perception: gravity (its own kinematics give
world up in the camera frame) and the range of door sizes it is built for; a hinge axis
that leans off the vertical or stands implausibly far from the handle is not believed.

Frames: records are in the camera optical frame of their scan (x right, y down, z
forward, metres); T_world_camera (4x4) from the robot's kinematics carries them into the
world (z up). Base poses are world (x, y, yaw).
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from ..geometry.vectors import unit as _unit
from ..priors import prior
from ..recognition.fields import DIRECTION_FIELDS, POINT_FIELDS

# m, camera to the door plane for the second look: both edges of a 1.1 m leaf in the
# Kinect's 57 deg field of view, the handle well beyond its 0.8 m minimum range.
LOOK_DISTANCE = 1.25
# m along the door from the handle toward the hinge, to the middle of a typical leaf (the
# handle sits 5-10 cm from the latch edge of a 0.75-1.1 m leaf); a push bar is centred.
HANDLE_TO_DOOR_MIDDLE = 0.40
# m the base backs off along its heading when a look made out neither door nor handle: the
# Kinect's 57 x 43 deg field of view then spans about 0.6 m more across and 0.45 m more
# up and down at the door (a long pull handle seen from near runs out of the view).
STEP_BACK = 0.6
# m the closer look backs off by, step by step, when the whole handle the first look saw would
# not fit its view (a pull bar running up the leaf is longer than the view is tall at
# LOOK_DISTANCE, and a piece of it, a foot or a leg, reads as a knob or a lever).
LOOK_STEP = 0.1
# A leaf's edges are vertical; an edge fit leaning more than this is a wrong fit (good fits
# lean less than 2 deg, the sensor's noise at 2 m).
HINGE_TILT_MAX = math.radians(3.0)
# m, horizontal grasp point to hinge axis for leaves 0.75-1.1 m wide: a handle near the
# latch edge, a push bar in the middle of the leaf.
HINGE_DISTANCE = {"push_bar": (0.30, 0.62)}
HINGE_DISTANCE_HANDLE = (0.55, 1.15)
_HINGE_KEYS = ("door_axis_point", "door_axis_direction", "hinge_side")
_POINT_KEYS, _DIRECTION_KEYS = POINT_FIELDS, DIRECTION_FIELDS


def usable(record: Mapping[str, Any] | None) -> bool:
    """A recognition record the planner can take: status ok, a type and a grasp point."""
    return (record is not None and record.get("status", "ok") == "ok" and record.get("type") is not None
            and record.get("grasp_point") is not None)


def hinge_credible(record: Mapping[str, Any], up_camera) -> bool:
    """The record's hinge axis is vertical within HINGE_TILT_MAX and stands at a plausible
    horizontal distance from the grasp point for its handle type. up_camera: world up (3,)
    in the record's camera frame."""
    if not usable(record) or record.get("door_axis_point") is None or record.get("door_axis_direction") is None:
        return False
    up = _unit(up_camera)
    d = _unit(record["door_axis_direction"])
    if math.acos(min(1.0, abs(float(d @ up)))) > HINGE_TILT_MAX:
        return False
    v = np.asarray(record["door_axis_point"], float) - np.asarray(record["grasp_point"], float)
    r = float(np.linalg.norm(v - (v @ up) * up))
    lo, hi = HINGE_DISTANCE.get(record["type"], HINGE_DISTANCE_HANDLE)
    return lo <= r <= hi


def look_base_pose(record: Mapping[str, Any], T_world_camera: np.ndarray, T_base_camera: np.ndarray,
                   distance: float = LOOK_DISTANCE, on_handle: bool = True,
                   toward_middle: bool = True) -> tuple[float, float, float] | None:
    """World base pose (x, y, yaw) from which the camera (mounted at T_base_camera in the
    base) faces the perceived door from `distance` (m) in front of its plane, centred on
    the leaf's middle as far as the record tells it: the handle shifted
    HANDLE_TO_DOOR_MIDDLE toward the hinge, or (no handle found, or on_handle False) the
    middle of the door's outline; with toward_middle False, the handle itself (all of a
    long pull handle in view, which a view shifted toward the hinge cuts). None without a
    door plane."""
    if record is None or record.get("door_plane_normal") is None:
        return None
    T = np.asarray(T_world_camera, float)
    n = T[:3, :3] @ np.asarray(record["door_plane_normal"], float)
    n[2] = 0.0
    if np.linalg.norm(n) < 1e-6:
        return None
    n = _unit(n)
    plane_point = T[:3, :3] @ np.asarray(record["door_plane_point"], float) + T[:3, 3]
    if np.dot(T[:2, 3] - plane_point[:2], n[:2]) < 0:
        n = -n  # toward the robot
    if on_handle and usable(record):
        c = T[:3, :3] @ np.asarray(record["grasp_point"], float) + T[:3, 3]
        if toward_middle and record["type"] != "push_bar" and record.get("hinge_side") in ("left", "right"):
            right = np.cross([0.0, 0.0, 1.0], n)  # the robot's right as it faces the door
            c = c + (HANDLE_TO_DOOR_MIDDLE if record["hinge_side"] == "right" else -HANDLE_TO_DOOR_MIDDLE) * right
    else:
        c = plane_point
    c = c - np.dot(c - plane_point, n) * n  # on the door plane
    yaw = math.atan2(-n[1], -n[0])
    # The camera sits off the base centre: place the base so that the camera is in front of c.
    Tbc = np.asarray(T_base_camera, float)
    cy, sy = math.cos(yaw), math.sin(yaw)
    off = np.array([cy * Tbc[0, 3] - sy * Tbc[1, 3], sy * Tbc[0, 3] + cy * Tbc[1, 3]])
    cam_xy = c[:2] + distance * n[:2]
    return float(cam_xy[0] - off[0]), float(cam_xy[1] - off[1]), float(yaw)


def handle_reach(record: Mapping[str, Any] | None, T_world_camera: np.ndarray) -> np.ndarray | None:
    """(5, 3) world points the handle of a record may cover: its grasp point, and half its
    `length` from it up, down and either way across the leaf, whichever way the handle runs in
    the door plane (a push bar runs across the leaf: up and down only its band's half height,
    `push_bar.band_half_width`). None without a usable record, a length or a door plane."""
    if not usable(record) or record.get("length") is None or record.get("door_plane_normal") is None:
        return None
    T = np.asarray(T_world_camera, float)
    g = T[:3, :3] @ np.asarray(record["grasp_point"], float) + T[:3, 3]
    n = T[:3, :3] @ np.asarray(record["door_plane_normal"], float)
    up = np.array([0.0, 0.0, 1.0])
    across = np.cross(up, n)
    if np.linalg.norm(across) < 1e-6:
        return None
    half = 0.5 * float(record["length"])
    tall = prior("push_bar.band_half_width") if record["type"] == "push_bar" else half
    return g + np.stack([np.zeros(3), tall * up, -tall * up, half * _unit(across), -half * _unit(across)])


def whole_handle_pose(record: Mapping[str, Any], T_world_camera: np.ndarray, T_base_camera: np.ndarray,
                      fits, farthest: float) -> tuple[tuple[float, float, float] | None, float]:
    """(base pose, distance): where the closer look stands so that all of the handle the
    record saw is in its view. fits(pose, points) -> bool: the world points (handle_reach) in
    the camera's view from that base pose (its field of view, with a margin). The default look
    (look_base_pose at LOOK_DISTANCE) when the handle fits there or the record gives no reach;
    else facing the handle itself, from LOOK_DISTANCE and then LOOK_STEP farther each time up
    to `farthest` (m from the door plane, the first look's own distance); (None, farthest) when
    it fits from none of them, and the first look, which held the whole handle, stays."""
    pose = look_base_pose(record, T_world_camera, T_base_camera)
    reach = handle_reach(record, T_world_camera)
    if pose is None or reach is None or fits(pose, reach):
        return pose, LOOK_DISTANCE
    d = LOOK_DISTANCE
    while d <= farthest:
        pose = look_base_pose(record, T_world_camera, T_base_camera, distance=d, toward_middle=False)
        if pose is not None and fits(pose, reach):
            return pose, d
        d += LOOK_STEP
    return None, farthest


def types_disagree(first: Mapping[str, Any] | None, second: Mapping[str, Any] | None) -> bool:
    """Both looks recognised a handle, of different types: one of them saw it wrong (a long
    handle cut by the closer view's border reads as a lever or a knob)."""
    return usable(first) and usable(second) and first["type"] != second["type"]


def to_frame(record: Mapping[str, Any], T_new_old: np.ndarray) -> dict[str, Any]:
    """The record's points and directions re-expressed in another camera frame (T_new_old
    maps the record's frame to the new one); other keys are kept."""
    T = np.asarray(T_new_old, float)
    out = dict(record)
    for k in _POINT_KEYS:
        if record.get(k) is not None:
            out[k] = (T[:3, :3] @ np.asarray(record[k], float) + T[:3, 3]).tolist()
    for k in _DIRECTION_KEYS:
        if record.get(k) is not None:
            out[k] = (T[:3, :3] @ np.asarray(record[k], float)).tolist()
    if record.get("finger_points") is not None:
        out["finger_points"] = (np.asarray(record["finger_points"], float) @ T[:3, :3].T + T[:3, 3]).tolist()
    return out


def merge_looks(first: Mapping[str, Any] | None, T_world_first: np.ndarray, second: Mapping[str, Any] | None,
                T_world_second: np.ndarray) -> tuple[dict[str, Any] | None, str]:
    """One record in the second look's camera frame, and a one-line account of the choice.

    The closer look gives the handle (type, grasp point, rotation centre, fingers) when it
    recognised one, else the first look does. The hinge axis comes from the look whose
    axis is credible (`hinge_credible`), the closer one first, and only from a look that
    saw the same handle type."""
    T1, T2 = np.asarray(T_world_first, float), np.asarray(T_world_second, float)
    T21 = np.linalg.solve(T2, T1)
    up2 = T2[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    a = None if first is None else to_frame(first, T21)
    if not usable(second):
        if not usable(a):
            return (dict(second) if second is not None else a), "no handle in either look"
        return a, "the closer look found no handle: the first look's record"
    out = dict(second)
    if hinge_credible(out, up2):
        return out, "closer look"
    if usable(a) and a["type"] == out["type"] and hinge_credible(a, up2):
        for k in _HINGE_KEYS:
            out[k] = a[k]
        return out, "closer look; hinge axis from the first look"
    return out, "closer look; no credible hinge axis in either look"
