"""A leaf the colour of its wall, recessed in it by less than the depth noise, merges with the
wall into one colour region whose row runs reach the image's sides; on the wall beside it stands
a box larger than the handle (a light switch's or a socket's plate). The door stage bounds the
region by the casings round the leaf (perception.leaf_bounds), so the handle stage finds the
knob on the leaf, not the larger box on the wall. Synthetic organised scans with known geometry;
the noise is half white, half smooth over about 9 pixels (a stereo matcher's window)."""

import numpy as np
import pytest
from scipy import ndimage

from toolkit.cloud import PointCloud
from toolkit.perception.leaf_bounds import leaf_stretch
from toolkit.recognition.pipeline import DoorPipeline, PipelineConfig

H, W, F, Z = 240, 424, 213.0, 1.8
LEAF = (-0.72, 0.12)  # m, the leaf's left and right edges (camera x)
CASING, CASING_PROUD, RECESS = 0.07, 0.012, 0.005  # casing width, its step off the wall, the leaf behind the wall
KNOB_R, KNOB_PROUD, BACKSET = 0.03, 0.06, 0.07
BOX = (0.45, 0.53, -0.02, 0.1, 0.03)  # the box on the wall: x0, x1, y0, y1 (m), its step off the wall
SIGMA = 0.01  # m, each of the white and the smooth part
COLOUR = (150, 120, 90)  # leaf, casing, wall and box alike


def merged_scan(seed: int) -> tuple[PointCloud, np.ndarray]:
    """Organised XYZRGB scan of a fronto-parallel leaf Z m away between x = LEAF, in a wall
    RECESS nearer the camera, a casing of CASING m standing CASING_PROUD off the wall beyond each
    edge, a knob BACKSET inside the right edge and the box BOX on the wall right of the leaf, all
    of one colour. Returns the cloud and the knob's centre (x, y) (m, camera frame)."""
    rng = np.random.default_rng(seed)
    rows, cols = np.mgrid[0:H, 0:W]
    xn, yn = (cols - W / 2) / F, (rows - H / 2) / F
    x, y = xn * Z, yn * Z
    leaf = (x >= LEAF[0]) & (x <= LEAF[1])
    casing = ~leaf & (x >= LEAF[0] - CASING) & (x <= LEAF[1] + CASING)
    knob_xy = np.array([LEAF[1] - BACKSET, 0.1])
    knob = leaf & ((x - knob_xy[0]) ** 2 + (y - knob_xy[1]) ** 2 <= KNOB_R ** 2)
    box = (x >= BOX[0]) & (x <= BOX[1]) & (y >= BOX[2]) & (y <= BOX[3])
    depth = np.where(leaf, Z, np.where(casing, Z - RECESS - CASING_PROUD, Z - RECESS))
    depth = depth - np.where(knob, KNOB_PROUD, 0.0) - np.where(box, BOX[4], 0.0)
    smooth = ndimage.gaussian_filter(rng.normal(0, 1, (H, W)), 3.0)
    depth = depth + SIGMA * rng.normal(0, 1, (H, W)) + SIGMA * smooth / smooth.std()
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    rgb = np.clip(np.array(COLOUR) + rng.normal(0, 2, (H * W, 3)), 0, 255).astype(np.uint8)
    return PointCloud(pts, rgb, pixels=np.arange(H * W), image_shape=(H, W)), knob_xy


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_handle_is_found_on_a_leaf_merged_with_its_wall(seed):
    cloud, knob_xy = merged_scan(seed)
    obs = DoorPipeline(PipelineConfig()).observe(cloud)
    # The knob, not the box on the wall: the cluster's centre within 2 cm of the knob's axis.
    centre = obs.handle.points.mean(axis=0)
    assert np.hypot(*(centre[:2] - knob_xy)) < 0.02
    # The door's right edge, where the region ran on across the casing, on the leaf's: within
    # 2 cm of the true one at the knob's height.
    edge = obs.door.right
    assert edge is not None and not edge.clipped
    at = edge.point_at_height_of(np.array([0.0, knob_xy[1], Z]))
    assert abs(at[0] / at[2] * Z - LEAF[1]) < 0.02


def test_a_run_across_a_casing_is_bounded_to_the_leaf_stretch():
    # Offsets in metres: casings 7 cm wide round a leaf from 0 to 0.9 m.
    strips = [(-0.07, 0.0), (0.9, 0.97)]
    # The run goes on across the right casing to where the data ends: the leaf between them.
    assert leaf_stretch(strips, (-0.08, 2.0), (True, False)) == ((0.0, 0), (0.9, 1))
    # Onto the wall on both sides.
    assert leaf_stretch(strips, (-1.5, 2.0), (False, False)) == ((0.0, 0), (0.9, 1))
    # One casing found, the other edge flush: the found edge bounds the leaf.
    assert leaf_stretch(strips[1:], (0.0, 2.0), (True, False)) == ((0.0, -1), (0.9, 0))


def test_a_run_the_casings_bound_or_without_casings_is_kept():
    strips = [(-0.07, 0.0), (0.9, 0.97)]
    assert leaf_stretch(strips, (0.0, 0.9), (True, True)) is None  # the leaf they bound
    assert leaf_stretch([], (-1.5, 2.0), (False, False)) is None  # a flush frame: nothing to bound by
    # A strip 3 cm inside a found edge (a handle's back plate, a hinge's knuckle): no crossing.
    assert leaf_stretch(strips + [(0.03, 0.05)], (0.0, 0.9), (True, True)) is None
    # A region beside the leaf (the wall alone, ending at a casing): which side is the leaf, the
    # run cannot tell.
    assert leaf_stretch(strips, (0.97, 1.9), (True, False)) is None
