"""The geometry of opening a door, as pure functions on arrays: base poses, the handle's turn
and the bar's press, the swing, the carried base, the push contacts and arcs.

The HTN methods (`toolkit.planning.htn`) call these and only choose between them. Frame:
the percept's z-up frame (normally the robot's base frame); points metres, angles radians;
a base pose is a 4x4 with x toward where it faces and z up; a TCP orientation is the 3x3 of
`grasp_pattern` (z into the surface touched). `ctx` is the door's geometry as plain lists
(`build_ctx`), as the planner's state carries it.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from toolkit.geometry.vectors import unit

from toolkit.priors import KNOB_TURN_MAX, LEVER_TURN_MAX

from . import arcs
from .grasp_pattern import GraspPattern, tcp_orientation
from .perception_input import DoorPercept, right_of
from .plan import PlanningConfig, jsonable

# Turned at most this far (rad) before the hand gives up on a door that has not given.
TURN_LIMIT = {"lever": LEVER_TURN_MAX.value, "knob": KNOB_TURN_MAX.value}


def _a(v) -> np.ndarray:
    return np.asarray(v, float)




def base_pose_facing(target, facing, base_z: float, distance: float, up) -> np.ndarray:
    """4x4 base pose `distance` (m) horizontally back from `target` against `facing` (the
    horizontal direction the base looks along), at height base_z, x along facing, z up."""
    u = unit(up)
    f = _a(facing) - np.dot(facing, u) * u
    f = unit(f)
    p = _a(target) - distance * f
    p = p - np.dot(p, u) * u + base_z * u
    T = np.eye(4)
    T[:3, :3] = np.column_stack([f, np.cross(u, f), u])
    T[:3, 3] = p
    return T


def base_params(T: np.ndarray) -> dict[str, Any]:
    """A base pose as the plan carries it: the 4x4 and (x, y, yaw) of its x axis."""
    x = T[:3, 0]
    return {"base_pose": T, "base_xy_yaw": [T[0, 3], T[1, 3], math.atan2(x[1], x[0])]}


def door_rotation(ctx: Mapping[str, Any], angle: float) -> np.ndarray:
    """3x3 rotation of the leaf opened by `angle` (rad) about its opening axis."""
    return arcs.rotation_matrix(ctx["open_axis"], angle)


def on_door(ctx: Mapping[str, Any], point, angle: float) -> np.ndarray:
    """A point fixed to the closed leaf, carried to door angle `angle` (rad)."""
    c = _a(ctx["hinge_foot"])
    return c + door_rotation(ctx, angle) @ (_a(point) - c)


def hinge_pin_point(edge_point, normal, opening: str, thickness: float) -> np.ndarray:
    """A point of the axis the leaf turns about, from a point of its hinge-side edge on the
    front face (the one a scan sees; normal toward the robot): a leaf turns about the
    corner on the side it swings to, so a pull door about that front edge and a push door
    about the back one, `thickness` (m, the leaf's) behind it. Planned about the front
    edge, a push door's held handle would run off the hand's arc across the grip by about
    thickness x the turn (8 mm by 10 deg), loading the fingers with hundreds of newtons."""
    e = _a(edge_point)
    return e - thickness * unit(normal) if opening == "push" else e


def build_ctx(p: DoorPercept, base_pose: np.ndarray, cfg: PlanningConfig) -> dict[str, Any]:
    """The door's geometry for the planner's state (plain lists): grasp pattern, axes, the
    hinge foot, the grasp point on the face and the horizontal toward the latch, the edge's
    radius, the swing angles and the turn limit (rad) of a lever or knob."""
    up = unit(cfg.up)
    n = _a(p.door_plane_normal)
    pattern = GraspPattern.from_percept(p, up, standoff=cfg.standoff, bar_half_depth=cfg.bar_half_depth)
    open_axis = arcs.door_open_axis(up, p.hinge_side, p.opening)
    hinge_foot = arcs.foot_on_axis(p.grasp_point, p.door_axis_point, open_axis)
    face_grasp = p.grasp_point - np.dot(p.grasp_point - p.door_plane_point, n) * n
    to_latch = face_grasp - hinge_foot
    to_latch = unit(to_latch - np.dot(to_latch, up) * up)
    r_grasp = arcs.radius(face_grasp, p.door_axis_point, open_axis)
    r_edge = 2.0 * r_grasp if p.type == "push_bar" else r_grasp + cfg.edge_margin
    return jsonable({
        "type": p.type, "opening": p.opening, "hinge_side": p.hinge_side,
        "up": up, "normal": n, "right": right_of(up, n),
        "mode": pattern.mode, "grasp_point": pattern.grasp_point,
        "pre_grasp_point": pattern.pre_grasp_point, "approach": pattern.approach,
        "orientation": pattern.orientation, "grasp_way": pattern.grasp_way,
        "finger_points": pattern.finger_points,
        "rotation_center": p.rotation_center, "spindle_axis": p.spindle_axis, "length": p.length,
        "turn_limit": TURN_LIMIT.get(p.type),
        "hinge_axis_point": p.door_axis_point, "open_axis": open_axis, "hinge_foot": hinge_foot,
        "hinge_pin_point": hinge_pin_point(p.door_axis_point, n, p.opening, cfg.door_thickness),
        "face_grasp": face_grasp, "to_latch": to_latch, "edge_radius": r_edge,
        "base_pose": base_pose, "base_z": float(base_pose[:3, 3] @ up),
        "swing_angle": math.radians(cfg.pull_swing_angle_deg if p.opening == "pull"
                                    else cfg.swing_angle_deg),
        "passable_angle": math.radians(cfg.passable_angle_deg),
        "config": cfg.model_dump(),
    })


def reach_params(ctx: Mapping[str, Any]) -> tuple[dict, dict, dict]:
    """Parameters of approach (base facing the grasp point), pre_grasp and the contact."""
    up = _a(ctx["up"])
    T = base_pose_facing(ctx["grasp_point"], -_a(ctx["normal"]), ctx["base_z"],
                         ctx["config"]["base_distance"], up)
    R = ctx["orientation"]
    return (jsonable(base_params(T)),
            jsonable({"tcp_position": ctx["pre_grasp_point"], "tcp_orientation": R,
                      "approach": ctx["approach"], "standoff": ctx["config"]["standoff"]}),
            jsonable({"tcp_position": ctx["grasp_point"], "tcp_orientation": R,
                      "grasp_way": ctx["grasp_way"], "finger_points": ctx["finger_points"],
                      "grip_to_tip": grip_to_tip(ctx)}))


def grip_to_tip(ctx: Mapping[str, Any]) -> float | None:
    """A lever's length left beyond the grasp point (m): its spindle-to-tip length less the
    grasp point's distance from the rotation centre; None for other handles or without a
    length. The hand narrows its fingers' spread on a lever too short for it (the skills)."""
    if ctx["type"] != "lever" or ctx.get("length") is None or ctx.get("rotation_center") is None:
        return None
    return float(ctx["length"]) - float(np.linalg.norm(_a(ctx["grasp_point"]) - _a(ctx["rotation_center"])))


def turn_params(ctx: Mapping[str, Any], tcp) -> dict[str, Any]:
    """The handle's turn from the held TCP pose (position, 3x3) about the spindle, as far as
    the turn limit: the executor turns along it until the door gives."""
    pos, rot, r = arcs.handle_turn_arc(ctx["rotation_center"], ctx["spindle_axis"], tcp[0],
                                       ctx["turn_limit"], ctx["config"]["waypoints"], tcp[1])
    return jsonable({"kind": "turn", "axis_point": ctx["rotation_center"], "axis": ctx["spindle_axis"],
                     "max_angle": ctx["turn_limit"], "radius": r, "waypoints": pos, "orientations": rot})


def press_params(ctx: Mapping[str, Any], tcp) -> dict[str, Any]:
    """The push bar pressed into the door from the TCP pose by the configured stroke."""
    d = -_a(ctx["normal"])
    stroke = ctx["config"]["press_stroke"]
    k = ctx["config"]["waypoints"]
    pos = _a(tcp[0]) + np.linspace(0.0, stroke, k)[:, None] * d
    rot = np.repeat(_a(tcp[1])[None], k, axis=0)
    return jsonable({"kind": "press", "direction": d, "stroke": stroke, "waypoints": pos, "orientations": rot})


def carried_base(ctx: Mapping[str, Any], base_pose: np.ndarray, angle: float, n: int) -> dict[str, Any]:
    """Base poses (4x4 and x, y, yaw) turned with the door from 0 to `angle` (rad) about
    the hinge axis, n of them: `base_follows` tells the executor to move the base so."""
    c = _a(ctx["hinge_foot"])
    poses, xyz = [], []
    for t in np.linspace(0.0, angle, n):
        R = door_rotation(ctx, t)
        T = np.eye(4)
        T[:3, :3] = R @ base_pose[:3, :3]
        T[:3, 3] = c + R @ (base_pose[:3, 3] - c)
        poses.append(T)
        xyz.append(base_params(T)["base_xy_yaw"])
    return {"base_follows": True, "base_poses": poses, "base_waypoints": xyz}


def swing_params(ctx: Mapping[str, Any], tcp, base_pose, direction: str) -> dict[str, Any]:
    """The held hand's arc about the hinge pin to the swing angle; a pulled door carries the
    base round the hinge with the leaf, so the arm's reach stays what it was. (The palm's
    push, which slides over the face, and the base placements keep the front-face edge, from
    which the base's clearance of the wall is measured.)"""
    pos, rot, r = arcs.door_swing_arc(ctx["hinge_pin_point"], ctx["open_axis"], tcp[0],
                                      0.0, ctx["swing_angle"], ctx["config"]["waypoints"], tcp[1])
    params = {"direction": direction, "axis_point": ctx["hinge_pin_point"],
              "axis": ctx["open_axis"], "angle": ctx["swing_angle"], "radius": r,
              "waypoints": pos, "orientations": rot}
    if direction == "pull":
        params.update(carried_base(ctx, _a(base_pose), ctx["swing_angle"], len(pos)))
    return jsonable(params)


def release_params(ctx: Mapping[str, Any], tcp, door_angle: float) -> dict[str, Any]:
    """Back off along the (swung) door normal, away from the handle."""
    n = door_rotation(ctx, door_angle) @ _a(ctx["normal"])
    retreat = _a(tcp[0]) + ctx["config"]["retreat"] * n
    return jsonable({"release_point": tcp[0], "retreat_point": retreat})


def push_arc(ctx: Mapping[str, Any], start: float, contact, orientation, base_pose) -> dict[str, Any]:
    """The hand's arc from door angle `start` to passable; the base keeps its horizontal
    offset from the hand (and its heading) so that the arm's reach stays the same.
    wall_normal: the closed door's normal toward the robot, in front of which the wall and
    the frame lie (a plan that opens wide from closed has no approach to take it from)."""
    pos, rot, r = arcs.door_swing_arc(ctx["hinge_axis_point"], ctx["open_axis"], contact,
                                      start, ctx["passable_angle"], ctx["config"]["waypoints"],
                                      orientation)
    up = _a(ctx["up"])
    shift = pos - pos[0]
    shift = shift - (shift @ up)[:, None] * up
    x, y, yaw = base_params(base_pose)["base_xy_yaw"]
    base = np.column_stack([x + shift[:, 0], y + shift[:, 1], np.full(len(pos), yaw)])
    return jsonable({"axis_point": ctx["hinge_axis_point"], "axis": ctx["open_axis"],
                     "start_angle": start, "end_angle": ctx["passable_angle"], "radius": r,
                     "waypoints": pos, "orientations": rot, "base_waypoints": base,
                     "wall_normal": ctx["normal"]})


def front_push(ctx: Mapping[str, Any], a0: float) -> tuple[dict, dict]:
    """Push door ajar at a0 (rad): the palm on the front face below the handle and in from
    the latch jamb (a push bar: below the bar), the base facing the leaf; (reposition, push).
    The push carries the latch edge's distance from the hinge axis (edge_radius), where the
    jamb the arm reaches past into the doorway begins."""
    cfg, up, n = ctx["config"], _a(ctx["up"]), _a(ctx["normal"])
    Rd = door_rotation(ctx, a0)
    inset = 0.0 if ctx["type"] == "push_bar" else cfg["push_contact_inset"]
    inward = inset * _a(ctx["to_latch"])
    contact = on_door(ctx, _a(ctx["face_grasp"]) - cfg["push_contact_drop"] * up - inward, a0)
    R = Rd @ tcp_orientation(-n, ctx["right"], up)
    # The base faces the leaf as the held swing leaves it, or as it stands when opened
    # further: facing a closed leaf (one pushed from shut), the base, which keeps its offset
    # from the hand, would come within 0.2 m of the leaf at the passable angle.
    facing = door_rotation(ctx, max(a0, ctx["swing_angle"])) @ n
    T = base_pose_facing(contact, -facing, ctx["base_z"], cfg["base_distance"], up)
    return (jsonable({"placement": "push_front", "contact": "front_face", "tcp_position": contact,
                      "tcp_orientation": R, **base_params(T)}),
            {**push_arc(ctx, a0, contact, R, T), "edge_radius": ctx["edge_radius"]})


def behind_push(ctx: Mapping[str, Any], a0: float) -> tuple[dict, dict]:
    """Pull door pulled ajar to a0 (rad): the base on the latch side clear of the leaf's
    sweep, the palm behind the edge on the back face, pushing toward the robot; (reposition,
    push)."""
    cfg, up, n = ctx["config"], _a(ctx["up"]), _a(ctx["normal"])
    to_latch, foot = _a(ctx["to_latch"]), _a(ctx["hinge_foot"])
    height = np.dot(_a(ctx["face_grasp"]) - foot, up) * up
    r_in = ctx["edge_radius"] - cfg["edge_inset"]
    face_point = foot + height + r_in * to_latch + np.dot(_a(ctx["face_grasp"]) - foot, n) * n
    contact = on_door(ctx, face_point - cfg["door_thickness"] * n, a0)
    R = door_rotation(ctx, a0) @ tcp_orientation(n, up, up)
    stand = foot + (ctx["edge_radius"] + cfg["base_distance"]) * to_latch + 0.5 * cfg["base_distance"] * n
    T = base_pose_facing(stand, -n, ctx["base_z"], 0.0, up)
    return (jsonable({"placement": "beside_edge", "contact": "back_face", "tcp_position": contact,
                      "tcp_orientation": R, **base_params(T)}),
            push_arc(ctx, a0, contact, R, T))
