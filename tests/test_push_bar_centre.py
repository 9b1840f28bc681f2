"""A push bar's grasp point (the bar's middle) from its two end housings and the door's edges
(recognition.corrections.push_bar_centre), on a synthetic bar whose middle is known. Camera
optical frame, metres."""
import numpy as np

from toolkit.perception.door import Door, Edge
from toolkit.recognition.corrections import push_bar_centre
from toolkit.recognition.parameters import handle_frame

DOOR_Z = 1.5  # m, the door plane's depth in front of the sensor
NORMAL = np.array([0.0, 0.0, -1.0])
UP = np.array([0.0, -1.0, 0.0])
PLANE = np.array([0.0, 0.0, -1.0, DOOR_Z])
BAR_MIDDLE = 0.03  # m right of the leaf's middle (x = 0) on the bar's own scene
LENGTH, BAR_H, HOUSING_H = 0.6, 0.03, 0.07  # m
HINGE_W, LATCH_W = 0.07, 0.18  # m, the end housings' widths (the latch one is longer)


def _front(x0, x1, h, z):
    x, y = np.meshgrid(np.arange(x0, x1, 0.004), np.arange(-h / 2, h / 2 + 1e-9, 0.004))
    return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])


def _bar(middle):
    """The front faces of a bar with its housings centred on its ends (x = middle ± L/2)."""
    z = DOOR_Z - 0.07
    return np.vstack([_front(middle - LENGTH / 2, middle + LENGTH / 2, BAR_H, z),
                      _front(middle - LENGTH / 2 - HINGE_W / 2, middle - LENGTH / 2 + HINGE_W / 2, HOUSING_H, z - 0.003),
                      _front(middle + LENGTH / 2 - LATCH_W / 2, middle + LENGTH / 2 + LATCH_W / 2, HOUSING_H, z - 0.003)])


def _door(half_width):
    def edge(x):
        return Edge(point=np.array([x, 0.0, DOOR_Z]), direction=UP, support=np.zeros((0, 3)))

    return Door(plane=PLANE, points=np.zeros((0, 3)), outline=np.zeros((0, 3)), region_mask=None, stride=1,
                left=None if half_width is None else edge(-half_width), right=None if half_width is None else edge(half_width))


def _grasp(door, points, with_points=True):
    cub = handle_frame(points, NORMAL, UP, None, "door_aligned", 90.0)
    start = cub.to_world(np.array([0.0, 0.0, cub.extents[2] / 2]))  # the cluster's middle, as templates give
    return push_bar_centre(door, cub, start, points if with_points else None), np.array([BAR_MIDDLE, 0.0, DOOR_Z - 0.07])


def test_without_edges_the_housings_give_the_bar_middle():
    gp, truth = _grasp(_door(None), _bar(BAR_MIDDLE))
    # The cluster's own middle is off by a quarter of the housings' difference in width.
    cluster, _ = _grasp(_door(None), _bar(BAR_MIDDLE), with_points=False)
    assert abs(cluster[0] - truth[0]) > 0.02
    assert abs(gp[0] - truth[0]) < 0.003


def test_edges_and_housings_that_agree_are_averaged():
    # The edges' middle 10 mm off to the left of the bar's middle: the mean of the two halves it.
    bar = _bar(0.0)
    door = _door(0.45)
    door.left.point[0] -= 0.02
    gp, _ = _grasp(door, bar)
    assert abs(gp[0] - (-0.005)) < 0.003


def test_edges_far_from_the_housings_are_not_averaged():
    bar = _bar(0.0)
    door = _door(0.45)
    door.left.point[0] -= 0.1  # the edges' middle 50 mm off: within the cluster gate, not the housings'
    gp, _ = _grasp(door, bar)
    assert abs(gp[0]) < 0.003
