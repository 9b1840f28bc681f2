"""The palm push's rule for the latch jamb (`jamb_margin`) on the robot's own kinematics:
a wall plane and a jamb placed about the arm of a robot at rest, in the ready pose; and one
staged scene (slow) whose closer swung the pushed leaf back onto the backing-off hand."""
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
def test_a_leaf_struck_ahead_of_the_palm_is_let_go_clear_of_its_closing():
    """A flat push bar on a push door with a closer (standard s000153), perception in the
    loop: the palm's push strikes the leaf ahead of it to 91 deg, and the closer swings it
    back after the hand. Backed off 0.10 m the hand was met by the leaf at 69 deg, the last
    touch short of passable (the door does not stay open, toolkit.trials.verdict); backed
    off PUSH_ON_BACK it is clear of it while the leaf is still passable."""
    import json
    from pathlib import Path

    from generators.config import DatasetConfig
    from generators.scene.spec import SceneSpec
    from toolkit.trials.trial import run_trial
    from toolkit.trials.verdict import PASSABLE_DEG

    path = Path(__file__).parent / "fixtures" / "trial_scenes" / "s000153.json"
    spec = SceneSpec.from_dict(json.loads(path.read_text()))
    assert spec.handle["type"] == "push_bar" and spec.door["closer_stiffness"] > 0
    r = run_trial(None, "", oracle=False, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    assert r.door_max_deg >= PASSABLE_DEG, r.door_max_deg
    assert r.door_let_go_deg >= PASSABLE_DEG, (r.door_let_go_deg, [e["message"] for e in r.events])
    assert r.success, (r.cause, r.message)
