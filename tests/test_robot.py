"""The door-opening robot: URDF, data-sheet limits, camera frame, whole-body IK and the hand."""
import math

import numpy as np
import pybullet as pb
import pytest

from toolkit.robot import gripper
from toolkit.robot.kinematics import Robot, rotation_error
from toolkit.robot.model import build_robot_urdf

# Data-sheet figures written out again here, so that a slip in model.py shows up.
IIWA_RANGE_DEG = [170, 120, 170, 120, 170, 120, 175]
IIWA_SPEED_DEG_S = [85, 85, 100, 75, 130, 135, 135]
IIWA_TORQUE_NM = [320, 320, 176, 176, 110, 40, 40]
FACING_DOOR = (0.0, -1.2, math.pi / 2)  # base pose in front of a door in the plane y = 0


@pytest.fixture(scope="module")
def client():
    cid = pb.connect(pb.DIRECT)
    yield cid
    pb.disconnect(cid)


@pytest.fixture(scope="module")
def robot(client, tmp_path_factory):
    return Robot(client, FACING_DOOR, cache_dir=tmp_path_factory.mktemp("robot"))


def _pose(position, approach, x_axis) -> np.ndarray:
    T = np.eye(4)
    z = np.asarray(approach, float) / np.linalg.norm(approach)
    x = np.asarray(x_axis, float) - np.dot(x_axis, z) * z
    x /= np.linalg.norm(x)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = x, np.cross(z, x), z, position
    return T


def _errors(robot, q, target):
    T = robot.tcp_pose(q)
    return np.linalg.norm(T[:3, 3] - target[:3, 3]), np.linalg.norm(rotation_error(target[:3, :3], T[:3, :3]))


def test_urdf_loads_with_expected_movable_joints(client, tmp_path):
    path = build_robot_urdf(tmp_path)
    body = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
    try:
        kinds = {}
        for j in range(pb.getNumJoints(body, physicsClientId=client)):
            info = pb.getJointInfo(body, j, physicsClientId=client)
            if info[2] != pb.JOINT_FIXED:
                kinds[info[1].decode()] = info[2]
        assert len(kinds) == 3 + 7 + 8
        assert kinds["base_x"] == kinds["base_y"] == pb.JOINT_PRISMATIC
        assert kinds["base_yaw"] == pb.JOINT_REVOLUTE
        assert sum(n.startswith("iiwa_joint_") for n in kinds) == 7
        hand = [n for n in kinds if n.startswith("sdh_")]
        assert len(hand) == 8 and sum(n.endswith("_base") for n in hand) == 2
        links = {pb.getJointInfo(body, j, physicsClientId=client)[12].decode()
                 for j in range(pb.getNumJoints(body, physicsClientId=client))}
        assert {"kinect_optical", "tcp", "sdh_palm", "iiwa_link_7"} <= links
    finally:
        pb.removeBody(body, physicsClientId=client)


def test_joint_limits_match_data_sheets(robot):
    info = {robot.joint_names[i]: pb.getJointInfo(robot.body, j, physicsClientId=robot.client)
            for i, j in enumerate(robot.joint_indices)}
    for k in range(7):
        i = info[f"iiwa_joint_{k + 1}"]
        assert i[8] == pytest.approx(-math.radians(IIWA_RANGE_DEG[k]))
        assert i[9] == pytest.approx(math.radians(IIWA_RANGE_DEG[k]))
        assert i[11] == pytest.approx(math.radians(IIWA_SPEED_DEG_S[k]))
        assert i[10] == pytest.approx(IIWA_TORQUE_NM[k])
    for name in gripper.BASE_JOINTS:
        assert (info[name][8], info[name][9]) == pytest.approx((0.0, math.pi / 2))
    for name in gripper.FLEX_JOINTS:
        assert (info[name][8], info[name][9]) == pytest.approx((-math.pi / 2, math.pi / 2))
        assert info[name][11] == pytest.approx(math.radians(210))
    assert info["base_x"][11] == pytest.approx(1.0) and info["base_yaw"][11] == pytest.approx(1.0)
    # The Robot's arrays agree with what pybullet loaded.
    for i, name in enumerate(robot.joint_names):
        assert robot.velocity_limits[i] == pytest.approx(info[name][11])
        if name != "base_yaw":
            assert tuple(robot.joint_limits[i]) == pytest.approx((info[name][8], info[name][9]))


