"""Letting go of the handle: open the hand and back it off along its own approach axis."""
from __future__ import annotations

import math

import numpy as np

from toolkit.robot import gripper, model

from .base import Skill, SkillContext

RELEASE_RETRIES = 2  # further back-offs while a finger still touches the handle
# m the hand slides toward its thumb's side, the fingers on top open, before the thumb opens.
THUMB_CLEARANCE = 0.025
# s over which a hand that pulled the door open backs off while its fingers open.
OPEN_BACK_TIME = 0.3
# s: the longest the hand is given to open before it backs off (a hand that pushed the door
# backs off once its fingers' encoders show them at rest, FingersSettled), and the fingers
# on top before the thumb's side slides clear.
OPEN_TIME_MAX, THUMB_OPEN_TIME_MAX = 0.5, 0.3


def tip_advance(ctx: SkillContext) -> float:
    """m by which the fingertips reach farther along the approach once the hand is open than
    they do now (encoders; each finger a proximal and a distal phalanx in its flexing plane,
    the proximal joint's angle from the approach, the distal's relative to it): a hand
    curled round a pulled bar or knob uncurls its tips onto the leaf behind it."""
    now = gripper.hand_joint_positions(ctx.robot)
    opened = gripper.open_configuration(ctx.grip.way)

    def reach(q, finger):
        a, d = q[f"{finger}_proximal"], q[f"{finger}_distal"]
        return model.PROXIMAL_LENGTH * math.cos(a) + model.DISTAL_LENGTH * math.cos(a + d)

    fingers = {n.rsplit("_", 1)[0] for n in gripper.FLEX_JOINTS}
    return max(0.0, max(reach(opened, f) - reach(now, f) for f in fingers))


class Release(Skill):
    """Open the hand and back it off along its own approach axis, from where it is: the
    plan's release point assumed the planned arc, which a re-estimated hinge or the
    compliant arm leave a few centimetres away."""

    name = "release"

    def run(self, ctx: SkillContext, p) -> None:
        ctrl = ctx.ctrl
        ctx.detach()
        # The compliant arm lags its command by up to the swing's HELD_BACK, loading the
        # handle through the grip: opened like that, the arm springs to its command and
        # drives an open finger into the handle (behind a bar, it drags the door along).
        # The command goes to where the encoders read the arm first.
        ctrl.q_cmd = ctx.sensors.joint_positions()
        ctrl.wait(0.1)
        if ctx.grip.way == "isosceles":
            self._clear_thumb(ctx)
        swing = ctx.step("swing")
        pulled = swing is not None and swing.params.get("direction") == "pull"
        ctx.grip.open()
        if pulled:
            # The leaf stands behind the handle, free to turn back: struck by the opening
            # tips it swings toward shut. The hand backs off by their advance as they open
            # (the fingers still behind the handle draw the door on, the way it opens).
            T = ctx.robot.tcp_pose(ctrl.q_cmd)
            back_T = T.copy()
            back_T[:3, 3] = T[:3, 3] - tip_advance(ctx) * T[:3, 2]
            q, ok, _ = ctx.robot.solve_ik(back_T, ctrl.q_cmd, base_weight=50.0, restarts=1)
            if ok:
                ctrl.move_to(q, min_time=OPEN_BACK_TIME, settle=0.0)
        if pulled:
            ctrl.wait(OPEN_TIME_MAX - OPEN_BACK_TIME)
        else:
            ctx.hand_settles(OPEN_TIME_MAX)
        ctrl.soft = False
        T_now = ctx.plan_tcp()
        ctx.R_hand = np.eye(3)
        back = float(np.linalg.norm(np.subtract(p["retreat_point"], p["release_point"])))
        here = T_now[:3, 3]
        qs, pts = ctx.line(here, here - back * T_now[:3, 2], T_now[:3, :3], 5, "release", base_weight=50.0)
        ctx.planned_paths["release"] = pts
        ctrl.follow(qs, seg_time=0.1)
        for _ in range(RELEASE_RETRIES):
            # A finger still feels the handle (caught round a bar): open wider and back off again.
            if not ctx.sensors.touching(1, threshold=0.1):
                break
            ctx.log("release", "a finger still touches the handle: the hand opens wider and backs off again")
            ctx.grip.open_wider()
            ctrl.wait(0.3)
            T = ctx.robot.tcp_pose(ctrl.q_cmd)
            back_T = T.copy()
            back_T[:3, 3] = T[:3, 3] - back * T[:3, 2]
            q, ok, _ = ctx.robot.solve_ik(back_T, ctrl.q_cmd, base_weight=50.0, restarts=1)
            if not ok:
                break
            ctrl.move_to(q, settle=0.1)

    @staticmethod
    def _clear_thumb(ctx: SkillContext) -> None:
        """In the isosceles way the thumb, closing on where a turned lever no longer was,
        can have curled in behind it: opened there it would sweep the lever, and the door
        with it, back toward shut. The fingers on top open, the hand slides THUMB_CLEARANCE
        toward its thumb's side (-TCP x: the hand closes thumb -> fingers along +x), clear
        of the grip; then the whole hand opens."""
        ctx.grip.open_fingers()
        ctx.hand_settles(THUMB_OPEN_TIME_MAX)
        T = ctx.robot.tcp_pose(ctx.ctrl.q_cmd)
        clear = T.copy()
        clear[:3, 3] = T[:3, 3] - THUMB_CLEARANCE * T[:3, 0]
        q, ok, _ = ctx.robot.solve_ik(clear, ctx.ctrl.q_cmd, base_weight=50.0, restarts=1)
        if ok:
            ctx.ctrl.move_to(q, min_time=0.3, settle=0.05)
