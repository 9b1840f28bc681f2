"""One full door-opening trial: scene from a dataset, robot at a sampled start, Kinect scan,
perception (or ground truth), opening policy (the HTN plan by default), execution in pybullet,
verdict. Perception and policy are plug-ins (toolkit.trials.plugins).

With perception in the loop the robot first drives up to a second, closer look (base only,
arm stowed, simulated like every other motion) and plans from the merge of both scans
(`toolkit.planning.look`); the oracle plans from the start.

Frames: world z up, wall face y = 0, robot at y < 0 facing +y (base yaw about pi/2). The
scan and the perception record are in the camera optical frame of the scan the plan came
from; the plan is in the robot's base frame at that scan's time. Lengths metres, angles radians unless a name says _deg; times s.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pybullet as pb
import yaml
from mcap.reader import make_reader

from generators.config import DatasetConfig
from generators.groundtruth import view_check_points, view_ground_truth, world_ground_truth
from generators.scene.spec import SceneSpec
from generators.scene.urdf import build_scene_model
from generators.scene.world import connect, load_scene
from generators.sensor import make_sensor
from generators.sensor.camera import Intrinsics, in_view
from toolkit.io.mcap_scan import depth_to_cloud
from toolkit.planning import look
from toolkit.planning.htn import PlanningError
from toolkit.recognition.records import ScanInput
from toolkit.robot.kinematics import Robot

from .disturb import NONE, Disturbances, believed_base_pose, odometry_error
from .execute import CAUSES, ExecutionFailure, Executor
from .mechanism import TrialMechanism
from .materials import SOLVER_ITERATIONS, set_contact_materials
from .plugins import (PLAN_PASSABLE_DEG, Perception, Policy, PolicyInput, load_perception,  # noqa: F401
                      load_policy, perceive, plugin_name)
from .result import TrialResult
from .verdict import CRITERION_CAUSE, PASSABLE_DEG, judge

# A pull door is pulled all the way by its handle, the base backing away round the hinge:
# released at a smaller angle, a door with a closer swings shut before the hand is behind it.
START_DISTANCE = (1.2, 2.0)  # m, base centre to the wall face
START_LATERAL = (-0.3, 0.3)  # m, base x about the door centre
START_YAW = math.radians(8.0)  # rad, +- about facing the door
PENETRATION_LIMIT = 0.02  # m: deeper robot contact with the floor, wall or frame is a collision
JOINT_TOLERANCE = 0.06  # rad or m beyond a scene joint limit counts as torn


def load_scene_spec(dataset_dir: str | Path, scene_id: str) -> SceneSpec:
    """The SceneSpec stored in the scene's MCAP metadata record 'scene'."""
    path = Path(dataset_dir) / "scenes" / f"{scene_id}.mcap"
    with open(path, "rb") as f:
        for m in make_reader(f).iter_metadata():
            if m.name == "scene":
                spec = m.metadata["spec"]
                return SceneSpec.from_dict(json.loads(spec) if isinstance(spec, str) else spec)
    raise KeyError(f"{path}: no 'scene' metadata")


def load_dataset_config(dataset_dir: str | Path) -> DatasetConfig:
    path = Path(dataset_dir) / "dataset.yaml"
    if not path.is_file():
        return DatasetConfig()
    data = yaml.safe_load(path.read_text()) or {}
    return DatasetConfig.model_validate(data.get("config", data))


def sample_start_pose(spec: SceneSpec, seed: int, attempt: int = 0) -> tuple[float, float, float]:
    """Base (x, y, yaw) in the world: 1.2-2.0 m in front of the wall, facing the door.
    attempt > 0 draws further candidates from their own streams."""
    rng = np.random.default_rng([seed, spec.index, 7] + ([attempt] if attempt else []))
    dist = rng.uniform(*START_DISTANCE)
    x = rng.uniform(*START_LATERAL)
    yaw = math.pi / 2 + rng.uniform(-START_YAW, START_YAW)
    return float(x), float(-dist), float(yaw)


# px a handle keeps from the image's border to count as in view (start pose, closer look).
VIEW_MARGIN_PX = 8
START_TRIES = 50  # start poses drawn until the robot's camera sees the door's edges and handle


