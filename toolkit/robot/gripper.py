"""The three-finger hand (in the manner of the Schunk SDH): grasp ways, targets, control, contact.

Joint angles in rad. Finger base angle theta (both coupled base joints take the same value):
0 puts fingers 1 and 2 side by side opposite the thumb (isosceles / parallel grasp way),
pi/3 spaces the three fingers at 120 deg, all closing toward the palm axis (equilateral /
centric grasp way). Positive proximal and distal angles close a finger; negative open it.

The control and contact functions take a `robot` with attributes client, body, joint_index
(name -> pybullet joint index) and link_index (name -> pybullet link index), i.e. a
kinematics.Robot.
"""
from __future__ import annotations

import math

import numpy as np
import pybullet as pb

from . import model

GRASP_WAYS = ("equilateral", "isosceles")
BASE_ANGLE = {"equilateral": math.pi / 3, "isosceles": 0.0}
BASE_JOINTS = ("sdh_finger_1_base", "sdh_finger_2_base")
FLEX_JOINTS = tuple(n for n in model.GRIPPER_JOINTS if not n.endswith("_base"))

# Opening: proximal out by 30 deg and distal back in, so the distal pads stand parallel to the
# approach axis, 2 * (FINGER_CIRCLE + PROXIMAL_LENGTH sin 30 deg) ~ 16 cm apart.
OPEN_PROXIMAL = -math.pi / 6
OPEN_DISTAL = math.pi / 6
# Closing targets lie past any contact on a handle, so the motors stall at their force limit
# and press with the data-sheet moment.
CLOSE_PROXIMAL = math.radians(60.0)
CLOSE_DISTAL = math.radians(30.0)


# The isosceles way's fingers 1 and 2 stand this far (m) either side of the palm axis along
# the grip, and this far (m) from it across, on their sites of the palm circle.
ISOSCELES_HALF_SPREAD = model.FINGER_CIRCLE * math.sin(model.FINGER_SITE_ANGLE["finger_1"])
FINGER_SITE_REACH = model.FINGER_CIRCLE * math.cos(model.FINGER_SITE_ANGLE["finger_1"])


def isosceles_base_angle(grip_to_tip: float | None) -> float | None:
    """The finger base angle (rad) for the isosceles way on a lever with `grip_to_tip` (m) of
    its length beyond the grasp point (the palm axis), or None for the way's own (0).

    Side by side (base angle 0) fingers 1 and 2 close ISOSCELES_HALF_SPREAD either side of
    the palm axis: on a lever so short that the tip-side finger would close wholly beyond
    its tip (farther past it than half a phalanx's width), one finger alone would press
    it. Turned in by theta the two close toward each other, meeting a grip on the palm axis
    ISOSCELES_HALF_SPREAD - FINGER_SITE_REACH tan(theta) either side of it: the angle
    that puts them side by side, a phalanx's width apart, within the equilateral way's."""
    half_width = 0.5 * model.PHALANX_WIDTH
    if grip_to_tip is None or ISOSCELES_HALF_SPREAD - grip_to_tip <= half_width:
        return None
    theta = math.atan2(ISOSCELES_HALF_SPREAD - half_width, FINGER_SITE_REACH)
    return min(theta, BASE_ANGLE["equilateral"])


def pad_force_limit() -> float:
    """The largest normal force (N) on a pad that the finger's drives can react anywhere on
    it: the distal joint's data-sheet moment (datasheets.md) at the pad's end nearest that
    joint. A pad pressed harder for longer than an impact is loaded beyond what the hand's
    drives hold: on a real hand they would be back-driven or its mechanism overloaded."""
    near = 0.5 * model.DISTAL_LENGTH * (1.0 - model.PAD_LENGTH_FRACTION)
    return model.DISTAL_TORQUE / near


def grasp_way_configuration(way: str) -> np.ndarray:
    """Finger base angles (rad) of (sdh_finger_1_base, sdh_finger_2_base) for a grasp way."""
    if way not in BASE_ANGLE:
        raise ValueError(f"grasp way must be one of {GRASP_WAYS}, not {way!r}")
    return np.full(2, BASE_ANGLE[way])


def _hand(way: str, proximal: float, distal: float) -> dict[str, float]:
    out = dict(zip(BASE_JOINTS, grasp_way_configuration(way).tolist()))
    for name in FLEX_JOINTS:
        out[name] = proximal if name.endswith("_proximal") else distal
    return out


def open_configuration(way: str = "equilateral") -> dict[str, float]:
    """Joint name -> angle (rad) of the open hand in the given grasp way."""
    return _hand(way, OPEN_PROXIMAL, OPEN_DISTAL)


def close_targets(way: str = "equilateral", proximal: float = CLOSE_PROXIMAL,
                  distal: float = CLOSE_DISTAL) -> dict[str, float]:
    """Joint name -> position target (rad) for closing the hand on an object.

    The targets are meant to be unreachable once the fingers touch the object: with the
    force-limited position control of command_fingers the grip then presses with the joint
    moment limit.
    """
    return _hand(way, proximal, distal)


