"""URDF of the door-opening robot: holonomic base, KUKA LBR iiwa 14 R820, SDH-like hand, Kinect.

Frames (all right-handed, metres, radians):

* ``world``: the scene's world frame (z up). The base joints ``base_x``, ``base_y`` (prismatic
  along world x, y) and ``base_yaw`` (about world z) place ``base_link``.
* ``base_link``: on the floor under the base centre; x forward (heading), y left, z up.
  A robot facing world +y has ``base_yaw = +pi/2``.
* ``iiwa_link_0`` .. ``iiwa_link_7``: the arm's links as in pybullet_data's model; the
  mounting flange is ``FLANGE_OFFSET`` along z of ``iiwa_link_7``.
* ``sdh_palm``: palm frame, z along the approach direction (out of the flange); the thumb sits
  at -x, fingers 1 and 2 at +-60 deg around the palm axis from +x.
* ``tcp``: tool centre point on the palm axis between the fingertips; z approach, x from the
  thumb toward the two opposing fingers.
* ``kinect_link``: sensor body, x forward (pitched down by ``KINECT_PITCH``), y left, z up.
* ``kinect_optical``: camera optical frame, x right, y down, z forward.

Joint limits, velocities and efforts come from the hardware data sheets; see datasheets.md.
"""
from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pybullet_data

from toolkit.io.atomic import write_atomic

DEG = math.pi / 180.0

# --- KUKA LBR iiwa 14 R820 (KUKA LBR iiwa brochure / specification, axis data) -------------
ARM_JOINTS = tuple(f"iiwa_joint_{i}" for i in range(1, 8))
ARM_RANGE_DEG = (170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 175.0)  # symmetric +- range
ARM_SPEED_DEG_S = (85.0, 85.0, 100.0, 75.0, 130.0, 135.0, 135.0)
ARM_TORQUE_NM = (320.0, 320.0, 176.0, 176.0, 110.0, 40.0, 40.0)
# Joint 7 to the mounting flange; 0.081 m (A6 to A7 origin in the model) + 0.045 m gives the
# 0.126 m A6-to-flange distance of the R820.
FLANGE_OFFSET = 0.045

# --- Holonomic base (generic omnidirectional platform; assumed figures) -------------------
BASE_JOINTS = ("base_x", "base_y", "base_yaw")
BASE_SIZE = (0.6, 0.6, 0.4)
BASE_CLEARANCE = 0.05  # floor to the bottom of the body (wheels)
BASE_TRAVEL = 20.0  # +- m of the prismatic joints: any scene fits
BASE_SPEED = (1.0, 1.0, 1.0)  # m/s, m/s, rad/s
BASE_EFFORT = (500.0, 500.0, 200.0)  # N, N, N*m
BASE_MASS = 80.0

# Arm mounting: on a pedestal at the front of the base, so the shoulder (A2) is at
# ARM_MOUNT[2] + 0.36 m ~ handle height.
ARM_MOUNT = (0.18, -0.08, 0.80)

# --- Kinect v1 on a mast at the rear of the base -------------------------------------------
KINECT_POSITION = (0.05, 0.22, 1.30)  # optical centre in base_link
KINECT_PITCH = 15.0 * DEG  # down from horizontal
KINECT_BOX = (0.07, 0.28, 0.06)  # depth, width, height of the sensor body
MAST_RADIUS = 0.025

# The links whose origins, joined in order, run along the arm's axis from the elbow to the
# palm: what sweeps past the door frame when the arm reaches into a doorway.
ARM_AXIS_LINKS = ("iiwa_link_3", "iiwa_link_4", "iiwa_link_5", "iiwa_link_6", "iiwa_link_7", "sdh_palm")