def test_numpy_fk_matches_pybullet(robot):
    rng = np.random.default_rng(3)
    q_saved = robot.configuration()
    lo, hi = robot.joint_limits.T
    try:
        for _ in range(3):
            q = rng.uniform(lo, hi)
            q[robot.base_q] = rng.uniform(-2, 2, 3)
            robot.set_configuration(q)
            poses = robot.fk()
            for link, li in robot.link_index.items():
                if li < 0:
                    continue
                s = pb.getLinkState(robot.body, li, computeForwardKinematics=True, physicsClientId=robot.client)
                R = np.array(pb.getMatrixFromQuaternion(s[5])).reshape(3, 3)
                assert np.allclose(poses[link][:3, 3], s[4], atol=1e-5), link
                assert np.allclose(poses[link][:3, :3], R, atol=1e-5), link
    finally:
        robot.set_configuration(q_saved)


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, 2.5])
def test_camera_optical_frame_looks_ahead_of_the_base(robot, yaw):
    q = robot.home_configuration((0.3, -0.4, yaw))
    T = robot.camera_pose(q)
    heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    right = np.cross(heading, [0.0, 0.0, 1.0])
    x, y, z = T[:3, 0], T[:3, 1], T[:3, 2]
    assert z @ heading > math.cos(math.radians(25))  # forward, pitched down slightly
    assert -0.5 < z[2] < 0.0
    assert y[2] < -0.9  # down
    assert x @ right > 0.999  # right
    assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)
    assert T[2, 3] == pytest.approx(1.3, abs=0.05)


def test_ik_reaches_sampled_reachable_poses(robot):
    rng = np.random.default_rng(11)
    lo, hi = robot.joint_limits.T
    q_start = robot.home_configuration(FACING_DOOR, arm="ready")
    ok_count, pos_err, ori_err = 0, [], []
    for _ in range(40):
        q = q_start.copy()
        q[robot.arm_q] = rng.uniform(lo[robot.arm_q], hi[robot.arm_q])
        q[robot.base_q] += rng.uniform([-0.5, -0.5, -0.5], [0.5, 0.5, 0.5])
        target = robot.tcp_pose(q)
        sol, ok, err = robot.solve_ik(target, q0=q_start)
        p, o = _errors(robot, sol, target)
        assert p == pytest.approx(err.position, abs=1e-9) and o == pytest.approx(err.orientation, abs=1e-9)
        assert robot.within_limits(sol)
        if ok:
            ok_count += 1
            pos_err.append(p)
            ori_err.append(o)
            assert p <= 0.005 and o <= 0.05
    assert ok_count >= 38, ok_count
    assert max(pos_err) <= 0.005 and max(ori_err) <= 0.05


@pytest.mark.parametrize("roll", ["lever", "knob"])
def test_ik_reaches_handle_poses_in_front_of_a_door(robot, roll):
    """Handle grasps 0.5-0.8 m ahead of the base at 0.85-1.1 m, hand approaching along +y."""
    bx, by, _ = FACING_DOOR
    q_start = robot.home_configuration(FACING_DOOR)
    # Lever: thumb below the bar, fingers above (TCP x up); knob: fingers closing sideways.
    x_axis = [0.0, 0.0, 1.0] if roll == "lever" else [1.0, 0.0, 0.0]
    for ahead in (0.5, 0.65, 0.8):
        for dx in (-0.2, 0.0, 0.2):
            for z in (0.85, 1.1):
                target = _pose([bx + dx, by + ahead, z], [0.0, 1.0, 0.0], x_axis)
                sol, ok, err = robot.solve_ik(target, q0=q_start)
                assert ok, (ahead, dx, z, err)
                assert err.position <= 0.005 and err.orientation <= 0.05
                assert robot.within_limits(sol)
                # The base stays on the robot's side of the door plane, well clear of it.
                assert sol[robot.base_q[1]] < -0.5


def test_ik_is_deterministic(robot):
    target = _pose([0.1, -0.55, 1.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0])
    q0 = robot.home_configuration(FACING_DOOR)
    a = robot.solve_ik(target, q0=q0)
    # The simulation's state must not leak into the result when q0 is given.
    saved = robot.configuration()
    robot.set_configuration(robot.home_configuration((1.0, 1.0, 0.3), arm="ready"))
    b = robot.solve_ik(target, q0=q0)
    robot.set_configuration(saved)
    assert np.array_equal(a[0], b[0]) and a[1] == b[1] and a[2] == b[2]


