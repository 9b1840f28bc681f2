"""Planning: arc geometry, sign conventions, grasp pattern, HTN decompositions, plan JSON."""
import json
import math

import numpy as np
import pytest

from generators.config import load_config
from generators.groundtruth import view_ground_truth, world_ground_truth
from generators.scene.spec import SceneSpec, sample_scene
from generators.scene.urdf import build_scene_model
from generators.sensor.camera import Intrinsics, invert, look_at
from toolkit.errors import ConfigError, InputError
from toolkit.planning import arcs, look
from toolkit.planning.grasp_pattern import GraspPattern
from toolkit.planning.htn import Plan, PlanningError, format_plan, plan_from_record, plan_open_door
from toolkit.planning.perception_input import DoorPercept
from toolkit.planning.plan import PlanningConfig
from toolkit.priors import prior

TYPES = ("lever", "knob", "pull_handle", "push_bar")
UP = np.array([0.0, 0.0, 1.0])
INTR = Intrinsics(640, 480, 525.0, 525.0, 320.0, 239.0)
RECOGNITION_KEYS = ("type", "rotation_center", "grasp_point", "finger_points", "length", "hinge_side",
                    "door_axis_point", "door_axis_direction", "door_plane_point", "door_plane_normal")

EXPECTED = {
    ("lever", "push"): ["approach", "pre_grasp", "grasp", "unlatch", "swing", "release", "reposition", "push"],
    ("knob", "push"): ["approach", "pre_grasp", "grasp", "unlatch", "swing", "release", "reposition", "push"],
    ("pull_handle", "push"): ["approach", "pre_grasp", "grasp", "swing", "release", "reposition", "push"],
    ("push_bar", "push"): ["approach", "pre_grasp", "press", "unlatch", "swing", "release", "reposition", "push"],
}
# A pull door is pulled ajar by the held handle (a push bar is wrapped, not pressed, since a
# palm cannot pull), then pushed on from behind its edge: the same primitive sequence.
EXPECTED.update({(t, "pull"): list(EXPECTED[(t, "push")]) for t in TYPES})
EXPECTED[("push_bar", "pull")][2] = "grasp"
# A push door that no latch holds is pushed open by the palm from closed, the bar never in
# the hand (held, its fingers lie between bar and leaf as the leaf swings in).
EXPECTED[("pull_handle", "push")] = ["reposition", "push"]


def _scene(htype: str, opening: str, hinge_side: str):
    cfg = load_config(handles={"types": {htype: 1.0}}, door={
        "push_probability": 1.0 if opening == "push" else 0.0,
        "hinge_left_probability": 1.0 if hinge_side == "left" else 0.0, "closer_probability": 0.0})
    spec = sample_scene(cfg, 0)
    if spec.door["opening"] != opening:
        # The generator puts push bars on push doors alone (EN 1125); the planner keeps its
        # method for one on a pull door, planned on a scene made so.
        spec = SceneSpec(**{**spec.to_dict(), "door": {**spec.door, "opening": opening}})
    return spec, world_ground_truth(build_scene_model(spec), 0.3)


_CACHE: dict = {}


def _view(htype: str, opening: str, hinge_side: str):
    """(world ground truth, view record in the camera optical frame, T_world_camera)."""
    key = (htype, opening, hinge_side)
    if key not in _CACHE:
        spec, gt = _scene(htype, opening, hinge_side)
        assert spec.door["hinge_side"] == hinge_side and spec.door["opening"] == opening
        T_wc = look_at(np.array([0.25, -1.6, 1.3]), gt["grasp_point"])
        _CACHE[key] = (gt, view_ground_truth(gt, T_wc, INTR, "s0", opening), T_wc)
    return _CACHE[key]


def _world_percept(htype, opening, side, keys=None) -> DoorPercept:
    gt, view, T_wc = _view(htype, opening, side)
    rec = view if keys is None else {k: view[k] for k in keys}
    return DoorPercept.from_json(rec, opening=opening).transformed(T_wc, frame="world")


