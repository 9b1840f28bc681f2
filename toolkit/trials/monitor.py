"""Contact and force monitoring, on two sides of a boundary.

`RobotSensors` is all the executor and its skills may read: the robot's joint encoders
(and the forward kinematics of their reading), the tactile pads (which finger touches the
handle, where and how hard) and a wrist force sensor. It holds no handle on the door's
joints or latch: whether the door has unlatched or moved is inferred from these readings.

`Referee` watches the scene itself for the record and the verdict (door and handle angles,
the latch, penetration into the fixed surroundings, the largest finger force); nothing the
robot decides reads it.

Frames: world (z up); forces N, moments N·m, lengths m, angles rad, time s.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Callable

import numpy as np
import pybullet as pb

from toolkit.robot import gripper
from toolkit.robot.kinematics import Robot

RECORD_HZ = 30
# Samples (at RECORD_HZ) over which a finger force counts as sustained (its median), so that
# the one-step impulses of a contact being made do not read as a held load: 0.2 s.
SUSTAIN_SAMPLES = 6


def held_force(window) -> float:
    """The largest finger force (N) held over a window of readings ((samples, fingers), N):
    the largest of the fingers' medians, so that a spike shorter than half the window does
    not count."""
    return float(np.max(np.median(np.asarray(window, float), axis=0)))


class RobotSensors:
    """The robot's own sensors in the simulation.

    robot: the Robot. touched_body, touched_link: what the tactile pads and the wrist
    sensor report contact with (the scene, its handle link); they are the simulator's
    means of producing the readings, not readings themselves, and are kept private.
    """

    def __init__(self, robot: Robot, touched_body: int, touched_link: int):
        self.robot = robot
        self._body, self._link = touched_body, touched_link
        # A fixed hand-handle constraint (the `constraint` hold ablation): its reaction is
        # part of what the wrist sensor reads.
        self.hold_constraint: int | None = None

    def joint_positions(self) -> np.ndarray:
        """Encoder reading of every joint (rad / m, Robot.joint_names order)."""
        return self.robot.configuration()

    def tcp_pose(self, q: np.ndarray | None = None) -> np.ndarray:
        """World 4x4 TCP pose from the encoders (or from q)."""
        return self.robot.tcp_pose(q)

    def finger_forces(self) -> dict[str, float]:
        """Tactile pads: finger -> normal force (N) on the handle."""
        return gripper.finger_contact_forces(self.robot, self._body, self._link)

    def finger_forces_any(self) -> dict[str, float]:
        """Tactile pads: finger -> normal force (N) on anything of the scene."""
        return gripper.finger_contact_forces(self.robot, self._body)

    def finger_force_off_handle(self) -> float:
        """Tactile pads: the most any finger presses (N) on the scene but the handle (the
        leaf, the lining beside it)."""
        on_handle = self.finger_forces()
        return max(v - on_handle.get(f, 0.0) for f, v in self.finger_forces_any().items())

    def touching(self, min_fingers: int = 2, threshold: float = 0.5) -> bool:
        return sum(f > threshold for f in self.finger_forces().values()) >= min_fingers

    def finger_contact_points(self, min_force: float = 0.5) -> dict[str, np.ndarray]:
        """Tactile pads: finger -> where it touches the handle (world, m)."""
        return gripper.finger_contact_points(self.robot, self._body, self._link, min_force)

    def hand_contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Where (n, 3) and with what force (n, 3, N, world) the handle presses on the hand."""
        pts, fs = [], []
        for c in pb.getContactPoints(bodyA=self.robot.body, bodyB=self._body, linkIndexB=self._link,
                                     physicsClientId=self.robot.client):
            pts.append(c[5])
            fs.append(c[9] * np.asarray(c[7]) + c[10] * np.asarray(c[11]) + c[12] * np.asarray(c[13]))
        return np.reshape(pts, (-1, 3)), np.reshape(fs, (-1, 3))

    def wrist_moment(self, axis_point, axis) -> float:
        """Moment (N*m) about the axis (axis_point, axis unit, world) of what the handle
        exerts on the hand, as a wrist force/torque sensor gives it with the hand's
        kinematics: the contact forces' moments, and the hold constraint's reaction while
        there is one."""
        k = np.asarray(axis, float)
        pts, fs = self.hand_contacts()
        m = float(np.sum(np.cross(pts - np.asarray(axis_point, float), fs) @ k)) if len(pts) else 0.0
        if self.hold_constraint is not None:
            state = pb.getConstraintState(self.hold_constraint, physicsClientId=self.robot.client)
            tcp = self.robot.link_pose(Robot.TCP_LINK)[:3, 3]
            f, tau = -np.asarray(state[:3]), -np.asarray(state[3:6])
            m += float(tau @ k + np.cross(tcp - np.asarray(axis_point, float), f) @ k)
        return m

    def wrist_force(self) -> np.ndarray:
        """Force (N, world) that the handle exerts on the hand, as a wrist force sensor reads
        it: the contact forces, and the hold constraint's reaction while there is one."""
        f = self.hand_contacts()[1].sum(axis=0)
        if self.hold_constraint is not None:
            # The constraint's force acts on its parent, the handle: the hand feels the opposite.
            f = f - np.asarray(pb.getConstraintState(self.hold_constraint, physicsClientId=self.robot.client)[:3])
        return f