def test_ik_moves_the_base_less_with_a_higher_base_weight(robot):
    q0 = robot.home_configuration(FACING_DOOR, arm="ready")
    target = robot.tcp_pose(q0)
    target[:3, 3] += [0.15, 0.05, -0.1]
    moves = []
    for w in (0.2, 20.0):
        sol, ok, _ = robot.solve_ik(target, q0=q0, base_weight=w)
        assert ok
        moves.append(np.linalg.norm(sol[robot.base_q[:2]] - q0[robot.base_q[:2]]))
    assert moves[1] < moves[0]


def _pad_angles(robot, q):
    """Angles (deg) of the three fingertip pads around the palm axis, palm frame."""
    poses = robot.fk(q)
    palm_inv = np.linalg.inv(poses["sdh_palm"])
    out = {}
    for f in ("finger_1", "finger_2", "thumb"):
        p = (palm_inv @ poses[f"sdh_{f}_pad"])[:3, 3]
        out[f] = math.degrees(math.atan2(p[1], p[0]))
    return out


def test_grasp_way_switch_moves_the_finger_bases(robot):
    assert gripper.grasp_way_configuration("isosceles") == pytest.approx([0.0, 0.0])
    assert gripper.grasp_way_configuration("equilateral") == pytest.approx([math.pi / 3] * 2)
    with pytest.raises(ValueError):
        gripper.grasp_way_configuration("spherical")
    q = robot.home_configuration(FACING_DOOR)
    for way in gripper.GRASP_WAYS:
        for name, v in gripper.open_configuration(way).items():
            q[robot.q_index[name]] = v
        a = _pad_angles(robot, q)
        if way == "equilateral":
            # Three pads 120 deg apart around the palm axis.
            gaps = np.diff(sorted(a.values()))
            assert gaps == pytest.approx([120.0, 120.0], abs=1.0)
        else:
            # Fingers 1 and 2 side by side on the +x side, the thumb alone opposite them.
            assert abs(a["finger_1"]) < 60 and abs(a["finger_2"]) < 60
            assert a["finger_1"] == pytest.approx(-a["finger_2"], abs=1e-6)
            assert abs(a["thumb"]) == pytest.approx(180.0, abs=1e-6)


def test_fingers_switch_way_and_grip_a_bar_in_simulation(client, tmp_path):
    """Force-limited finger control in pybullet: switch grasp way, close on a bar, read forces."""
    cid = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, 0, physicsClientId=cid)
        r = Robot(cid, (0.0, 0.0, 0.0), cache_dir=tmp_path)
        q = r.home_configuration((0.0, 0.0, 0.0), arm="ready")
        for name, v in gripper.open_configuration("isosceles").items():
            q[r.q_index[name]] = v
        r.set_configuration(q)
        r.hold()
        gripper.command_fingers(r, gripper.open_configuration("equilateral"))
        for _ in range(240):
            pb.stepSimulation(physicsClientId=cid)
        pos = gripper.hand_joint_positions(r)
        for name in gripper.BASE_JOINTS:
            assert pos[name] == pytest.approx(math.pi / 3, abs=0.02)

        gripper.command_fingers(r, gripper.open_configuration("isosceles"))
        for _ in range(240):
            pb.stepSimulation(physicsClientId=cid)
        T = r.tcp_pose()
        # A fixed bar along the TCP's y axis, between the thumb and the two fingers.
        col = pb.createCollisionShape(pb.GEOM_CYLINDER, radius=0.012, height=0.25, physicsClientId=cid)
        orn = pb.getQuaternionFromEuler([math.pi / 2, 0, 0])  # cylinder axis (z) -> world y
        bar = pb.createMultiBody(0, col, basePosition=T[:3, 3].tolist(), baseOrientation=orn,
                                 physicsClientId=cid)
        assert abs(T[:3, 1] @ [0, 1, 0]) > 0.99
        gripper.command_fingers(r, gripper.close_targets("isosceles"))
        for _ in range(360):
            pb.stepSimulation(physicsClientId=cid)
        forces = gripper.finger_contact_forces(r, bar)
        assert set(forces) == {"finger_1", "finger_2", "thumb"}
        assert all(f > 1.0 for f in forces.values()), forces
        # The pads touch the bar's surface, the thumb opposite the two fingers: across
        # the approach, midway between them lies the bar's axis (the bar's height here).
        touch = gripper.finger_contact_points(r, bar)
        assert set(touch) == {"finger_1", "finger_2", "thumb"}
        for p in touch.values():
            assert np.hypot(p[0] - T[0, 3], p[2] - T[2, 3]) == pytest.approx(0.012, abs=0.003)
        assert (touch["thumb"][2] - T[2, 3]) * (touch["finger_1"][2] - T[2, 3]) < 0
        mid = 0.5 * (touch["thumb"] + 0.5 * (touch["finger_1"] + touch["finger_2"]))
        assert mid[2] == pytest.approx(T[2, 3], abs=0.002)
        pos = gripper.hand_joint_positions(r)
        # The bar stops the fingers short of their targets: the grip is force limited.
        assert pos["sdh_thumb_proximal"] < gripper.CLOSE_PROXIMAL - 0.1
    finally:
        pb.disconnect(cid)


