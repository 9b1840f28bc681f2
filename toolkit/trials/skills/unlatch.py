"""Freeing the latch, sensed: the handle is turned (or the bar pressed) until the door
gives, as the robot can tell it from its own sensors.

A lever or knob is turned force-guided along the plan's arc about the spindle, toward the
Mechanisms priors' turn limit (a lever's first try only to a lever's usual travel,
LEVER_TRAVEL), and stops early at the handle's stop, felt as the hand
lagging its commanded turn (encoders), or as the wrist force, or its moment about the
spindle at the grip's radius, rising past what a door's operable parts may need
(STOP_FORCE_RISE; on a lever asked at its free end, so felt larger at a hand nearer the
spindle). A knob on a push door held by friction ends its turn at the lag alone: the wrist's moment about
its spindle is bounded by the pads' sliding friction, and a return spring that asks most of
the grip reads as the stop (`_turn`). A stop is reported only where the hand had followed its commanded arc
(the arm's encoders) through more than its own lag allowance (STOP_LAG) before it was held
back: held back sooner, the handle has not been seen to turn at all. On a lever, the
fingers pushed open by the lever (the hand's encoders) are its stop as well: the lever
bears on the fingers on top and cannot turn without them. On a knob they are not: a knob
is round about its spindle, so a friction grip slides round it with the pads' touch where
it was, and fingers pushed open tell no more than that the grip may have given, not how
far the knob turned: the turn goes on (FINGER_YIELD). Even
a knob's stop is a reading, not a proof: none of the robot's readings tells a knob turning
against a weak spring from a grip sliding round a knob that stays (the wrist's moment about
the spindle is the spring's in one case, the pads' sliding friction in the other); the
test that follows decides. The turn's report says what was read (`TurnReport`). Before a
knob on a push door is turned, the hand goes in along it until a fingertip touches the door
beyond it (the tactile reading on the scene but the handle) and stops just short of it
(`_seat`): held at its grip's margin against its return spring, a knob kept turned by the
pads alone spun back into its latch while a test push drew the leaf through the same pads'
friction; seated, the fingertips carry the push onto the leaf (a normal force, no friction
asked of the pads). The first test push holds the hand's turn still, the next turns on
through the test (TEST_TURN_ON), its pads dragging the knob toward its stop: either has
let a knob spin back into its latch where the other freed it. Then a
small test pull (or push) along the door's opening direction: if the hand, measured by its
encoders, gets most of the way and the handle with it, as the touch on the pads shows it in
the world (a hand sliding along a knob that stays moves as far as one holding a door that
gives, but leaves its touch behind on the knob), the door has given. If not, the hand turns
back, grasps again and turns once more, LATCH_TRIES times to the limit in all. The touch is
watched over the pads during the turn: a handle moving over them by more than SLIP_DISTANCE
is a slip, counted.

Frames world, metres, radians, newtons, seconds.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toolkit.planning import arcs
from toolkit.robot import gripper
from toolkit.priors import LEVER_TRAVEL, OPERATING_FORCE_MAX
from toolkit.planning.contact_sensing import (contact_slip, door_gave, handle_moved, lever_angle_from_contacts,
                                              to_hand_frame)

from ..failures import ExecutionFailure
from .base import Skill, SkillContext, pose
from .reach import regrasp

# Force-guided turn: forces across the spindle axis below the deadband (N) are the handle's
# return spring and friction; beyond it the hand gives way by the admittance (m/N), at most
# TURN_STEP_MAX per waypoint and TURN_OFFSET_MAX in all (m).
TURN_FORCE_DEADBAND = 40.0
TURN_ADMITTANCE = 3e-5
TURN_STEP_MAX = 0.004
TURN_OFFSET_MAX = 0.025
TURN_STEP = math.radians(2.0)  # rad of commanded turn per waypoint: the stop is felt within it
TURN_SEG_TIME = 0.05  # s per waypoint
# At the handle's stop: the hand held back this far (rad) behind its commanded turn, or the
# wrist force risen by more than twice what accessible hardware may need to operate (ADA
# 309.4, prior mechanism.operating_force_max) since the turn began (N).
STOP_LAG = math.radians(6.0)
STOP_FORCE_RISE = 2.0 * OPERATING_FORCE_MAX.value
# rad: a smaller lever angle read from the pads' touch is within the reading's own error
# (a millimetre over the fingers' 4 cm spread).
PRETURN_MIN = 0.03
TEST_TRAVEL = 0.02  # m of the test pull or push along the door's opening direction
# s: the test's duration. A knob turned past its latch is held against its return spring by
# the pads' friction alone, near all of it; the test's own push or pull along the spindle
# asks the same friction for the force that starts the leaf moving, mostly the leaf's
# inertia under the cosine blend's peak acceleration (about 4 D / T^2). In 0.4 s the two
# together exceed the grip and the knob spins back into its latch before the leaf has left
# the frame; in twice the time the inertial part is a quarter.
TEST_TIME = 0.8
LATCH_TRIES = 2
# Seating the hand on a knob (`Unlatch._seat`): SEAT_STEP (m) in along the approach per
# SEAT_STEP_TIME (s), SEAT_TRAVEL at most, until a finger presses more than SEAT_TOUCH (N) on
# the scene beyond the handle; then SEAT_CLEAR back. Seated flush the fingertips pressed the
# rose with about 100 N and lifted the pads off the knob (standard s000032); a millimetre off,
# the pads keep their grip and the test push meets the leaf at once.
SEAT_STEP, SEAT_STEP_TIME, SEAT_TRAVEL, SEAT_TOUCH, SEAT_CLEAR = 0.001, 0.05, 0.03, 1.0, 0.001
# rad: how far a seated hand turns back before the swing. The turn to the limit leaves the
# hand 20-25 deg past a knob at its stop; so turned, the thumb met the leaf with 400-1000 N
# as the hand left the knob (standard s000177).
UNSEAT_TURN_BACK = math.radians(20.0)
# rad: how much farther a seated hand turns a knob during every second test push. Held
# still, the pads let a ball knob at its stop spin back into its latch with the leaf 0.3-0.4
# deg out of its frame (standard s000032), turning on they kept it turned and the leaf gave;
# a tulip knob spun back under the pads turning on (0.26 deg out, s000130) and stayed turned
# under the pads held still. 10 deg did not keep s000032's knob out of its latch, 20 did.
TEST_TURN_ON = math.radians(20.0)
# m: where along a lever each try after the first grasps it, from the planned grasp point
# toward the lever's free end (`Unlatch._retry_grasp`): a few millimetres, about the
# perceived grasp point's error; first inward, where both fingers on top stay on the lever
# (5 mm outward the tip-side finger closed past the tip of s000152's lever).
REGRASP_ALONG = (-0.005, 0.005)
RETRY_OPEN_TIME_MAX = 0.3  # s at most for the hand to open before it turns back for another try
SLIP_DISTANCE = 0.010  # m of the touch moving over the pads (its centroid jitters by a few mm as contacts come and go)
SLIP_FINGERS = 2  # fingers under which the touch must move (contact_slip)
# rad: a finger joint pushed open this far from the most closed it has been during the turn
# (the hand's joint encoders): the handle resists more than the fingers' data-sheet moments
# can push, i.e. it stands at its stop while the arm turns on. A friction grip yields at
# its fingers long before the wrist feels STOP_FORCE_RISE. (Under the hold-constraint
# ablation the weld, not the fingers, carries the handle: their joints tell nothing there.)
# On a knob it ends no turn: there the fingers were pushed open 7 deg within the first
# 14-20 deg, at a third of the spring's moment at the unlatch angle, while the knob turned
# as far as the hand (the standard set's s000141, s000145 and s000150; on s000150 a grasp
# pressing one pad five times harder than the others evening out); stopped there, the knob was left short of its latch
# and the test pull's pads sliding along it read as the door giving. The turn goes on to
# the stop or the limit and the test decides; the yield is reported (TurnReport.grip_gave)
# where no stop followed it.
FINGER_YIELD = math.radians(6.0)


@dataclass
class TurnReport:
    """What one turn of a lever or knob showed the robot's sensors.

    turned: the hand's rotation about the spindle (rad, arm encoders) at the end.
    stop_felt: the handle held the hand back after turning with it (see the module).
    grip_gave: the fingers were pushed open on a knob: the grip gave, the knob's own turn
    unknown. held_early: the handle held the hand back, or pushed the fingers open, before
    the hand had turned past its own lag allowance: no turn of the handle seen."""

    turned: float
    stop_felt: bool = False
    grip_gave: bool = False
    held_early: bool = False

    def describe(self) -> str:
        d = math.degrees(self.turned)
        if self.stop_felt:
            return f"turning the handle to its stop ({d:.1f} deg)"
        if self.grip_gave:
            return f"the hand turned {d:.1f} deg and the grip gave on the knob, no stop felt"
        if self.held_early:
            return f"the handle resisted within the first {math.degrees(STOP_LAG):.0f} deg of turn, no turn of it seen"
        return f"the hand turned {d:.1f} deg about the spindle without feeling the handle's stop"


def finger_flex(ctx: SkillContext) -> np.ndarray:
    """Encoder reading (rad) of the hand's flexing joints, in gripper.FLEX_JOINTS order."""
    q = ctx.sensors.joint_positions()
    return q[[ctx.robot.q_index[n] for n in gripper.FLEX_JOINTS]]