# --- Three-finger hand in the manner of the Schunk SDH ------------------------------------
PALM_RADIUS = 0.045
PALM_LENGTH = 0.085  # flange to the finger base joints
FINGER_CIRCLE = 0.038  # radius of the circle of finger bases around the palm axis
KNUCKLE_LENGTH = 0.0165  # finger base joint to proximal joint
PROXIMAL_LENGTH = 0.0865
DISTAL_LENGTH = 0.068
PHALANX_WIDTH = 0.020  # across the flexion axis
PHALANX_THICKNESS = 0.018  # along the closing direction
PAD_THICKNESS = 0.004
PAD_LENGTH_FRACTION = 0.8  # of the distal phalanx, centred on it
PAD_FRICTION = 0.9  # rubber pad on a metal handle: lateral (Coulomb) friction, see datasheets.md
FINGER_BASE_RANGE = (0.0, 90.0 * DEG)  # finger 1/2 rotation about the palm axis
FINGER_FLEX_RANGE = (-90.0 * DEG, 90.0 * DEG)  # proximal and distal joints
FINGER_SPEED = 210.0 * DEG
FINGER_BASE_TORQUE = 2.1  # N*m (assumed, see datasheets.md)
PROXIMAL_TORQUE = 2.1
DISTAL_TORQUE = 1.4
FINGERS = ("finger_1", "finger_2", "thumb")
# Angle of each finger base on the palm circle, from palm +x about palm +z.
FINGER_SITE_ANGLE = {"finger_1": 60.0 * DEG, "finger_2": -60.0 * DEG, "thumb": 180.0 * DEG}
# TCP on the palm axis, at the middle of the distal phalanges of straight fingers.
TCP_OFFSET = PALM_LENGTH + KNUCKLE_LENGTH + PROXIMAL_LENGTH + 0.5 * DISTAL_LENGTH

ROBOT_URDF = "doorkit_robot.urdf"
MODEL_VERSION = "1"


def finger_joint_names(finger: str) -> tuple[str, ...]:
    """The movable joints of one finger, base joint first where there is one."""
    names = (f"sdh_{finger}_proximal", f"sdh_{finger}_distal")
    return names if finger == "thumb" else (f"sdh_{finger}_base",) + names


GRIPPER_JOINTS = ("sdh_finger_1_base", "sdh_finger_2_base") + tuple(
    n for f in FINGERS for n in finger_joint_names(f) if not n.endswith("_base"))


@dataclass(frozen=True)
class JointSpec:
    """A movable joint: limits (rad or m), velocity (rad/s or m/s), effort (N*m or N)."""

    name: str
    lower: float
    upper: float
    velocity: float
    effort: float
    continuous: bool = False


def joint_specs() -> dict[str, JointSpec]:
    """Every movable joint of the robot with its data-sheet limits, in URDF order of kind."""
    out: dict[str, JointSpec] = {}
    for name, v, f in zip(BASE_JOINTS[:2], BASE_SPEED[:2], BASE_EFFORT[:2]):
        out[name] = JointSpec(name, -BASE_TRAVEL, BASE_TRAVEL, v, f)
    out["base_yaw"] = JointSpec("base_yaw", -math.pi, math.pi, BASE_SPEED[2], BASE_EFFORT[2], continuous=True)
    for name, r, v, t in zip(ARM_JOINTS, ARM_RANGE_DEG, ARM_SPEED_DEG_S, ARM_TORQUE_NM):
        out[name] = JointSpec(name, -r * DEG, r * DEG, v * DEG, t)
    for name in GRIPPER_JOINTS:
        if name.endswith("_base"):
            out[name] = JointSpec(name, *FINGER_BASE_RANGE, FINGER_SPEED, FINGER_BASE_TORQUE)
        else:
            torque = PROXIMAL_TORQUE if name.endswith("_proximal") else DISTAL_TORQUE
            out[name] = JointSpec(name, *FINGER_FLEX_RANGE, FINGER_SPEED, torque)
    return out


# --- URDF text helpers -------------------------------------------------------------------

def _f(v) -> str:
    return " ".join(f"{float(x):.9g}" for x in v)


def _inertial(mass: float, size=(0.05, 0.05, 0.05), xyz=(0, 0, 0)) -> str:
    # Solid-box inertia; good enough for a kinematically driven simulation.
    a, b, c = size
    ixx, iyy, izz = (mass / 12.0 * (b * b + c * c), mass / 12.0 * (a * a + c * c), mass / 12.0 * (a * a + b * b))
    return (f'<inertial><origin xyz="{_f(xyz)}" rpy="0 0 0"/><mass value="{mass:.9g}"/>'
            f'<inertia ixx="{ixx:.9g}" ixy="0" ixz="0" iyy="{iyy:.9g}" iyz="0" izz="{izz:.9g}"/></inertial>')


