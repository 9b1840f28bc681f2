"""Swinging the door open by the held handle: a push door by the hand's arc about the hinge
from where it is; a pull door by carrying the whole robot round the hinge with the leaf,
the hinge re-estimated from the hand's own path after the first part of the arc.

Whether the door came along is read from the robot's sensors: a latched or stuck door holds
the compliant hand back from its commanded path (encoders); a hand no longer touching the
handle (pads) has slipped. Frames world, metres, radians, seconds.
"""
from __future__ import annotations

import math

import numpy as np

from toolkit.planning import arcs
from toolkit.planning.base_placement import carried_poses
from toolkit.planning.hinge_refit import MIN_TURN, refit_hinge, turn_about_vertical
from toolkit.robot import gripper
from toolkit.robot.model import FINGER_SITE_ANGLE

from ..controller import PHYSICS_HZ
from ..failures import ExecutionFailure
from .base import Skill, SkillContext, pose

# rad/s, mean door speed while the base is carried round the hinge: SWING_RATE in the first
# carry, which takes the leaf out of its frame, SWING_RATE_OPEN in those after it, the latch
# clear. A carry's cosine blend peaks at an acceleration of pi^2/2 rate^2 / angle, which the
# grip must give the leaf: at 0.3 rad/s a lever (the standard set's s000030) slid out of the
# hand in the third carry; at 0.25 it held.
SWING_RATE, SWING_RATE_OPEN = 0.2, 0.25
# Past the first carry the joints may peak at this fraction of their data-sheet velocities
# (datasheets.md): SWING_RATE_OPEN paces the carry, not the soft arm's own speed.
CARRY_PEAK_SPEED = 1.0
# The first part of a carried swing, after which the hinge axis is re-estimated from the
# hand's path (rad), and the largest credible correction of the planned axis (m).
HINGE_REFIT_ANGLE = math.radians(20.0)
HINGE_REFIT_MAX = 0.6
# m between the commanded and the measured TCP at the end of the swing: the door held the
# hand back.
HELD_BACK = 0.04
# m of it at a waypoint of a held push swing: the hand has met the frame (Swing._push_held).
# A free swing lags 0.1-0.2 mm; against the jamb's lining the lag runs 0.5, 1.1, 2.3, 6.7 mm
# over four waypoints while the digit's load rises past the pads' limit.
PUSH_HELD_BACK = 0.001
# Share of the pad's force limit (gripper.pad_force_limit) at which a held push swing stops:
# a grip presses 15-25 N per pad, a digit caught against the lining climbs past the limit
# within a few hundredths of a second, and the criterion judges 0.2 s held.
PAD_GUARD = 0.5
# m the hand is turned back along the hinge arc, from where the encoders read it, in s, when
# a held push swing stops: held where it stopped, the digit stayed wedged between the handle
# and the lining with 290 N for the 0.15 s before the knob's turn back began (standard
# s000180, perception in the loop), past the criterion's 0.2 s held.
EASE_BACK, EASE_TIME = 0.005, 0.05
# N a digit of the hand holding a knob presses on the scene beside it (the leaf, the lining)
# at the end of a held push swing, beyond which the knob is turned back before the hand
# lets go (Swing._push_held); a free grip reads nothing there.
FRAME_TOUCH = 10.0
# A pulled knob's grip settles, once the door gives, to the way's own distal target
# (skills/unlatch.py): the distal phalanges uncurl and their tips, behind the knob, meet the
# leaf. Pressing on it they drove it back toward shut, 5.7 to 2.9 deg, a pad at 230-290 N for
# 0.25 s (standard s000199). Over TIPS_TIME (s), while a digit bears more than FRAME_TOUCH on
# the scene beside the knob, the hand draws back along its approach TIPS_STEP (m) per
# TIPS_STEP_TIME (s), TIPS_BACK_MAX (m) at most (`Swing._clear_tips`): the way the leaf opens.
# At 2 or 4 mm a step the leaf no longer closed, but a pad still held 216-229 N over the
# criterion's 0.2 s there; at 6 mm, 191-202 N.
TIPS_TIME, TIPS_STEP, TIPS_STEP_TIME, TIPS_BACK_MAX = 0.3, 0.006, 0.02, 0.04
# Carries of a pulled door beyond the target angle's share of HINGE_REFIT_ANGLE parts: each
# re-fit may find a little less turned than commanded (the compliant hand lags the leaf).
CARRY_MARGIN = 2
# A carry that turns the hand by less than this share of its commanded angle has stalled:
# the leaf no longer comes along (caught, blocked, or out of the hand).
STALL_SHARE = 0.25
# The carried robot yields along the leaf to the handle's push across the grip (the wrist
# force along the hinge-to-hand direction, its part across the grip's axis): the stiff arm
# carried on a circle a few millimetres off the handle's own presses a vertical bar
# sideways into the two fingers on one side with a hundred newtons, against the one thumb
# on the other, within the first 2 deg, and the bar works its way out past the thumb. A
# grip along the leaf (a lever, a horizontal bar) is pushed along its length, which no
# finger stands across: yielding there slides the hand along it, off a short lever. N left alone,
# (m/s)/N beyond, m/s and m at most; and no farther than RADIAL_LAG (m) ahead of the hand
# along that direction (encoders): a push that the hand does not give way to is not a
# few millimetres of path error.
RADIAL_DEADBAND, RADIAL_ADMITTANCE, RADIAL_SPEED, RADIAL_SHIFT = 10.0, 5e-4, 0.05, 0.08
RADIAL_LAG = 0.005


