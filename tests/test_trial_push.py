"""The palm push's rule for the latch jamb (`jamb_margin`) on the robot's own kinematics:
a wall plane and a jamb placed about the arm of a robot at rest, in the ready pose; and
staged scenes (slow) of pushes on from the hand."""
from __future__ import annotations

import numpy as np
import pybullet as pb
import pytest

from toolkit.robot.kinematics import Robot
from toolkit.robot.model import ARM_AXIS_LINKS
from toolkit.trials.skills.push import JAMB_CLEARANCE, JAMB_DEPTH, jamb_margin


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    """(robot, q, the arm axis's link origins, world): base at the origin facing +x."""
    cid = pb.connect(pb.DIRECT)
    try:
        r = Robot(cid, (0.0, 0.0, 0.0), cache_dir=tmp_path_factory.mktemp("robot"))
        q = r.home_configuration((0.0, 0.0, 0.0), arm="ready")
        poses = r.fk(q)
        yield r, q, np.array([poses[link][:3, 3] for link in ARM_AXIS_LINKS])
    finally:
        pb.disconnect(cid)


def _jamb(wall_x: float, latch_y: float, edge: float):
    """A wall plane x = wall_x facing the robot (-x), the hinge at y = latch_y - edge, the
    latch toward +y: its jamb at y = latch_y."""
    return np.array([wall_x, latch_y - edge, 0.0]), np.array([-1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), edge


def test_an_arm_reaching_across_the_jamb_has_no_margin(arm):
    r, q, pts = arm
    # The wall through the elbow, the jamb 5 cm to the hinge side of it: the elbow is 5 cm or
    # more past it.
    elbow = pts[ARM_AXIS_LINKS.index("iiwa_link_4")]
    assert jamb_margin(r, q, _jamb(elbow[0], elbow[1] - 0.05, 0.8)) <= -0.05 + 1e-9


def test_an_arm_inside_the_doorway_or_in_front_of_the_wall_is_clear(arm):
    r, q, pts = arm
    # The wall through the arm's middle, the jamb a clearance and 5 cm beyond its farthest
    # point toward the latch.
    m = jamb_margin(r, q, _jamb(pts[:, 0].mean(), pts[:, 1].max() + JAMB_CLEARANCE + 0.05, 0.8))
    assert m == pytest.approx(JAMB_CLEARANCE + 0.05, abs=1e-9)
    # The jamb on the arm, but the wall 5 cm beyond the band in front of it that counts.
    assert jamb_margin(r, q, _jamb(pts[:, 0].max() + JAMB_DEPTH + 0.05, pts[:, 1].mean(), 0.8)) == np.inf


@pytest.mark.slow
def test_the_push_on_from_the_hand_slides_toward_the_hinge_before_the_arm_crosses_the_jamb():
    """A 69 mm return lever on a push door with a closer (standard set s000126), perception
    in the loop: the leaf follows the opened hand and the push goes on from there, beside the
    latch edge. Reaching on from there the arm crossed the latch jamb by up to 11 cm, pinned
    on the frame while the leaf pressed a digit with 210-270 N for seconds, and the door
    stalled at 27 deg. The palm slid toward the hinge instead, the arm keeps inside the jamb
    and the push takes the door past passable with the pads within their limit."""
    from toolkit.robot import gripper

    r, pushed = _staged_push("s000126", oracle=False)
    assert any("pushes it on from there" in m for m in pushed), pushed
    crossing = [m for m in pushed if m.startswith("the arm passes -")]
    assert not crossing, crossing
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.door_max_deg >= 70.0 and r.success, (r.cause, r.message, r.door_max_deg)


def _staged_push(scene_id: str, oracle: bool):
    """The trial of a staged lever push door (tests/fixtures/trial_scenes) and its release
    and push messages."""
    import json
    from pathlib import Path

    from generators.config import load_config
    from generators.scene.spec import SceneSpec
    from toolkit.trials.trial import run_trial

    path = Path(__file__).parent / "fixtures" / "trial_scenes" / f"{scene_id}.json"
    spec = SceneSpec.from_dict(json.loads(path.read_text()))
    assert spec.handle["type"] == "lever" and spec.door["opening"] == "push"
    r = run_trial(None, "", oracle=oracle, spec=spec, dataset_config=load_config("configs/datasets/standard.yaml"),
                  time_limit=40.0)
    return r, [e["message"] for e in r.events if e["kind"] in ("release", "push")]


@pytest.mark.slow
def test_a_palm_slid_in_past_its_reach_slides_back_out_along_the_leaf():
    """A return lever on a push door without a closer (standard set s000129), oracle: the
    leaf follows the opened hand 19 cm out from the plan's push radius. Slid in along the
    leaf to keep the arm inside the latch jamb, the palm reached nothing farther on the arc
    three waypoints on and the push ended with the door at 27 deg. Slid back out to where
    it reaches, the push takes the door past passable without the arm crossing the jamb."""
    r, pushed = _staged_push("s000129", oracle=True)
    assert any("pushes it on from there" in m for m in pushed), pushed
    assert not [m for m in pushed if m.startswith("push ends at waypoint")], pushed
    assert not [m for m in pushed if m.startswith("the arm passes -")], pushed
    assert r.door_max_deg >= 70.0 and r.success, (r.cause, r.message, r.door_max_deg)