def effort_limits() -> dict[str, float]:
    """Joint name -> moment limit (N*m) of the hand's joints, from the data sheet."""
    specs = model.joint_specs()
    return {n: specs[n].effort for n in model.GRIPPER_JOINTS}


def command_fingers(robot, targets: dict[str, float], forces: dict[str, float] | None = None,
                    position_gain: float = 0.3) -> None:
    """Force-limited position control of the hand joints named in `targets` (rad).

    forces: joint name -> maximum motor moment (N*m); default the data-sheet limits. The two
    finger base joints are mechanically coupled on the real hand (one motor); if only one of
    them is given, the other gets the same target.
    """
    targets = dict(targets)
    for a, b in (BASE_JOINTS, BASE_JOINTS[::-1]):
        if a in targets and b not in targets:
            targets[b] = targets[a]
    limits = effort_limits()
    forces = {**limits, **(forces or {})}
    specs = model.joint_specs()
    # Each joint at most at its data-sheet speed (datasheets.md, 210 deg/s): an unlimited
    # position motor of 2 N*m swings a light phalanx into the handle many times faster than
    # the hand can, and the simulator's recovery from the deep contact it makes reads as
    # hundreds of newtons on the pad.
    for n in targets:
        pb.setJointMotorControl2(robot.body, robot.joint_index[n], pb.POSITION_CONTROL,
                                 targetPosition=float(targets[n]), force=float(forces[n]),
                                 positionGain=position_gain, maxVelocity=specs[n].velocity,
                                 physicsClientId=robot.client)


def couple_finger_bases(robot, max_force: float = 50.0) -> int:
    """Tie the two finger base joints together in the simulation, as the real hand's single
    base-rotation motor does; returns the pybullet constraint id.

    A gear constraint (ratio -1 between the knuckle links, whose joint axes are opposite)
    keeps both base angles changing alike, so an object pushing on one finger turns both.
    max_force (N*m) bounds the coupling moment.
    """
    a, b = (robot.link_index[f"sdh_{f}_knuckle"] for f in ("finger_1", "finger_2"))
    c = pb.createConstraint(robot.body, a, robot.body, b, pb.JOINT_GEAR, [0, 0, 1], [0, 0, 0], [0, 0, 0],
                            physicsClientId=robot.client)
    pb.changeConstraint(c, gearRatio=-1, maxForce=max_force, physicsClientId=robot.client)
    return c


def finger_links(finger: str) -> tuple[str, ...]:
    """The links of one finger that can touch an object."""
    p = f"sdh_{finger}"
    return (f"{p}_knuckle", f"{p}_proximal_link", f"{p}_distal_link", f"{p}_pad")


def _finger_contacts(robot, other_body: int, other_link: int | None):
    """(finger, pybullet contact point) for every contact of a finger with `other_body`
    (only its link `other_link` when given), as of the last simulation step."""
    kw = {} if other_link is None else {"linkIndexB": other_link}
    for finger in model.FINGERS:
        for link in finger_links(finger):
            for c in pb.getContactPoints(bodyA=robot.body, bodyB=other_body, linkIndexA=robot.link_index[link],
                                         physicsClientId=robot.client, **kw):
                yield finger, c


def finger_contact_forces(robot, other_body: int, other_link: int | None = None) -> dict[str, float]:
    """Finger name -> summed normal contact force (N) between that finger and `other_body`.

    other_link: restrict to one link of the other body (e.g. the handle link of a door); by
    default all its links count. Forces are those of the last simulation step.
    """
    out = {f: 0.0 for f in model.FINGERS}
    for finger, c in _finger_contacts(robot, other_body, other_link):
        out[finger] += c[9]
    return out


def finger_contact_points(robot, other_body: int, other_link: int | None = None,
                          min_force: float = 0.5) -> dict[str, np.ndarray]:
    """Finger name -> where it touches `other_body` (world, m): the normal-force-weighted
    mean of its contact points, as the tactile pads of the SDH report it; fingers pressing
    less than min_force (N) in all are left out."""
    acc: dict[str, list] = {}
    for finger, c in _finger_contacts(robot, other_body, other_link):
        a = acc.setdefault(finger, [np.zeros(3), 0.0])
        a[0] = a[0] + c[9] * np.asarray(c[6], float)
        a[1] += c[9]
    return {f: p / w for f, (p, w) in acc.items() if w >= min_force}


def hand_joint_positions(robot) -> dict[str, float]:
    """Joint name -> current angle (rad) of the hand's joints."""
    names = list(model.GRIPPER_JOINTS)
    states = pb.getJointStates(robot.body, [robot.joint_index[n] for n in names], physicsClientId=robot.client)
    return {n: s[0] for n, s in zip(names, states)}
