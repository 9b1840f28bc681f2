"""The trajectory controller: joint-space motions timed by the joints' velocity limits,
sent as force-limited position commands at the physics rate, with whole-body IK wrappers.

Joint values are radians (revolute) or metres (prismatic: base x, y), in the order of
`Robot.joint_names`; time seconds; Cartesian targets are world 4x4 TCP poses.
"""
from __future__ import annotations

import math
from typing import Callable

import numpy as np
import pybullet as pb

from toolkit.robot.kinematics import Robot

from .failures import ExecutionFailure

PHYSICS_HZ = 240
# Position gains of the arm's motors; while the hand is coupled to the door (`soft`) the
# wrist and forearm give way to a few millimetres of path error instead of loading the
# handle hard: their moments are scaled by SOFT_MOMENT.
GAIN, SOFT_GAIN, SOFT_MOMENT = 0.3, 0.15, 0.6
# Mean joint speed of a free motion (the hand not on the door) as a fraction of the data-sheet
# velocity: its cosine blend then peaks at the data-sheet velocity itself (pi/2 times the mean).
FREE_MEAN_SPEED = 2.0 / math.pi
# s: a long free motion (the arm unfolding) cruises at the data-sheet velocity between a
# smooth start and stop of this length each (peak acceleration pi/2 times the velocity over
# it: 5 rad/s^2 at the iiwa's A4), rather than peaking there once under a cosine blend.
FREE_RAMP = 0.4


def ramp_profile(t: float, dur: float, ramp: float) -> tuple[float, float]:
    """Path fraction b(t) in [0, 1] and its rate (1/s) of a motion of `dur` s that cruises
    at constant speed between a start and a stop of `ramp` s each (dur >= 2 ramp), the speed
    rising and falling as a half cosine: the speed is continuous, its peak 1 / (dur - ramp)
    of the path per second."""
    area = dur - ramp

    def up(x: float) -> float:  # the ramp's integral of (1 - cos(pi x / ramp)) / 2 over [0, x]
        return 0.5 * x - 0.5 * ramp / math.pi * math.sin(math.pi * x / ramp)

    t = min(max(t, 0.0), dur)
    if t < ramp:
        return up(t) / area, 0.5 * (1 - math.cos(math.pi * t / ramp)) / area
    if t > dur - ramp:
        x = dur - t
        return 1.0 - up(x) / area, 0.5 * (1 - math.cos(math.pi * x / ramp)) / area
    return (t - 0.5 * ramp) / area, 1.0 / area


