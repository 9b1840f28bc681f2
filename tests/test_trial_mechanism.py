"""The trials' knob return spring is a torsion spring: its moment rises with the turn to
the stated figure at full travel, where the generator's position motor resists with the
full figure from the first degree on."""
from __future__ import annotations

from contextlib import contextmanager

import numpy as np
import pybullet as pb
import pytest

from generators.config import load_config
from generators.scene.mechanism import DoorMechanism
from generators.scene.spec import sample_scene
from generators.scene.urdf import build_scene_model
from generators.scene.world import load_scene
from toolkit.trials.mechanism import KNOB_SPRING_TORQUE, TrialMechanism, spring_moment

DT = 1.0 / 240.0


def one_handle_scene(handle_type: str):
    """(spec, scene model) of the first scene of a dataset of one handle type, no closer."""
    cfg = load_config(handles={"types": {handle_type: 1.0}},
                      splits={"train": 1.0, "val": 0, "test": 0, "test_unseen": 0}, door={"closer_probability": 0.0})
    spec = sample_scene(cfg, 0)
    return spec, build_scene_model(spec)


@contextmanager
def staged_world(model):
    """(pybullet client, loaded scene) of `model` in a fresh DIRECT world, gravity on, step DT;
    disconnected on leaving."""
    cid = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=cid)
        pb.setTimeStep(DT, physicsClientId=cid)
        yield cid, load_scene(model, cid)
    finally:
        pb.disconnect(cid)


@pytest.fixture(scope="module")
def knob_scene():
    return one_handle_scene("knob")


def _settle_under(knob_scene, make, torque: float, seconds: float = 1.5):
    """The knob's angle (rad) and latch after `seconds` under an external moment `torque`
    (N·m) about its spindle, turning it away from rest; the mechanism `make(scene)`."""
    spec, model = knob_scene
    with staged_world(model) as (cid, scene):
        mech = make(scene)
        h = scene.joint_index["handle_joint"]
        axis = np.array(pb.getJointInfo(scene.body, h, physicsClientId=cid)[13])
        for _ in range(int(seconds / DT)):
            mech.step()
            R = np.reshape(pb.getMatrixFromQuaternion(pb.getLinkState(scene.body, h, physicsClientId=cid)[5]), (3, 3))
            pb.applyExternalTorque(scene.body, h, (torque * R @ axis).tolist(), pb.WORLD_FRAME, physicsClientId=cid)
            pb.stepSimulation(physicsClientId=cid)
        return mech.handle_position, mech.latched, mech.handle_limits


def test_spring_moment_is_linear_to_the_figure_at_full_travel():
    assert spring_moment(0.6, 1.2, 1.5) == pytest.approx(0.75)
    assert spring_moment(1.2, 1.2, 1.5) == pytest.approx(1.5)
    assert spring_moment(-0.1, 1.2, 1.5) == 0.0


@pytest.mark.parametrize("torque", [0.4, 0.9])
def test_a_knob_turns_as_far_as_its_spring_lets_a_moment_turn_it(knob_scene, torque):
    spec, model = knob_scene
    q, latched, (lo, hi) = _settle_under(knob_scene, lambda s: TrialMechanism(s, spec.door, model.handle.unlatch,
                                                                              "knob"), torque)
    # Hooke: the moment over the spring's rate, the stated figure over the full travel.
    expect = torque / KNOB_SPRING_TORQUE * (hi - lo)
    assert q == pytest.approx(expect, abs=0.01)
    assert latched == (expect < model.handle.unlatch)
    # The generator's motor holds the same knob at rest under the same moment.
    q_motor, _, _ = _settle_under(knob_scene, lambda s: DoorMechanism(s, spec.door, model.handle.unlatch), torque)
    assert q_motor < 0.01


def test_the_knob_returns_to_rest_and_its_stop_holds(knob_scene):
    spec, model = knob_scene
    make = lambda s: TrialMechanism(s, spec.door, model.handle.unlatch, "knob")  # noqa: E731
    q, _, _ = _settle_under(knob_scene, make, 0.0)
    assert abs(q) < 0.01
    q, latched, (_, hi) = _settle_under(knob_scene, make, 10.0)  # far beyond the spring
    assert not latched and q == pytest.approx(hi, abs=0.01)