def _turned_about(R1: np.ndarray, R0: np.ndarray, k: np.ndarray) -> float:
    """Angle (rad) of the rotation R1 R0^T about the unit axis k."""
    R = R1 @ R0.T
    w = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(math.atan2(0.5 * (w @ k), 0.5 * (np.trace(R) - 1.0)))


def _about_spindle(ctx: SkillContext, p, x: np.ndarray, R: np.ndarray, angle: float) -> np.ndarray:
    """World TCP pose (4x4) of position x and orientation R (world) turned by `angle` (rad,
    positive unlatching) about the spindle of the turn's parameters p."""
    k = ctx.world_R(p["axis"])
    k = k / np.linalg.norm(k)
    pos, rot, _ = arcs.handle_turn_arc(ctx.world(p["axis_point"]), k, x, angle, 2, R)
    return pose(pos[-1], rot[-1])


def _count_grip_gave(ctx: SkillContext, turned: float) -> None:
    """A turn whose grip gave on the knob (TurnReport.grip_gave) counted as a slip."""
    ctx.slips += 1
    ctx.log("slip", f"the grip gave on the knob after the hand turned {math.degrees(turned):.1f} deg")


def _friction_knob(ctx: SkillContext, direction: str) -> bool:
    """A knob held by friction on a door opened by `direction` ("push": the hand is seated on
    it, `Unlatch._seat`; "pull")."""
    swing = ctx.step("swing")
    return ctx.handle_type == "knob" and ctx.hold == "contact" and swing is not None and \
        swing.params["direction"] == direction