class TrajectoryController:
    """Moves the robot along joint-space paths.

    robot: the Robot. step_world: advances the world by one physics step (the door's
    mechanism and the simulator). speed: mean joint speed, as a fraction of the joints'
    data-sheet velocities, of motions while the hand is on the door (`soft`); free motions
    peak at the data-sheet velocities (FREE_MEAN_SPEED). time_limit: simulated seconds in
    all (ExecutionFailure('timeout') beyond).
    """

    def __init__(self, robot: Robot, step_world: Callable[[], None], *, speed: float = 0.5,
                 time_limit: float = 90.0):
        self.robot = robot
        self.client = robot.client
        self.step_world = step_world
        self.speed = speed
        self.time_limit = time_limit
        self.t = 0.0
        self.ticks = 0
        self.q_cmd = robot.configuration()
        self.soft = False
        # Called after every physics step while set: a skill's watch on the robot's own
        # sensors between its waypoints.
        self.watch: Callable[[], None] | None = None
        self._idx = robot.ik_q
        self._pb_idx = robot.joint_indices[self._idx].tolist()
        self._vmax = robot.velocity_limits[self._idx] * speed
        self._vfree = robot.velocity_limits[self._idx] * FREE_MEAN_SPEED

    def command(self, q: np.ndarray, qd: np.ndarray) -> None:
        """Force-limited position command of the arm and base toward q with feed-forward qd."""
        forces = self.robot.effort_limits[self._idx].copy()
        gain = GAIN
        if self.soft:
            forces[3:] *= SOFT_MOMENT
            gain = SOFT_GAIN
        pb.setJointMotorControlArray(
            self.robot.body, self._pb_idx, pb.POSITION_CONTROL, targetPositions=q[self._idx].tolist(),
            targetVelocities=qd[self._idx].tolist(), forces=forces.tolist(),
            positionGains=[gain] * len(self._idx), velocityGains=[1.0] * len(self._idx),
            physicsClientId=self.client)

    def tick(self, n: int = 1) -> None:
        for _ in range(n):
            if self.t >= self.time_limit:
                raise ExecutionFailure("timeout", f"time limit {self.time_limit:.0f} s reached")
            self.ticks += 1
            self.t = self.ticks / PHYSICS_HZ
            self.step_world()
            if self.watch is not None:
                self.watch()

    def wait(self, seconds: float) -> None:
        self.command(self.q_cmd, np.zeros(self.robot.dof))
        self.tick(max(1, int(round(seconds * PHYSICS_HZ))))

    def wait_until(self, done: Callable[[], bool], max_seconds: float) -> float:
        """Hold the commanded configuration until `done()`, read after every physics step
        (a condition on the robot's own sensors), is true, or for max_seconds at most: a
        wait that ends when what it waits for has happened. Returns the seconds waited."""
        self.command(self.q_cmd, np.zeros(self.robot.dof))
        t0 = self.t
        for _ in range(max(1, int(round(max_seconds * PHYSICS_HZ)))):
            self.tick()
            if done():
                break
        return self.t - t0

    def _short_yaw(self, dq: np.ndarray) -> np.ndarray:
        yaw = self.robot.base_q[2]
        dq[yaw] = (dq[yaw] + math.pi) % (2 * math.pi) - math.pi
        return dq

    def move_to(self, q_target: np.ndarray, min_time: float = 0.0, settle: float = 0.1) -> None:
        """Joint-space straight line from the commanded configuration to q_target, timed so
        that no joint exceeds its velocity limit (free) or moves faster than speed × its limit on
        average (on the door); the continuous yaw takes the short way. A free motion long
        enough cruises at the velocity limit between FREE_RAMP starts and stops
        (`ramp_profile`); otherwise a cosine blend from rest to rest."""
        q0 = self.q_cmd.copy()
        dq = self._short_yaw(np.asarray(q_target, float) - q0)
        vmax = self._vmax if self.soft else self._vfree
        dur = max(min_time, float(np.max(np.abs(dq[self._idx]) / vmax)), 1.0 / PHYSICS_HZ)
        ramp = None
        if not self.soft:
            cruise = float(np.max(np.abs(dq[self._idx]) / (self._vfree / FREE_MEAN_SPEED))) + FREE_RAMP
            if cruise < dur and cruise >= min_time:
                dur, ramp = cruise, FREE_RAMP
        n = max(1, int(math.ceil(dur * PHYSICS_HZ)))
        # Smooth start and stop, with the matching feed-forward velocity.
        for k in range(1, n + 1):
            if ramp is None:
                s = k / n
                b = 0.5 - 0.5 * math.cos(math.pi * s)
                bd = 0.5 * math.pi * math.sin(math.pi * s) / dur
            else:
                b, bd = ramp_profile(k * dur / n, dur, ramp)
            self.q_cmd = q0 + b * dq
            self.command(self.q_cmd, bd * dq)
            self.tick()
        self.q_cmd = q0 + dq
        if settle > 0:
            self.wait(settle)

    def follow(self, qs: list[np.ndarray], seg_time: float = 0.0) -> None:
        """Through a sequence of configurations: each segment is a timed straight line."""
        for q in qs:
            self.move_to(q, min_time=seg_time, settle=0.0)
        self.wait(0.1)

    def sweep(self, qs: list[np.ndarray], min_time: float = 0.0, settle: float = 0.1,
              offset: Callable[[], np.ndarray] | None = None, peak: float | None = None) -> None:
        """Through a sequence of configurations as one motion: piecewise linear in joint
        space, with a single cosine blend from rest to rest over the whole path (no stop at
        the waypoints), timed so that no joint exceeds speed × its velocity limit. For
        motions coupled to the door, whose inertia would otherwise be jerked at every
        waypoint. offset: called before every command, a joint-space correction (rad / m)
        added to the path from there on (a skill's compliance to what its sensors read);
        the last one stays in the commanded configuration. peak: the fraction of the
        data-sheet velocities the joints may reach at the blend's peak (None: speed)."""
        pts = [self.q_cmd.copy()]
        for q in qs:
            pts.append(pts[-1] + self._short_yaw(np.asarray(q, float) - pts[-1]))
        pts = np.array(pts)
        # Each segment's share of the path: the time it needs at full speed.
        vmax = self._vmax if peak is None else self.robot.velocity_limits[self._idx] * peak
        seg = np.array([float(np.max(np.abs(b[self._idx] - a[self._idx]) / vmax))
                        for a, b in zip(pts[:-1], pts[1:])])
        total = float(seg.sum())
        if total <= 0:
            self.wait(settle)
            return
        cum = np.concatenate([[0.0], np.cumsum(seg)]) / total
        # The cosine blend peaks at pi/2 times the mean rate.
        dur = max(min_time, 0.5 * math.pi * total, 1.0 / PHYSICS_HZ)
        n = max(1, int(math.ceil(dur * PHYSICS_HZ)))
        off = np.zeros_like(pts[0])
        for k in range(1, n + 1):
            u = k / n
            b = 0.5 - 0.5 * math.cos(math.pi * u)
            bd = 0.5 * math.pi * math.sin(math.pi * u) / dur
            i = min(int(np.searchsorted(cum, b, side="right")) - 1, len(seg) - 1)
            w = (b - cum[i]) / max(cum[i + 1] - cum[i], 1e-12)
            dq = pts[i + 1] - pts[i]
            if offset is not None:
                off = offset()
            self.q_cmd = pts[i] + w * dq + off
            self.command(self.q_cmd, bd * dq / max(cum[i + 1] - cum[i], 1e-12))
            self.tick()
        self.q_cmd = pts[-1] + off
        if settle > 0:
            self.wait(settle)

    def ik(self, T_world_tcp: np.ndarray, q0: np.ndarray, base_weight: float | None = None,
           what: str = "") -> np.ndarray:
        """Whole-body IK for a world TCP pose (4x4) from q0; ExecutionFailure('ik_failed')."""
        q, ok, err = self.robot.solve_ik(T_world_tcp, q0, base_weight=base_weight, restarts=4)
        if not ok:
            raise ExecutionFailure("ik_failed", f"{what}: no IK solution (position error {err.position * 1000:.0f} mm, "
                                                f"orientation {math.degrees(err.orientation):.1f} deg)")
        return q

    def ik_path(self, poses: list[np.ndarray], q0: np.ndarray, base_seeds=None, base_weight=None,
                what: str = "") -> list[np.ndarray]:
        """IK along Cartesian poses, each seeded with the previous solution (and, if given,
        that waypoint's base pose), so the path stays on one branch."""
        out, q = [], q0.copy()
        for i, T in enumerate(poses):
            if base_seeds is not None:
                q = q.copy()
                q[self.robot.base_q] = base_seeds[i]
            q = self.ik(T, q, base_weight=base_weight, what=f"{what} waypoint {i}")
            out.append(q)
        return out
