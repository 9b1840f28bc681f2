"""Reaching the handle: approach (where the base will go), pre_grasp (base there, arm
unfolded, hand in front of the handle, shaped for the grasp), grasp (in and close, again
a little deeper or shallower where fewer than two fingers touch), press (palm on a push
bar). Frames and units as in `skills.base`."""
from __future__ import annotations

import math

import numpy as np

from toolkit.robot import gripper

from ..failures import ExecutionFailure
from .base import Skill, SkillContext, pose

FAR_STANDOFF = 0.15  # m behind the pre-grasp pose, where the arm unfolds to
READY_SEED = np.array([0.0, 0.8, 0.0, -1.6, 0.0, -1.0, 0.0])
STOW_SEED = np.array([0.0, -0.3, 0.0, 1.8, 0.0, -1.0, 0.0])
REGRASP_OFFSETS = (-0.012, 0.012)  # m along the approach from the planned grasp point
TOUCH = 0.5  # N on a pad: the finger touches
# s: the longest a hand opening again for another grasp, and one opening for a palm press,
# is waited for before it moves on (it moves on once its fingers are at rest, hand_settles).
REOPEN_TIME_MAX, PRESS_OPEN_TIME_MAX = 0.4, 0.3
# Grips the hand centres itself on after closing (centre_on_grip) before pulling a door open
# by them: fixed handles and bars, which nothing turns afterwards (a push door's held swing
# is short, and its arc leans the handle on the pads the other way). N of wrist force across
# the approach left alone, m/N, m per move, moves.
CENTRED_GRIPS = ("pull_handle", "push_bar")
CENTRE_DEADBAND, CENTRE_ADMITTANCE, CENTRE_STEP, CENTRE_MOVES = 20.0, 1e-4, 0.008, 3
# A knob of a pull door, closed on (its distal joints past it, KNOB_CLOSE_DISTAL), that pushes
# the hand back out along the approach with more than KNOB_OUT_FRACTION of the pads' summed
# normal force: the pads sit on the knob's front slope, ahead of its widest section, their
# normals tilted out by about asin(push / sum) (`deepen_on_knob`). There a 25 mm ball knob
# (standard s000150) pushed the hand out with 35 N of the pads' 61: it turned with the pads
# short of its spring at the unlatch angle, and the test pull drew the hand off it. The
# closed hand slides that much deeper along it, KNOB_DEEPEN_MAX (m) at most: grasped 5 or
# 10 mm deeper, or slid 10 mm deeper closed, the knob was turned past its latch and the
# door pulled open.
KNOB_OUT_FRACTION, KNOB_DEEPEN_MAX = 0.25, 0.010


class Approach(Skill):
    name = "approach"

    def run(self, ctx: SkillContext, p) -> None:
        ctx.approach_base = ctx.world_base(p["base_xy_yaw"])


