"""What every skill works with: the robot's controller, sensors and hand, the plan's frame,
and the hand's orientation correction while it holds the handle.

A skill reads the world only through `SkillContext.sensors` (joint encoders, tactile pads,
wrist force sensor): no skill sees the door's joints or latch.

Frames: the plan's points are in the plan frame (the robot's base frame at scan time);
`T` (4x4) carries them into the world (z up). Metres, radians, seconds, newtons.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from toolkit.planning.plan import Step
from toolkit.robot.gripper import CLOSE_DISTAL

from ..controller import PHYSICS_HZ, TrajectoryController
from ..grip import KNOB_CLOSE_DISTAL, FingersSettled, GripController
from ..monitor import RobotSensors

# s: the longest a closing hand is given to come to rest on the handle (the time every
# closing took before it ended on the fingers' encoders). A knob's grip, which turns it by the
# pads' friction alone, is held that long whatever the encoders read: ended where its fingers
# came to rest (0.10 s), the pads on seed 7's s000000 were pushed open at the turn's start
# and its latch was not freed; held 0.8 s, the same grasp turned it. The hold-constraint
# ablation keeps the fixed time too: its weld is made where the closing ends, and ended
# early, a lever's swing (tests/test_trials.py, its rotation centre estimated off) was held
# 82 mm back from its path.
CLOSE_TIME_MAX = 0.8


def pose(p, R) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.asarray(R, float)
    T[:3, 3] = np.asarray(p, float)
    return T


def yaw_pose(x: float, y: float, yaw: float) -> np.ndarray:
    T = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:2, 3] = x, y
    return T


@dataclass
class Event:
    t: float
    kind: str
    message: str
    data: dict[str, Any] = field(default_factory=dict)


@dataclass
class SkillContext:
    """The executor's state as the skills share it.

    ctrl: trajectory controller; sensors: the robot's sensors; grip: the hand; T: plan
    frame -> world (4x4); hold: 'contact' (friction) or 'constraint' (ablation);
    attach / detach: add or remove the hold constraint (no-ops under friction holding);
    steps: the plan's steps; handle_type: the plan's.
    """

    ctrl: TrajectoryController
    sensors: RobotSensors
    grip: GripController
    T: np.ndarray
    hold: str
    attach: Callable[[], None]
    detach: Callable[[], None]
    steps: list[Step] = field(default_factory=list)
    handle_type: str = ""
    events: list[Event] = field(default_factory=list)
    planned_paths: dict[str, np.ndarray] = field(default_factory=dict)  # step -> (n, 3) world
    # Right-multiplied onto the plan's TCP orientations while the hand holds the handle.
    R_hand: np.ndarray = field(default_factory=lambda: np.eye(3))
    slips: int = 0
    regrasps: int = 0
    approach_base: np.ndarray | None = None
    # The released door rests on the open hand (a closer drives it shut): no reposition,
    # the push goes on from where the hand is (Release, Push).
    door_on_hand: bool = False
    pre_grasp_point: Any = None

    @property
    def robot(self):
        return self.ctrl.robot

    def log(self, kind: str, message: str, **data) -> None:
        self.events.append(Event(self.ctrl.t, kind, message, data))

    def step(self, name: str) -> Step | None:
        return next((s for s in self.steps if s.name == name), None)

    # --- frames ---------------------------------------------------------------------------

    def world(self, p) -> np.ndarray:
        return self.T[:3, :3] @ np.asarray(p, float) + self.T[:3, 3]

    def world_R(self, R) -> np.ndarray:
        return self.T[:3, :3] @ np.asarray(R, float)

    def world_pose(self, p, R) -> np.ndarray:
        return pose(self.world(p), self.world_R(R) @ self.R_hand)

    def world_base(self, xy_yaw) -> np.ndarray:
        T = self.T @ yaw_pose(*xy_yaw)
        return np.array([T[0, 3], T[1, 3], math.atan2(T[1, 0], T[0, 0])])

    def plan_tcp(self) -> np.ndarray:
        """The commanded TCP pose in the plan frame (4x4)."""
        return np.linalg.solve(self.T, self.robot.tcp_pose(self.ctrl.q_cmd))

    def to_latch(self) -> np.ndarray | None:
        """World horizontal unit direction from the hinge axis toward the grasp point (from
        the plan's swing and grasp steps), or None."""
        swing, contact = self.step("swing"), self.step("grasp") or self.step("press")
        if swing is None or contact is None:
            return None
        d = self.world(contact.params["tcp_position"]) - self.world(swing.params["axis_point"])
        d[2] = 0.0
        n = np.linalg.norm(d)
        return d / n if n > 1e-6 else None

    def wall_normal(self) -> np.ndarray | None:
        """World horizontal unit normal of the closed door (toward the robot), from the
        plan's approach to the handle or, in a plan that pushes the door open from closed
        without one, from its push; None without either."""
        pre, push = self.step("pre_grasp"), self.step("push")
        if pre is not None and "approach" in pre.params:
            n = -self.world_R(np.eye(3)) @ np.asarray(pre.params["approach"], float)
        elif push is not None and "wall_normal" in push.params:
            n = self.world_R(np.eye(3)) @ np.asarray(push.params["wall_normal"], float)
        else:
            return None
        n[2] = 0.0
        return n / np.linalg.norm(n)

    def hand_correction(self, R_plan, way: str, to_latch=None) -> np.ndarray:
        """Rotation about the approach axis from the plan's grasp frame to the hand's.

        The plan's TCP x runs along the grip (the fingers spread along it); this hand closes
        thumb → fingers along its TCP x, so it is turned a quarter about z so that it closes
        across the grip: thumb on top for a horizontal bar, below for a lever (the two
        fingers on top press it down, twice the thumb's moment); for a
        vertical grip the two fingers go to the latch side (`to_latch`, world, horizontal)
        and the wider-opening thumb to the hinge side, away from the frame's jamb."""
        Rw = self.world_R(R_plan)
        y = Rw[:, 1]
        if way == "equilateral" and self.handle_type == "knob":
            return np.eye(3)
        if to_latch is not None and abs(y[2]) < 0.5:
            x_new = y if np.dot(y, to_latch) > 0 else -y
        elif self.handle_type == "lever" and way == "isosceles":
            # The two fingers on top, the thumb below: the lever is pressed down by the
            # two stronger digits.
            x_new = y if y[2] > 0 else -y
        else:
            x_new = -y if y[2] > 0 else y
        z = Rw[:, 2]
        R_new = np.column_stack([x_new, np.cross(z, x_new), z])
        return Rw.T @ R_new

    # --- Cartesian motions ----------------------------------------------------------------

    def line(self, p_from, p_to, R, n: int, what: str, base_weight=None):
        """IK along a straight TCP line (plan frame) at orientation R (plan frame, with the
        hand's correction): (configurations, world points (n, 3))."""
        pts = np.linspace(self.world(p_from), self.world(p_to), n)
        Rw = self.world_R(R) @ self.R_hand
        return self.ctrl.ik_path([pose(x, Rw) for x in pts], self.ctrl.q_cmd, base_weight=base_weight,
                                 what=what), pts

    def in_from_here(self, target, R, what: str, n: int = 6) -> None:
        """Straight line of the TCP from its commanded position to `target` (plan frame),
        orientation R (plan frame), the base nearly still."""
        qs, pts = self.line(self.plan_tcp()[:3, 3], target, R, n, what, base_weight=50.0)
        self.planned_paths[what] = pts
        self.ctrl.follow(qs, seg_time=0.15)

    def shifted_ik(self, d) -> np.ndarray | None:
        """The arm's configuration with the TCP moved by d (world, m) from its commanded pose,
        orientation kept, the base nearly still; None without an IK solution."""
        T = self.robot.tcp_pose(self.ctrl.q_cmd)
        T[:3, 3] += d
        q, ok, _ = self.robot.solve_ik(T, self.ctrl.q_cmd, base_weight=50.0, restarts=1)
        return q if ok else None

    def hand_settles(self, max_seconds: float) -> float:
        """Wait until the hand's fingers, commanded to a new shape, are at rest (their
        encoders, FingersSettled), max_seconds at most; the seconds waited."""
        return self.ctrl.wait_until(FingersSettled(self.robot, PHYSICS_HZ), max_seconds)

    def _closing_distal(self) -> float:
        """The distal joints' closing target (rad): past a knob on a pull door
        (KNOB_CLOSE_DISTAL), the way's own elsewhere. On a push door the fingertips, kept
        straight, go on to the leaf beyond the knob (skills/unlatch.py, `_seat`): curled in
        to 90 deg they met no door within the seat's 30 mm (standard s000130)."""
        swing = self.step("swing")
        if self.handle_type == "knob" and swing is not None and swing.params["direction"] == "pull":
            return KNOB_CLOSE_DISTAL
        return CLOSE_DISTAL

    def close_hand(self, force: float | None = None) -> dict[str, float]:
        """Close the fingers on what lies between them, until their encoders show them at
        rest (FingersSettled) or CLOSE_TIME_MAX has passed (a knob, or under the constraint
        hold: CLOSE_TIME_MAX); the pads' normal forces (N)."""
        self.grip.close(force, distal=self._closing_distal())
        if self.handle_type == "knob" or self.hold != "contact":
            # (See CLOSE_TIME_MAX.)
            self.ctrl.wait(CLOSE_TIME_MAX)
        else:
            waited = self.hand_settles(CLOSE_TIME_MAX)
            self.log("hand", f"the fingers came to rest after {waited:.2f} s", waited=waited)
        return self.sensors.finger_forces()


class Skill:
    """One primitive action of the plan, carried out on the robot: `run(ctx, params)`."""

    name = ""

    def run(self, ctx: SkillContext, params: dict[str, Any]) -> None:
        raise NotImplementedError
