"""The hinge side from the door's edges only from edges that can bound the handle's leaf: a
line found along the leaf's top or bottom (more than 45 deg off the door's up) or one farther
from the handle than any leaf is wide (door.leaf_max_width) gives no side, reported with a
reason, instead of a side by chance. Camera optical frame, metres; a fronto-parallel door 2 m
away, the handle at x = 0.3."""
from types import SimpleNamespace

import numpy as np
import pytest

from toolkit.perception.config import HandleStageConfig
from toolkit.perception.door import Door, Edge
from toolkit.priors import prior
from toolkit.recognition import hinge_side as hs
from toolkit.recognition.records import Observation
from toolkit.recognition.stages.hinge import HingeStage

Z = 2.0
UP = np.array([0.0, -1.0, 0.0])
CENTRE = np.array([0.3, 0.0, Z])


def _edge(x: float, direction=UP, clipped=False) -> Edge:
    d = np.asarray(direction, float)
    return Edge(np.array([x, 0.0, Z]), d / np.linalg.norm(d), np.zeros((5, 3)), clipped)


def _hinge(left: Edge | None, right: Edge | None):
    plane = np.array([0.0, 0.0, -1.0, Z])
    pts = np.array([[-0.5, -1.0, Z], [0.5, -1.0, Z], [0.5, 1.0, Z], [-0.5, 1.0, Z]])
    door = Door(plane, pts, pts, None, 1, left, right)
    handle = SimpleNamespace(points=CENTRE + np.array([[0.0, -0.01, 0.0], [0.0, 0.01, 0.0]]),
                             heights=np.array([0.05, 0.05]))
    obs = Observation(door, handle, SimpleNamespace(center=CENTRE), np.zeros(308), np.zeros(1), UP)
    return HingeStage(HandleStageConfig()).run(obs, "knob")


def test_an_upright_latch_edge_gives_the_other_side():
    h = _hinge(_edge(-0.5, clipped=True), _edge(0.4))
    assert h.side == "left" and h.reason is None


@pytest.mark.parametrize("right", [
    _edge(0.4, (1.0, -0.1, 0.0)),  # along the leaf's top, 84 deg off up
    _edge(0.3 + prior("door.leaf_max_width") + 0.2),  # upright, beyond any leaf's width
])
def test_an_edge_that_bounds_no_leaf_of_the_handle_gives_no_side(right):
    h = _hinge(_edge(-0.5, clipped=True), right)
    assert h.side is None and h.edge is None
    assert h.reason == hs.NO_LEAF_EDGE
