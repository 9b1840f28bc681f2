"""The trials' door mechanism: the scene's (generators.scene.mechanism.DoorMechanism) with
a knob's return spring modelled as a spring.

The generator gives every lever and knob a return spring of 1.5 N·m *at full travel*, and
drives it as a position motor at that force limit: held anywhere off its rest, the handle
is pulled back with the full 1.5 N·m, from its first degree of turn on. A lever is held by
its shape (the fingers on top carry it) and does not mind; a knob is held by friction
alone, and a three-finger pinch of the SDH-like hand (about 18 N per pad, datasheets.md)
transmits at most μ r ΣN ≈ 0.9 × r × 54 N about the spindle: 0.97 N·m on a 20 mm knob,
1.5 N·m only from a 31 mm one. Under the motor most knobs could not be turned at all.

Here a knob's spring is a torsion spring: its moment rises in proportion to the turn from
rest, to `knob_spring` at the handle's full travel (its upper joint limit), so that at the
unlatch angle (0.6-0.9 rad of 1.1-1.3, generators/handles/knob.py) it is 0.7-1.2 N·m for
the generator's 1.5. The figure and the linear law are the trial's model of a knob latch
set (toolkit/robot/datasheets.md, "Door hardware the trials assume"); setting it here
changes no generated scene file. The rigid stops at either end of the travel stay the
generator's.

A trial's disturbances (toolkit.trials.disturb) are applied here too: an EN 1154 closer in
place of the scene's, the hinge friction and the handle's return spring scaled.

Moments N·m, angles rad.
"""
from __future__ import annotations

import pybullet as pb

from generators.scene.mechanism import HANDLE_SPRING_TORQUE, STOP_PENETRATION, DoorMechanism

from .disturb import NONE, Disturbances, closer_moment

# N·m: the knob's return spring at full travel, the generator's figure for levers and knobs.
KNOB_SPRING_TORQUE: float = HANDLE_SPRING_TORQUE


def spring_moment(q: float, full_travel: float, at_full: float) -> float:
    """Return moment (N·m, toward rest) of a linear torsion spring turned q (rad) from rest,
    giving `at_full` at `full_travel` (rad > 0); nothing at or below rest."""
    return at_full * max(q, 0.0) / full_travel


class TrialMechanism(DoorMechanism):
    """DoorMechanism whose knob return spring is a torsion spring of `knob_spring` (N·m) at
    full travel (see the module); levers and the push bar as the generator has them.

    handle_type: the scene's handle type ('knob' gets the spring). disturbances: the trial's
    (closer, hinge friction, handle spring; none by default)."""

    def __init__(self, scene, spec_door: dict, unlatch: float | None, handle_type: str,
                 knob_spring: float = KNOB_SPRING_TORQUE, disturbances: Disturbances = NONE):
        if knob_spring < 0:
            raise ValueError(f"knob_spring must be >= 0 N·m, not {knob_spring}")
        d = disturbances
        door = dict(spec_door, hinge_friction=spec_door["hinge_friction"] * d.hinge_friction)
        if d.closer is not None:
            # The EN 1154 closer in place of the scene's spring (0: no closer at all).
            door["closer_stiffness"] = 0.0
        super().__init__(scene, door, unlatch)
        self.spring = knob_spring * d.handle_spring if handle_type == "knob" and self.handle is not None else None
        self.return_spring *= d.handle_spring
        self.closer_size = d.closer or None
        lo, hi = self.handle_limits
        self.rest, self.full_travel = lo, hi - lo

    @property
    def has_closer(self) -> bool:
        return self.closer_size is not None or self.closer > 0

    def step(self) -> None:
        super().step()
        if self.closer_size is not None:
            v = pb.getJointState(self.body, self.hinge, physicsClientId=self.client)[1]
            self.apply_hinge_torque(-closer_moment(self.closer_size, self.door_angle, v))

    def _drive_handle(self, q: float) -> None:
        lo, hi = self.handle_limits
        if self.spring is None or q > hi + STOP_PENETRATION or q < lo - STOP_PENETRATION:
            super()._drive_handle(q)
            return
        c = self.client
        # The motor off (a position motor at its force limit is no spring), the spring's
        # moment as a joint torque, which the leaf reacts.
        pb.setJointMotorControl2(self.body, self.handle, pb.VELOCITY_CONTROL, targetVelocity=0.0, force=0.0,
                                 physicsClientId=c)
        pb.setJointMotorControl2(self.body, self.handle, pb.TORQUE_CONTROL,
                                 force=-spring_moment(q - self.rest, self.full_travel, self.spring), physicsClientId=c)
