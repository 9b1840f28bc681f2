"""Whether a door's points lie on another door's plane (perception.door.Door.on_plane_of) and
whether a leaf is bounded by both its edges, on synthetic leaves: a leaf recessed behind its wall
is another surface, the same leaf with its depth noise is not; and the pipeline keeping such a
leaf when the geometry alone finds the wall (camera optical frame, metres)."""
from __future__ import annotations

import numpy as np
import pytest

from toolkit.cloud import PointCloud
from toolkit.perception.config import DoorStageConfig
from toolkit.perception.door import PLANE_NOISE_K, Door, Edge
from toolkit.perception.handle import HandleCluster, NoHandleError
from toolkit.recognition.pipeline import DoorPipeline, PipelineConfig
from toolkit.recognition.stages.features import Features
from toolkit.sensors import NoiseModel

NORMAL = np.array([0.4, 0.1, -0.9]) / np.linalg.norm([0.4, 0.1, -0.9])
LEAF_POINT = np.array([0.0, 0.0, 2.4])
RECESS = 0.05  # m: the leaf behind its wall's face, as a leaf set deep in its frame is
SIGMA = 0.02  # m: a stereo camera's depth noise at 2.4 m
FLOOR = 0.01  # m: the door stage's plane_threshold
LEAF_WIDTH = 0.9  # m: leaves are 0.61-1.25 m wide (DIN 18101)
WALL_WIDTH = 2.6  # m: the wall beside a leaf, seen from 2 m


def _noise(sigma: float = SIGMA) -> NoiseModel:
    return NoiseModel((sigma, 0.0, 0.0), "config")


def _plane(point: np.ndarray) -> np.ndarray:
    # The normal points toward the sensor (n.p + d > 0 in front of the plane).
    return np.append(NORMAL, -float(NORMAL @ point))


def _edge(clipped: bool = False) -> Edge:
    return Edge(np.zeros(3), np.array([0.0, -1.0, 0.0]), np.zeros((5, 3)), clipped)