def arc_path(ctx: SkillContext, p, what: str, angle: float, base_weight=None, n: int = 10) -> list[np.ndarray]:
    """Configurations along the plan's arc (axis_point, axis in the plan frame) started from
    the commanded TCP pose and turned by `angle` (rad): the hand keeps whatever it holds as
    it is now."""
    ctrl = ctx.ctrl
    T0 = ctx.robot.tcp_pose(ctrl.q_cmd)
    c, k = ctx.world(p["axis_point"]), ctx.world_R(p["axis"])
    pos, rot = arcs.arc_waypoints(arcs.foot_on_axis(T0[:3, 3], c, k), k, T0[:3, 3], angle, n, T0[:3, :3])
    ctx.planned_paths.setdefault(what, np.array([ctx.world(w) for w in p["waypoints"]]))
    return ctrl.ik_path([pose(x, R) for x, R in zip(pos[1:], rot[1:])], ctrl.q_cmd, base_weight=base_weight,
                        what=what)


def arc_from_here(ctx: SkillContext, p, what: str, angle: float, seg_time: float, base_weight=None,
                  n: int = 10) -> None:
    """The hand along arc_path."""
    ctx.ctrl.follow(arc_path(ctx, p, what, angle, base_weight, n), seg_time=seg_time)


def lag(ctx: SkillContext) -> float:
    """m between the commanded and the measured TCP (encoders)."""
    return float(np.linalg.norm(ctx.robot.tcp_pose(ctx.ctrl.q_cmd)[:3, 3] - ctx.sensors.tcp_pose()[:3, 3]))


def carried(ctx: SkillContext, c: np.ndarray, k: np.ndarray, angle: float, n: int) -> list[np.ndarray]:
    """Configurations that carry the whole robot, as commanded now, round the hinge axis
    through c along k (world) by 0 < t <= `angle` (rad) in n equal steps: the base turns
    with the leaf and the arm keeps its joints, so the hand keeps its grip on the handle
    and the base its clearance from the leaf. Each is refined by whole-body IK on the
    carried TCP pose (exact for a vertical axis; a tilted estimate is absorbed by the arm)."""
    ctrl, robot = ctx.ctrl, ctx.robot
    q0 = ctrl.q_cmd.copy()
    bq = robot.base_q
    idx = robot.ik_q
    out, q = [], q0
    for base, T in carried_poses(q0[bq], robot.tcp_pose(q0), c, k, np.linspace(0.0, angle, n + 1)[1:]):
        seed = q.copy()
        seed[idx] = q0[idx]
        seed[bq] = base
        q = ctrl.ik(T, seed, base_weight=1.0, what="swing (base carried)")
        out.append(q)
    return out


