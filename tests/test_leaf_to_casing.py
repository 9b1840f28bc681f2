"""A leaf edge drawn short of its casing (the leaf's row runs stopped by a knob near the latch
edge, or by the depth noise) bounds nothing: the handle stage measures a candidate against the
casing beyond it, so a knob between that edge and its casing is the handle, not a crumb of
noise well inside the edges. Camera optical frame, metres; a fronto-parallel leaf 2 m away."""
import numpy as np
import pytest

from toolkit.cloud import PointCloud
from toolkit.perception.door import Door, Edge
from toolkit.perception.handle import HandleExtractor

H, W, F, Z = 480, 640, 580.0, 2.0
UP = np.array([0.0, -1.0, 0.0])
LEAF = (-0.45, 0.45)  # the leaf's true edges (x)
CASINGS = ((-0.52, -0.453), (0.453, 0.52))  # casing strips beyond a 3 mm gap, 2 cm proud
KNOB = (0.37, 0.0, 0.03)  # centre x, y and radius: 8 cm from the latch edge, 6 cm proud
CRUMB = (-0.1, -0.3, 0.01)  # centre x, y and half side of a 4 cm bump (a crumb of noise)
SHORT_EDGE = 0.34  # the right edge as found: where the knob cuts the leaf's row runs


def _edge(x: float) -> Edge:
    return Edge(np.array([x, 0.0, Z]), UP.copy(), np.zeros((0, 3)))


def _scene():
    """(cloud, knob pixel mask, crumb pixel mask): the leaf, its casings and the wall 2 cm
    behind it, with the knob and the crumb standing proud of the leaf."""
    rows, cols = np.mgrid[0:H, 0:W]
    xn, yn = (cols - W / 2) / F, (rows - H / 2) / F
    x, y = xn * Z, yn * Z
    knob = np.hypot(x - KNOB[0], y - KNOB[1]) <= KNOB[2]
    crumb = (np.abs(x - CRUMB[0]) <= CRUMB[2]) & (np.abs(y - CRUMB[1]) <= CRUMB[2])
    casing = np.zeros_like(knob)
    for lo, hi in CASINGS:
        casing |= (x >= lo) & (x <= hi)
    leaf = (x >= LEAF[0]) & (x <= LEAF[1])
    depth = np.where(leaf, Z, np.where(casing, Z - 0.02, Z + 0.02))
    depth = depth - np.where(knob, 0.06, 0.0) - np.where(crumb, 0.04, 0.0)
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    col = np.where(leaf[..., None], [200, 180, 150], [90, 90, 90]).reshape(-1, 3).astype(np.uint8)
    return PointCloud(pts, col, pixels=np.arange(H * W), image_shape=(H, W)), knob, crumb


def _door(right_x: float, casings=True) -> Door:
    outline = np.array([[LEAF[0], -1, Z], [LEAF[1], -1, Z], [LEAF[1], 1, Z], [LEAF[0], 1, Z]], float)
    strips = tuple((_edge(lo), _edge(hi)) for lo, hi in CASINGS) if casings else ()
    return Door(np.array([0.0, 0.0, -1.0, Z]), np.zeros((1, 3)), outline, None, 1, _edge(LEAF[0]),
                _edge(right_x), strips)


def test_knob_beyond_an_edge_short_of_its_casing_is_the_handle():
    cloud, knob, crumb = _scene()
    found = HandleExtractor(min_cluster_size=20).extract(cloud, _door(SHORT_EDGE), cloud.organized_images())
    assert knob.reshape(-1)[found.pixels].mean() > 0.9
    assert knob.reshape(-1)[found.pixels].sum() > 0.8 * knob.sum()


def test_without_casings_the_edge_still_bounds_the_leaf():
    # Nothing says the leaf runs on past the edge: the candidate inside it is kept, as before.
    cloud, knob, crumb = _scene()
    found = HandleExtractor(min_cluster_size=20).extract(cloud, _door(SHORT_EDGE, casings=False),
                                                        cloud.organized_images())
    assert crumb.reshape(-1)[found.pixels].mean() > 0.9


@pytest.mark.parametrize("x, inside", [
    (0.0, True),                     # mid-leaf
    (0.37, True),                    # between the short edge and the casing
    (0.447, False),                  # within the 1 cm margin of the casing's inner side
    (0.48, False),                   # on the casing strip
    (0.60, False),                   # the wall beyond the casing
    (-0.445, False),                 # within the margin of the left edge, found at the leaf's own boundary
])
def test_within_casings(x, inside):
    door = _door(SHORT_EDGE)
    assert door.within_casings(np.array([[x, 0.1, Z]]), 0.01) is inside


def test_a_piece_reaching_onto_the_casing_is_the_casing_s():
    # Its centre lies between the short edge and the casing, its end on the strip.
    door = _door(SHORT_EDGE)
    piece = np.array([[x, 0.1, Z] for x in np.linspace(0.43, 0.47, 9)])
    assert not door.within_casings(piece, 0.01)
    assert door.within_casings(piece - [0.06, 0.0, 0.0], 0.01)


def test_within_casings_ignores_a_strip_the_edge_lies_on():
    # An edge found on a casing strip: what lies beyond it is the casing or the wall.
    door = _door(0.47)
    assert door.within_casings(np.array([[0.40, 0.1, Z]]), 0.01)
    assert not door.within_casings(np.array([[0.49, 0.1, Z]]), 0.01)
    assert not door.within_casings(np.array([[0.60, 0.1, Z]]), 0.01)
