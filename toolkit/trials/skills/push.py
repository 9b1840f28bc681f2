"""Opening the door wide with the palm: reposition (base and hand to the leaf's front face,
or beside the edge with the hand behind it) and push (round the hinge to passable, the base
held in front of the wall). Frames world, metres, radians, seconds."""
from __future__ import annotations

import math

import numpy as np

from toolkit.planning import arcs
from toolkit.planning.base_placement import push_base_candidates, wall_clearance
from toolkit.robot.model import ARM_AXIS_LINKS

from ..failures import ExecutionFailure
from .base import Skill, SkillContext, pose
from .reach import FAR_STANDOFF, READY_SEED, STOW_SEED

# m, base centre to the closed door's plane at least: half the base's depth, a few degrees of
# heading, the frame's depth.
WALL_CLEARANCE = 0.45
DIRECT_BASE_SHIFT = 0.5  # m
PUSH_SLIDE_STEP, PUSH_SLIDE_MAX = 0.08, 0.32  # m along the leaf toward the hinge
PUSH_MIN_RADIUS = 0.30  # m from the hinge: nearer, the push needs too much force
# m: the arm's axis (link origin to link origin) kept this far inside the latch jamb: the
# joint housings stand out of it by more than a link's radius (the elbow met the jamb 11 cm
# from its axis). Reaching through the doorway from a base beside it, the elbow otherwise
# swings out across the jamb and pins the robot on the frame.
JAMB_CLEARANCE = 0.12
# m: how far in front of the hinge axis the frame's face may lie (the leaf's thickness and
# recess) and a link's radius beyond it.
JAMB_DEPTH = 0.20
JAMB_SLIDE = 0.30  # m along the wall: the farthest base candidate of a push kept off the jamb
# rad the push of a door that presses on the hand goes on past the plan's end (the passable
# angle): backing off from it, the hand leaves a leaf that a closer swings after it, and the
# door counts as staying open only if it was passable when the hand last touched it
# (toolkit.trials.verdict).
PUSH_ON_MARGIN = math.radians(15.0)
PUSH_ON_RATE = 0.2  # rad/s, mean door speed of that push
# m the hand backs off from such a door at the push's end: a leaf swung after it by the
# closer followed a 0.1 m back-off onto the pads before the trial ended.
PUSH_ON_BACK = 0.25
# Share of that push over which the palm slides along the leaf from the handle, where it let
# go, in to the plan's push radius (the front push's contact, in from the latch jamb): pushed
# on from the handle itself, the arm reached across the latch jamb by up to 10 cm at 10-20 deg
# and the frame held it there, the leaf stopped at 18 deg (standard s000002, s000016, EN 1154
# size 2 and 3 closers).
PUSH_ON_SLIDE = 0.3


class Reposition(Skill):
    """Base to the plan's placement with the arm folded, the arm unfolded to a point
    FAR_STANDOFF + 0.08 m back from the contact along the approach, then straight in to
    8 cm short of the leaf and onto it: the unfolding arm sweeps wide, clear of the leaf
    and the frame."""

    name = "reposition"

    def run(self, ctx: SkillContext, p) -> None:
        ctrl, robot = ctx.ctrl, ctx.robot
        T = ctx.world_pose(p["tcp_position"], p["tcp_orientation"])
        approach = T[:3, 2]
        pre = T.copy()
        pre[:3, 3] = T[:3, 3] - 0.08 * approach
        far = T.copy()
        far[:3, 3] = pre[:3, 3] - FAR_STANDOFF * approach
        if p.get("contact") == "front_face" and ctx.door_on_hand:
            ctx.log("reposition", "the hand holds the door where it let go of the handle: no reposition")
            return
        if p.get("contact") == "front_face" and self._directly(ctx, pre, T):
            return
        q0 = ctrl.q_cmd.copy()
        q0[robot.base_q] = ctx.world_base(p["base_xy_yaw"])
        q0[robot.arm_q] = READY_SEED
        # The hand folds in while the base moves, then reaches the pre-contact pose.
        qb = ctrl.q_cmd.copy()
        qb[robot.arm_q] = STOW_SEED
        qfar = ctrl.ik(far, q0, what="reposition (far)")
        qb[robot.base_q] = qfar[robot.base_q]
        ctx.grip.fold()
        ctrl.move_to(qb)
        ctrl.move_to(qfar)
        pts = np.linspace(far[:3, 3], pre[:3, 3], 3)
        qs = ctrl.ik_path([pose(x, T[:3, :3]) for x in pts[1:]] + [T], ctrl.q_cmd, base_weight=50.0,
                          what="reposition contact")
        ctx.planned_paths["reposition"] = np.array([far[:3, 3], pre[:3, 3], T[:3, 3]])
        ctrl.follow(qs[:-1], seg_time=0.15)
        ctrl.follow(qs[-1:], seg_time=0.4)

    @staticmethod
    def _directly(ctx: SkillContext, pre: np.ndarray, T: np.ndarray) -> bool:
        """The hand from where it let go straight to the front face, the base nearly still,
        when the arm reaches both poses from here without moving the base more than
        DIRECT_BASE_SHIFT: a door with a closer is back in its latch within a couple of
        seconds of being let go, long before a base manoeuvre ends. False (nothing done)
        otherwise."""
        ctrl, robot = ctx.ctrl, ctx.robot
        qpre, ok1, _ = robot.solve_ik(pre, ctrl.q_cmd, base_weight=50.0, restarts=1)
        if not ok1:
            return False
        qT, ok2, _ = robot.solve_ik(T, qpre, base_weight=50.0, restarts=1)
        bq = robot.base_q[:2]
        if not ok2 or max(np.linalg.norm(qpre[bq] - ctrl.q_cmd[bq]), np.linalg.norm(qT[bq] - ctrl.q_cmd[bq])) \
                > DIRECT_BASE_SHIFT:
            return False
        ctx.grip.fold()
        ctx.planned_paths["reposition"] = np.array([pre[:3, 3], T[:3, 3]])
        ctrl.move_to(qpre, settle=0.0)
        ctrl.move_to(qT, min_time=0.3, settle=0.05)
        ctx.log("reposition", "hand moved straight to the front face")
        return True