class PreGrasp(Skill):
    """Base to the handle while the arm unfolds to a point FAR_STANDOFF farther back along
    the approach, then a straight line in to the pre-grasp pose: an
    unfolding arm sweeps wide, and an unlatched door (a pull handle's) swings at a touch.
    The hand is already turned and shaped for the grasp that follows."""

    name = "pre_grasp"

    def run(self, ctx: SkillContext, p) -> None:
        contact = ctx.step("grasp") or ctx.step("press")
        if contact is not None and contact.name == "grasp":
            way = contact.params["grasp_way"]
            ctx.R_hand = ctx.hand_correction(contact.params["tcp_orientation"], way, ctx.to_latch())
            ctx.grip.preshape(way, gripper.isosceles_base_angle(contact.params.get("grip_to_tip"))
                              if way == "isosceles" else None)
            if ctx.grip.base_angle is not None:
                ctx.log("grasp", f"a lever {1000 * contact.params['grip_to_tip']:.0f} mm long beyond the grasp: "
                                 f"the fingers close side by side (base angle "
                                 f"{math.degrees(ctx.grip.base_angle):.0f} deg)")
        T = ctx.world_pose(p["tcp_position"], p["tcp_orientation"])
        ctx.pre_grasp_point = p["tcp_position"]
        far = T.copy()
        far[:3, 3] = T[:3, 3] - FAR_STANDOFF * T[:3, 2]
        ctx.planned_paths["pre_grasp"] = np.array([far[:3, 3], T[:3, 3]])
        robot, ctrl = ctx.robot, ctx.ctrl
        q0 = ctrl.q_cmd.copy()
        q0[robot.base_q] = ctx.approach_base
        q0[robot.arm_q] = READY_SEED
        q = ctrl.ik(far, q0, what="pre-grasp (far)")
        # The base drives there while the arm unfolds, both in one motion: the unfolding
        # (the elbow turning over, some 4 rad of A4) is the longer, and the hand, behind the
        # base's final place until it stops, stays back from the far pose.
        ctrl.move_to(q)
        pts = np.linspace(far[:3, 3], T[:3, 3], 4)
        qs = ctrl.ik_path([pose(x, T[:3, :3]) for x in pts[1:]], ctrl.q_cmd, base_weight=50.0, what="pre-grasp")
        ctrl.follow(qs, seg_time=0.15)


def centre_on_grip(ctx: SkillContext) -> None:
    """The closed hand moved across its approach the way the handle pushes it (the wrist
    force across the approach, beyond CENTRE_DEADBAND, times CENTRE_ADMITTANCE, at most
    CENTRE_STEP per move, CENTRE_MOVES moves): a grip planned a few millimetres beside the
    handle's true place leaves the stiff arm pressing one finger on it with over a hundred
    newtons, unbalanced by the others, and the handle works its way out of the hand under
    the pull that follows."""
    ctrl, sensors = ctx.ctrl, ctx.sensors
    for _ in range(CENTRE_MOVES):
        T = ctx.robot.tcp_pose(ctrl.q_cmd)
        z = T[:3, 2]
        f = sensors.wrist_force()
        f = f - (f @ z) * z
        mag = float(np.linalg.norm(f))
        if mag <= CENTRE_DEADBAND:
            return
        d = min(CENTRE_ADMITTANCE * (mag - CENTRE_DEADBAND), CENTRE_STEP) * f / mag
        q = ctx.shifted_ik(d)
        if q is None:
            return
        ctrl.move_to(q, min_time=0.2, settle=0.1)
        ctx.log("grasp", f"the handle pushes the hand {mag:.0f} N across the approach: the hand moves "
                         f"{1000 * float(np.linalg.norm(d)):.0f} mm its way", force=mag)


def deepen_on_knob(ctx: SkillContext, p, approach: np.ndarray, forces: dict[str, float]) -> None:
    """A knob pushing the closed hand back out along `approach` (plan frame, unit, into the
    door) by more than KNOB_OUT_FRACTION of the pads' summed normal force `forces` (N) is
    gripped deeper (see KNOB_OUT_FRACTION), the closed hand sliding in along it, the fingers
    closed again there: by where the widest section lies on a round knob whose pads touch
    it at their distance r from the approach line through the TCP with normals tilted out
    by asin(push / sum), r tan(tilt), KNOB_DEEPEN_MAX at most."""
    sensors = ctx.sensors
    a = ctx.world_R(approach)
    total = sum(forces.values())
    out = -float(sensors.wrist_force() @ a)
    if total <= 0 or out <= KNOB_OUT_FRACTION * total:
        return
    tilt = math.asin(min(out / total, 1.0))
    x = sensors.tcp_pose()[:3, 3]
    radii = [float(np.linalg.norm(np.cross(c - x, a))) for c in sensors.finger_contact_points().values()]
    if not radii:
        return
    depth = min(float(np.median(radii)) * math.tan(tilt), KNOB_DEEPEN_MAX)
    # Slid in closed: opened, the uncurled fingertips touched the scene beside the knob 7 mm
    # short of the depth asked (standard s000150), and moved in open regardless, a finger
    # pressed 210 N (s000017).
    ctx.in_from_here(ctx.plan_tcp()[:3, 3] + depth * approach, p["tcp_orientation"], "deepen", n=3)
    again = ctx.close_hand()
    ctx.log("grasp", f"the knob pushes the hand out {out:.0f} N of the pads' {total:.0f}: the pads are ahead of "
                     f"its widest section; the closed hand slid {1000 * depth:.0f} mm deeper, pads "
                     + ", ".join(f"{v:.0f}" for v in again.values()) + " N", push_out=out, deeper=depth)
    if touching_fingers(again) < 2:
        raise ExecutionFailure("slipped", f"the fingers do not hold the knob taken deeper (forces {again})")