def choose_start_pose(spec: SceneSpec, seed: int, model, robot: Robot, intr: Intrinsics,
                      sensor) -> tuple[float, float, float]:
    """The first sampled start pose from which the mast Kinect (arm stowed) sees both door
    edges around the handle's height and the whole handle, as the generator's views do: a
    robot walks up until it sees the door. Falls back to the first draw."""
    must = view_check_points(model, spec)
    for attempt in range(START_TRIES):
        pose = sample_start_pose(spec, seed, attempt)
        if in_view(robot.camera_pose(robot.home_configuration(pose)), intr, sensor, must, margin_px=VIEW_MARGIN_PX):
            return pose
    return sample_start_pose(spec, seed, 0)


def _dist(a, b) -> float | None:
    if a is None or b is None:
        return None
    return float(np.linalg.norm(np.asarray(a, float) - np.asarray(b, float)))


def _hdist(a, b, d) -> float | None:
    """Distance between two axes of direction d (through a and b), metres."""
    if a is None or b is None:
        return None
    v = np.asarray(a, float) - np.asarray(b, float)
    d = np.asarray(d, float) / np.linalg.norm(d)
    return float(np.linalg.norm(v - (v @ d) * d))


def run_trial(dataset_dir: str | Path, scene_id: str, *, oracle: bool = False, seed: int = 0,
              time_limit: float = 90.0, hold: str = "contact", spec: SceneSpec | None = None,
              dataset_config: DatasetConfig | None = None, second_look: bool = True,
              perturb: Callable[[dict[str, Any]], dict[str, Any]] | None = None,
              perception: Perception | None = None, policy: Policy | None = None,
              knob_spring: float | None = None, disturbances: Disturbances = NONE) -> TrialResult:
    """Run one trial on scene `scene_id` of the dataset (or on `spec` when given).

    oracle: plan from the ground truth of the scan's camera pose instead of perception.
    time_limit: simulated seconds for the execution. hold: 'contact' (friction grasp, the
    default) or 'constraint' (the ablation: contact-gated fixed hand-handle constraint;
    recorded in the result).
    second_look: with perception, drive closer and scan again before planning (see
    `_second_look`); the oracle plans from the start. perturb: applied to the planning
    record (camera optical frame) before planning, e.g. an oracle record given perception
    errors of a known size. perception, policy: plug-ins (toolkit.trials.plugins; None: the
    pipeline and the HTN planner), recorded by name in the result. knob_spring: a knob's
    return spring at full travel (N·m; None: the trials' KNOB_SPRING_TORQUE), as when the
    moment a grip transmits is measured against a spring it cannot beat. disturbances:
    closer, hinge friction, handle spring and odometry error (toolkit.trials.disturb; none by
    default), recorded in the result.
    """
    wall0 = time.perf_counter()
    if perception is None and not oracle:
        perception = load_perception()
    policy = policy if policy is not None else load_policy()
    spec = spec if spec is not None else load_scene_spec(dataset_dir, scene_id)
    cfg = dataset_config if dataset_config is not None else load_dataset_config(dataset_dir)
    model = build_scene_model(spec)
    res = TrialResult(scene_id=spec.scene_id, handle_type=spec.handle["type"], opening=spec.door["opening"],
                      hinge_side=spec.door["hinge_side"], oracle=oracle, seed=seed, spec=spec.to_dict(), hold=hold,
                      perception="oracle" if oracle else plugin_name(perception),
                      policy=plugin_name(policy), disturbances=disturbances.columns())
    odometry = odometry_error(disturbances, seed, spec.index)
    res.odometry_error = odometry
    client = connect()
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=client)
        pb.setPhysicsEngineParameter(fixedTimeStep=1.0 / 240, numSolverIterations=SOLVER_ITERATIONS,
                                     physicsClientId=client)
        scene = load_scene(model, client)
        mech = TrialMechanism(scene, spec.door, model.handle.unlatch, spec.handle["type"],
                              disturbances=disturbances,
                              **({} if knob_spring is None else {"knob_spring": knob_spring}))
        robot = Robot(client)
        set_contact_materials(robot, scene)
        mast = _mast_sensor(cfg)
        intr = mast.intrinsics()
        start = choose_start_pose(spec, seed, model, robot, intr, mast)
        robot.set_configuration(robot.home_configuration(start))
        res.start_pose = list(start)
        res.robot_urdf = Path(robot.urdf_path).read_text()
        res.robot_joint_names = list(robot.joint_names)
        res.scene_urdf, res.scene_meshes = model.urdf, model.meshes
        robot.hold()

        # --- scan, and a second, closer look --------------------------------------------
        scan_id = f"{spec.scene_id}_trial{seed}"
        ex = Executor(robot, scene, mech, robot.link_pose("base_link"), time_limit=time_limit, hold=hold,
                      on_sample=res.samples.append)
        ex.referee.passable = math.radians(PASSABLE_DEG)
        res.scan = _scan(scene, robot, intr, cfg, np.random.default_rng([seed, spec.index, 11]), ex.t)
        if oracle:
            record = None
            res.perception_status = "oracle"
        else:
            record = _perceive(perception, res, res.scan, intr, scan_id)
            ex.log("look", f"scan from the start: {record['status']} {record.get('type')}")
            if second_look:
                record = _second_look(ex, record, res, scene, intr, cfg,
                                      np.random.default_rng([seed, spec.index, 11, 1]), scan_id, perception)
            res.perception_status = record["status"]
        T_world_base = robot.link_pose("base_link")
        res.T_world_base = T_world_base
        # The plan goes into the world through the base pose the robot believes it has.
        ex.T = believed_base_pose(T_world_base, odometry)
        T_wc = np.asarray(res.scan["T_world_camera"])
        gt = view_ground_truth(world_ground_truth(model, spec.handle["alpha"]), T_wc, intr, scan_id,
                               spec.door["opening"])
        if oracle:
            record = gt
        if perturb is not None:
            record = perturb(record)
        res.record = record
        res.detected_type = record.get("type")
        if not oracle or perturb is not None:
            res.grasp_error = _dist(record.get("grasp_point"), gt["grasp_point"])
            res.rotation_center_error = _dist(record.get("rotation_center"), gt["rotation_center"])
            res.axis_error = _hdist(record.get("door_axis_point"), gt["door_axis_point"], gt["door_axis_direction"])
        if res.perception_status not in ("ok", "oracle") or record.get("grasp_point") is None:
            return _fail(res, "no_detection", f"perception: {res.perception_status}", wall0, ex)
        if res.detected_type != res.handle_type:
            return _fail(res, "wrong_type", f"detected {res.detected_type}, is {res.handle_type}", wall0, ex)

        # --- plan ---------------------------------------------------------------------
        T_base_camera = np.linalg.solve(T_world_base, T_wc)
        try:
            plan = policy(PolicyInput(record, T_base_camera, spec.door["opening"], ex.sensors))
        except (PlanningError, ValueError, KeyError) as e:
            return _fail(res, "plan_failed", str(e), wall0, ex)
        res.plan = plan.to_json()
        res.plan_steps = plan.names

        # --- execute ------------------------------------------------------------------
        cause, message = None, ""
        try:
            ex.run(plan)
            ex.wait(0.5)
        except ExecutionFailure as e:
            cause, message = e.cause, str(e)
            ex.log("failure", message, cause=cause)
        res.events = [{"t": e.t, "kind": e.kind, "message": e.message, **e.data} for e in ex.events]
        res.planned_paths = ex.planned_paths
        ref = ex.referee
        res.executed_path = np.array(ref.executed_tcp) if ref.executed_tcp else np.zeros((0, 3))
        res.constraint_used = ex.constraint_used
        res.sim_time = ex.t
        res.slips, res.regrasps = ex.ctx.slips, ex.ctx.regrasps
        res.time_to_open = ref.t_passable
        res.door_max_deg = math.degrees(ref.max_door)
        res.door_final_deg = math.degrees(mech.door_angle)
        res.door_let_go_deg = math.degrees(ref.door_let_go)
        res.handle_max = None if mech.handle is None else float(ref.max_handle)
        res.max_finger_force = ref.max_force
        res.max_finger_force_sustained = ref.max_sustained_force
        res.max_static_contact_force = ref.max_static_force
        res.max_penetration = ref.max_penetration
        res.released = not ex.holding_constraint and not ex.touching(1, threshold=0.1)
        torn = _torn(scene, mech, ref)
        if cause is None:
            if torn:
                cause, message = "collision", torn
            elif ref.max_penetration > PENETRATION_LIMIT:
                cause, message = "collision", f"robot penetrated the scene by {1000 * ref.max_penetration:.0f} mm"
            elif res.door_max_deg < PASSABLE_DEG:
                cause, message = "slipped", f"door reached {res.door_max_deg:.1f} deg only"
            elif not res.released:
                cause, message = "slipped", "the hand did not let go"
        res.criteria, res.first_failed = judge(
            executed=cause is None, door_max_deg=res.door_max_deg, door_final_deg=res.door_final_deg,
            door_let_go_deg=res.door_let_go_deg, released=res.released,
            has_closer=mech.has_closer, has_latch=model.handle.unlatch is not None,
            unlatched_by_hand=ref.unlatched_by_hand, max_penetration=ref.max_penetration,
            max_sustained_finger_force=ref.max_sustained_force, constraint_used=ex.constraint_used, hold=hold)
        if cause is None and res.first_failed is not None:
            cause = CRITERION_CAUSE.get(res.first_failed, "slipped")
            message = f"success criterion {res.first_failed!r} not met"
        res.success = res.first_failed is None
        res.cause, res.message = cause, message
        res.wall_time = time.perf_counter() - wall0
        return res
    finally:
        pb.disconnect(client)


