"""Ground truth of a scene (world frame) and of a view (camera optical frame)."""
from __future__ import annotations

from typing import Any

import numpy as np

from generators.scene.layout import R_WORLD_HANDLE
from generators.scene.urdf import SceneModel
from generators.sensor.camera import Intrinsics, to_camera
from toolkit.geometry.grasp_way import finger_points, grasp_way

UP_WORLD = np.array([0.0, 0.0, 1.0])
DOOR_NORMAL_WORLD = np.array([0.0, -1.0, 0.0])  # toward the robot


def _h2w_point(model: SceneModel, p) -> np.ndarray | None:
    return None if p is None else model.layout.handle_origin + R_WORLD_HANDLE @ np.asarray(p, float)


def _h2w_dir(p) -> np.ndarray | None:
    return None if p is None else R_WORLD_HANDLE @ np.asarray(p, float)


def world_ground_truth(model: SceneModel, alpha: float) -> dict[str, Any]:
    """Key points of the closed door in the world frame (metres), as numpy arrays."""
    g, lay = model.handle, model.layout
    grasp = _h2w_point(model, g.grasp_point)
    grip_axis = _h2w_dir(g.grip_axis)
    fingers = finger_points(g.type, grasp, grip_axis, DOOR_NORMAL_WORLD, UP_WORLD, g.grip_radius)
    return {
        "type": g.type,
        "substyle": g.substyle,
        "rotation_center": _h2w_point(model, g.rotation_center),
        # The former ground truth's point (the spindle at the mid-depth of the grip, return leg included), kept
        # for comparison: not observable on a return lever.
        "rotation_center_mid_depth": _h2w_point(model, g.extras.get("rotation_center_mid_depth", g.rotation_center)),
        "grasp_point": grasp,
        "finger_points": fingers,
        "grasp_way": grasp_way(g.type),
        "length": float(g.length),
        "grip_axis": grip_axis,
        "spindle_axis": _h2w_dir(g.spindle_axis),
        "door_plane_point": lay.door_plane_point,
        "door_plane_normal": DOOR_NORMAL_WORLD,
        "door_axis_point": lay.door_axis_point,
        "door_axis_direction": UP_WORLD,
        "hinge_pin_point": np.array([lay.pin_point[0], lay.pin_point[1], lay.door_axis_point[2]]),
        "hinge_pin_direction": UP_WORLD * lay.hinge_axis_sign,
        "alpha": alpha,
    }


POINT_KEYS = ("rotation_center", "rotation_center_mid_depth", "grasp_point", "door_plane_point", "door_axis_point", "hinge_pin_point")
DIR_KEYS = ("grip_axis", "spindle_axis", "door_plane_normal", "door_axis_direction", "hinge_pin_direction")


def view_ground_truth(world_gt: dict[str, Any], T_world_camera: np.ndarray, intr: Intrinsics,
                      scan_id: str, opening: str) -> dict[str, Any]:
    """The world ground truth expressed in one view's camera optical frame, JSON-ready.

    hinge_side is decided in the image: the side of the hinge edge relative to the latch.
    """
    R = T_world_camera[:3, :3]
    out: dict[str, Any] = {"scan": scan_id, "frame": "camera_optical", "type": world_gt["type"],
                           "substyle": world_gt["substyle"], "grasp_way": world_gt["grasp_way"],
                           "length": world_gt["length"], "opening": opening, "alpha": world_gt["alpha"]}
    for k in POINT_KEYS:
        v = world_gt[k]
        out[k] = None if v is None else to_camera(T_world_camera, v[None])[0].tolist()
    for k in DIR_KEYS:
        v = world_gt[k]
        out[k] = None if v is None else (v @ R).tolist()
    out["finger_points"] = to_camera(T_world_camera, world_gt["finger_points"]).tolist()
    # Hinge side as seen: compare the image columns of the hinge edge and of the handle.
    uv = intr.project(to_camera(T_world_camera, np.stack([world_gt["door_axis_point"], world_gt["grasp_point"]])))
    out["hinge_side"] = "left" if uv[0, 0] < uv[1, 0] else "right"
    out["world"] = {k: (None if world_gt[k] is None else np.asarray(world_gt[k]).tolist())
                    for k in POINT_KEYS + DIR_KEYS + ("finger_points",)}
    out["camera"] = {"K": intr.K.tolist(), "width": intr.width, "height": intr.height,
                     "T_world_camera": T_world_camera.tolist()}
    return out


def view_check_points(model: SceneModel, spec) -> np.ndarray:
    """(N, 3) world points a useful view must show: both leaf edges 10 cm above and below
    the handle's height, and the corners of the handle's bounding box (door closed)."""
    lay, d = model.layout, spec.door
    h = spec.handle["mounting_height"]
    y = lay.handle_origin[1]
    edges = [[s * d["width"] / 2, y, h + dz] for s in (-1, 1) for dz in (-0.1, 0.1)]
    return np.vstack([edges, handle_check_points(model)])


def handle_check_points(model: SceneModel) -> np.ndarray:
    """(8, 3) world corners of the handle's bounding box (door closed)."""
    verts = np.concatenate([p.visual.vertices for p in model.handle.moving + model.handle.fixed])
    lo, hi = verts.min(0), verts.max(0)
    corners = np.array([[x, yy, z] for x in (lo[0], hi[0]) for yy in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return model.layout.handle_origin + corners @ R_WORLD_HANDLE.T


def edges_in_view(model: SceneModel, spec, T_world_camera: np.ndarray, intr: Intrinsics) -> dict[str, bool]:
    """{"hinge": bool, "latch": bool}: the leaf's edge on that side shows in the image at the
    handle's height (its point there projects inside the image, in front of the camera)."""
    lay, d = model.layout, spec.door
    x_hinge = float(lay.door_axis_point[0])
    out = {}
    for name, x in (("hinge", x_hinge), ("latch", -x_hinge)):
        p = to_camera(T_world_camera, np.array([[x, lay.handle_origin[1], spec.handle["mounting_height"]]]))
        uv = intr.project(p)[0] if p[0, 2] > 0 else np.array([-1.0, -1.0])
        out[name] = bool(p[0, 2] > 0 and 0 <= uv[0] <= intr.width - 1 and 0 <= uv[1] <= intr.height - 1)
    return out