# --- arcs --------------------------------------------------------------------------------

def test_rotation_matrix_is_a_right_handed_rotation():
    R = arcs.rotation_matrix([0, 0, 2.0], math.pi / 2)
    assert np.allclose(R @ R.T, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    assert np.allclose(R @ [1, 0, 0], [0, 1, 0])


def test_arc_90_degrees_about_z():
    c = np.array([1.0, 2.0, 0.5])
    pos, rot = arcs.arc_waypoints(c, [0, 0, 1], c + [0.3, 0, 0], math.pi / 2, 7)
    assert pos.shape == (7, 3) and rot.shape == (7, 3, 3)
    assert np.allclose(pos[0], c + [0.3, 0, 0]) and np.allclose(pos[-1], c + [0, 0.3, 0])
    assert np.allclose(rot[0], np.eye(3)) and np.allclose(rot[-1] @ [1, 0, 0], [0, 1, 0])


def test_arc_radius_centre_and_plane():
    rng = np.random.default_rng(3)
    axis = rng.normal(size=3)
    axis_point, start = rng.normal(size=3), rng.normal(size=3)
    foot = arcs.foot_on_axis(start, axis_point, axis)
    pos, _ = arcs.arc_waypoints(axis_point, axis, start, 2.0, 25)
    r = arcs.radius(start, axis_point, axis)
    k = axis / np.linalg.norm(axis)
    assert np.allclose(np.linalg.norm(pos - foot, axis=1), r)  # about the axis' foot
    assert np.allclose([arcs.radius(p, axis_point, axis) for p in pos], r)
    assert np.allclose((pos - start) @ k, 0.0)  # in the plane through start, normal to the axis
    # Equal steps: every chord the same length, 2 r sin(step / 2).
    chords = np.linalg.norm(np.diff(pos, axis=0), axis=1)
    assert np.allclose(chords, 2 * r * math.sin(2.0 / 24 / 2))


def test_arc_carries_the_tool_orientation():
    R0 = arcs.rotation_matrix([1, 1, 0], 0.4)
    _, rot = arcs.arc_waypoints([0, 0, 0], [0, 0, 1], [1, 0, 0], 0.7, 3, orientation_start=R0)
    assert np.allclose(rot[0], R0) and np.allclose(rot[-1], arcs.rotation_matrix([0, 0, 1], 0.7) @ R0)
    with pytest.raises(ValueError):
        arcs.arc_waypoints([0, 0, 0], [0, 0, 1], [1, 0, 0], 0.7, 1)


# --- sign conventions --------------------------------------------------------------------

@pytest.mark.parametrize("side", ["left", "right"])
def test_lever_pressed_down_and_knob_top_toward_hinge(side):
    n = np.array([0.0, -1.0, 0.0])  # toward a robot at y < 0; its right is +x
    toward_hinge = np.array([-1.0 if side == "left" else 1.0, 0.0, 0.0])
    axis = arcs.handle_turn_axis(n, side)
    centre = np.array([0.0, 0.0, 1.0])
    lever_tip = centre + 0.12 * toward_hinge  # levers point toward the hinge
    pos, _, r = arcs.handle_turn_arc(centre, axis, lever_tip, 0.5, 5)
    assert np.all(np.diff(pos[:, 2]) < 0) and np.isclose(r, 0.12)
    knob_top = centre + 0.03 * UP
    pos, _, _ = arcs.handle_turn_arc(centre, axis, knob_top, 0.5, 5)
    assert np.dot(pos[-1] - pos[0], toward_hinge) > 0


@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("opening", ["push", "pull"])
def test_door_swings_away_when_pushed_toward_when_pulled(side, opening):
    n = np.array([0.0, -1.0, 0.0])
    hinge = np.array([-0.45 if side == "left" else 0.45, 0.0, 1.0])
    latch = np.array([-hinge[0] * 0.8, 0.0, 1.0])
    axis = arcs.door_open_axis(UP, side, opening)
    assert np.allclose(axis, arcs.swing_axis_from_geometry(hinge, -UP, latch, n, opening))
    expected = UP if (side == "left") == (opening == "push") else -UP
    assert np.allclose(axis, expected)
    pos, _, r = arcs.door_swing_arc(hinge, axis, latch, 0.0, math.radians(30), 4)
    moved = np.dot(pos[-1] - pos[0], n)
    assert (moved < 0) if opening == "push" else (moved > 0)
    assert np.isclose(r, abs(latch[0] - hinge[0]))


@pytest.mark.parametrize("htype", TYPES)
@pytest.mark.parametrize("side", ["left", "right"])
@pytest.mark.parametrize("opening", ["push", "pull"])
def test_conventions_match_the_generated_doors(htype, side, opening):
    gt, _, _ = _view(htype, opening, side)
    n = gt["door_plane_normal"]
    if gt["spindle_axis"] is not None:
        assert np.allclose(gt["spindle_axis"], arcs.handle_turn_axis(n, side))
    assert np.allclose(gt["hinge_pin_direction"], arcs.door_open_axis(UP, side, opening))


# --- percept -----------------------------------------------------------------------------

def test_percept_from_view_ground_truth_back_to_world():
    gt, view, T_wc = _view("lever", "push", "left")
    p = _world_percept("lever", "push", "left")
    for k in ("rotation_center", "grasp_point", "door_axis_point", "door_plane_point", "finger_points",
              "grip_axis", "spindle_axis", "door_plane_normal", "door_axis_direction"):
        assert np.allclose(getattr(p, k), gt[k], atol=1e-9), k
    assert p.frame == "world" and p.opening == "push" and p.hinge_side == "left"
    assert np.isclose(p.grip_radius, np.linalg.norm(gt["finger_points"][0] - gt["grasp_point"]))
    back = p.transformed(invert(T_wc), frame="camera_optical")
    assert np.allclose(back.grasp_point, view["grasp_point"])
    assert np.allclose(back.spindle_axis, view["spindle_axis"])


@pytest.mark.parametrize("htype", TYPES)
@pytest.mark.parametrize("side", ["left", "right"])
def test_completed_recognition_record_recovers_axes(htype, side):
    gt, _, _ = _view(htype, "push", side)
    p = _world_percept(htype, "push", side, keys=RECOGNITION_KEYS)
    assert p.spindle_axis is None and p.grip_axis is None
    q = p.completed(UP, viewer=[0.0, -2.0, 1.0])
    assert q.hinge_side == side
    if gt["spindle_axis"] is not None:
        assert np.allclose(q.spindle_axis, gt["spindle_axis"], atol=1e-6)
    assert abs(np.dot(q.grip_axis, gt["grip_axis"])) > 1 - 1e-6


def test_percept_rejects_bad_records():
    _, view, _ = _view("knob", "push", "left")
    with pytest.raises(InputError):
        DoorPercept.from_json({**view, "status": "no_door", "error": "no plane"})
    with pytest.raises(InputError):
        DoorPercept.from_json({**view, "type": "doorbell"})
    with pytest.raises(InputError):
        DoorPercept.from_json({k: v for k, v in view.items() if k != "grasp_point"})


# --- grasp pattern -----------------------------------------------------------------------

@pytest.mark.parametrize("htype", TYPES)
@pytest.mark.parametrize("opening", ["push", "pull"])
def test_grasp_pattern_faces_the_door(htype, opening):
    gt, _, _ = _view(htype, opening, "right")
    p = _world_percept(htype, opening, "right").completed(UP, viewer=[0.0, -2.0, 1.0])
    g = GraspPattern.from_percept(p, UP)
    R = g.orientation
    assert np.allclose(R.T @ R, np.eye(3)) and np.isclose(np.linalg.det(R), 1.0)
    n = gt["door_plane_normal"]
    assert np.allclose(R[:, 2], -n) and np.allclose(g.approach, -n)
    d = lambda x: np.dot(x - gt["door_plane_point"], n)  # noqa: E731 - height above the door face
    assert d(g.pre_grasp_point) > d(g.grasp_point) >= 0.0
    assert np.isclose(d(g.pre_grasp_point) - d(g.grasp_point), g.standoff)
    spread = UP if htype == "knob" else gt["grip_axis"]
    assert abs(np.dot(R[:, 0], spread)) > 1 - 1e-6
    assert g.mode == ("press" if (htype, opening) == ("push_bar", "push") else "grasp")
    assert g.grasp_way == ("isosceles" if htype == "lever" else "equilateral")
    assert g.finger_points.shape == (3, 3)


# --- HTN ---------------------------------------------------------------------------------

@pytest.mark.parametrize("htype", TYPES)
@pytest.mark.parametrize("opening", ["push", "pull"])
@pytest.mark.parametrize("side", ["left", "right"])
def test_decomposition_per_type_and_opening(htype, opening, side):
    gt, _, _ = _view(htype, opening, side)
    plan = plan_open_door(_world_percept(htype, opening, side), np.eye(4))
    assert plan.names == EXPECTED[(htype, opening)]
    steps = {s.name: s.params for s in plan.steps}
    n = gt["door_plane_normal"]
    contact = steps["reposition"]["contact"]
    assert contact == ("front_face" if opening == "push" else "back_face")
    assert np.isclose(steps["push"]["end_angle"], math.radians(70.0))
    if "swing" not in steps:
        assert steps["push"]["start_angle"] == 0.0  # pushed from closed
        return
    swing = steps["swing"]
    assert swing["direction"] == opening
    moved = np.dot(np.subtract(swing["waypoints"][-1], swing["waypoints"][0]), n)
    assert (moved < 0) if opening == "push" else (moved > 0)
    assert steps["push"]["start_angle"] == swing["angle"]
    if htype == "lever":
        turn = np.asarray(steps["unlatch"]["waypoints"])
        assert steps["unlatch"]["kind"] == "turn" and np.all(np.diff(turn[:, 2]) < 0)
        assert np.allclose(np.linalg.norm(turn - gt["rotation_center"], axis=1)[0],
                           np.linalg.norm(turn - gt["rotation_center"], axis=1), atol=1e-3)
    if htype == "push_bar":
        assert steps["unlatch"]["kind"] == "press"
        assert steps["unlatch"]["stroke"] > 0.008  # past the bar's unlatch travel
    # The hand starts the swing where a press left it; a turn ends where the door gives,
    # unknown to the plan, so the swing is planned from the grasp.
    if htype == "push_bar":
        assert np.allclose(swing["waypoints"][0], steps["unlatch"]["waypoints"][-1])
    elif "grasp" in steps:
        assert np.allclose(swing["waypoints"][0], steps["grasp"]["tcp_position"])
    if htype in ("lever", "knob"):
        # Turned at most as far as the Mechanisms priors allow, not to a known unlatch angle.
        limit = prior("mechanism.lever_turn_max" if htype == "lever" else "mechanism.knob_turn_max")
        assert steps["unlatch"]["max_angle"] == pytest.approx(limit)


def test_passable_angle_and_unknown_opening():
    p = _world_percept("knob", "pull", "left")
    plan = plan_open_door(p, None, {"passable_angle_deg": 85.0})
    assert np.isclose(plan.steps[-1].params["end_angle"], math.radians(85.0))
    with pytest.raises(PlanningError):
        plan_open_door(DoorPercept.from_json({**_view("knob", "pull", "left")[1], "opening": None}))
    with pytest.raises(ConfigError):
        plan_open_door(p, None, {"passable_deg": 85.0})


def test_plan_json_round_trip_and_text():
    plan = plan_open_door(_world_percept("lever", "pull", "right"))
    text = json.dumps(plan.to_json())
    again = Plan.from_json(json.loads(text))
    assert again == plan and again.names == plan.names
    listing = format_plan(plan)
    assert listing.count("\n") == len(plan.steps)
    for name in plan.names:
        assert name in listing


@pytest.mark.parametrize("htype, opening", [("knob", "push"), ("knob", "pull"), ("pull_handle", "pull")])
@pytest.mark.parametrize("side", ["left", "right"])
def test_swing_turns_about_the_generated_hinge_pin(htype, opening, side):
    """The perceived hinge edge is the front face's; a push door turns about its back
    corner (the generated scene's hinge pin), a pull door about the front one: the held
    swing is planned about the pin, off it by no more than the leaf's thickness differs
    from the assumed one."""
    spec, _ = _scene(htype, opening, side)
    gt, _, _ = _view(htype, opening, side)
    plan = plan_open_door(_world_percept(htype, opening, side), np.eye(4))
    steps = {s.name: s.params for s in plan.steps}
    pin, k = gt["hinge_pin_point"], gt["hinge_pin_direction"]
    tol = abs(spec.door["thickness"] - PlanningConfig().door_thickness) + 1e-3
    assert arcs.radius(steps["swing"]["axis_point"], pin, k) <= tol
    if opening == "push":
        # Planned about the front edge, the hand would miss the pin by the leaf's thickness.
        assert arcs.radius(gt["door_axis_point"], pin, k) > spec.door["thickness"] - 1e-3


def test_planning_in_the_base_frame_matches_the_world():
    """A record in the camera frame, planned in the base frame via T_base_camera, gives
    the same motions as planning in the world with the base's world pose."""
    gt, view, T_wc = _view("lever", "push", "left")
    T_wb = np.eye(4)
    T_wb[:3, :3] = arcs.rotation_matrix(UP, math.pi / 2 + 0.2)  # base x roughly toward the door
    T_wb[:3, 3] = [0.1, -1.4, 0.0]
    in_base = plan_from_record(view, invert(T_wb) @ T_wc, opening="push")
    in_world = plan_open_door(_world_percept("lever", "push", "left"), T_wb)
    assert in_base.names == in_world.names
    for a, b in zip(in_base.steps, in_world.steps):
        for key in ("tcp_position", "waypoints", "base_pose"):
            if key in a.params:
                pa = np.asarray(a.params[key])
                pw = np.asarray(b.params[key])
                if key == "base_pose":
                    assert np.allclose(T_wb @ pa, pw, atol=1e-9)
                else:
                    pa = pa.reshape(-1, 3) @ T_wb[:3, :3].T + T_wb[:3, 3]
                    assert np.allclose(pa, pw.reshape(-1, 3), atol=1e-9), (a.name, key)


def _distance_to_segment(p, a, b):
    t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(p - (a + t * (b - a))))


