"""Letting go of the handle: open the hand and back it off along its own approach axis; a
door pushed ajar that follows the opened hand (a closer drives it shut) is held there instead,
for the push to go on from the hand (Release._door_on_hand)."""
from __future__ import annotations

import math

import numpy as np

from toolkit.planning.contact_sensing import door_gave, handle_moved
from toolkit.robot import gripper, model

from ..controller import PHYSICS_HZ
from ..grip import FingersSettled
from .base import Skill, SkillContext

RELEASE_RETRIES = 2  # further back-offs while a finger still touches the handle
# m the hand slides toward its thumb's side, the fingers on top open, before the thumb opens.
THUMB_CLEARANCE = 0.025
# s over which a hand that pulled the door open backs off while its fingers open.
OPEN_BACK_TIME = 0.3
# N the handle presses on the opened hand (wrist force), s after the fingers opened: a door
# pushed ajar that presses on like this is driven shut (a closer), beyond what its hinge
# friction and the arm's settling give.
DOOR_ON_HAND_FORCE, DOOR_ON_HAND_WAIT = 6.0, 0.3
# m the opened hand then backs off, in s, to tell a leaf driven shut, which follows it and
# presses on, from a pressed push bar springing back out, which stays behind within its
# stroke of a centimetre or two, and from a lever's return spring pressing up into a finger.
FOLLOW_BACK, FOLLOW_TIME, FOLLOW_SETTLE = 0.03, 0.2, 0.3
# Share of FOLLOW_BACK the touch must move with the hand: on a push bar three quarters, more
# than its stroke, through which a pressed bar springs back out along the back-off; on a lever
# or knob, which turn about their spindles and carry no touch along the back-off by their
# springs, half. A leaf set going from rest lags the back-off: on a lever's push door against a
# size 3 closer (standard s000016) the touch moved 19 mm of the 30 while the leaf pressed on
# with 14-25 N; read as not following, the door re-latched before the palm reached its face.
FOLLOW_SHARE_BAR, FOLLOW_SHARE = 0.75, 0.5
PRESS_READINGS = 12
# s the backed-off hand waits, its pads watched, for a pulled leaf that coasts on after it let
# go: standard s000061's, drawn on from 81.5 to 86 deg, met a finger 0.4 s after the
# back-off, and the trial ended with the hand on the handle.
PULLED_WATCH = 0.6
# s: the longest the hand is given to open before it backs off (a hand that pushed the door
# backs off once its fingers' encoders show them at rest, FingersSettled), and the fingers
# on top before the thumb's side slides clear.
OPEN_TIME_MAX, THUMB_OPEN_TIME_MAX = 0.5, 0.3
# Share of the pad limit at which a finger opening off a turned lever is pressed by the lever
# springing back up under it (standard s000026: finger_1 at 207 N against the 206 N limit
# within 0.05 s of opening, 110-140 N while the hand slid clear); the hand then gives way
# along the wrist force, GIVE_STEP (m) in GIVE_TIME (s) a time, at most GIVE_STEPS times.
GIVE_SHARE, GIVE_STEP, GIVE_TIME, GIVE_STEPS = 0.25, 0.01, 0.04, 4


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
        opened = ctrl.t
        if not pulled and _palm_follows(ctx) and self._door_on_hand(ctx):
            return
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
        # (The fingers' OPEN_TIME_MAX to open, in which the door on the hand was felt for.)
        if pulled:
            ctrl.wait(OPEN_TIME_MAX - OPEN_BACK_TIME)
        else:
            ctx.hand_settles(max(OPEN_TIME_MAX - (ctrl.t - opened), 0.0))
        ctrl.soft = False
        T_now = ctx.plan_tcp()
        ctx.R_hand = np.eye(3)
        back = float(np.linalg.norm(np.subtract(p["retreat_point"], p["release_point"])))
        here = T_now[:3, 3]
        qs, pts = ctx.line(here, here - back * T_now[:3, 2], T_now[:3, :3], 5, "release", base_weight=50.0)
        ctx.planned_paths["release"] = pts
        ctrl.follow(qs, seg_time=0.1)

        def touched() -> bool:
            return ctx.sensors.touching(1, threshold=0.1)

        for _ in range(RELEASE_RETRIES):
            # A finger still feels the handle (caught round a bar), or a pulled leaf, drawn on
            # by the opening fingers, coasts onto it within PULLED_WATCH: open wider and back
            # off again.
            if pulled and not touched():
                ctrl.wait_until(touched, PULLED_WATCH)
            if not touched():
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
    def _door_on_hand(ctx: SkillContext) -> bool:
        """Whether the door the hand pushed ajar presses on the opened hand by more than
        DOOR_ON_HAND_FORCE (wrist force): a closer swings such a leaf shut, and
        re-latches it, within a second of being let go, before a back-off and a reposition
        to its front face end. Still pressed after backing off FOLLOW_BACK, the pads' touch
        carried along with the hand (the leaf follows it), the hand stays there, holding the leaf, and the push goes on
        from there (ctx.door_on_hand); otherwise the release goes on from where it is."""
        ctrl = ctx.ctrl
        ctrl.wait(DOOR_ON_HAND_WAIT)
        T = ctx.robot.tcp_pose(ctrl.q_cmd)

        def pressed() -> float:
            # The median over PRESS_READINGS physics steps: contacts come and go.
            seen = []
            for _ in range(PRESS_READINGS):
                ctrl.wait(0.0)
                seen.append(float(np.linalg.norm(ctx.sensors.wrist_force())))
            return float(np.median(seen))

        if pressed() <= DOOR_ON_HAND_FORCE:
            return False
        back_T = T.copy()
        back_T[:3, 3] = T[:3, 3] - FOLLOW_BACK * T[:3, 2]
        q, ok, _ = ctx.robot.solve_ik(back_T, ctrl.q_cmd, base_weight=50.0, restarts=1)
        if not ok:
            return False
        touch = ctx.sensors.finger_contact_points()
        # (The leaf, from rest, lags the hand's back-off: the settle lets it catch up.)
        ctrl.move_to(q, min_time=FOLLOW_TIME, settle=FOLLOW_SETTLE)
        # The handle came along where the pads' touch moved with the hand (a lever's return
        # spring pressing it up into a finger leaves the touch behind on the lever).
        moved = handle_moved(touch, ctx.sensors.finger_contact_points(), -T[:3, 2])
        back = pressed()
        share = FOLLOW_SHARE_BAR if ctx.handle_type == "push_bar" else FOLLOW_SHARE
        if moved is None or not door_gave(moved, FOLLOW_BACK, share) or back <= DOOR_ON_HAND_FORCE:
            return False
        ctx.door_on_hand = True
        ctx.log("release", f"the door follows the opened hand, pressing on it with {back:.0f} N: the hand "
                           f"holds it and pushes it on from there", pressed_back=back)
        return True

    @staticmethod
    def _clear_thumb(ctx: SkillContext) -> None:
        """In the isosceles way the thumb, closing on where a turned lever no longer was,
        can have curled in behind it: opened there it would sweep the lever, and the door
        with it, back toward shut. The fingers on top open, the hand slides THUMB_CLEARANCE
        toward its thumb's side (-TCP x: the hand closes thumb -> fingers along +x), clear
        of the grip; then the whole hand opens."""
        ctx.grip.open_fingers()
        _give_way(ctx, THUMB_OPEN_TIME_MAX)
        T = ctx.robot.tcp_pose(ctx.ctrl.q_cmd)
        clear = T.copy()
        clear[:3, 3] = T[:3, 3] - THUMB_CLEARANCE * T[:3, 0]
        q, ok, _ = ctx.robot.solve_ik(clear, ctx.ctrl.q_cmd, base_weight=50.0, restarts=1)
        if ok:
            ctx.ctrl.move_to(q, min_time=0.3, settle=0.05)


