"""Trial disturbances: an EN 1154 closer holds a staged door with the standard's moments, the
odometry error moves the believed base pose by the drawn amount (the same draw for the same
seed), and a bad setting is refused in one line."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pybullet as pb
import pytest

from test_trial_mechanism import DT, one_handle_scene, staged_world
from toolkit.errors import ConfigError
from toolkit.trials.disturb import Disturbances, believed_base_pose, odometry_error, parse_disturbances
from toolkit.trials.mechanism import TrialMechanism

# EN 1154:1996 Table 1, power sizes 1-4: least closing moment with the door 0-4 deg and 88-92 deg
# open, largest opening moment between 0 and 60 deg (N·m).
EN1154 = {1: (9.0, 3.0, 26.0), 2: (13.0, 4.0, 36.0), 3: (18.0, 6.0, 47.0), 4: (26.0, 9.0, 62.0)}


@pytest.fixture(scope="module")
def pull_door():
    """A door with a fixed pull handle (no latch) and no closer of its own."""
    return one_handle_scene("pull_handle")


def _hinge_moment(pull_door, disturbances: Disturbances, angle: float, velocity: float = 0.0) -> float:
    """The mean moment (N·m, opening positive) a hinge motor needs over 0.5 s to hold the door at
    `angle` rad (velocity 0) or to drive it open at `velocity` rad/s from `angle`."""
    spec, model = pull_door
    with staged_world(model) as (cid, scene):
        mech = TrialMechanism(scene, spec.door, model.handle.unlatch, spec.handle["type"], disturbances=disturbances)
        pb.resetJointState(scene.body, mech.hinge, angle, velocity, physicsClientId=cid)
        seen = []
        for i in range(int(0.5 / DT)):
            if velocity == 0.0:
                pb.setJointMotorControl2(scene.body, mech.hinge, pb.POSITION_CONTROL, targetPosition=angle,
                                         force=500.0, physicsClientId=cid)
            else:
                pb.setJointMotorControl2(scene.body, mech.hinge, pb.VELOCITY_CONTROL, targetVelocity=velocity,
                                         force=500.0, physicsClientId=cid)
            mech.step()
            pb.stepSimulation(physicsClientId=cid)
            if i > 24:
                seen.append(pb.getJointState(scene.body, mech.hinge, physicsClientId=cid)[3])
        return float(np.mean(seen))


@pytest.mark.parametrize("size", [1, 2, 3, 4])
def test_a_closer_of_a_power_size_holds_the_door_with_the_standards_moments(pull_door, size):
    closed, open_, opening_max = EN1154[size]
    d = Disturbances(closer=size)
    assert _hinge_moment(pull_door, d, math.radians(2.0)) == pytest.approx(closed, rel=0.03)
    assert _hinge_moment(pull_door, d, math.radians(90.0)) == pytest.approx(open_, rel=0.03)
    # Opened at a walking pace the closer resists more than it closes, and no more than the
    # standard's largest opening moment (the door's own hinge damping adds a little).
    opening = _hinge_moment(pull_door, d, math.radians(10.0), velocity=0.5)
    assert closed * 0.9 < opening <= opening_max


def test_no_closer_and_the_scenes_own(pull_door):
    assert abs(_hinge_moment(pull_door, Disturbances(closer=0), math.radians(30.0))) < 0.5
    spec, model = pull_door
    with staged_world(model) as (_, scene):
        door = dict(spec.door, closer_stiffness=4.0)
        own = TrialMechanism(scene, door, None, "pull_handle")
        off = TrialMechanism(scene, door, None, "pull_handle", disturbances=Disturbances(closer=0))
        assert own.has_closer and not off.has_closer and off.closer == 0.0
        stiff = TrialMechanism(scene, door, None, "pull_handle", disturbances=Disturbances(hinge_friction=5.0))
        assert stiff.friction == pytest.approx(5.0 * spec.door["hinge_friction"])


def test_the_odometry_error_moves_the_believed_pose_by_the_draw():
    d = Disturbances(odometry_xy=0.03, odometry_yaw=math.radians(2.0))
    err = odometry_error(d, seed=4, scene_index=17)
    assert err == odometry_error(d, seed=4, scene_index=17)
    assert err != odometry_error(d, seed=5, scene_index=17)
    yaw = 1.4
    T = np.eye(4)
    T[:3, :3] = [[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]]
    T[:3, 3] = [0.2, -1.5, 0.0]
    B = believed_base_pose(T, err)
    dx, dy, dyaw = err
    # The offset is in the base frame: rotated by the base's yaw into the world.
    shift = np.array([dx * math.cos(yaw) - dy * math.sin(yaw), dx * math.sin(yaw) + dy * math.cos(yaw), 0.0])
    np.testing.assert_allclose(B[:3, 3] - T[:3, 3], shift, atol=1e-12)
    assert math.atan2(B[1, 0], B[0, 0]) == pytest.approx(yaw + dyaw, abs=1e-12)
    # Over many trials the draws have the stated spread; none at all without the disturbance.
    draws = np.array([odometry_error(d, 0, i) for i in range(2000)])
    np.testing.assert_allclose(draws.std(axis=0), [0.03, 0.03, math.radians(2.0)], rtol=0.08)
    assert odometry_error(Disturbances(), 0, 3) == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("text, says", [
    ("closer=5", "closer"), ("closer=2.5", "closer"), ("hinge_friction=0", "hinge_friction"),
    ("handle_spring=-1", "handle_spring"), ("odometry_yaw=nan", "odometry_yaw"), ("stiffness=2", "unknown key"),
    ("closer", "key=value")])
def test_a_bad_disturbance_is_refused_in_one_line(text, says):
    with pytest.raises(ConfigError) as e:
        parse_disturbances(text)
    assert says in str(e.value) and "\n" not in str(e.value)


def test_disturbances_parse_and_label():
    d = parse_disturbances("closer=3, hinge_friction=2")
    assert (d.closer, d.hinge_friction, d.handle_spring) == (3, 2.0, 1.0)
    assert d.label == "closer=3,hinge_friction=2"
    assert parse_disturbances(None).label == "none"
    assert parse_disturbances("closer=scene").closer is None


def test_the_study_reports_each_level_with_its_intervals():
    from evaluation.studies.disturbances import level_rows
    levels = [("none", Disturbances(closer=0)), ("EN 3", Disturbances(closer=3))]
    ok = [True] * 18 + [False] * 6
    tables = {"closer=0": pd.DataFrame({"scene_id": [f"s{i}" for i in range(24)], "success": ok,
                                        "cause": [None] * 18 + ["slipped"] * 6})}
    rows = level_rows("closer", levels, tables, np.random.default_rng(0))
    assert len(rows) == 1  # a level not run is left out
    r = rows[0]
    assert (r["success"], r["n"], r["causes"]) == (18, 24, {"slipped": 6})
    # Wilson score interval of 18/24 at 95 %, by its formula.
    z, n, p = 1.959964, 24, 0.75
    mid, half = (p + z * z / (2 * n)) / (1 + z * z / n), z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    np.testing.assert_allclose(r["wilson95"], [mid - half, mid + half], atol=1e-4)
    lo, hi = r["bootstrap95"]
    assert lo < 0.75 < hi and 0.5 < lo and hi <= 1.0