@pytest.mark.parametrize("htype", TYPES)
@pytest.mark.parametrize("opening", ["push", "pull"])
def test_base_follows_the_hand_clear_of_the_leaf(htype, opening):
    gt, _, _ = _view(htype, opening, "left")
    plan = plan_open_door(_world_percept(htype, opening, "left"))
    push = plan.steps[-1].params
    hand = np.asarray(push["waypoints"])[:, :2]
    base = np.asarray(push["base_waypoints"])
    assert np.allclose(base[:, :2] - hand, base[0, :2] - hand[0])  # constant offset
    assert np.allclose(base[:, 2], base[0, 2])
    hinge = gt["door_axis_point"][:2]
    edge0 = hinge + 2.2 * (gt["grasp_point"][:2] - hinge)  # generous: past the latch edge
    axis = np.asarray(push["axis"])
    for angle, b in zip(np.linspace(push["start_angle"], push["end_angle"], len(base)), base):
        edge = hinge + (arcs.rotation_matrix(axis, angle)[:2, :2] @ (edge0 - hinge))
        leaf = _distance_to_segment(b[:2], hinge, edge)
        assert leaf > 0.25, (angle, leaf)


@pytest.mark.parametrize("side", ["left", "right"])
def test_pull_door_held_to_the_passable_angle(side):
    """With pull_swing_angle_deg = passable_angle_deg the handle is held until the door is
    passable: no push follows, and the base turns round the hinge with the leaf."""
    gt, _, _ = _view("lever", "pull", side)
    plan = plan_open_door(_world_percept("lever", "pull", side), np.eye(4),
                          {"passable_angle_deg": 75.0, "pull_swing_angle_deg": 75.0})
    assert plan.names == ["approach", "pre_grasp", "grasp", "unlatch", "swing", "release"]
    swing = plan.steps[4].params
    assert swing["base_follows"] and np.isclose(swing["angle"], math.radians(75.0))
    base = np.asarray(swing["base_waypoints"])
    hinge = np.asarray(gt["door_axis_point"])[:2]
    hand = np.asarray(swing["waypoints"])[:, :2]
    # A rigid turn about the hinge: distances to the hinge and to the hand stay the same.
    assert np.allclose(np.linalg.norm(base[:, :2] - hinge, axis=1), np.linalg.norm(base[0, :2] - hinge), atol=1e-6)
    assert np.allclose(np.linalg.norm(base[:, :2] - hand, axis=1), np.linalg.norm(base[0, :2] - hand[0]), atol=1e-6)
    turned = (base[-1, 2] - base[0, 2] + math.pi) % (2 * math.pi) - math.pi
    assert np.isclose(abs(turned), math.radians(75.0))
    # The base backs away from the wall as the leaf comes toward it.
    n = np.asarray(gt["door_plane_normal"])[:2]
    assert np.dot(base[-1, :2] - base[0, :2], n) > 0.1
    with pytest.raises(ConfigError):
        plan_open_door(_world_percept("lever", "pull", side), None,
                       {"passable_angle_deg": 75.0, "pull_swing_angle_deg": 80.0})