def jamb_margin(robot, q, jamb) -> float:
    """How far (m) the arm's axis at q stays inside the doorway from the latch jamb wherever
    it comes within JAMB_DEPTH of the wall plane or passes it (inf where it does neither).
    jamb: (hinge axis point, wall normal toward the robot, horizontal unit from the hinge
    toward the latch, the latch edge's distance from the hinge axis), world."""
    hinge, n, to_latch, edge = jamb
    poses = robot.fk(q)
    ends = np.array([poses[link][:3, 3] for link in ARM_AXIS_LINKS])
    w = np.linspace(0.0, 1.0, 5)[:, None, None]
    pts = ((1 - w) * ends[:-1] + w * ends[1:]).reshape(-1, 3)
    near = (np.asarray(hinge) - pts) @ n > -JAMB_DEPTH
    across = (pts[near] - np.asarray(hinge)) @ to_latch
    return float(edge - across.max()) if len(across) else math.inf


def _push_ik(ctx: SkillContext, T, seed, q_prev, n, plane, floor: float, jamb=None,
             strict: bool = False) -> np.ndarray | None:
    """Whole-body IK for a push waypoint with the base at least `floor` (m) in front of
    the closed door's plane (see Push) and, given the latch jamb (`jamb_margin`), the arm
    JAMB_CLEARANCE inside it, or failing that (unless `strict`) as far inside as a base so
    placed allows; None without a solution."""
    robot = ctx.robot
    bq = robot.base_q
    if n is None:
        q, ok, _ = robot.solve_ik(T, seed, base_weight=2.0, restarts=4)
        return q if ok else None
    found = []

    def fits(q, ok) -> bool:
        if not ok or wall_clearance(q[bq], plane, n) < floor - 0.02:
            return False
        margin = math.inf if jamb is None else jamb_margin(robot, q, jamb)
        found.append((margin, q))
        return margin >= JAMB_CLEARANCE

    q, ok, _ = robot.solve_ik(T, seed, base_weight=2.0, restarts=2)
    if fits(q, ok):
        return q
    bases = push_base_candidates(q_prev[bq], seed[bq], plane, n, floor)
    if jamb is not None:
        # Farther along the wall either way: toward the hinge, the arm reaches through the
        # doorway straight.
        bases += push_base_candidates(q_prev[bq], seed[bq], plane, n, floor, slide=JAMB_SLIDE)[2:4]
    for b in bases:
        s0 = q_prev.copy()
        s0[bq] = b
        q, ok, _ = robot.solve_ik(T, s0, base_weight=1e4, restarts=0, max_iterations=60)
        if fits(q, ok):
            return q
    if not found or strict:
        return None
    margin, q = max(found, key=lambda f: f[0])
    ctx.log("push", f"the arm passes {margin * 100:.0f} cm inside the latch jamb: no base in front of the "
                    f"wall keeps it {JAMB_CLEARANCE * 100:.0f} cm inside")
    return q