def _mast_sensor(cfg: DatasetConfig):
    """The robot's mast sensor: a Kinect v1 with the dataset config's overrides and
    switches, whatever models the dataset's scenes were scanned with."""
    return make_sensor(cfg.sensor, "kinect_v1")


def _scan(scene, robot: Robot, intr: Intrinsics, cfg: DatasetConfig, rng: np.random.Generator,
          t: float) -> dict[str, Any]:
    """One Kinect scan from the robot's camera as it stands: depth (mm, noisy), colour,
    intrinsics, the camera pose in the world from the robot's kinematics, sim time t (s)."""
    T_wc = robot.camera_pose()
    rgb, depth, _labels = scene.render(T_wc, intr)
    depth_mm = _mast_sensor(cfg).apply(depth, intr, rng)
    return {"depth_mm": depth_mm, "rgb": rgb, "K": intr.K, "T_world_camera": T_wc, "t": t}


def _perceive(perception: Perception, res: TrialResult, scan: dict[str, Any], intr: Intrinsics,
              scan_id: str) -> dict[str, Any]:
    """The perception's record of a scan (camera optical frame; plugins.perceive); its wall time
    is added to res.perception_time."""
    t0 = time.perf_counter()
    record = perceive(perception, ScanInput(scan_id, depth_to_cloud(scan["depth_mm"], intr.K, scan["rgb"])))
    res.perception_time += time.perf_counter() - t0
    return record