def _leaf(point: np.ndarray, sigma: float, n: int = 400, seed: int = 0, left=None, right=None,
          width: float = LEAF_WIDTH) -> Door:
    """A leaf `width` wide (m) of n points on the plane through point, moved along the line of
    sight by N(0, sigma)."""
    rng = np.random.default_rng(seed)
    u = np.cross(NORMAL, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(NORMAL, u)
    pts = point + rng.uniform(-0.5, 0.5, (n, 1)) * width * u + rng.uniform(-0.9, 0.9, (n, 1)) * v
    ray = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    pts = pts + rng.normal(0.0, sigma, (n, 1)) * ray
    return Door(_plane(point), pts, pts, None, 1, left, right)


def test_a_noisy_leaf_lies_on_its_own_plane():
    for seed in range(5):
        leaf = _leaf(LEAF_POINT, SIGMA, seed=seed)
        assert leaf.on_plane_of(leaf, _noise(), FLOOR, PLANE_NOISE_K)


def test_a_recessed_leaf_is_off_its_walls_plane():
    leaf = _leaf(LEAF_POINT, SIGMA)
    wall = _leaf(LEAF_POINT + RECESS * NORMAL, SIGMA, seed=1)  # the wall's face, nearer the sensor
    assert not leaf.on_plane_of(wall, _noise(), FLOOR, PLANE_NOISE_K)
    assert not wall.on_plane_of(leaf, _noise(), FLOOR, PLANE_NOISE_K)


def test_the_noise_widens_the_test_and_the_floor_bounds_it():
    leaf = _leaf(LEAF_POINT, 0.0)
    near = _leaf(LEAF_POINT + 0.006 * NORMAL, 0.0)  # 6 mm apart: within the 1 cm floor
    off = _leaf(LEAF_POINT + RECESS * NORMAL, 0.0)
    assert leaf.on_plane_of(near, NoiseModel.none(), FLOOR, PLANE_NOISE_K)
    assert not leaf.on_plane_of(off, NoiseModel.none(), FLOOR, PLANE_NOISE_K)
    # A noise of 3 cm (k sigma = 6 cm) cannot tell 5 cm apart.
    assert leaf.on_plane_of(off, _noise(0.03), FLOOR, PLANE_NOISE_K)


def test_a_bounded_leaf_shows_both_edges_a_leaf_wide():
    assert _leaf(LEAF_POINT, 0.0, left=_edge(), right=_edge()).is_bounded_leaf()
    assert not _leaf(LEAF_POINT, 0.0, left=_edge(), right=_edge(clipped=True)).is_bounded_leaf()
    assert not _leaf(LEAF_POINT, 0.0, left=None, right=_edge()).is_bounded_leaf()
    # A wall whose far side the data ends on shows two edges too, but is wider than any leaf.
    assert not _leaf(LEAF_POINT, 0.0, left=_edge(), right=_edge(), width=WALL_WIDTH).is_bounded_leaf()


# -- the pipeline's colour-to-geometry fallback (DoorPipeline.observe) ------------------------

class _DoorStage:
    """The door stage of a scan whose colour finds the leaf (`colour`) and whose geometry alone
    finds `shape`."""

    def __init__(self, colour: Door, shape: Door):
        self.colour, self.shape = colour, shape
        self.config = DoorStageConfig()

    def run(self, cloud, images=None, noise=None, colour: bool = True) -> Door:
        return self.colour if colour else self.shape


class _HandleStage:
    """No handle on the leaf the colour found (it is lost in the noise); a patch proud of any
    other surface."""

    def __init__(self, leaf: Door):
        self.leaf = leaf

    def run(self, cloud, door, images=None, noise=None) -> HandleCluster:
        if door is self.leaf:
            raise NoHandleError("no handle: no cluster of handle points")
        p = np.full((20, 3), LEAF_POINT)
        return HandleCluster(p, np.tile(-NORMAL, (20, 1)), np.full(20, 0.03), None)


class _Stub:
    def __init__(self, out):
        self.out = out

    def run(self, *args, **kwargs):
        return self.out


def _pipeline(colour: Door, shape: Door) -> DoorPipeline:
    pipe = DoorPipeline(PipelineConfig())
    stages = (_DoorStage(colour, shape), _HandleStage(colour))
    pipe.stages_for = lambda images: stages
    pipe.stages["noise"] = _Stub(_noise())
    pipe.stages["features"] = _Stub(Features(np.array([0.0, -1.0, 0.0]), None, np.zeros(308), np.zeros(4), None))
    return pipe


def _scan() -> PointCloud:
    """A small organised scan with colours at the leaf's depth (what the stubs are given)."""
    h, w = 40, 60
    rows, cols = np.mgrid[0:h, 0:w]
    z = np.full(h * w, LEAF_POINT[2])
    pts = np.stack([(cols.ravel() - w / 2) * 0.02, (rows.ravel() - h / 2) * 0.02, z], axis=1)
    return PointCloud(pts, np.full((h * w, 3), 120, np.uint8), pixels=np.arange(h * w), image_shape=(h, w))


def test_a_bounded_leaf_is_not_replaced_by_the_wall_beside_it():
    leaf = _leaf(LEAF_POINT, SIGMA, left=_edge(), right=_edge())
    wall = _leaf(LEAF_POINT + RECESS * NORMAL, SIGMA, seed=1, left=_edge(), right=_edge(clipped=True))
    with pytest.raises(NoHandleError, match="another surface"):
        _pipeline(leaf, wall).observe(_scan())


def test_the_geometry_still_takes_over_from_a_region_running_out_of_view():
    # The colour region is the wall (it runs out of view); the geometry finds the leaf.
    wall = _leaf(LEAF_POINT + RECESS * NORMAL, SIGMA, seed=1, left=_edge(), right=_edge(clipped=True))
    leaf = _leaf(LEAF_POINT, SIGMA, left=_edge(), right=_edge())
    assert _pipeline(wall, leaf).observe(_scan()).door is leaf


def test_the_geometry_still_takes_over_from_a_wall_wider_than_a_leaf():
    wall = _leaf(LEAF_POINT + RECESS * NORMAL, SIGMA, seed=1, left=_edge(), right=_edge(), width=WALL_WIDTH)
    leaf = _leaf(LEAF_POINT, SIGMA, left=_edge(), right=_edge())
    assert _pipeline(wall, leaf).observe(_scan()).door is leaf


def test_the_geometry_takes_over_on_the_same_leaf():
    leaf = _leaf(LEAF_POINT, SIGMA, left=_edge(), right=_edge())
    refit = _leaf(LEAF_POINT, SIGMA, seed=2, left=_edge(), right=_edge())
    assert _pipeline(leaf, refit).observe(_scan()).door is refit