def _shape(geometry: str, xyz=(0, 0, 0), rpy=(0, 0, 0), material: str | None = None, collide: bool = True) -> str:
    origin = f'<origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/>'
    mat = f'<material name="{material}"/>' if material else ""
    out = f"<visual>{origin}<geometry>{geometry}</geometry>{mat}</visual>"
    if collide:
        out += f"<collision>{origin}<geometry>{geometry}</geometry></collision>"
    return out


def _box(size) -> str:
    return f'<box size="{_f(size)}"/>'


def _cyl(radius: float, length: float) -> str:
    return f'<cylinder radius="{radius:.9g}" length="{length:.9g}"/>'


def _link(name: str, body: str = "", friction: float | None = None) -> str:
    contact = f'<contact><lateral_friction value="{friction:.9g}"/></contact>' if friction is not None else ""
    return f'<link name="{name}">{contact}{body}</link>'


def _fixed(name: str, parent: str, child: str, xyz=(0, 0, 0), rpy=(0, 0, 0)) -> str:
    return (f'<joint name="{name}" type="fixed"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/></joint>')


def _movable(spec: JointSpec, kind: str, parent: str, child: str, axis, xyz=(0, 0, 0), rpy=(0, 0, 0),
             damping: float = 0.0) -> str:
    if spec.continuous:
        kind = "continuous"
        limit = f'<limit effort="{spec.effort:.9g}" velocity="{spec.velocity:.9g}"/>'
    else:
        limit = (f'<limit lower="{spec.lower:.9g}" upper="{spec.upper:.9g}" effort="{spec.effort:.9g}" '
                 f'velocity="{spec.velocity:.9g}"/>')
    return (f'<joint name="{spec.name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{_f(xyz)}" rpy="{_f(rpy)}"/><axis xyz="{_f(axis)}"/>{limit}'
            f'<dynamics damping="{damping:.9g}"/></joint>')


# Massless frames get a negligible inertia; pybullet would otherwise assume 1 kg.
_FRAME_INERTIAL = _inertial(1e-4, (0.01, 0.01, 0.01))

_MATERIALS = {"dark": "0.15 0.15 0.17 1", "grey": "0.55 0.55 0.58 1", "orange": "1.0 0.42 0.04 1",
              "pad": "0.05 0.05 0.05 1", "kinect": "0.08 0.08 0.08 1"}


# --- Parts -------------------------------------------------------------------------------

def _base(specs: dict[str, JointSpec]) -> list[str]:
    tiny = _inertial(0.5, (0.1, 0.1, 0.1))
    z_body = BASE_CLEARANCE + BASE_SIZE[2] / 2
    top = BASE_CLEARANCE + BASE_SIZE[2]
    pedestal_h = ARM_MOUNT[2] - top
    mast_h = KINECT_POSITION[2] - top - KINECT_BOX[2] / 2
    body = (_inertial(BASE_MASS, BASE_SIZE, (0, 0, z_body))
            + _shape(_box(BASE_SIZE), (0, 0, z_body), material="dark")
            + _shape(_cyl(0.09, pedestal_h), (ARM_MOUNT[0], ARM_MOUNT[1], top + pedestal_h / 2), material="grey")
            + _shape(_cyl(MAST_RADIUS, mast_h), (KINECT_POSITION[0], KINECT_POSITION[1], top + mast_h / 2),
                     material="grey"))
    return [
        _link("world"),
        _link("base_x_link", tiny),
        _link("base_y_link", tiny),
        _link("base_link", body),
        _movable(specs["base_x"], "prismatic", "world", "base_x_link", (1, 0, 0)),
        _movable(specs["base_y"], "prismatic", "base_x_link", "base_y_link", (0, 1, 0)),
        _movable(specs["base_yaw"], "revolute", "base_y_link", "base_link", (0, 0, 1)),
    ]