def _second_look(ex: Executor, first: dict[str, Any], res: TrialResult, scene, intr: Intrinsics,
                 cfg: DatasetConfig, rng: np.random.Generator, scan_id: str,
                 perception: Perception) -> dict[str, Any]:
    """Drive the base (arm stowed) to look.look_base_pose in front of the perceived door,
    scan again (once more, facing the middle of the leaf's outline, when that scan shows no
    handle; or centred on the handle, when it shows a handle of another type than the first
    look's), and merge with the first look (look.merge_looks); res.scan becomes the closer
    scan. A first look that made out neither door nor handle is taken again from
    look.STEP_BACK farther back first. Returns the merged record, in the closer scan's camera
    frame. Without a door plane in the first look, or when the base cannot get there, the
    first record stays."""
    robot = ex.robot
    T_w1 = np.asarray(res.scan["T_world_camera"])
    T_base_camera = np.linalg.solve(robot.link_pose("base_link"), T_w1)
    pose = _closer_pose(ex, first, T_w1, T_base_camera, intr, cfg)
    if pose is None and look.usable(first) and first.get("door_plane_normal") is not None:
        ex.log("look", f"the {first['type']} the first look saw ({first['length']:.2f} m) fits no closer view: "
                       "no second look")
        return first
    if pose is None and not look.usable(first):
        # Neither door nor handle made out: a view cut by the field of view (a long handle
        # from near). Back the base off along its heading and look again, wider.
        x, y, yaw = ex.q_cmd[robot.base_q]
        back = (x - look.STEP_BACK * math.cos(yaw), y - look.STEP_BACK * math.sin(yaw), yaw)
        ex.step_name = "look"
        try:
            scan0, wider = _look_from(ex, back, res, scene, intr, cfg, rng, scan_id, perception)
        except ExecutionFailure as e:
            ex.log("look", f"no wider look: {e}")
            return first
        ex.log("look", f"nothing recognised: the base backs off {look.STEP_BACK:.1f} m and looks again: "
                       f"{wider['status']} {wider.get('type')}")
        first, T_w1 = wider, np.asarray(scan0["T_world_camera"])
        res.scan = scan0
        pose = _closer_pose(ex, first, T_w1, T_base_camera, intr, cfg)
    if pose is None:
        ex.log("look", "no door plane in the first look: no second look")
        return first
    ex.step_name = "look"
    try:
        scan, second = _look_from(ex, pose, res, scene, intr, cfg, rng, scan_id, perception)
        ex.log("look", f"closer scan: {second['status']} {second.get('type')}")
        if not look.usable(second):
            # Centred on a handle seen where there is none (or beside the leaf's middle):
            # once more, centred on the middle of the leaf's outline in the first look.
            pose = look.look_base_pose(first, T_w1, T_base_camera, on_handle=False)
            scan3, third = _look_from(ex, pose, res, scene, intr, cfg, rng, scan_id, perception)
            ex.log("look", f"scan facing the leaf's middle: {third['status']} {third.get('type')}")
            if look.usable(third):
                scan, second = scan3, third
        elif look.types_disagree(first, second):
            # The two looks saw different handles: once more, centred on the handle as the
            # first look saw it, and the type two looks agree on is taken (the closer look's
            # when none agree).
            pose = look.look_base_pose(first, T_w1, T_base_camera, toward_middle=False)
            scan3, third = _look_from(ex, pose, res, scene, intr, cfg, rng, scan_id, perception)
            ex.log("look", f"the looks disagree ({first['type']}, {second['type']}); scan centred on the handle: "
                           f"{third['status']} {third.get('type')}")
            if look.usable(third) and third["type"] == first["type"]:
                scan, second = scan3, third
    except ExecutionFailure as e:
        ex.log("look", f"no closer look: {e}")
        return first
    merged, how = look.merge_looks(first, T_w1, second, scan["T_world_camera"])
    ex.log("look", f"planning from: {how}")
    res.scan = scan
    return merged