class RadialYield:
    """The base's (x, y) correction (m, world) of a carry: integrated at every physics step
    from the wrist force along the hinge-to-hand direction (horizontal, from the axis
    through c along k) less its part along the grip's axis (`grip`: that axis in the TCP
    frame, turning with the hand), RADIAL_ADMITTANCE beyond RADIAL_DEADBAND, at most
    RADIAL_SPEED and RADIAL_SHIFT in all, RADIAL_LAG ahead of the hand. Moving the base
    moves the whole robot, the arm's joints as they are: the hand follows the handle's own
    circle."""

    def __init__(self, ctx: SkillContext, c: np.ndarray, k: np.ndarray, grip: np.ndarray):
        self.ctx, self.c, self.k, self.grip = ctx, c, k, np.asarray(grip, float)
        self.shift = np.zeros(2)
        self.q = np.zeros(ctx.robot.dof)

    def __call__(self) -> np.ndarray:
        ctx = self.ctx
        T = ctx.sensors.tcp_pose()
        x = T[:3, 3]
        r = x - arcs.foot_on_axis(x, self.c, self.k)
        r[2] = 0.0
        norm = float(np.linalg.norm(r))
        if norm > 1e-6:
            g = T[:3, :3] @ self.grip
            r = r / norm
            r = (r - (r @ g) * g)[:2]
            push = float(ctx.sensors.wrist_force()[:2] @ r)
            excess = math.copysign(max(abs(push) - RADIAL_DEADBAND, 0.0), push)
            ahead = float((ctx.robot.tcp_pose(ctx.ctrl.q_cmd)[:2, 3] - x[:2]) @ r)
            if excess * ahead > 0 and abs(ahead) >= RADIAL_LAG:
                excess = 0.0
            speed = min(RADIAL_ADMITTANCE * abs(excess), RADIAL_SPEED)
            self.shift += math.copysign(speed, excess) * r / PHYSICS_HZ
            size = float(np.linalg.norm(self.shift))
            if size > RADIAL_SHIFT:
                self.shift *= RADIAL_SHIFT / size
        self.q[ctx.robot.base_q[:2]] = self.shift
        return self.q


def grip_axis_in_hand(ctx: SkillContext) -> np.ndarray:
    """The held grip's axis in the TCP frame (unit): the planned grasp's spread (its x, along
    a bar or lever) or, for a knob, its approach (the spindle), through the hand's
    correction of that grasp (ctx.R_hand)."""
    axis = np.array([0.0, 0.0, 1.0]) if ctx.handle_type == "knob" else np.array([1.0, 0.0, 0.0])
    return np.asarray(ctx.R_hand, float).T @ axis


def carry(ctx: SkillContext, c, k, angle: float, rate: float = SWING_RATE) -> None:
    # About 4 deg per segment: the joint-space straight lines between the carried
    # configurations then stay within a few millimetres of the arc. `rate` (rad/s) of door
    # speed on average; SWING_RATE in the first carry: slow enough at the start that the
    # leaf, not a pressed push bar's spring, gives way to the first pull.
    n = max(2, int(math.ceil(math.degrees(angle) / 4.0)))
    comply = RadialYield(ctx, c, k, grip_axis_in_hand(ctx)) if ctx.hold == "contact" else None
    ctx.ctrl.sweep(carried(ctx, c, k, angle, n), min_time=angle / rate, offset=comply,
                   peak=None if rate <= SWING_RATE else CARRY_PEAK_SPEED)
    if comply is not None and np.any(comply.shift):
        ctx.log("swing", f"the base yielded {1000 * float(np.linalg.norm(comply.shift)):.0f} mm along the leaf "
                         f"to the handle's push", radial_shift=float(np.linalg.norm(comply.shift)))


