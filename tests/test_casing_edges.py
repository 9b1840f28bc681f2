"""A leaf the colour of its wall, recessed in it by less than the depth noise (an active-stereo
camera's σ of ~1.4 cm at 1.8 m): leaf and wall merge into one colour region whose row runs reach
the wall's far ends, and only the casing round the leaf, standing proud of both, shows where the
leaf ends. Synthetic organised scans with known edges; the noise is half white, half smooth
over about 9 pixels (a stereo matcher's window)."""
import numpy as np
import pytest
from scipy import ndimage

from toolkit.cloud import PointCloud
from toolkit.perception.door_edges import casing_ridges
from toolkit.perception.lines import point_line_distances
from toolkit.recognition.pipeline import DoorPipeline, PipelineConfig

H, W, F, Z = 240, 424, 213.0, 1.8
LEAF_HALF = 0.42  # m, half the leaf's width
# m: the leaf's centre off the image's toward its hinge, so that the merged region's ends (the
# image's sides) stand nearer the handle on the hinge side than on the latch side.
SHIFT = 0.6
CASING, CASING_PROUD, RECESS = 0.07, 0.012, 0.005  # casing width, its step off the wall, the leaf behind the wall
KNOB_R, KNOB_PROUD, BACKSET = 0.03, 0.06, 0.07
SIGMA = 0.01  # m, each of the white and the smooth part
COLOUR = (150, 120, 90)  # leaf, casing and wall alike


def merged_scan(hinge: str, seed: int) -> tuple[PointCloud, float]:
    """Organised XYZRGB scan of a fronto-parallel leaf Z m away, LEAF_HALF either side of x =
    ±SHIFT (toward the hinge side), in a wall
    RECESS nearer the camera, a casing of CASING m standing CASING_PROUD off the wall beyond each
    edge, a knob BACKSET inside the latch edge (the edge away from `hinge`), all of one colour.
    Returns the cloud and the hinge edge's camera x."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:H, 0:W]
    xn, yn = (cols - W / 2) / F, (rows - H / 2) / F
    x, y = xn * Z, yn * Z
    toward_hinge = -1.0 if hinge == "left" else 1.0
    centre = toward_hinge * SHIFT
    leaf = np.abs(x - centre) <= LEAF_HALF
    casing = ~leaf & (np.abs(x - centre) <= LEAF_HALF + CASING)
    hinge_x = centre + toward_hinge * LEAF_HALF
    knob_x = centre - toward_hinge * (LEAF_HALF - BACKSET)
    knob = leaf & ((x - knob_x) ** 2 + (y - 0.1) ** 2 <= KNOB_R ** 2)
    depth = np.where(leaf, Z, np.where(casing, Z - RECESS - CASING_PROUD, Z - RECESS))
    depth = depth - np.where(knob, KNOB_PROUD, 0.0)
    smooth = ndimage.gaussian_filter(rng.normal(0, 1, (H, W)), 3.0)
    depth = depth + SIGMA * rng.normal(0, 1, (H, W)) + SIGMA * smooth / smooth.std()
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    rgb = np.clip(np.array(COLOUR) + rng.normal(0, 2, (H * W, 3)), 0, 255).astype(np.uint8)
    return PointCloud(pts, rgb, pixels=np.arange(H * W), image_shape=(H, W)), hinge_x


def test_casing_ridges_find_strips_proud_of_both_sides():
    # A profile at 100 px/m: the leaf at 0, the wall 1 cm nearer on the left, casings of
    # 7 cm standing 1.5 cm off the wall either side of the leaf (columns 40-46, 127-133).
    p = np.zeros(200)
    p[:40] = p[134:] = 0.01
    p[40:47] = p[127:134] = 0.025
    p[60:100] = 0.012  # a 40 cm step: wider than any casing
    p[110:112] = 0.003  # a bump under the threshold
    ridges = casing_ridges(p, 100.0, 0.03, 0.12, 0.04, 0.005)
    assert sorted((c0, c1) for c0, c1, _ in ridges) == [(40, 46), (127, 133)]


@pytest.mark.parametrize("hinge", ["left", "right"])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_hinge_side_from_the_casings_of_a_leaf_merged_with_its_wall(hinge, seed):
    cloud, hinge_x = merged_scan(hinge, seed)
    pipe = DoorPipeline(PipelineConfig())
    obs = pipe.observe(cloud)
    side, edge = pipe.hinge_side(obs, "knob")
    assert side == hinge
    # The hinge axis on the leaf's edge: within 2 cm of the true line at the knob's height.
    assert edge is not None
    assert point_line_distances(np.array([[hinge_x, 0.1, Z]]), edge.point, edge.direction)[0] < 0.02