def _kinect() -> list[str]:
    # The body lies behind the optical centre so that it stays out of the camera's own view.
    body = _inertial(0.5, KINECT_BOX, (-KINECT_BOX[0] / 2, 0, 0)) + _shape(
        _box(KINECT_BOX), (-KINECT_BOX[0] / 2, 0, 0), material="kinect")
    return [
        _link("kinect_link", body),
        _link("kinect_optical", _FRAME_INERTIAL),
        _fixed("kinect_mount", "base_link", "kinect_link", KINECT_POSITION, (0, KINECT_PITCH, 0)),
        # ROS optical convention: z_opt = x_body, x_opt = -y_body, y_opt = -z_body.
        _fixed("kinect_optical_joint", "kinect_link", "kinect_optical", (0, 0, 0), (-math.pi / 2, 0, -math.pi / 2)),
    ]


def _arm(specs: dict[str, JointSpec]) -> list[str]:
    """The iiwa's links and joints from pybullet_data, renamed, with data-sheet limits."""
    src = Path(pybullet_data.getDataPath()) / "kuka_iiwa" / "model.urdf"
    root = ET.parse(src).getroot()
    mesh_dir = src.parent
    out: list[str] = []
    for el in root:
        if el.tag not in ("link", "joint"):
            continue
        el = _renamed(el)
        for mesh in el.iter("mesh"):
            mesh.set("filename", str((mesh_dir / mesh.get("filename")).resolve()))
        for mat in el.iter("material"):
            # Inline the colours: the source's named materials are defined at its top level.
            name = mat.get("name")
            mat.attrib = {"name": f"iiwa_{name}"}
        if el.tag == "link" and el.get("name") == "iiwa_link_0":
            # The source gives link 0 no mass (it expects a fixed base); on a mobile base every
            # link needs one.
            el.find("inertial/mass").set("value", "5.0")
        if el.tag == "joint":
            s = specs[el.get("name")]
            lim = el.find("limit")
            lim.attrib = {"lower": f"{s.lower:.9g}", "upper": f"{s.upper:.9g}", "effort": f"{s.effort:.9g}",
                          "velocity": f"{s.velocity:.9g}"}
        out.append(ET.tostring(el, encoding="unicode"))
    out.append(_fixed("iiwa_mount", "base_link", "iiwa_link_0", ARM_MOUNT))
    return out


def _renamed(el: ET.Element) -> ET.Element:
    def rn(name: str) -> str:
        return name.replace("lbr_iiwa_", "iiwa_")

    el.set("name", rn(el.get("name")))
    for tag in ("parent", "child"):
        sub = el.find(tag)
        if sub is not None:
            sub.set("link", rn(sub.get("link")))
    return el


def _hand(specs: dict[str, JointSpec]) -> list[str]:
    palm_body = (_inertial(0.6, (2 * PALM_RADIUS, 2 * PALM_RADIUS, PALM_LENGTH), (0, 0, PALM_LENGTH / 2))
                 + _shape(_cyl(PALM_RADIUS, PALM_LENGTH), (0, 0, PALM_LENGTH / 2), material="grey"))
    out = [
        _link("sdh_palm", palm_body),
        _link("tcp", _FRAME_INERTIAL),
        # Turned half a turn so that with the arm in a vertical plane and A7 at 0 the thumb is
        # below the fingers: a lever handle's grasp sits mid-range of A7.
        _fixed("sdh_mount", "iiwa_link_7", "sdh_palm", (0, 0, FLANGE_OFFSET), (0, 0, math.pi)),
        _fixed("tcp_joint", "sdh_palm", "tcp", (0, 0, TCP_OFFSET)),
    ]
    for finger in FINGERS:
        out += _finger(finger, specs)
    return out


def _phalanx(length: float) -> str:
    size = (PHALANX_THICKNESS, PHALANX_WIDTH, length)
    return _inertial(0.05, size, (0, 0, length / 2)) + _shape(_box(size), (0, 0, length / 2), material="grey")