class Swing(Skill):
    name = "swing"

    def run(self, ctx: SkillContext, p) -> None:
        if p.get("base_follows"):
            self._pull(ctx, p)
        elif ctx.hold == "contact" and ctx.step("grasp") is not None:
            # (The constraint ablation's welded hand lags from the first waypoint on: it
            # keeps the plain swing.)
            self._push_held(ctx, p)
        else:
            arc_from_here(ctx, p, "swing", p["angle"], seg_time=0.2, base_weight=20.0)
        ctx.ctrl.wait(0.2)
        held = lag(ctx)
        if held > HELD_BACK:
            raise ExecutionFailure("latch_not_freed", f"the door held the hand {1000 * held:.0f} mm back from "
                                                      f"its path after the swing")
        if ctx.hold == "contact" and ctx.step("grasp") is not None and not ctx.sensors.touching(1):
            ctx.slips += 1
            ctx.log("slip", "the hand no longer touches the handle at the end of the swing")

    def _push_held(self, ctx: SkillContext, p) -> None:
        """A push door swung by the handle in the hand, the hand watched at every waypoint
        for being held back or a digit pressed hard: a handle sits a backset from the latch
        edge, and the digits on its latch side (the two fingers round a vertical bar, the
        digit a knob's turn brought round) meet the jamb's lining as the leaf swings in.
        Held back by more than PUSH_HELD_BACK, or a pad pressed beyond PAD_GUARD of what the
        finger's drives react at two of the last three waypoints (the median of the pads'
        readings over each; a digit caught between handle and lining), the hand stops and
        eases back EASE_BACK along its arc at once (`_ease_back`), the door ajar and its
        latch clear of the strike; a knob is turned back (untwisting the digit out from
        between knob and lining, which would drag the door shut as the hand lets go), as it
        is at the end of a swing that ran its whole arc with a digit bearing more than
        FRAME_TOUCH on the scene beside the knob; the palm pushes the door on from there (the
        plan's release, reposition and push)."""
        ctrl = ctx.ctrl
        guard = PAD_GUARD * gripper.pad_force_limit()
        recent: list[bool] = []
        readings: list[float] = []
        # The pads read at every physics step, a waypoint judged by their median: a contact
        # being made reads as a one-step impulse, a digit caught in stick-slip as a force
        # that comes and goes, low at some waypoints' ends.
        ctrl.watch = lambda: readings.append(max(ctx.sensors.finger_forces_any().values()))
        try:
            path = arc_path(ctx, p, "swing", p["angle"], base_weight=20.0, n=40)
            # The plain swing's pace (10 waypoints of 0.2 s), watched four times as often.
            for i, q in enumerate(path):
                readings.clear()
                ctrl.move_to(q, min_time=0.05, settle=0.0)
                held = lag(ctx)
                pressed = float(np.median(readings)) if readings else 0.0
                recent = (recent + [pressed > guard])[-3:]
                if held > PUSH_HELD_BACK or sum(recent) >= 2:
                    break
            else:
                ctrl.wait(0.1)
                beside = ctx.sensors.finger_force_off_handle() if ctx.handle_type == "knob" else 0.0
                if beside > FRAME_TOUCH:
                    # Opened there, the digit against the lining is pushed onto it and
                    # drags the knob, and the leaf with it, back toward shut as the hand
                    # backs off (standard s000102: 190 N, the door from 11.7 to 7.7 deg).
                    ctx.log("swing", f"a digit bears {beside:.0f} N on the scene beside the knob at "
                                     "the end of the swing: the knob is turned back")
                    self._turn_back(ctx)
                return
        finally:
            ctrl.watch = None
        knob = ctx.handle_type == "knob"
        ctx.log("swing", f"the hand is held {1000 * held:.1f} mm back, a pad pressed {pressed:.0f} N, at "
                         f"waypoint {i + 1}: the swing ends there"
                         + (" and the knob is turned back" if knob else ""), held_back=held, pressed=pressed)
        self._ease_back(ctx, p)
        ctrl.wait(0.1)
        if knob:
            self._turn_back(ctx)

    @staticmethod
    def _ease_back(ctx: SkillContext, p) -> None:
        """The hand from where it is (encoders) EASE_BACK back along its arc about the plan's
        hinge, toward shut: the digit that met the lining comes off it at once. Where no IK
        solution is found the command goes to where the hand is."""
        ctrl = ctx.ctrl
        ctrl.q_cmd = ctx.sensors.joint_positions()
        T = ctx.sensors.tcp_pose()
        c, k = ctx.world(p["axis_point"]), ctx.world_R(p["axis"])
        radius = arcs.radius(T[:3, 3], c, k)
        if radius <= EASE_BACK:
            return
        back = -math.copysign(EASE_BACK / radius, p["angle"])
        pos, rot, _ = arcs.door_swing_arc(c, k, T[:3, 3], 0.0, back, 2, T[:3, :3])
        q, ok, _ = ctx.robot.solve_ik(pose(pos[-1], rot[-1]), ctrl.q_cmd, base_weight=50.0, restarts=0)
        if ok:
            ctrl.move_to(q, min_time=EASE_TIME, settle=0.0)

    @staticmethod
    def _turn_back(ctx: SkillContext) -> None:
        """The hand rolled about its approach (the knob's spindle: a knob is grasped on its
        axis) back toward the roll it grasped with, holding the knob, as far as the first
        roll that puts a digit on the hinge side and the other two 60 deg either side of the
        latch side (the farthest all three stand from the lining); not past the grasp's
        roll (the knob at rest). Without a latch side known, back to the grasp's roll."""
        grasp = ctx.step("grasp")
        T = ctx.robot.tcp_pose(ctx.ctrl.q_cmd)
        x, y, z = T[:3, 0], T[:3, 1], T[:3, 2]
        x0 = (ctx.world_R(grasp.params["tcp_orientation"]) @ ctx.R_hand)[:, 0]
        x0 = x0 - (x0 @ z) * z
        roll = math.atan2(float(np.cross(x, x0) @ z), float(x @ x0))
        to_latch = ctx.to_latch()
        if to_latch is not None:
            hinge = math.atan2(-float(to_latch @ y), -float(to_latch @ x))
            rolls = [(hinge - a + math.pi) % (2 * math.pi) - math.pi for a in FINGER_SITE_ANGLE.values()]
            back = [r for r in rolls if r * roll >= 0 and abs(r) <= abs(roll) + 1e-6]
            roll = min(back, key=abs) if back else roll
        ctx.log("swing", f"the hand rolls {math.degrees(roll):.0f} deg back about the knob", roll=roll)
        target = T.copy()
        target[:3, :3] = arcs.rotation_matrix(z, roll) @ T[:3, :3]
        q, ok, _ = ctx.robot.solve_ik(target, ctx.ctrl.q_cmd, base_weight=50.0, restarts=1)
        if ok:
            ctx.ctrl.move_to(q, min_time=0.6, settle=0.2)

    @staticmethod
    def _clear_tips(ctx: SkillContext) -> None:
        """The hand drawn back along its approach while a digit presses the scene beside
        the pulled knob (see TIPS_TIME); nothing where none does."""
        ctrl, sensors = ctx.ctrl, ctx.sensors
        T = ctx.robot.tcp_pose(ctrl.q_cmd)
        back, most, t_end = 0.0, 0.0, ctrl.t + TIPS_TIME
        while ctrl.t < t_end:
            beside = sensors.finger_force_off_handle()
            most = max(most, beside)
            if beside <= FRAME_TOUCH or back + TIPS_STEP > TIPS_BACK_MAX + 1e-9:
                ctrl.wait(TIPS_STEP_TIME)
                continue
            target = T.copy()
            target[:3, 3] = T[:3, 3] - (back + TIPS_STEP) * T[:3, 2]
            q, ok, _ = ctx.robot.solve_ik(target, ctrl.q_cmd, base_weight=50.0, restarts=0)
            if not ok:
                break
            back += TIPS_STEP
            ctrl.move_to(q, min_time=TIPS_STEP_TIME, settle=0.0)
        if back > 0:
            ctx.log("swing", f"a digit pressed {most:.0f} N on the scene beside the knob as the grip settled: "
                             f"the hand drew back {1000 * back:.0f} mm along its approach", tips_back=back)

    def _pull(self, ctx: SkillContext, p) -> None:
        """Carried round the planned hinge by HINGE_REFIT_ANGLE, then by that much again and
        again, each time round the hinge re-estimated from the hand's whole path so far: an
        axis a few centimetres off moves the hand off the handle's arc in proportion to the
        angle turned, and a longer path fixes the centre better.

        Bounded by max_carries(angle) carries, and by the hand's measured turn (encoders):
        a carry that turns it by less than STALL_SHARE of its command ends the swing as a
        failure (latch_not_freed while the pads still touch the handle, slipped when not)."""
        ctx.planned_paths["swing"] = np.array([ctx.world(w) for w in p["waypoints"]])
        if ctx.handle_type == "knob" and ctx.hold == "contact":
            self._clear_tips(ctx)
        c, k = ctx.world(p["axis_point"]), ctx.world_R(p["axis"])
        c0, k0 = c, k
        T0 = ctx.sensors.tcp_pose()
        rest = p["angle"]
        for _ in range(max_carries(p["angle"])):
            part = min(HINGE_REFIT_ANGLE, rest)
            before = ctx.sensors.tcp_pose()
            carry(ctx, c, k, part, SWING_RATE if rest >= p["angle"] else SWING_RATE_OPEN)
            rest -= part
            after = ctx.sensors.tcp_pose()
            _check_turning(ctx, abs(turn_about_vertical(before, after)), part, abs(turn_about_vertical(T0, after)))
            if rest <= 1e-3:
                return
            c_fit, turned = refit_hinge(T0, after, c0, k0, HINGE_REFIT_MAX)
            if turned is None:
                continue
            moved = float(np.linalg.norm((c_fit - arcs.foot_on_axis(c_fit, c0, k0))[:2]))
            ctx.log("swing", f"hinge re-estimated from the hand's path, {1000 * moved:.0f} mm "
                             f"from the planned axis; {math.degrees(turned):.1f} deg turned", hinge_shift=moved)
            # Vertical through the fitted centre, same sense of turning.
            k = np.array([0.0, 0.0, 1.0 if k0[2] >= 0 else -1.0])
            c, rest = c_fit, p["angle"] - turned
        raise ExecutionFailure("latch_not_freed", f"the door stalled: {max_carries(p['angle'])} carries turned the "
                                                  f"hand {math.degrees(p['angle'] - rest):.0f} deg of "
                                                  f"{math.degrees(p['angle']):.0f}")


def max_carries(angle: float) -> int:
    """How many carries a pull of `angle` (rad) may take: its HINGE_REFIT_ANGLE parts and
    CARRY_MARGIN more."""
    return int(math.ceil(angle / HINGE_REFIT_ANGLE - 1e-9)) + CARRY_MARGIN


def _check_turning(ctx: SkillContext, gained: float, commanded: float, total: float) -> None:
    """ExecutionFailure when a carry commanded to turn `commanded` rad turned the hand by
    `gained` < STALL_SHARE of it (`total`: rad turned since the swing began). A last part
    shorter than the re-fit's MIN_TURN is not judged: the arm's lag is its size there."""
    if gained >= STALL_SHARE * commanded or commanded < MIN_TURN:
        return
    held = ctx.hold != "contact" or ctx.sensors.touching(1)
    raise ExecutionFailure("latch_not_freed" if held else "slipped",
                           f"the door stalled: a carry of {math.degrees(commanded):.0f} deg turned the hand "
                           f"{math.degrees(gained):.1f} deg ({math.degrees(total):.0f} deg in all)"
                           + ("" if held else ", the hand off the handle"))
