"""The trials' pure estimators and the executor's structure: hinge refit, carried base
poses, wall clearance, what the pads tell (lever angle, slip, a test pull), the skill
registry and the sensor boundary."""
from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from toolkit.planning import arcs
from toolkit.planning.base_placement import carried_poses, held_off_wall, push_base_candidates, wall_clearance
from toolkit.planning.contact_sensing import (contact_slip, door_gave, handle_moved, lever_angle_from_contacts,
                                              moment_about_axis, to_hand_frame)
from toolkit.planning.hinge_refit import refit_hinge


def _pose(p, yaw):
    T = np.eye(4)
    T[:3, :3] = arcs.rotation_matrix([0, 0, 1], yaw)
    T[:3, 3] = p
    return T


def test_hinge_refit_recovers_the_true_axis_from_two_hand_poses():
    hinge = np.array([0.4, 0.1, 0.0])
    T0 = _pose([1.2, 0.1, 1.0], 0.3)
    R = arcs.rotation_matrix([0, 0, 1], math.radians(20))
    T1 = _pose(hinge + R @ (T0[:3, 3] - hinge), 0.3 + math.radians(20))
    planned = hinge + [0.05, -0.03, 0.0]  # 6 cm off
    c, turned = refit_hinge(T0, T1, planned, [0, 0, 1], max_shift=0.6)
    assert turned == pytest.approx(math.radians(20), abs=1e-9)
    assert np.allclose(c[:2], hinge[:2], atol=1e-9) and c[2] == planned[2]


def test_hinge_refit_refuses_small_turns_and_implausible_radii():
    T0 = _pose([1.0, 0.0, 1.0], 0.0)
    T_small = _pose([1.0, 0.01, 1.0], math.radians(3))
    c, turned = refit_hinge(T0, T_small, [0, 0, 0], [0, 0, 1], 0.6)
    assert turned is None
    # A pure rotation of the hand in place: the fitted centre is the hand itself (radius 0).
    c, turned = refit_hinge(T0, _pose([1.0, 0.0, 1.0], math.radians(20)), [0, 0, 0], [0, 0, 1], 0.6)
    assert turned is None


def test_carried_poses_turn_base_and_hand_rigidly_about_the_hinge():
    axis_point, axis = np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    T_tcp = _pose([0.8, -0.5, 1.0], 0.2)
    out = carried_poses([0.8, -1.1, math.pi / 2], T_tcp, axis_point, axis, [0.0, math.radians(30)])
    (b0, T0), (b1, T1) = out
    assert np.allclose(b0, [0.8, -1.1, math.pi / 2]) and np.allclose(T0, T_tcp)
    # Distances to the axis kept, the heading turned by the angle, the base-hand offset rigid.
    assert np.hypot(*b1[:2]) == pytest.approx(np.hypot(0.8, -1.1))
    assert b1[2] == pytest.approx(math.pi / 2 + math.radians(30))
    assert np.linalg.norm(T1[:2, 3] - b1[:2]) == pytest.approx(np.linalg.norm(T_tcp[:2, 3] - b0[:2]))


def test_base_held_off_the_wall():
    n, wall = np.array([0.0, -1.0]), np.array([0.0, 0.0, 0.0])
    assert wall_clearance([0.3, -0.2], wall, n) == pytest.approx(0.2)
    b = held_off_wall([0.3, -0.2, 1.0], wall, n, 0.45)
    assert np.allclose(b, [0.3, -0.45, 1.0])
    cands = push_base_candidates([0.0, -0.1, 1.5], [0.3, -0.2, 1.5], wall, n, 0.45)
    assert all(wall_clearance(c, wall, n) >= 0.45 - 1e-12 for c in cands)
    assert np.allclose(cands[0], [0.0, -0.45, 1.5])


def test_lever_angle_from_two_finger_contacts():
    axis_point, axis = np.zeros(3), np.array([0.0, -1.0, 0.0])  # spindle out of a wall y = 0
    grasp = np.array([0.10, -0.06, 0.0])  # lever pointing +x
    for deg in (0.0, 10.0, 30.0):
        a = math.radians(deg)
        d = np.array([math.cos(a), 0.0, -math.sin(a)])  # turned down by deg
        got = lever_angle_from_contacts(0.09 * d, 0.05 * d, axis_point, axis, grasp)
        assert abs(got) == pytest.approx(a, abs=1e-9)
    assert lever_angle_from_contacts(np.zeros(3), [0.0, 0.005, 0.001], axis_point, axis, grasp) is None


def test_slip_from_the_touch_moving_over_the_pads():
    T = _pose([1.0, 0.0, 1.0], 0.5)
    pts = {"finger_1": np.array([1.0, 0.02, 1.0]), "thumb": np.array([1.0, -0.02, 1.0])}
    before = to_hand_frame(T, pts)
    T_moved = _pose([1.0, 0.0, 1.0], 0.5)
    after = to_hand_frame(T_moved, {k: v + [0.0, 0.0, 0.008] for k, v in pts.items()})
    assert contact_slip(before, after) == pytest.approx(0.008)
    # The same world points seen from a hand that moved with them: no slip.
    T2 = _pose([1.1, 0.0, 1.0], 0.5)
    assert contact_slip(before, to_hand_frame(T2, {k: v + [0.1, 0, 0] for k, v in pts.items()})) \
        == pytest.approx(0.0, abs=1e-12)
    assert contact_slip(before, {"thumb": before["thumb"]}) == 0.0  # one finger lifted, the other still
    assert contact_slip(before, {}) == math.inf