def test_push_contact_is_in_from_the_latch_edge():
    gt, _, _ = _view("knob", "push", "left")
    plan = plan_open_door(_world_percept("knob", "push", "left"))
    rep = next(s for s in plan.steps if s.name == "reposition").params
    swing = next(s for s in plan.steps if s.name == "swing").params
    hinge = np.asarray(gt["door_axis_point"])
    r_contact = arcs.radius(rep["tcp_position"], hinge, swing["axis"])
    r_grasp = arcs.radius(gt["grasp_point"], hinge, swing["axis"])
    assert np.isclose(r_grasp - r_contact, 0.12, atol=0.02)


# --- second look ---------------------------------------------------------------------------

def _base_camera_mount() -> np.ndarray:
    """T_base_camera like the robot's mast Kinect: 5 cm ahead of the base centre, 22 cm to
    its left, 1.3 m up, looking along the base's x and 15 deg down."""
    T = look_at(np.array([0.05, 0.22, 1.3]), np.array([1.05, 0.22, 1.3 - math.tan(math.radians(15.0))]))
    return T


def _camera_at(base_xy_yaw) -> np.ndarray:
    x, y, yaw = base_xy_yaw
    T_wb = np.eye(4)
    T_wb[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    T_wb[:2, 3] = x, y
    return T_wb @ _base_camera_mount()


def _tilted(record: dict, T_wc: np.ndarray, degrees: float) -> dict:
    """The record with its hinge axis turned `degrees` about the door normal (camera frame)."""
    R = arcs.rotation_matrix(np.asarray(record["door_plane_normal"], float), math.radians(degrees))
    return {**record, "door_axis_direction": (R @ np.asarray(record["door_axis_direction"], float)).tolist()}


@pytest.mark.parametrize("htype", TYPES)
def test_true_hinge_axes_are_credible_and_wrong_fits_are_not(htype):
    gt, view, T_wc = _view(htype, "push", "right")
    up = T_wc[:3, :3].T @ UP
    rec = {**view, "status": "ok"}
    assert look.hinge_credible(rec, up)
    assert not look.hinge_credible(_tilted(rec, T_wc, 6.0), up)
    # An edge fitted in the middle of the leaf: the axis far too near the handle.
    g, a = np.asarray(view["grasp_point"]), np.asarray(view["door_axis_point"])
    assert not look.hinge_credible({**rec, "door_axis_point": (g + 0.45 * (a - g)).tolist()}, up)
    assert not look.hinge_credible({**rec, "status": "no_handle"}, up)


@pytest.mark.parametrize("htype", ["lever", "push_bar"])
@pytest.mark.parametrize("side", ["left", "right"])
def test_look_pose_faces_the_leaf_from_the_look_distance(htype, side):
    gt, view, T_wc = _view(htype, "push", side)
    pose = look.look_base_pose({**view, "status": "ok"}, T_wc, _base_camera_mount())
    cam = _camera_at(pose)
    n = np.asarray(gt["door_plane_normal"])
    p = cam[:3, 3] - np.asarray(gt["door_plane_point"])
    assert np.isclose(p @ n, look.LOOK_DISTANCE, atol=1e-6)
    # The optical axis points at the door, horizontally along its normal.
    z = cam[:3, 2].copy()
    z[2] = 0.0
    assert np.dot(z / np.linalg.norm(z), -n) > 1 - 1e-9
    # Laterally: a handle's leaf middle lies toward the hinge; a push bar is the middle.
    lateral = np.cross(UP, n)  # the robot's right
    shift = float((cam[:3, 3] - np.asarray(gt["grasp_point"])) @ lateral)
    want = 0.0 if htype == "push_bar" else (look.HANDLE_TO_DOOR_MIDDLE if side == "right" else -look.HANDLE_TO_DOOR_MIDDLE)
    assert np.isclose(shift, want, atol=1e-6)
    # Facing the middle of the door's outline instead (a handle seen where there is none).
    middle = _camera_at(look.look_base_pose({**view, "status": "ok"}, T_wc, _base_camera_mount(), on_handle=False))
    assert np.isclose(float((middle[:3, 3] - np.asarray(gt["door_plane_point"])) @ lateral), 0.0, atol=1e-6)
    assert look.look_base_pose({"status": "no_door", "door_plane_normal": None}, T_wc, _base_camera_mount()) is None


@pytest.mark.parametrize("htype", ["lever", "pull_handle"])
@pytest.mark.parametrize("side", ["left", "right"])
def test_look_pose_centred_on_the_handle(htype, side):
    """toward_middle False: the camera stands in front of the handle itself, at the look
    distance, facing the door."""
    gt, view, T_wc = _view(htype, "push", side)
    cam = _camera_at(look.look_base_pose({**view, "status": "ok"}, T_wc, _base_camera_mount(), toward_middle=False))
    n = np.asarray(gt["door_plane_normal"])
    assert np.isclose((cam[:3, 3] - np.asarray(gt["door_plane_point"])) @ n, look.LOOK_DISTANCE, atol=1e-6)
    lateral = np.cross(UP, n)
    assert np.isclose(float((cam[:3, 3] - np.asarray(gt["grasp_point"])) @ lateral), 0.0, atol=1e-6)


def _sees(pose, points, margin_px: int = 8) -> bool:
    """The world points (N, 3) project inside INTR's image, margin_px from its border, from
    the camera of the base pose (the pinhole model of INTR)."""
    cam = _camera_at(pose)
    pc = (np.asarray(points, float) - cam[:3, 3]) @ cam[:3, :3]
    if np.any(pc[:, 2] <= 0.0):
        return False
    u = INTR.fx * pc[:, 0] / pc[:, 2] + INTR.cx
    v = INTR.fy * pc[:, 1] / pc[:, 2] + INTR.cy
    return bool(np.all((u >= margin_px) & (u <= INTR.width - 1 - margin_px)
                       & (v >= margin_px) & (v <= INTR.height - 1 - margin_px)))


@pytest.mark.parametrize("side", ["left", "right"])
def test_the_closer_look_stands_back_until_all_of_a_long_handle_fits_its_view(side):
    """A pull bar of 1.1 m up the leaf is taller than the view at the look distance (480 px at
    f = 525 px span 1.14 m at 1.25 m, tilted 15 deg down from a camera 1.3 m up): the closer
    look faces the bar from farther, where its ends are in view; a short handle keeps the
    usual look; and no look closer than the first one holds the bar: none."""
    gt, view, T_wc = _view("pull_handle", "push", side)
    mount = _base_camera_mount()
    short = {**view, "status": "ok", "length": 0.15}
    pose, d = look.whole_handle_pose(short, T_wc, mount, _sees, farthest=2.0)
    assert d == look.LOOK_DISTANCE and pose == look.look_base_pose(short, T_wc, mount)
    long = {**view, "status": "ok", "length": 1.1}
    pose, d = look.whole_handle_pose(long, T_wc, mount, _sees, farthest=2.5)
    assert look.LOOK_DISTANCE < d <= 2.5
    cam = _camera_at(pose)
    n, g = np.asarray(gt["door_plane_normal"]), np.asarray(gt["grasp_point"])
    assert np.isclose((cam[:3, 3] - np.asarray(gt["door_plane_point"])) @ n, d, atol=1e-6)
    assert np.isclose(float((cam[:3, 3] - g) @ np.cross(UP, n)), 0.0, atol=1e-6)  # facing the bar
    ends = g + np.outer([0.55, -0.55], UP)
    assert _sees(pose, ends)
    nearer = look.look_base_pose(long, T_wc, mount, distance=d - look.LOOK_STEP, toward_middle=False)
    assert not _sees(nearer, ends)
    assert look.whole_handle_pose(long, T_wc, mount, _sees, farthest=look.LOOK_DISTANCE + 0.05)[0] is None


def test_looks_disagree_only_when_both_saw_a_handle_of_another_type():
    a = {"status": "ok", "type": "pull_handle", "grasp_point": [0.0, 0.0, 1.0]}
    assert look.types_disagree(a, {**a, "type": "lever"})
    assert not look.types_disagree(a, dict(a))
    assert not look.types_disagree(a, {"status": "no_handle", "type": None, "grasp_point": None})
    assert not look.types_disagree({**a, "status": "unknown_handle"}, {**a, "type": "knob"})


def test_merged_looks_take_the_credible_hinge_into_the_closer_frame():
    gt, view1, T1 = _view("knob", "push", "left")
    T2 = look_at(np.array([-0.1, -1.15, 1.3]), gt["grasp_point"])
    view2 = view_ground_truth(gt, T2, INTR, "s0", "push")
    rec1, rec2 = {**view1, "status": "ok"}, {**view2, "status": "ok"}
    merged, how = look.merge_looks(rec1, T1, _tilted(rec2, T2, 15.0), T2)
    assert "first look" in how
    for k in ("door_axis_point", "door_axis_direction", "grasp_point"):
        assert np.allclose(merged[k], view2[k], atol=1e-9), k
    merged, how = look.merge_looks(rec1, T1, rec2, T2)
    assert how == "closer look" and np.allclose(merged["grasp_point"], view2["grasp_point"])
    # The closer look saw no handle: the first look's record, in the closer camera's frame.
    merged, _ = look.merge_looks(rec1, T1, {"status": "no_handle", "type": None, "grasp_point": None}, T2)
    for k in ("grasp_point", "rotation_center", "door_plane_normal", "finger_points"):
        assert np.allclose(merged[k], view2[k], atol=1e-9), k


def test_the_grasp_says_how_much_lever_lies_beyond_it():
    """grip_to_tip: the lever's spindle-to-tip length less the grasp point's distance from its
    rotation centre (the ground truth's own length, grasp point and centre); None for a knob."""
    for side in ("left", "right"):
        gt, _, _ = _view("lever", "push", side)
        grasp = next(s for s in plan_open_door(_world_percept("lever", "push", side), np.eye(4)).steps
                     if s.name == "grasp")
        # The generator's grasp point is 0.3 of the length from the free end.
        assert grasp.params["grip_to_tip"] == pytest.approx(0.3 * gt["length"], abs=0.004)
    knob = next(s for s in plan_open_door(_world_percept("knob", "push", "left"), np.eye(4)).steps
                if s.name == "grasp")
    assert knob.params["grip_to_tip"] is None