class Unlatch(Skill):
    name = "unlatch"

    def run(self, ctx: SkillContext, p) -> None:
        ctx.planned_paths["unlatch"] = np.array([ctx.world(w) for w in p["waypoints"]])
        if p.get("kind") == "turn":
            self._turn_until_gives(ctx, p)
        else:
            self._press(ctx, p)

    # --- a push bar ------------------------------------------------------------------------

    def _press(self, ctx: SkillContext, p) -> None:
        poses = [ctx.world_pose(x, R) for x, R in zip(p["waypoints"], p["orientations"])]
        qs = ctx.ctrl.ik_path(poses, ctx.ctrl.q_cmd, base_weight=50.0, what="unlatch")
        ctx.ctrl.follow(qs, seg_time=0.12)
        ctx.ctrl.wait(0.2)
        swing = ctx.step("swing")
        if swing is not None and swing.params["direction"] == "pull":
            # A test pull would let the bar out again; the swing's own start tells whether
            # the door gives (the door holds the hand back from its path if not).
            return
        if not self._door_gives(ctx):
            raise ExecutionFailure("latch_not_freed", "the door does not give to a test push after the bar's press")

    # --- a lever or knob ------------------------------------------------------------------

    def _turn_until_gives(self, ctx: SkillContext, p) -> None:
        start = ctx.ctrl.q_cmd.copy()
        limits = self._limits(ctx, p)
        for attempt, upto in enumerate(limits):
            seated = self._seat(ctx)
            report = self._turn(ctx, p, upto)
            ctx.ctrl.wait(0.2)
            turn_on = seated and attempt % 2 == 1
            if self._door_gives(ctx, p if turn_on else None):
                if seated:
                    self._unseat(ctx, p, turn_on)
                if ctx.handle_type == "knob":
                    # The latch is free: the swing holds the leaf, not the knob's spring. Its
                    # distal joints pressing on (KNOB_CLOSE_DISTAL), pads on pull knobs held
                    # 220-350 N for 0.2 s in the swing and release (standard s000127, s000199).
                    ctx.grip.close()
                return
            if attempt + 1 < len(limits):
                # Back to where the turn began and take the handle again.
                ctx.log("unlatch", "the door does not give: the hand turns back and grasps again")
                ctx.grip.preshape(ctx.grip.way, ctx.grip.base_angle)
                ctx.hand_settles(RETRY_OPEN_TIME_MAX)
                ctx.ctrl.move_to(start, settle=0.2)
                regrasp(ctx, self._retry_grasp(ctx, p, attempt), "latch still engaged")
        if ctx.hold == "contact" and not ctx.sensors.touching(1):
            raise ExecutionFailure("slipped", "the hand lost the handle while turning it")
        if report.grip_gave:
            raise ExecutionFailure("slipped", f"the door does not give: {report.describe()}")
        raise ExecutionFailure("latch_not_freed", f"the door does not give after {report.describe()}")

    def _seat(self, ctx: SkillContext) -> float:
        """On a knob of a push door held by friction: in along the approach until a finger
        touches the door beyond the knob, then SEAT_CLEAR back (see the module and SEAT_*). How far in (m) the
        hand stays; 0 where no finger touched (the hand back at its grasp)."""
        if not _friction_knob(ctx, "push"):
            return 0.0
        ctrl, sensors = ctx.ctrl, ctx.sensors

        def on_door() -> bool:
            return sensors.finger_force_off_handle() > SEAT_TOUCH

        if on_door():
            # A grasp that put a fingertip on the door already is left as it is.
            return 0.0
        T = ctx.robot.tcp_pose(ctrl.q_cmd)
        went, touched = 0.0, False
        while not touched and went < SEAT_TRAVEL - 1e-9:
            went += SEAT_STEP
            target = T.copy()
            target[:3, 3] += went * T[:3, 2]
            ctrl.move_to(ctrl.ik(target, ctrl.q_cmd, base_weight=50.0, what="seat"), min_time=SEAT_STEP_TIME,
                         settle=0.0)
            touched = on_door()
        if not touched:
            # No door within reach of the tips: the hand goes back to its grasp.
            went = SEAT_CLEAR
        target = T.copy()
        target[:3, 3] += (went - SEAT_CLEAR) * T[:3, 2]
        ctrl.move_to(ctrl.ik(target, ctrl.q_cmd, base_weight=50.0, what="seat"), min_time=0.1, settle=0.2)
        pads = ", ".join(f"{v:.0f}" for v in sensors.finger_forces().values())
        ctx.log("unlatch", (f"in {1000 * went:.0f} mm along the knob to the door, back {1000 * SEAT_CLEAR:.0f} mm"
                            if touched else f"no door met within {1000 * SEAT_TRAVEL:.0f} mm along the knob")
                + f": pads {pads} N", seat=went - SEAT_CLEAR, seat_touched=touched)
        return went - SEAT_CLEAR if touched else 0.0

    def _unseat(self, ctx: SkillContext, p, turned_on: bool) -> None:
        """The leaf out of its frame, its latch cannot catch again: the hand turns back
        UNSEAT_TURN_BACK, and the test's TEST_TURN_ON where it turned on (`turned_on`),
        toward the turn the swing expects. It stays in along the
        knob: drawn back out with the pads on it, it pulled the leaf back into its latch
        (s000111)."""
        ctrl = ctx.ctrl
        T = ctx.robot.tcp_pose(ctrl.q_cmd)
        back = _about_spindle(ctx, p, T[:3, 3], T[:3, :3], -UNSEAT_TURN_BACK - (TEST_TURN_ON if turned_on else 0.0))
        ctrl.move_to(ctrl.ik(back, ctrl.q_cmd, base_weight=50.0, what="unseat"), min_time=0.3, settle=0.0)

    def _preturn(self, ctx: SkillContext, p) -> float:
        """How far the closing fingers have already turned a lever (rad), from where the two
        fingers along it touch it; 0 when unknown or within the reading's error."""
        if ctx.handle_type != "lever":
            return 0.0
        touch = ctx.sensors.finger_contact_points()
        if "finger_1" not in touch or "finger_2" not in touch:
            return 0.0
        grasp = ctx.step("grasp").params["tcp_position"]
        a = lever_angle_from_contacts(touch["finger_1"], touch["finger_2"], ctx.world(p["axis_point"]),
                                      ctx.world_R(p["axis"]), ctx.world(grasp))
        return a if a is not None and a > PRETURN_MIN else 0.0

    @staticmethod
    def _retry_grasp(ctx: SkillContext, p, attempt: int) -> dict:
        """The grasp's parameters for the try after `attempt` (0 the first): on a lever the
        grasp point moved along it by REGRASP_ALONG[attempt] (m, positive toward its free
        end, across the spindle in the plan frame), the grasp as planned on other handles.
        The same grasp taken again meets the lever the same way: on the standard set's
        s000152, perceived 4 mm nearer the spindle than the ground truth's, the tip-side
        finger pressed the tapered lever 4 mm inside its end, slid off it as the hand turned
        and pushed the fingers open with the lever at 0.01 rad, three times with the same pad
        forces to the tenth of a newton; taken 5 mm inward it turned the lever past its latch."""
        g = dict(ctx.step("grasp").params)
        if ctx.handle_type != "lever" or attempt >= len(REGRASP_ALONG):
            return g
        x, c = np.asarray(g["tcp_position"], float), np.asarray(p["axis_point"], float)
        k = np.asarray(p["axis"], float)
        k = k / np.linalg.norm(k)
        out = (x - c) - ((x - c) @ k) * k
        g["tcp_position"] = (x + REGRASP_ALONG[attempt] * out / np.linalg.norm(out)).tolist()
        ctx.log("unlatch", f"the next grasp {1000 * REGRASP_ALONG[attempt]:+.0f} mm along the lever",
                shift=REGRASP_ALONG[attempt])
        return g

    @staticmethod
    def _lever_beyond(ctx: SkillContext) -> float | None:
        """How far (m) a lever reaches beyond the hand (the plan's grip_to_tip); None on
        any other handle or without it. The operating force a handle may need
        (STOP_FORCE_RISE) is asked at a lever's free end; a hand nearer the spindle feels
        it larger by the ratio of the radii. Read at the hand's radius, the 1.5 N m return
        spring of a short lever gripped a third of its length out (standard s000081, the
        wrist force up 48-52 N) stopped every turn at 8 deg, short of its latch."""
        grasp = ctx.step("grasp")
        beyond = grasp.params.get("grip_to_tip") if grasp is not None else None
        if ctx.handle_type != "lever" or beyond is None:
            return None
        return max(float(beyond), 0.0)

    @staticmethod
    def _limits(ctx: SkillContext, p) -> list[float]:
        """How far (rad from rest) each try turns the handle: LATCH_TRIES times to the turn
        limit, on a lever after a first try to its usual travel (LEVER_TRAVEL)."""
        first = [LEVER_TRAVEL.value] if ctx.handle_type == "lever" and LEVER_TRAVEL.value < p["max_angle"] else []
        return first + [p["max_angle"]] * LATCH_TRIES

    def _turn(self, ctx: SkillContext, p, upto: float) -> TurnReport:
        """Turn the held handle about the plan's spindle axis, from the commanded TCP pose,
        force-guided, until it holds the hand back, the grip gives or the handle's turn from
        rest reaches `upto` (rad); what the sensors showed (TurnReport). A rotation
        centre estimated a few millimetres off puts the commanded arc beside the handle's
        own; held stiffly the hand would load the handle and overdrive it past its stop,
        compliant it follows the handle's arc."""
        ctrl, sensors = ctx.ctrl, ctx.sensors
        if ctx.hold == "contact" and ctx.handle_type == "lever":
            ctx.grip.squeeze()
        pre = self._preturn(ctx, p)
        limit = upto - pre
        if pre > 0:
            ctx.log("unlatch", f"the grasp has turned the lever {math.degrees(pre):.1f} deg already: "
                               f"turning {math.degrees(limit):.1f} deg at most", pre_turn=pre)
        T0 = ctx.robot.tcp_pose(ctrl.q_cmd)
        T0m = sensors.tcp_pose()
        c = ctx.world(p["axis_point"])
        k = ctx.world_R(p["axis"])
        k = k / np.linalg.norm(k)
        foot = arcs.foot_on_axis(T0[:3, 3], c, k)
        n = max(2, int(math.ceil(limit / TURN_STEP)))
        pos, rot = arcs.arc_waypoints(foot, k, T0[:3, 3], limit, n + 1, T0[:3, :3])
        touch0 = to_hand_frame(T0m, sensors.finger_contact_points())
        offset = np.zeros(3)
        stopped = None
        f0 = float(np.linalg.norm(sensors.wrist_force()))
        m0 = 0.0
        # The grip's radius about the spindle: the hand's on a lever, the pads' on a knob.
        touch = list(sensors.finger_contact_points().values())
        r_grip = max([float(np.linalg.norm(np.cross(p_ - foot, k))) for p_ in touch] +
                     [float(np.linalg.norm(T0[:3, 3] - foot)), 0.02])
        stop_moment, stop_force = STOP_FORCE_RISE * r_grip, STOP_FORCE_RISE
        beyond = self._lever_beyond(ctx)
        if beyond is not None:
            # The operating force asked at the lever's end, felt at the hand's radius (see _lever_beyond).
            r_hand = max(float(np.linalg.norm(T0[:3, 3] - foot)), 0.02)
            stop_moment = STOP_FORCE_RISE * max(r_grip, r_hand + beyond)
            stop_force = max(STOP_FORCE_RISE, stop_moment / r_hand)
        if _friction_knob(ctx, "pull"):
            # A knob's own spring asks up to 1.2 N m at its unlatch angle (toolkit.trials.mechanism),
            # more than the operating force at a 20-25 mm knob's pads: read as a stop, it
            # ended the turn short of the latch (standard s000065 at 0.81 rad against 0.87,
            # s000150 taken at its widest section at 0.79 against 0.81). Its stop is the hand
            # held back (STOP_LAG) or the wrist force's rise.
            stop_moment = math.inf
        flex_max = finger_flex(ctx)
        # A seated knob ends its turn at the hand's lag alone, not at a rise of the wrist's
        # force or moment: its spring at the unlatch angle asks 0.8-1.2 N m where the
        # operating-force rise at a 20-25 mm grip stands at 0.9-1.1 N m, and turns stopped
        # there within 0.01 rad past the latch (standard s000054, s000130; seed 7 s000113)
        # crept back into it before the test push. Turned on, the pads slide round a knob at
        # its stop, holding it there with their sliding friction: that overdrives nothing.
        # Not on a pull door: there the knob so turned was held through the swing with its
        # pads at 371 N, past their limit (standard s000145).
        pinched = _friction_knob(ctx, "push")
        followed = 0.0  # rad: the hand's measured turn while it kept to its commanded arc
        gave = False  # the fingers pushed open on a knob
        for i in range(1, n + 1):
            ctrl.move_to(ctrl.ik(pose(pos[i] + offset, rot[i]), ctrl.q_cmd, base_weight=50.0,
                                 what=f"unlatch waypoint {i}"), min_time=TURN_SEG_TIME, settle=0.0)
            Tm = sensors.tcp_pose()
            moment = abs(sensors.wrist_moment(foot, k))
            lag = i * limit / n - abs(_turned_about(Tm[:3, :3], T0m[:3, :3], k))
            touch = to_hand_frame(Tm, sensors.finger_contact_points())
            if ctx.hold == "contact" and contact_slip(touch0, touch, SLIP_FINGERS) > SLIP_DISTANCE:
                ctx.slips += 1
                ctx.log("slip", f"the handle moved over the pads while turning (waypoint {i})")
                touch0 = touch
            force_rise = float(np.linalg.norm(sensors.wrist_force())) - f0
            flex = finger_flex(ctx)
            flex_max = np.maximum(flex_max, flex)
            yielded = float(np.max(flex_max - flex))
            pushed_open = ctx.hold == "contact" and yielded > FINGER_YIELD
            if i == 1:
                # The moment of the first step is the handle's spring and friction with the
                # arm's own loading of the grip: the baseline of the rise.
                m0 = moment
            elif lag > STOP_LAG or (not pinched and (force_rise > stop_force or moment - m0 > stop_moment)) or \
                    (pushed_open and ctx.handle_type != "knob"):
                stopped = (i, lag, moment, force_rise, yielded)
                break
            elif pushed_open and not gave:
                # On a knob the turn goes on (see FINGER_YIELD).
                gave = True
                ctx.log("unlatch", f"the fingers are pushed open {math.degrees(yielded):.1f} deg on the knob after "
                                   f"{math.degrees(i * limit / n - lag):.1f} deg (moment {moment:.2f} N m): "
                                   "the turn goes on", yielded=yielded)
            if lag <= STOP_LAG:
                followed = max(followed, i * limit / n - lag)
            f = sensors.wrist_force()
            f -= (f @ k) * k
            mag = float(np.linalg.norm(f))
            if mag > TURN_FORCE_DEADBAND:
                step = TURN_ADMITTANCE * (mag - TURN_FORCE_DEADBAND) * f / mag
                step *= min(1.0, TURN_STEP_MAX / float(np.linalg.norm(step)))
                offset = offset + step
                total = float(np.linalg.norm(offset))
                if total > TURN_OFFSET_MAX:
                    offset *= TURN_OFFSET_MAX / total
        if np.linalg.norm(offset) > 1e-3:
            ctx.log("unlatch", f"the hand gave way {1000 * np.linalg.norm(offset):.0f} mm to the handle's arc",
                    offset=offset.tolist())
        turned = abs(_turned_about(sensors.tcp_pose()[:3, :3], T0m[:3, :3], k))
        report = TurnReport(turned)
        if stopped is None:
            ctx.log("unlatch", f"turned to {math.degrees(upto):.0f} deg from rest, {math.degrees(turned):.1f} deg "
                               "by the hand, no stop felt", turned=turned, stop_felt=False, upto=upto)
            if gave:
                report.grip_gave = True
                _count_grip_gave(ctx, turned)
            return report
        # Stop pressing on whatever holds the hand: the command goes back to where it is.
        ctrl.q_cmd = sensors.joint_positions()
        _, lag, moment, force_rise, yielded = stopped
        held_back = lag > STOP_LAG or force_rise > stop_force or moment - m0 > stop_moment
        # Fingers pushed open on a knob: the grip gave (see the module).
        report.grip_gave = ctx.handle_type == "knob" and not held_back
        report.held_early = not report.grip_gave and followed <= STOP_LAG
        report.stop_felt = not (report.grip_gave or report.held_early)
        what = ("handle stop felt" if report.stop_felt else
                "the grip gave on the knob" if report.grip_gave else "the handle resisted from the start")
        ctx.log("unlatch", f"{what} after {math.degrees(turned):.1f} deg "
                           f"(followed its arc {math.degrees(followed):.1f} deg, lag {math.degrees(lag):.1f} deg, "
                           f"moment {moment:.2f} N m, wrist force up {force_rise:.0f} N, "
                           f"fingers pushed open {math.degrees(yielded):.1f} deg)",
                turned=turned, followed=followed, stop_felt=report.stop_felt, grip_gave=report.grip_gave, upto=upto)
        if report.grip_gave:
            _count_grip_gave(ctx, turned)
        return report

    # --- the test ---------------------------------------------------------------------------

    def _door_gives(self, ctx: SkillContext, turn=None) -> bool:
        """A small test pull or push along the door's opening direction at the hand: whether
        the hand got there (the door moves) or was held back (latched). Where the door gave
        the hand stays; where not, it goes back. turn: the turn's parameters where the hand
        turns on TEST_TURN_ON about the spindle meanwhile (a seated knob), else None."""
        swing = ctx.step("swing")
        if swing is None:
            return True
        ctrl, sensors = ctx.ctrl, ctx.sensors
        c, k = ctx.world(swing.params["axis_point"]), ctx.world_R(swing.params["axis"])
        T = ctx.robot.tcp_pose(ctrl.q_cmd)
        r = T[:3, 3] - arcs.foot_on_axis(T[:3, 3], c, k)
        d = np.cross(k, r)
        d /= np.linalg.norm(d)
        q_back = ctrl.q_cmd.copy()
        T0m = sensors.tcp_pose()
        p0 = T0m[:3, 3]
        touch0w = sensors.finger_contact_points()
        touch0 = to_hand_frame(T0m, touch0w)
        target = T.copy()
        target[:3, 3] += TEST_TRAVEL * d
        if turn is not None:
            target = _about_spindle(ctx, turn, target[:3, 3], target[:3, :3], TEST_TURN_ON)
        ctrl.move_to(ctrl.ik(target, ctrl.q_cmd, base_weight=50.0, what="test pull"), min_time=TEST_TIME, settle=0.2)
        Tm = sensors.tcp_pose()
        moved = float((Tm[:3, 3] - p0) @ d)
        grasped = ctx.step("grasp") is not None
        touch1w = sensors.finger_contact_points()
        # A hand that has let go of the handle, or pulled it through its fingers, moves
        # freely whatever the door does.
        slip = contact_slip(touch0, to_hand_frame(Tm, touch1w), SLIP_FINGERS)
        # Under the constraint ablation the hand cannot slip; its pads' touch points still
        # shift as the fingers flex on the weld.
        slipped = ctx.hold == "contact" and grasped and slip > SLIP_DISTANCE
        if slipped:
            ctx.slips += 1
            ctx.log("slip", f"the handle slipped {1000 * min(slip, 1.0):.0f} mm over the pads in the test")
        # The door gives where the handle went with the hand, as far as the touch on the
        # pads shows (a palm push touches no handle and has the hand's motion alone). On a
        # lever the touch moving over the pads does not veto it: on turned levers it moved
        # 20-30 mm over the fingers, across the pull, in tests that took the leaf out of the
        # frame with the handle going along with the hand, and a hand sliding along a
        # latched lever leaves the touch behind on it. Not so on a knob: pads sliding along
        # its round grip can carry their touch with them (the handle read as moving 16-19 mm
        # with the door shut), and the touch moving over the pads is the sign left.
        handle = handle_moved(touch0w, touch1w, d) if grasped and ctx.hold == "contact" else moved
        holding = not grasped or (sensors.touching(1) and not (slipped and ctx.handle_type != "lever"))
        gave = door_gave(moved, TEST_TRAVEL) and handle is not None and door_gave(handle, TEST_TRAVEL) and holding
        handle_mm = "-" if handle is None else f"{1000 * handle:.0f}"
        ctx.log("unlatch", f"test {'pull' if swing.params['direction'] == 'pull' else 'push'}: "
                           f"the hand moved {1000 * moved:.0f} of {1000 * TEST_TRAVEL:.0f} mm, "
                           f"the handle under its pads {handle_mm} mm: "
                           + ("the door gives" if gave else "the door holds"), moved=moved, handle_moved=handle,
                gave=gave, turned_on=turn is not None)
        if not gave:
            ctrl.move_to(q_back, settle=0.1)
        return gave
