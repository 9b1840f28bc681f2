"""Waits that end on what the robot senses: a closing hand is done once its fingers'
encoders show them at rest (grip.FingersSettled), on a knob-sized sphere between the pads or
on nothing, sooner than the fixed time it used to be given; where it ended, the fingers
stand within a degree of where they still stand a second later (the simulation's own later
state is the reference), and on the sphere all three pads press on it."""
from __future__ import annotations

import math

import pybullet as pb
import pytest

from toolkit.robot import gripper
from toolkit.robot.kinematics import Robot
from toolkit.trials.controller import PHYSICS_HZ, TrajectoryController
from toolkit.trials.grip import FingersSettled, GripController
from toolkit.trials.materials import HANDLE_FRICTION, SOLVER_ITERATIONS
from toolkit.trials.monitor import RobotSensors
from toolkit.trials.skills.base import CLOSE_TIME_MAX

REST = math.radians(1.0)  # rad: a finger this near its later angle is at rest
LATER = 1.0  # s after the wait ended, where the fingers' rest is read


@pytest.fixture(scope="module")
def urdf_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("robot")


def _close(urdf_dir, sphere_radius: float | None):
    """Preshape, then close the equilateral way on a fixed sphere of `sphere_radius` (m) at
    the TCP (None: on nothing) until the fingers settle. Returns (seconds waited, largest
    flex angle short of its closing target (rad), largest flex angle change
    over the LATER seconds after (rad), pads' forces where the wait ended (N))."""
    cid = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        pb.setPhysicsEngineParameter(fixedTimeStep=1.0 / PHYSICS_HZ, numSolverIterations=SOLVER_ITERATIONS,
                                     physicsClientId=cid)
        robot = Robot(cid, (0.0, 0.0, 0.0), cache_dir=urdf_dir)
        robot.set_configuration(robot.home_configuration((0.0, 0.0, 0.0), arm="ready"))
        robot.hold()
        body = -1
        if sphere_radius is not None:
            col = pb.createCollisionShape(pb.GEOM_SPHERE, radius=sphere_radius, physicsClientId=cid)
            body = pb.createMultiBody(0, col, basePosition=robot.tcp_pose()[:3, 3].tolist(), physicsClientId=cid)
            pb.changeDynamics(body, -1, lateralFriction=HANDLE_FRICTION, physicsClientId=cid)
        ctrl = TrajectoryController(robot, lambda: pb.stepSimulation(physicsClientId=cid))
        grip = GripController(robot)
        sensors = RobotSensors(robot, body, -1)
        grip.preshape("equilateral")
        ctrl.wait(0.5)
        grip.close()
        waited = ctrl.wait_until(FingersSettled(robot, PHYSICS_HZ), CLOSE_TIME_MAX)
        q1 = gripper.hand_joint_positions(robot)
        forces = sensors.finger_forces() if sphere_radius is not None else {}
        ctrl.wait(LATER)
        q2 = gripper.hand_joint_positions(robot)
        targets = gripper.close_targets("equilateral")
        short = max(abs(q1[n] - targets[n]) for n in gripper.FLEX_JOINTS)
        drift = max(abs(q2[n] - q1[n]) for n in gripper.FLEX_JOINTS)
        return waited, short, drift, forces
    finally:
        pb.disconnect(cid)


def test_a_hand_closing_on_a_knob_is_done_when_its_fingers_rest_on_it(urdf_dir):
    waited, _, drift, forces = _close(urdf_dir, 0.025)
    assert waited < CLOSE_TIME_MAX, waited
    assert drift < REST, math.degrees(drift)
    assert len(forces) == 3 and min(forces.values()) > 1.0, forces


def test_a_hand_closing_on_nothing_is_done_when_its_fingers_reach_their_targets(urdf_dir):
    waited, short, drift, _ = _close(urdf_dir, None)
    # The fingers went the whole way first: the wait did not end before they got there.
    assert short < 2 * REST, math.degrees(short)
    assert waited < CLOSE_TIME_MAX, waited
    assert drift < REST, math.degrees(drift)


def test_a_wait_whose_condition_never_comes_ends_at_its_limit(urdf_dir):
    cid = pb.connect(pb.DIRECT)
    try:
        robot = Robot(cid, (0.0, 0.0, 0.0), cache_dir=urdf_dir)
        ctrl = TrajectoryController(robot, lambda: pb.stepSimulation(physicsClientId=cid))
        assert ctrl.wait_until(lambda: False, 0.25) == pytest.approx(0.25, abs=1.0 / PHYSICS_HZ)
        assert ctrl.t == pytest.approx(0.25, abs=1.0 / PHYSICS_HZ)
    finally:
        pb.disconnect(cid)
