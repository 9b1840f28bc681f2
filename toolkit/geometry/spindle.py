"""The sign of a lever's or knob's spindle axis, shared by the recognition result, the ground
truth's convention and the planner (pure geometry on arrays, one frame throughout).

A lever points from its spindle toward the hinge, so pressing it down is counter-clockwise as
the robot facing the door sees it on a left-hinged door and clockwise on a right-hinged one:
with the door normal n toward the robot, the axis about which a positive (right-hand) turn
unlatches is +n for a left hinge and -n for a right one. A knob turns the same way (its top
toward the hinge), the spindle joint's sign in the generated doors.
"""
from __future__ import annotations

import numpy as np

from .vectors import unit as _unit

HINGE_SIDES = ("left", "right")


def handle_turn_axis(door_normal, hinge_side: str) -> np.ndarray:
    """Unit spindle direction (3,) along which a positive turn unlatches a lever or knob:
    +door_normal (toward the robot) for a left hinge, -door_normal for a right one."""
    n = _unit(door_normal)
    if hinge_side not in HINGE_SIDES:
        raise ValueError(f"hinge_side must be 'left' or 'right', got {hinge_side!r}")
    return n if hinge_side == "left" else -n