@dataclass
class Sample:
    """One recorded instant (RECORD_HZ): simulated time (s), robot configuration (rad / m,
    Robot.joint_names order), commanded configuration, scene joints (hinge rad, handle rad
    or m), finger normal forces on the scene (N, per finger), step name, latch state."""

    t: float
    q: np.ndarray
    q_cmd: np.ndarray
    hinge: float
    handle: float | None
    forces: dict[str, float]
    step: str
    latched: bool = False


class Referee:
    """Watches the scene at every physics step for the record and the verdict.

    scene, mech: the loaded scene and its door mechanism; sensors: the robot's sensors
    (their readings are recorded beside the scene's state); on_sample: called with every
    Sample (RECORD_HZ).
    """

    def __init__(self, robot: Robot, scene, mech, sensors: RobotSensors,
                 on_sample: Callable[[Sample], None] | None = None):
        self.robot, self.scene, self.mech, self.sensors = robot, scene, mech, sensors
        self.on_sample = on_sample
        self.max_handle = -np.inf
        self.max_door = 0.0
        self.max_force = 0.0
        # N: the largest finger force held for SUSTAIN_SAMPLES samples (their median).
        self.max_sustained_force = 0.0
        self._recent_forces: deque = deque(maxlen=SUSTAIN_SAMPLES)
        # N: the largest summed robot contact force on the fixed surroundings held for
        # SUSTAIN_SAMPLES samples. Bullet's stiff contacts keep penetrations to millimetres
        # even where an arm link grinds along the frame; the force tells it.
        self.max_static_force = 0.0
        self._recent_static: deque = deque(maxlen=SUSTAIN_SAMPLES)
        self.max_penetration = 0.0  # m, deepest robot contact with the fixed surroundings
        self.joint_extremes: dict[str, tuple[float, float]] = {}  # scene joint -> (min, max)
        self.executed_tcp: list[np.ndarray] = []  # world TCP positions at RECORD_HZ
        # Whether the latch freed while a finger pressed on the handle (None: never freed).
        self.unlatched_by_hand: bool | None = None
        self._was_latched = mech.latched
        self.passable = np.inf  # rad: door angle from which the opening counts as done
        self.t_passable: float | None = None  # s: first time the door reached it
        # rad: the door's angle when the robot last touched its moving parts (leaf or handle)
        # or held them by the hold constraint, at RECORD_HZ: where the robot left the door.
        self.door_let_go = 0.0
        labels = scene.model.link_labels
        client = scene.client
        # Links of the fixed surroundings (floor, wall, frame, distractors): penetrating them
        # is a collision; pressing into the handle or leaf is the task.
        self._static_links = {-1} | {
            j for j in range(pb.getNumJoints(scene.body, physicsClientId=client))
            if labels.get(pb.getJointInfo(scene.body, j, physicsClientId=client)[12].decode())
            in ("floor", "wall", "frame", "distractor")}
        self._tcp_link = robot.link_index[Robot.TCP_LINK]

    def _extreme(self, name: str, v: float) -> None:
        lo, hi = self.joint_extremes.get(name, (v, v))
        self.joint_extremes[name] = (min(lo, v), max(hi, v))

    def observe(self, t: float, ticks: int, step: str, q_cmd: np.ndarray, physics_hz: int) -> None:
        """After each physics step: extremes every step, a Sample at RECORD_HZ."""
        a = self.mech.door_angle
        self.max_door = max(self.max_door, a)
        if self.t_passable is None and a >= self.passable:
            self.t_passable = t
        self._extreme("hinge", a)
        h = self.mech.handle_position
        if h is not None:
            self.max_handle = max(self.max_handle, h)
            self._extreme("handle_joint", h)
        if self._was_latched and not self.mech.latched and self.unlatched_by_hand is None:
            self.unlatched_by_hand = self.sensors.touching(1)
        self._was_latched = self.mech.latched
        if ticks % (physics_hz // RECORD_HZ) == 0:
            self._sample(t, step, q_cmd)

    def _sample(self, t: float, step: str, q_cmd: np.ndarray) -> None:
        client = self.scene.client
        held = self.sensors.hold_constraint is not None
        static = 0.0
        for c in pb.getContactPoints(bodyA=self.robot.body, bodyB=self.scene.body, physicsClientId=client):
            if c[4] in self._static_links:
                self.max_penetration = max(self.max_penetration, -c[8])
                static += c[9]
            else:
                held = True
        self._recent_static.append([static])
        if len(self._recent_static) == SUSTAIN_SAMPLES:
            self.max_static_force = max(self.max_static_force, held_force(self._recent_static))
        if held:
            self.door_let_go = self.mech.door_angle
        forces = self.sensors.finger_forces_any()
        self.max_force = max(self.max_force, max(forces.values()))
        self._recent_forces.append(list(forces.values()))
        if len(self._recent_forces) == SUSTAIN_SAMPLES:
            self.max_sustained_force = max(self.max_sustained_force, held_force(self._recent_forces))
        # The simulator's forward kinematics of the measured state: the same pose as
        # Robot.tcp_pose(q), at a fraction of its cost 30 times a second.
        tcp = pb.getLinkState(self.robot.body, self._tcp_link, computeForwardKinematics=True,
                              physicsClientId=client)[4]
        self.executed_tcp.append(np.array(tcp))
        if self.on_sample is not None:
            self.on_sample(Sample(t, self.robot.configuration(), q_cmd.copy(), self.mech.door_angle,
                                  self.mech.handle_position, forces, step, self.mech.latched))
