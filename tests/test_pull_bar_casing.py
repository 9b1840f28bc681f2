"""An upright pull bar standing proud of the leaf over more than half of the leaf's rows in view
shows in the leaf's column profile as a strip standing proud of both its sides, as a casing
does; a casing runs the leaf's full height, a bar ends within it (pull_handle.max_length), so the
bar is no casing strip, and a bar beyond a leaf edge found askew and short of the casing (a few
rows' run ends) is measured against the casing at its own height. Camera optical frame, metres;
a fronto-parallel leaf 2 m away."""
import numpy as np
import pytest

from toolkit.cloud import PointCloud
from toolkit.perception.door import Door, DoorDetector, Edge
from toolkit.perception.door_edges import proud_stretch
from toolkit.priors import prior

H, W, F, Z = 480, 640, 580.0, 2.0
LEAF = (-0.45, 0.45)  # the leaf's edges (x); it runs past the image's top and bottom
CASINGS = ((-0.52, -0.453), (0.453, 0.52))  # 2 cm proud of the leaf, beyond a 3 mm gap
BAR = (0.36, 0.39, -0.5, 0.35, 0.06)  # x from, x to, y from, y to, stands proud (a 0.85 m bar)


def _scene(seed: int) -> PointCloud:
    """The leaf, its casings and the wall 2 cm behind it, the bar on the leaf; depth noise of
    3 mm, colour by surface (the leaf's colour on the bar too)."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:H, 0:W]
    xn, yn = (cols - W / 2) / F, (rows - H / 2) / F
    x, y = xn * Z, yn * Z
    leaf = (x >= LEAF[0]) & (x <= LEAF[1])
    casing = np.zeros_like(leaf)
    for lo, hi in CASINGS:
        casing |= (x >= lo) & (x <= hi)
    bar = (x >= BAR[0]) & (x <= BAR[1]) & (y >= BAR[2]) & (y <= BAR[3])
    depth = np.where(leaf, Z, np.where(casing, Z - 0.02, Z + 0.02)) - np.where(bar, BAR[4], 0.0)
    depth = depth + rng.normal(0.0, 0.003, depth.shape)
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    col = np.where(leaf[..., None], [200, 180, 150], [90, 90, 90]).reshape(-1, 3).astype(np.uint8)
    return PointCloud(pts, col, pixels=np.arange(H * W), image_shape=(H, W))


def _strip_x(door: Door) -> list[tuple[float, float]]:
    # Each strip's two sides' x at the image's middle row, where y = 0.
    at = np.array([0.0, 0.0, Z])
    return [tuple(sorted(float(e.point_at_height_of(at)[0]) for e in strip)) for strip in door.casings]


def test_the_bar_spans_most_rows_and_is_shorter_than_any_pull_handle():
    # The scene is the case the test is about: the bar covers over half of the rows in view.
    assert (BAR[3] - BAR[2]) / (H / F * Z) > 0.5
    assert BAR[3] - BAR[2] < prior("pull_handle.max_length")


@pytest.mark.parametrize("seed", [0, 1])
def test_a_pull_bar_is_no_casing_strip(seed):
    door = DoorDetector().detect(_scene(seed))
    strips = _strip_x(door)
    # Every strip found lies on a casing, within 1.5 cm (a few pixels' blur at 2 m), and both
    # casings are found: none lies over the bar.
    def on(strip, casing):
        return casing[0] - 0.015 < strip[0] and strip[1] < casing[1] + 0.015
    assert all(any(on(s, c) for c in CASINGS) for s in strips), strips
    assert all(any(on(s, c) for s in strips) for c in CASINGS), strips


def test_proud_stretch_is_the_bar_s_rows_through_noise():
    rng = np.random.default_rng(0)
    step = rng.normal(0.0, 0.004, 200)
    step[60:150] += 0.05
    step[100:104] = np.nan  # rows without data inside the bar
    i, j = proud_stretch(step, 0.005)
    assert abs(i - 60) <= 2 and abs(j - 149) <= 2
    assert proud_stretch(np.full(50, -0.01), 0.005) is None


def _edge(x: float, direction=(0.0, -1.0, 0.0)) -> Edge:
    d = np.asarray(direction, float)
    return Edge(np.array([x, 0.0, Z]), d / np.linalg.norm(d), np.zeros((0, 3)))


def test_a_long_piece_beyond_an_askew_edge_is_measured_against_the_casing_at_its_height():
    # The right edge found 0.25 m short of the casing and 8 degrees askew: along a 1 m bar 4 cm
    # inside the casing the edge's offsets wander by 14 cm, past the casing's side at the
    # bar's ends; against the casing at each point's height the bar stays 4 cm inside.
    outline = np.array([[LEAF[0], -1, Z], [LEAF[1], -1, Z], [LEAF[1], 1, Z], [LEAF[0], 1, Z]], float)
    tilt = np.tan(np.radians(8.0))
    strips = tuple((_edge(lo), _edge(hi)) for lo, hi in CASINGS)
    door = Door(np.array([0.0, 0.0, -1.0, Z]), np.zeros((1, 3)), outline, None, 1, _edge(LEAF[0]),
                _edge(0.20, (tilt, -1.0, 0.0)), strips)
    bar = np.array([[0.41, y, Z] for y in np.linspace(-0.5, 0.5, 41)])
    assert door.within_casings(bar, 0.01)
    assert not door.within_casings(bar + [0.06, 0.0, 0.0], 0.01)  # on the casing strip
