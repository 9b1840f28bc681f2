"""Planar range images of unorganised clouds: pixels of an exact pinhole grid recovered,
the nearer point kept where two share a ray, jittered and thinned rays still filling the
image, bad input refused."""
from __future__ import annotations

import numpy as np
import pytest

from toolkit.cloud import PointCloud
from toolkit.errors import InputError
from toolkit.perception.range_image import (IRREGULAR_COARSEN, angular_pitch, density_pitch, grid_pitch,
                                            organize)


def _grid_scan(h=120, w=160, f=580.0, seed=0):
    """An organised scan of a bumpy surface ~1.5 m ahead: points (h*w, 3), pixel indices."""
    rows, cols = np.mgrid[0:h, 0:w]
    z = 1.5 + 0.05 * np.sin(cols / 9.0) + 0.03 * np.cos(rows / 7.0)
    z = z + np.random.default_rng(seed).normal(0, 0.002, z.shape)
    xn, yn = (cols - w / 2 + 0.3) / f, (rows - h / 2 - 0.2) / f
    pts = np.stack([xn * z, yn * z, z], axis=-1).reshape(-1, 3)
    return pts, np.arange(h * w)


def test_exact_grid_gets_its_pixels_back():
    pts, pix = _grid_scan()
    holes = np.random.default_rng(1).random(len(pts)) < 0.2  # invalid pixels
    pts, pix = pts[~holes], pix[~holes]
    order = np.random.default_rng(2).permutation(len(pts))  # the file's order means nothing
    assert angular_pitch(pts) == pytest.approx(1 / 580.0, rel=1e-6)
    assert grid_pitch(pts) == pytest.approx(1 / 580.0, rel=1e-6)
    cloud = organize(PointCloud(pts[order]))
    assert len(cloud) == len(pts)
    # The same image up to the offset of its first row and column.
    r0, c0 = np.divmod(pix[order], 160)
    r1, c1 = np.divmod(cloud.pixels, cloud.image_shape[1])
    assert len(np.unique(r1 - r0)) == 1 and len(np.unique(c1 - c0)) == 1
    assert np.array_equal(cloud.points, pts[order])


def test_nearer_point_of_a_ray_is_kept():
    pts, _ = _grid_scan(40, 40)
    behind = pts[:10] * 1.5  # the same rays, farther: hidden behind the first points
    cloud = organize(PointCloud(np.vstack([behind, pts])), pitch=1 / 580.0)
    assert len(cloud) == len(pts)
    assert not np.isin(cloud.points[:, 2], behind[:, 2]).any()


@pytest.mark.parametrize("kind", ["jitter", "thinned"])
def test_irregular_rays_still_fill_the_image(kind):
    pts, _ = _grid_scan()
    rng = np.random.default_rng(3)
    if kind == "jitter":
        # Noise across the rays, half a pixel: the nearest spacing shrinks, the density not.
        pts = pts + np.c_[rng.normal(0, 0.5 / 580.0, (len(pts), 2)) * pts[:, 2:3], np.zeros(len(pts))]
        assert angular_pitch(pts) < 0.8 / 580.0
        assert density_pitch(pts) == pytest.approx(1 / 580.0, rel=0.1)
    else:
        pts = pts[rng.random(len(pts)) < 0.5]
    cloud = organize(PointCloud(pts))
    h, w = cloud.image_shape
    assert len(np.unique(cloud.pixels)) == len(cloud)
    assert len(cloud) / (h * w) > 0.9  # pixels with a ray
    # Pixels IRREGULAR_COARSEN times the one-ray size: most rays keep one.
    assert len(cloud) / len(pts) > 0.9 / IRREGULAR_COARSEN ** 2


def test_organize_refuses_what_is_not_a_view():
    with pytest.raises(InputError, match="in front of the sensor"):
        organize(PointCloud(np.array([[0.0, 0.0, 1.0], [0.1, 0.0, -1.0]])))
    with pytest.raises(InputError, match="at least two"):
        organize(PointCloud(np.array([[0.0, 0.0, 1.0]])))
    with pytest.raises(InputError, match="pitch must be positive"):
        organize(PointCloud(np.array([[0.0, 0.0, 1.0], [0.1, 0.0, 1.0]])), pitch=0.0)


def test_max_side_coarsens_the_grid():
    pts, _ = _grid_scan()
    cloud = organize(PointCloud(pts), max_side=80)
    assert max(cloud.image_shape) <= 80


def test_image_pitch_of_an_organised_scan_is_one_over_its_focal():
    from toolkit.perception.range_image import image_pitch
    pts, _ = _grid_scan()
    img = pts.reshape(120, 160, 3)
    valid = np.random.default_rng(4).random((120, 160)) > 0.3
    img = np.where(valid[..., None], img, np.nan)
    assert image_pitch(img, valid) == pytest.approx(1 / 580.0, rel=1e-6)
    assert np.isnan(image_pitch(img, np.zeros_like(valid)))