SDH_SPEED_DEG_S = 210  # datasheets.md, every joint of the hand


def test_fingers_close_no_faster_than_the_data_sheet(tmp_path):
    """Opened to closed on nothing: every flexing joint's speed stays at the data sheet's
    210 deg/s (within the solver's overshoot of a few per cent), and the 90 deg of proximal
    travel take at least 90 / 210 s."""
    cid = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, 0, physicsClientId=cid)
        r = Robot(cid, (0.0, 0.0, 0.0), cache_dir=tmp_path)
        q = r.home_configuration((0.0, 0.0, 0.0), arm="ready")
        r.set_configuration(q)
        r.hold()
        idx = [r.joint_index[n] for n in gripper.FLEX_JOINTS]
        gripper.command_fingers(r, gripper.close_targets("equilateral"))
        fastest, steps_to_close = 0.0, None
        travel = gripper.CLOSE_PROXIMAL - gripper.OPEN_PROXIMAL
        for k in range(1, 241):
            pb.stepSimulation(physicsClientId=cid)
            states = pb.getJointStates(r.body, idx, physicsClientId=cid)
            fastest = max(fastest, max(abs(s[1]) for s in states))
            if steps_to_close is None and gripper.hand_joint_positions(r)["sdh_thumb_proximal"] > \
                    gripper.CLOSE_PROXIMAL - 0.02:
                steps_to_close = k
        assert math.degrees(fastest) <= SDH_SPEED_DEG_S * 1.05, math.degrees(fastest)
        assert steps_to_close is not None
        assert steps_to_close / 240 >= (travel - 0.02) / math.radians(SDH_SPEED_DEG_S) - 1 / 240
    finally:
        pb.disconnect(cid)


def _pads_on_the_palm_axis(robot, base_angle: float) -> dict[str, np.ndarray]:
    """Palm-frame positions (m) of the pads of fingers 1 and 2 in the isosceles way with
    `base_angle`, each finger closed (proximal swept, distal at the close target) until its
    pad's centre comes to the palm axis's plane across the closing (palm x = 0)."""
    q = robot.home_configuration(FACING_DOOR)
    out = {}
    for f in ("finger_1", "finger_2"):
        for name, v in gripper.close_targets("isosceles", 0.0).items():
            q[robot.q_index[name]] = v
        for name in gripper.BASE_JOINTS:
            q[robot.q_index[name]] = base_angle
        best = None
        for prox in np.linspace(-0.5, 1.5, 401):
            q[robot.q_index[f"sdh_{f}_proximal"]] = prox
            poses = robot.fk(q)
            p = (np.linalg.inv(poses["sdh_palm"]) @ poses[f"sdh_{f}_pad"])[:3, 3]
            if best is None or abs(p[0]) < abs(best[0]):
                best = p
        out[f] = best
    return out


def test_a_short_levers_base_angle_closes_the_two_fingers_side_by_side(robot):
    """A lever 22 mm long beyond the grasp point (a 73 mm lever grasped 0.3 of its length
    from the tip): side by side (base angle 0) the fingers meet the palm axis's plane 33 mm
    either side of it, past the tip; turned in by gripper.isosceles_base_angle they meet it
    within a phalanx's width and a few millimetres of each other (the hand's forward
    kinematics, not the planar model the angle comes from)."""
    from toolkit.robot import model
    wide = _pads_on_the_palm_axis(robot, 0.0)
    assert abs(wide["finger_1"][1]) == pytest.approx(gripper.ISOSCELES_HALF_SPREAD, abs=0.004)
    theta = gripper.isosceles_base_angle(0.022)
    assert theta is not None and 0.0 < theta <= math.pi / 3
    narrow = _pads_on_the_palm_axis(robot, theta)
    gap = abs(narrow["finger_1"][1] - narrow["finger_2"][1])
    assert model.PHALANX_WIDTH - 0.006 <= gap <= model.PHALANX_WIDTH + 0.012, gap
    # A lever long enough keeps the side-by-side fingers: 100 mm, grasped 30 mm from the tip.
    assert gripper.isosceles_base_angle(0.030) is None and gripper.isosceles_base_angle(None) is None