def test_slip_needs_the_touch_to_move_under_two_fingers():
    """One finger's touch jumping (its contact passing from the pad to the phalanx's edge)
    is not a slip when read over two fingers; the handle moving under every pad is."""
    before = {"finger_1": np.array([0.0, 0.02, 0.15]), "finger_2": np.array([0.0, -0.02, 0.15]),
              "thumb": np.array([0.03, 0.0, 0.15])}
    jump = dict(before, finger_1=before["finger_1"] + [0.0, 0.0, 0.015])
    assert contact_slip(before, jump) == pytest.approx(0.015)
    assert contact_slip(before, jump, min_fingers=2) == pytest.approx(0.0)
    slid = {k: v + [0.0, 0.012, 0.0] for k, v in before.items()}
    assert contact_slip(before, slid, min_fingers=2) == pytest.approx(0.012)
    # Fewer fingers touching in both than asked: all of them must have moved.
    assert contact_slip(before, {"thumb": before["thumb"] + [0.0, 0.0, 0.02]}, 2) == pytest.approx(0.02)


def test_held_finger_force_ignores_impact_spikes():
    from toolkit.trials.monitor import SUSTAIN_SAMPLES, held_force
    window = np.full((SUSTAIN_SAMPLES, 3), 10.0)
    window[2, 0] = 450.0  # the one-step impulse of a finger meeting the handle
    assert held_force(window) == pytest.approx(10.0)
    window[: SUSTAIN_SAMPLES // 2 + 1, 1] = 60.0  # pressed for most of the window
    assert held_force(window) == pytest.approx(60.0)


def test_pad_force_limit_from_the_data_sheet():
    from toolkit.robot.gripper import pad_force_limit
    # datasheets.md: distal joint 1.4 N m; distal phalanx 0.068 m, pad over its middle 80 %,
    # so the pad's end nearest the joint lies 0.0068 m from it.
    assert pad_force_limit() == pytest.approx(1.4 / 0.0068, rel=1e-6)


def test_door_gives_and_moment_about_the_spindle():
    assert door_gave(0.018, 0.02) and not door_gave(0.004, 0.02) and not door_gave(0.0, 0.0)
    # 10 N tangential at 0.1 m from a z axis: 1 N m.
    assert moment_about_axis([[0.1, 0, 0]], [[0, 10.0, 0]], [0, 0, 0], [0, 0, 1]) == pytest.approx(1.0)


def test_a_hand_sliding_along_a_knob_that_stays_is_not_the_door_giving():
    """A test pull of 20 mm along +y. Holding a door that gives, the touch goes with the
    hand; sliding 18 mm along a latched knob (the door's play 2 mm), the touch stays on
    the knob's widest ring: the hand's own motion reads alike in both."""
    d = np.array([0.0, 1.0, 0.0])
    ring = {f: np.array([0.03 * math.cos(a), 0.0, 1.0 + 0.03 * math.sin(a)])
            for f, a in zip(("finger_1", "finger_2", "thumb"), (0.5, 2.6, 4.7))}
    held = {f: p + 0.02 * d for f, p in ring.items()}
    slid = {f: p + 0.002 * d for f, p in ring.items()}
    assert handle_moved(ring, held, d) == pytest.approx(0.02)
    assert handle_moved(ring, slid, d) == pytest.approx(0.002)
    assert door_gave(handle_moved(ring, held, d), 0.02) and not door_gave(handle_moved(ring, slid, d), 0.02)
    # One finger's touch jumping to its phalanx's edge does not decide.
    jumped = {**held, "thumb": held["thumb"] - 0.03 * d}
    assert handle_moved(ring, jumped, d) == pytest.approx(0.02)
    assert handle_moved(ring, {}, d) is None
    assert handle_moved(ring, {"finger_1": held["finger_1"]}, -2 * d) == pytest.approx(-0.02)


def test_one_skill_per_htn_action():
    from toolkit.planning import htn
    from toolkit.trials.skills import SKILLS
    actions = {"approach", "pre_grasp", "grasp", "press", "unlatch", "swing", "release", "reposition", "push"}
    assert set(SKILLS) == actions
    assert all(hasattr(htn, a) for a in actions)
    assert all(cls.name == name for name, cls in SKILLS.items())


SKILLS_DIR = Path(__file__).resolve().parents[1] / "toolkit" / "trials" / "skills"
SCENE_STATE = {"mech", "latched", "door_angle", "handle_position", "referee", "scene", "joint_index",
               "getJointState", "unlatch"}


def test_skills_read_the_world_only_through_the_robots_sensors():
    """No skill touches the door's mechanism, its joints or the scene's pybullet ids: only
    SkillContext (controller, sensors, hand), which holds none of them."""
    from toolkit.trials.skills import SkillContext
    fields = set(SkillContext.__dataclass_fields__)
    assert not fields & SCENE_STATE
    for path in SKILLS_DIR.glob("*.py"):
        tree = ast.parse(path.read_text())
        names = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
        names |= {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
        assert not names & (SCENE_STATE - {"unlatch"}), (path.name, names & SCENE_STATE)
        imports = {a.name for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) for a in n.names}
        imports |= {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert not any("pybullet" in m or "mechanism" in m or "generators" in m for m in imports), path.name