def _finger(finger: str, specs: dict[str, JointSpec]) -> list[str]:
    """One finger: [base joint,] proximal and distal phalanges and a fingertip pad.

    Finger frames: x is the closing direction (toward the object), y the flexion axis, z along
    the phalanx; positive flexion turns the phalanx toward +x (closing).
    """
    a = FINGER_SITE_ANGLE[finger]
    site = (FINGER_CIRCLE * math.cos(a), FINGER_CIRCLE * math.sin(a), PALM_LENGTH)
    p = f"sdh_{finger}"
    knuckle = (_inertial(0.05, (0.03, 0.03, KNUCKLE_LENGTH), (0, 0, KNUCKLE_LENGTH / 2))
               + _shape(_cyl(0.016, KNUCKLE_LENGTH), (0, 0, KNUCKLE_LENGTH / 2), material="grey"))
    pad_size = (PAD_THICKNESS, PHALANX_WIDTH * 0.9, DISTAL_LENGTH * PAD_LENGTH_FRACTION)
    pad = _inertial(0.005, pad_size, (0, 0, 0)) + _shape(_box(pad_size), material="pad")
    out = [_link(f"{p}_knuckle", knuckle), _link(f"{p}_proximal_link", _phalanx(PROXIMAL_LENGTH)),
           _link(f"{p}_distal_link", _phalanx(DISTAL_LENGTH)), _link(f"{p}_pad", pad, friction=PAD_FRICTION)]
    if finger == "thumb":
        # The thumb closes toward palm +x from its site at 180 deg.
        out.append(_fixed(f"{p}_site", "sdh_palm", f"{p}_knuckle", site, (0, 0, 0)))
    else:
        # At base angle 0 both fingers close toward palm -x, side by side opposite the thumb
        # (isosceles / parallel grasp); at 60 deg they point at the palm axis (equilateral).
        # Finger 2 turns the other way, so both base joints take the same (coupled) angle.
        axis = (0, 0, 1) if finger == "finger_1" else (0, 0, -1)
        out.append(_movable(specs[f"{p}_base"], "revolute", "sdh_palm", f"{p}_knuckle", axis, site,
                            (0, 0, math.pi), damping=0.05))
    out.append(_movable(specs[f"{p}_proximal"], "revolute", f"{p}_knuckle", f"{p}_proximal_link", (0, 1, 0),
                        (0, 0, KNUCKLE_LENGTH), damping=0.05))
    out.append(_movable(specs[f"{p}_distal"], "revolute", f"{p}_proximal_link", f"{p}_distal_link", (0, 1, 0),
                        (0, 0, PROXIMAL_LENGTH), damping=0.05))
    out.append(_fixed(f"{p}_pad_joint", f"{p}_distal_link", f"{p}_pad",
                      (PHALANX_THICKNESS / 2 + PAD_THICKNESS / 2, 0, DISTAL_LENGTH / 2)))
    return out


def robot_urdf_text() -> str:
    """The robot's URDF as a string (mesh paths absolute, into pybullet_data)."""
    specs = joint_specs()
    materials = "".join(f'<material name="{k}"><color rgba="{v}"/></material>' for k, v in _MATERIALS.items())
    materials += ('<material name="iiwa_Grey"><color rgba="0.2 0.2 0.2 1.0"/></material>'
                  '<material name="iiwa_Orange"><color rgba="1.0 0.423529411765 0.0392156862745 1.0"/></material>'
                  '<material name="iiwa_Blue"><color rgba="0.5 0.7 1.0 1.0"/></material>')
    parts = _base(specs) + _kinect() + _arm(specs) + _hand(specs)
    body = "\n  ".join(parts)
    return f'<?xml version="1.0"?>\n<robot name="doorkit_robot">\n  {materials}\n  {body}\n</robot>\n'


def build_robot_urdf(folder: str | os.PathLike) -> Path:
    """Write the robot's URDF into `folder` (created if needed) and return its path.

    Meshes stay in pybullet_data and are referenced by absolute path. The file is replaced
    atomically and only when its content changes, so concurrent builders do not collide.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / ROBOT_URDF
    text = robot_urdf_text()
    if path.exists() and path.read_text() == text:
        return path
    write_atomic(path, text)
    return path