def _closer_pose(ex: Executor, first: dict[str, Any], T_w1: np.ndarray, T_base_camera: np.ndarray,
                 intr: Intrinsics, cfg: DatasetConfig) -> tuple[float, float, float] | None:
    """The base pose of the closer look (look.whole_handle_pose): all of the handle the first
    look saw in the mast sensor's view, VIEW_MARGIN_PX from its border, no farther from the
    door than the first look stood; None without a door plane or when no such view is closer."""
    sensor = _mast_sensor(cfg)

    def fits(pose, points) -> bool:
        q = ex.q_cmd.copy()
        q[ex.robot.base_q] = pose
        return in_view(ex.robot.camera_pose(q), intr, sensor, points, margin_px=VIEW_MARGIN_PX)

    if first is None or first.get("door_plane_normal") is None:
        return None
    farthest = abs(float(np.dot(first["door_plane_normal"], first["door_plane_point"])))
    pose, distance = look.whole_handle_pose(first, T_w1, T_base_camera, fits, farthest)
    if pose is not None and distance > look.LOOK_DISTANCE:
        ex.log("look", f"the {first['type']} the first look saw ({first['length']:.2f} m) fits the view from "
                       f"{distance:.2f} m, facing it")
    return pose


def _look_from(ex: Executor, pose, res: TrialResult, scene, intr: Intrinsics, cfg: DatasetConfig,
               rng: np.random.Generator, scan_id: str, perception: Perception) -> tuple[dict[str, Any], dict[str, Any]]:
    """Drive the base to the world pose (x, y, yaw), arm as it is, and scan: (scan, record)."""
    q = ex.q_cmd.copy()
    q[ex.robot.base_q] = pose
    ex.move_to(q, settle=0.3)
    scan = _scan(scene, ex.robot, intr, cfg, rng, ex.t)
    return scan, _perceive(perception, res, scan, intr, scan_id)


def _torn(scene, mech, ex) -> str:
    """A scene joint pushed past its limit (the simulation's sign of a torn part), or ''."""
    for name in ("hinge", "handle_joint"):
        j = scene.joint_index[name]
        info = pb.getJointInfo(scene.body, j, physicsClientId=scene.client)
        if info[2] == pb.JOINT_FIXED:
            continue
        lo, hi = info[8], info[9]
        if name == "hinge":
            lo, hi = 0.0, math.radians(110)
        lo_seen, hi_seen = ex.joint_extremes.get(name, (lo, hi))
        if lo_seen < lo - JOINT_TOLERANCE or hi_seen > hi + JOINT_TOLERANCE:
            return f"{name} driven past its limit ({lo_seen:.3f}..{hi_seen:.3f}, limits {lo:.3f}..{hi:.3f})"
    return ""


def _fail(res: TrialResult, cause: str, message: str, wall0: float, ex: Executor | None = None) -> TrialResult:
    assert cause in CAUSES
    res.cause, res.message, res.success = cause, message, False
    if ex is not None:
        ex.log("failure", message, cause=cause)
        res.events = [{"t": e.t, "kind": e.kind, "message": e.message, **e.data} for e in ex.events]
        res.sim_time = ex.t
    res.wall_time = time.perf_counter() - wall0
    return res
