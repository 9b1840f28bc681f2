"""The door's up (stages.features.door_up) from its edges and casings, against the true up of a
synthetic leaf seen with the camera rolled and the leaf turned (camera optical frame)."""
from __future__ import annotations

import numpy as np

from toolkit.perception.door import Door, Edge
from toolkit.recognition.stages.features import door_up

NORMAL = np.array([0.3, 0.1, -0.95]) / np.linalg.norm([0.3, 0.1, -0.95])
# The true up: the camera rolled about 8 deg, made parallel to the leaf.
_u = np.array([0.14, -1.0, 0.0]) - (np.array([0.14, -1.0, 0.0]) @ NORMAL) * NORMAL
UP = _u / np.linalg.norm(_u)
ACROSS = np.cross(UP, NORMAL)
TOLERANCE_DEG = 4.0  # the lines below are drawn at most 3 deg off their true direction


def _turned(deg: float, base=UP) -> np.ndarray:
    """base turned by deg in the leaf's plane (toward ACROSS), pointing to the image's up."""
    t = np.radians(deg)
    v = np.cos(t) * base + np.sin(t) * np.cross(base, NORMAL)
    return v if v[1] <= 0 else -v


def _edge(direction, clipped: bool) -> Edge:
    return Edge(np.zeros(3), direction / np.linalg.norm(direction), np.zeros((10, 3)), clipped)


def _door(left, right, casings=()) -> Door:
    plane = np.append(NORMAL, 2.0)
    pts = np.zeros((4, 3))
    return Door(plane, pts, pts, None, 1, left, right, tuple(casings))


def _angle_deg(a, b) -> float:
    return float(np.degrees(np.arccos(min(1.0, abs(float(a @ b))))))


def test_parallel_edges_give_their_mean():
    up = door_up(_door(_edge(_turned(3.0), False), _edge(_turned(-2.0), False)))
    assert _angle_deg(up, UP) < TOLERANCE_DEG


def test_an_edge_across_the_leaf_is_outvoted_by_the_casings():
    # The leaf's upright edge clipped by the view, a run along the leaf's top found as the other
    # edge (unclipped): the casings' sides run along the upright one.
    casings = [(_edge(_turned(2.0), False), _edge(_turned(2.5), False)),
               (_edge(_turned(-1.0), False), _edge(_turned(-1.5), False))]
    for wrong in (88.0, 60.0):
        door = _door(_edge(_turned(3.0), True), _edge(_turned(wrong), False), casings)
        assert _angle_deg(door_up(door), UP) < TOLERANCE_DEG
        mirrored = _door(_edge(_turned(wrong), False), _edge(_turned(3.0), True), casings)
        assert _angle_deg(door_up(mirrored), UP) < TOLERANCE_DEG


def test_without_casings_the_edge_nearer_the_image_up_is_kept():
    door = _door(_edge(_turned(-3.0), False), _edge(_turned(85.0), False))
    assert _angle_deg(door_up(door), UP) < TOLERANCE_DEG


def test_no_edge_gives_the_image_up_on_the_leaf():
    up = door_up(_door(None, None))
    assert abs(float(up @ NORMAL)) < 1e-9
    assert _angle_deg(up, UP) < 10.0  # the camera's 8 deg roll is not seen without edges
