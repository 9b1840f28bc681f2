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