def touching_fingers(forces: dict[str, float]) -> int:
    return sum(f > TOUCH for f in forces.values())


def regrasp(ctx: SkillContext, p, why: str) -> dict[str, float]:
    """Open, go in along the approach to the planned grasp point from where the hand is now,
    close again: after a slip or a grasp that missed. Returns the pads' forces."""
    ctx.regrasps += 1
    ctx.grip.preshape(ctx.grip.way, ctx.grip.base_angle)
    ctx.hand_settles(REOPEN_TIME_MAX)
    ctx.in_from_here(p["tcp_position"], p["tcp_orientation"], "regrasp", n=3)
    forces = ctx.close_hand()
    ctx.log("regrasp", f"{why}: the hand opened and closed again on the handle", forces=forces)
    return forces


class Grasp(Skill):
    """In along the approach to the grasp point and close. Where fewer than two fingers
    touch the handle (a grasp point estimated too deep puts the fingertips on the door
    face, too shallow closes them in front of the grip) the hand opens and tries again
    REGRASP_OFFSETS (m) along the approach from there."""

    name = "grasp"

    def run(self, ctx: SkillContext, p) -> None:
        ctx.grip.way = p["grasp_way"]
        ctx.ctrl.wait(0.2)
        ctx.in_from_here(p["tcp_position"], p["tcp_orientation"], "grasp")
        forces = ctx.close_hand()
        ctx.log("grasp", "fingers closed", forces=forces)
        approach = np.asarray(p["tcp_position"], float) - np.asarray(ctx.pre_grasp_point, float)
        approach /= np.linalg.norm(approach)
        for off in REGRASP_OFFSETS:
            if touching_fingers(forces) >= 2:
                break
            ctx.grip.preshape(ctx.grip.way, ctx.grip.base_angle)
            ctx.hand_settles(REOPEN_TIME_MAX)
            target = np.asarray(p["tcp_position"], float) + off * approach
            ctx.in_from_here(target, p["tcp_orientation"], "regrasp", n=3)
            forces = ctx.close_hand()
            ctx.log("grasp", f"fingers closed again {1000 * off:+.0f} mm along the approach", forces=forces)
        if touching_fingers(forces) < 2:
            raise ExecutionFailure("slipped", f"the fingers do not hold the handle (forces {forces})")
        swing = ctx.step("swing")
        pulled = ctx.hold == "contact" and swing is not None and swing.params["direction"] == "pull"
        if pulled and ctx.handle_type in CENTRED_GRIPS:
            centre_on_grip(ctx)
        if pulled and ctx.handle_type == "knob":
            deepen_on_knob(ctx, p, approach, forces)
        ctx.attach()
        ctx.ctrl.soft = True


class Press(Skill):
    name = "press"

    def run(self, ctx: SkillContext, p) -> None:
        ctx.grip.open("equilateral")
        ctx.hand_settles(PRESS_OPEN_TIME_MAX)
        ctx.in_from_here(p["tcp_position"], p["tcp_orientation"], "press")
        ctx.ctrl.soft = True