def _give_way(ctx: SkillContext, max_seconds: float) -> None:
    """While the fingers open (until their encoders are at rest, max_seconds at most), the
    hand gives way to a handle pressing a pad beyond GIVE_SHARE of its limit: it moves along
    the force the wrist sensor reads (world), out of the way of a lever springing back up,
    until no pad is pressed like that; then the fingers are let settle."""
    ctrl = ctx.ctrl
    limit = GIVE_SHARE * gripper.pad_force_limit()
    settled = FingersSettled(ctx.robot, PHYSICS_HZ)
    t0 = ctrl.t

    def pressed() -> bool:
        return max(ctx.sensors.finger_forces().values(), default=0.0) > limit

    ctrl.wait_until(lambda: pressed() or settled(), max_seconds)
    if not pressed():
        return
    for _ in range(GIVE_STEPS):
        if not pressed():
            break
        f = ctx.sensors.wrist_force()
        n = float(np.linalg.norm(f))
        if n == 0.0:
            break
        q = ctx.shifted_ik(GIVE_STEP * f / n)
        if q is None:
            break
        ctx.log("release", f"a pad is pressed by {max(ctx.sensors.finger_forces().values()):.0f} N as the "
                           f"fingers open: the hand gives way along the wrist force")
        ctrl.move_to(q, min_time=GIVE_TIME, settle=0.0)
    ctx.hand_settles(max(max_seconds - (ctrl.t - t0), 0.0))


def _palm_follows(ctx: SkillContext) -> bool:
    """Whether the plan's next steps push the door on with the palm from its front face."""
    rep = ctx.step("reposition")
    return rep is not None and rep.params.get("contact") == "front_face" and ctx.step("push") is not None