def _slid_push_ik(ctx: SkillContext, T, to_hinge, start: float, seed, q_prev, n, plane, floor: float, jamb,
                  strict: bool) -> tuple[np.ndarray | None, float]:
    """`_push_ik` for the push waypoint T with the palm slid `start` (m) along the leaf
    toward the hinge (`to_hinge`, world, from T to the hinge axis), and PUSH_SLIDE_STEP
    farther each time it finds nothing, up to PUSH_SLIDE_MAX and no nearer the hinge than
    PUSH_MIN_RADIUS: (the configuration or None, the slide it reached)."""
    r = float(np.linalg.norm(to_hinge))
    qi, at = None, start
    while qi is None and at <= PUSH_SLIDE_MAX + 1e-9 and (at == 0 or r - at > PUSH_MIN_RADIUS):
        Ti = T.copy()
        Ti[:3, 3] = T[:3, 3] + at * to_hinge / r
        qi = _push_ik(ctx, Ti, seed, q_prev, n, plane, floor, jamb, strict)
        if qi is None:
            at += PUSH_SLIDE_STEP
    return qi, at


class Push(Skill):
    """The palm pushed round the hinge arc, the base following the hand (keeping its
    offset from where the push starts) but kept WALL_CLEARANCE (m) in front of the
    closed door's plane, where the wall and the frame lie; held there, the base may
    slide along the wall and turn a little for the arm to reach. Where the arm cannot
    reach the arc from in front of the wall at all, the push ends."""

    name = "push"

    def run(self, ctx: SkillContext, p) -> None:
        ctrl, robot = ctx.ctrl, ctx.robot
        ctrl.soft = True
        poses = (self._on_from_here(ctx, p) if ctx.door_on_hand else
                 [ctx.world_pose(x, R) for x, R in zip(p["waypoints"], p["orientations"])])
        ctx.planned_paths["push"] = np.array([T[:3, 3] for T in poses])
        n = ctx.wall_normal()
        plane = ctx.world(p["axis_point"])
        bq = robot.base_q
        b0 = ctrl.q_cmd[bq].copy()
        k = ctx.world_R(p["axis"])
        # A base that the reposition left nearer than WALL_CLEARANCE is not pulled back.
        floor = WALL_CLEARANCE if n is None else min(WALL_CLEARANCE, wall_clearance(b0, plane, n))
        jamb = self._jamb(p, poses[0], n, plane)
        qs, q, inset = [], ctrl.q_cmd.copy(), 0.0
        for i, T in enumerate(poses):
            seed = q.copy()
            seed[bq] = b0
            seed[bq[:2]] = b0[:2] + (T[:2, 3] - poses[0][:2, 3])
            # Out of reach: the palm slides along the leaf toward the hinge, where the face
            # is nearer to the wall at a given angle (and stays there for the rest).
            to_hinge = arcs.foot_on_axis(T[:3, 3], plane, k) - T[:3, 3]
            # So too before the arm crosses the latch jamb: reaching across it, the arm was
            # pinned on the frame while the leaf pressed on the open hand (standard s000126:
            # a digit 210-270 N for seconds, the door at 27 deg; seed 7's s000160 broke free
            # and struck the leaf out of the hand). Only where no slide keeps it inside, the
            # least crossing from the slide the push had.
            qi, at = _slid_push_ik(ctx, T, to_hinge, inset, seed, q, n, plane, floor, jamb, jamb is not None)
            if qi is None and jamb is not None:
                qi, at = _slid_push_ik(ctx, T, to_hinge, inset, seed, q, n, plane, floor, jamb, False)
            if qi is None and inset > 0:
                # Slid in to keep the arm inside the jamb, the palm may reach nothing farther
                # on the arc from there (standard s000129, return lever, push: the push ended
                # at 27 deg): it slides back out along the leaf to the least slide that reaches.
                qi, at = _slid_push_ik(ctx, T, to_hinge, 0.0, seed, q, n, plane, floor, jamb, False)
                if qi is not None:
                    ctx.log("push", f"waypoint {i} out of reach with the palm {100 * inset:.0f} cm in along the "
                                    f"leaf: it slides back out to {100 * at:.0f} cm", slide=at)
            inset = at
            if qi is None:
                if i == 0:
                    raise ExecutionFailure("ik_failed", "push waypoint 0: no IK solution")
                ctx.log("push", f"push ends at waypoint {i} of {len(poses)}: the arc is out of reach "
                                f"from in front of the wall")
                break
            q = qi
            qs.append(q)
        if ctx.door_on_hand:
            # One motion, no stop at the waypoints: the leaf, pressing on the open hand,
            # strikes it at every restart (a pad loaded past its limit).
            ctrl.sweep(qs, min_time=(p["end_angle"] - p["start_angle"] + PUSH_ON_MARGIN) / PUSH_ON_RATE)
        else:
            ctrl.follow(qs, seg_time=0.35)
        ctrl.soft = False
        ctrl.wait(0.3)
        # Let go: back the hand off the leaf.
        T = robot.tcp_pose(ctrl.q_cmd)
        if ctx.door_on_hand and self._clear_of_the_leaf(ctx, T):
            return
        back = T.copy()
        back[:3, 3] = T[:3, 3] - 0.10 * T[:3, 2]
        ctrl.move_to(ctrl.ik(back, ctrl.q_cmd, base_weight=50.0, what="retreat"))
        ctx.log("release", "hand backed off the leaf")

    @staticmethod
    def _clear_of_the_leaf(ctx: SkillContext, T: np.ndarray) -> bool:
        """The hand PUSH_ON_BACK back along its approach from T (world), the leaf's closing
        direction where it pushes: the leaf a closer swings after the hand then has that
        arc to cover before it reaches the hand again. False (nothing done) without an IK
        solution."""
        far = T.copy()
        far[:3, 3] = T[:3, 3] - PUSH_ON_BACK * T[:3, 2]
        q, ok, _ = ctx.robot.solve_ik(far, ctx.ctrl.q_cmd, base_weight=50.0, restarts=2)
        if not ok:
            return False
        ctx.ctrl.move_to(q, settle=0.0)
        ctx.log("release", f"hand backed off the leaf by {100 * PUSH_ON_BACK:.0f} cm, clear of its closing")
        return True

    @staticmethod
    def _on_from_here(ctx: SkillContext, p) -> list[np.ndarray]:
        """The hand's arc (world poses) about the plan's hinge from where it holds a door
        that presses on it (ctx.door_on_hand), by the plan's push and PUSH_ON_MARGIN more:
        let go at the passable angle, such a door follows the backing-off hand shut. A hand
        farther from the hinge than the plan's push (its radius) slides along the leaf in to
        that radius over the first PUSH_ON_SLIDE of the arc: a point on the leaf, turned
        with it, at a shorter distance from the hinge stays on the leaf. (Not on a push bar.)"""
        T0 = ctx.robot.tcp_pose(ctx.ctrl.q_cmd)
        c, k = ctx.world(p["axis_point"]), ctx.world_R(p["axis"])
        turn = p["end_angle"] - p["start_angle"] + PUSH_ON_MARGIN
        foot = arcs.foot_on_axis(T0[:3, 3], c, k)
        pos, rot = arcs.arc_waypoints(foot, k, T0[:3, 3], turn, len(p["waypoints"]), T0[:3, :3])
        r0 = float(np.linalg.norm(T0[:3, 3] - foot))
        # A push bar's hand rests on the bar, off the leaf, which the plan's push does not
        # leave for the face (no inset): slid along the bar, the thumb caught on it (standard
        # s000005, size 3 closer, oracle: 336 N held).
        r1 = r0 if ctx.handle_type == "push_bar" else min(r0, float(p.get("radius", r0)))
        share = np.clip(np.linspace(0.0, 1.0, len(pos)) / PUSH_ON_SLIDE, 0.0, 1.0)
        scale = (r0 + share * (r1 - r0)) / r0
        pos = foot + scale[:, None] * (pos - foot)
        if r1 < r0:
            ctx.log("push", f"the palm slides {100 * (r0 - r1):.0f} cm in along the leaf to the plan's push radius",
                    slide=r0 - r1)
        return [pose(x, R) for x, R in zip(pos, rot)]

    @staticmethod
    def _jamb(p, T0: np.ndarray, n, plane):
        """The latch jamb for `jamb_margin` from the plan's latch edge (None without it or
        the wall): the hand's first contact lies on the leaf between the hinge and the latch."""
        if n is None or "edge_radius" not in p:
            return None
        along = np.array([-n[1], n[0], 0.0])
        if np.dot(T0[:3, 3] - plane, along) < 0:
            along = -along
        return plane, n, along, float(p["edge_radius"])
