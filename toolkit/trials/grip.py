"""The hand's grip controller: preshape, close to a force, open.

Closing to a force: each flexing joint is driven toward a target past any contact with its
moment limited to what presses the pad on the object with the asked normal force at the
finger's lever arm, never more than the data sheet allows (toolkit/robot/datasheets.md);
the finger stalls on the object pressing with that force, whatever the object's size.
Forces N, moments N·m, angles rad.
"""
from __future__ import annotations

import math

import numpy as np

from toolkit.robot import gripper, model

# rad: the distal joints' closing target on a knob. At CLOSE_DISTAL the distal joints stood at
# their target on knobs (30 deg, the encoders reading 0.52-0.58 rad, standard s000048, s000063),
# short of the knob, and the proximal drives alone pressed the pads: 19-20 N a pad on s000063,
# whose spring there asks all the moment that pinch transmits at the unlatch angle. A target
# past the knob lets the distal drives press as well (22-23 N a pad there), and the grip's
# moment about the spindle rises with it.
KNOB_CLOSE_DISTAL = math.radians(90.0)
# Fingers opened this far (rad, proximal; distal the opposite, pads parallel to the
# approach) before a grasp: about 11 cm between the pads, wide enough round any generated
# grip, narrow enough to stay clear of the frame beside a handle near the latch edge.
PRESHAPE_PROXIMAL = -math.radians(20.0)
# Lever arms (m) of the proximal and distal joints to a pad pressing on an object held
# between the distal phalanges' middles.
PROXIMAL_ARM = model.PROXIMAL_LENGTH + 0.5 * model.DISTAL_LENGTH
DISTAL_ARM = 0.5 * model.DISTAL_LENGTH


def closing_moments(way: str, force: float | None) -> dict[str, float]:
    """Joint name -> motor moment limit (N*m) for closing in `way` with `force` (N) per pad
    (None: the data-sheet moments). In the isosceles way two fingers oppose one thumb: each
    of the two gets half the thumb's moment, so the grip is balanced and does not drive a
    lever against its rest stop."""
    lim = gripper.effort_limits()
    out = {}
    for n in gripper.FLEX_JOINTS:
        m = lim[n]
        if force is not None:
            m = min(m, force * (PROXIMAL_ARM if n.endswith("_proximal") else DISTAL_ARM))
        if way == "isosceles" and not n.startswith("sdh_thumb"):
            m *= 0.5
        out[n] = m
    return out


# The fingers have come to rest (stalled on what they close on, or at their targets) once no
# flexing joint's encoder has moved more than SETTLED_MOTION (rad) over the last
# SETTLED_WINDOW (s): a finger moving at its data-sheet 210 deg/s covers 10 deg in that
# window, a pad stalled on a handle under its force-limited moment well under one.
SETTLED_WINDOW = 0.05
SETTLED_MOTION = math.radians(0.5)


class FingersSettled:
    """A condition for `TrajectoryController.wait_until`: true once the hand's flexing
    joints (their encoders) have come to rest after a command, as judged over the last
    SETTLED_WINDOW; read once per physics step."""

    def __init__(self, robot, physics_hz: int):
        self.robot = robot
        self.window = max(2, int(round(SETTLED_WINDOW * physics_hz)) + 1)
        self.readings: list[np.ndarray] = []

    def __call__(self) -> bool:
        q = gripper.hand_joint_positions(self.robot)
        self.readings = (self.readings + [np.array([q[n] for n in gripper.FLEX_JOINTS])])[-self.window:]
        if len(self.readings) < self.window:
            return False
        r = np.array(self.readings)
        return float(np.max(r.max(axis=0) - r.min(axis=0))) <= SETTLED_MOTION


class GripController:
    """Preshapes, closes and opens the hand of `robot` in a grasp way."""

    def __init__(self, robot):
        self.robot = robot
        self.way = "equilateral"
        # rad: the finger base angle of this grasp when not the way's own (a narrowed
        # isosceles spread on a short lever, gripper.isosceles_base_angle), else None.
        self.base_angle: float | None = None

    def set(self, targets: dict[str, float], moments: dict[str, float] | None = None) -> None:
        gripper.command_fingers(self.robot, targets, moments)

    def _shaped(self, targets: dict[str, float]) -> dict[str, float]:
        """The way's targets with this grasp's finger base angle."""
        if self.base_angle is None:
            return targets
        return {**targets, **{n: self.base_angle for n in gripper.BASE_JOINTS}}

    def preshape(self, way: str, base_angle: float | None = None) -> None:
        """Open in `way`; base_angle (rad): the finger base angle when not the way's own."""
        self.way, self.base_angle = way, base_angle
        if way == "isosceles":
            # A lever's grip is short and clear of the frame: the full opening.
            self.set(self._shaped(gripper.open_configuration(way)))
        else:
            self.set(self._shaped(gripper.close_targets(way, PRESHAPE_PROXIMAL, -PRESHAPE_PROXIMAL)))

    def open(self, way: str | None = None) -> None:
        if way is not None and way != self.way:
            self.way, self.base_angle = way, None
        self.set(self._shaped(gripper.open_configuration(self.way)))

    def open_fingers(self) -> None:
        """Open fingers 1 and 2, the thumb held where its encoders read it."""
        targets = self._shaped(gripper.open_configuration(self.way))
        now = gripper.hand_joint_positions(self.robot)
        targets.update({n: now[n] for n in targets if n.startswith("sdh_thumb")})
        self.set(targets)

    def open_wider(self) -> None:
        self.set(self._shaped(gripper.close_targets(self.way, PRESHAPE_PROXIMAL * 2.5, 0.0)))

    def fold(self) -> None:
        """Fingers half closed, out of the way, for travelling and palm pushes."""
        self.set(gripper.close_targets("equilateral", proximal=0.3, distal=0.3))

    def squeeze(self) -> None:
        """The fingers at their data-sheet moments, the isosceles halving off: while the
        hand turns a lever down, the two fingers on top carry the lever against its return
        spring and must not be the first to give (toolkit/robot/datasheets.md: 2.1 N*m
        proximal, 1.4 N*m distal). In the isosceles way the thumb below stays where its
        encoders read it: closing on as the lever turns away from it, it would curl in
        behind the lever and drag lever and door with it when the hand opens."""
        targets = self._shaped(gripper.close_targets(self.way))
        if self.way == "isosceles":
            now = gripper.hand_joint_positions(self.robot)
            targets.update({n: now[n] for n in targets if n.startswith("sdh_thumb")})
        self.set(targets, None)

    def close(self, force: float | None = None, distal: float = gripper.CLOSE_DISTAL) -> None:
        """Close on what lies between the fingers, pressing with `force` (N) per pad at
        most (None: the data-sheet moments); distal: the distal joints' target (rad), past
        the object (KNOB_CLOSE_DISTAL on a knob)."""
        moments = closing_moments(self.way, force)
        if self.way != "isosceles" and force is None:
            moments = None  # the data sheet's moments as they are
        self.set(self._shaped(gripper.close_targets(self.way, distal=distal)), moments)
