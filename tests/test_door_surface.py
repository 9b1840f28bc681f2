"""Whether a door's points lie on another door's plane (perception.door.Door.on_plane_of) and
whether a leaf is bounded by both its edges, on synthetic leaves: a leaf recessed behind its wall
is another surface, the same leaf with its depth noise is not (camera optical frame, metres)."""
from __future__ import annotations

import numpy as np

from toolkit.perception.door import PLANE_NOISE_K, Door, Edge
from toolkit.sensors import NoiseModel

NORMAL = np.array([0.4, 0.1, -0.9]) / np.linalg.norm([0.4, 0.1, -0.9])
LEAF_POINT = np.array([0.0, 0.0, 2.4])
RECESS = 0.05  # m: the leaf behind its wall's face, as a leaf set deep in its frame is
SIGMA = 0.02  # m: a stereo camera's depth noise at 2.4 m
FLOOR = 0.01  # m: the door stage's plane_threshold


def _noise(sigma: float = SIGMA) -> NoiseModel:
    return NoiseModel((sigma, 0.0, 0.0), "config")


def _plane(point: np.ndarray) -> np.ndarray:
    # The normal points toward the sensor (n.p + d > 0 in front of the plane).
    return np.append(NORMAL, -float(NORMAL @ point))


def _edge(clipped: bool = False) -> Edge:
    return Edge(np.zeros(3), np.array([0.0, -1.0, 0.0]), np.zeros((5, 3)), clipped)


def _leaf(point: np.ndarray, sigma: float, n: int = 400, seed: int = 0, left=None, right=None) -> Door:
    """A leaf of n points on the plane through point, moved along the line of sight by N(0, sigma)."""
    rng = np.random.default_rng(seed)
    u = np.cross(NORMAL, [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(NORMAL, u)
    pts = point + rng.uniform(-0.4, 0.4, (n, 1)) * u + rng.uniform(-0.9, 0.9, (n, 1)) * v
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


def test_both_edges_must_be_found_and_in_view():
    assert _leaf(LEAF_POINT, 0.0, left=_edge(), right=_edge()).shows_both_edges()
    assert not _leaf(LEAF_POINT, 0.0, left=_edge(), right=_edge(clipped=True)).shows_both_edges()
    assert not _leaf(LEAF_POINT, 0.0, left=None, right=_edge()).shows_both_edges()
