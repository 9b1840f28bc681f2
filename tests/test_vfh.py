"""VFH: agreement with PCL 1.13's recorded histograms, analytic cases, invariants, errors."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from toolkit.errors import InputError
from toolkit.perception.vfh import F1, F2, F3, F4, VIEWPOINT, vfh, vfh_with_size

FIXTURES = Path(__file__).parent / "fixtures" / "pcl_vfh"
CLOUDS = ["plane", "cylinder", "box_corner", "sphere_cap", "handle"]


def _read_ascii_pcd(path: Path) -> dict[str, np.ndarray]:
    """Fields of an unorganised ascii PCD file as float32 arrays of shape (N, COUNT)."""
    lines = path.read_text().splitlines()
    header: dict[str, list[str]] = {}
    for start, line in enumerate(lines, 1):
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        header[key] = values
        if key == "DATA":
            break
    assert header["DATA"] == ["ascii"], f"{path.name}: only ascii PCD is read here"
    data = np.array([row.split() for row in lines[start:] if row.strip()], dtype=np.float32)
    fields, col = {}, 0
    for name, count in zip(header["FIELDS"], map(int, header["COUNT"])):
        fields[name] = data[:, col:col + count]
        col += count
    return fields


def _load_cloud(name: str) -> tuple[np.ndarray, np.ndarray]:
    f = _read_ascii_pcd(FIXTURES / f"{name}_in.pcd")
    points = np.hstack([f["x"], f["y"], f["z"]])
    normals = np.hstack([f["normal_x"], f["normal_y"], f["normal_z"]])
    return points, normals


def _plane(n_side: int = 20, z: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """A fronto-parallel square on the optical axis; normals (0, 0, -1) face the sensor."""
    u, v = np.meshgrid(np.linspace(-0.1, 0.1, n_side), np.linspace(-0.1, 0.1, n_side))
    points = np.stack([u.ravel(), v.ravel(), np.full(u.size, z)], axis=1)
    normals = np.tile([0.0, 0.0, -1.0], (len(points), 1))
    return points, normals


def _cylinder(rng, count: int = 1000, half_angle_deg: float = 70.0):
    """A vertical cylinder (r = 3 cm) facing the sensor at z = 1 m, with radial normals."""
    theta = rng.uniform(-np.radians(half_angle_deg), np.radians(half_angle_deg), count)
    y = rng.uniform(-0.07, 0.07, count)
    normals = np.stack([np.sin(theta), np.zeros(count), -np.cos(theta)], axis=1)
    points = 0.03 * normals + np.stack([np.zeros(count), y, np.full(count, 1.0)], axis=1)
    return points, normals


@pytest.fixture
def rng():
    return np.random.default_rng(7)


# ---------------------------------------------------------------- PCL 1.13 agreement
@pytest.mark.parametrize("name", CLOUDS)
def test_pcl_compat_matches_recorded_pcl(name):
    points, normals = _load_cloud(name)
    ref = _read_ascii_pcd(FIXTURES / f"{name}_vfh.pcd")["vfh"][0]
    got = vfh(points, normals, pcl_compat=True)
    incr = 100.0 / (len(points) - 1)
    diff = np.abs(got.astype(np.float64) - ref)
    # PCL prints 8 significant digits: below 1e-3 is the same bin content. A tie at a bin
    # edge moves one pair between two neighbouring bins: at most 2 such moves are allowed,
    # each changing two bins by one increment.
    moved = diff > 1e-3
    assert moved.sum() <= 4, f"{name}: bins differing from PCL: {np.nonzero(moved)[0]}"
    assert diff.max() <= 2 * incr + 1e-3
    assert diff.sum() <= 4 * incr + 0.05


def test_pcl_compat_hits_only_middle_bins_of_f2_f3(rng):
    points, normals = _cylinder(rng)
    h = vfh(points, normals, pcl_compat=True)
    for block in (F2, F3):
        hit = np.nonzero(h[block])[0]
        assert hit.min() >= 15 and hit.max() <= 29
    # The correct binning spreads f3 over more than those 15 bins for a wide cylinder.
    hit = np.nonzero(vfh(points, normals)[F3])[0]
    assert hit.min() < 15 or hit.max() > 29


# ---------------------------------------------------------------- analytic cases
def test_plane_facing_sensor_single_bins():
    points, normals = _plane()
    n = len(points)
    h = vfh(points, normals)
    full = 100.0 * n / (n - 1)  # no grid point sits on the centroid: every pair is valid
    # f1 = atan2(0, 1) = 0, f2 = f3 = 0: all in the middle bin 22 of each block.
    for block in (F1, F2, F3):
        assert h[block][22] == pytest.approx(full, rel=1e-6)
        assert np.count_nonzero(h[block]) == 1
    assert not h[F4].any()
    # cos = 1 between every normal and the direction to the sensor: the last bin.
    assert h[VIEWPOINT][127] == pytest.approx(100.0, rel=1e-6)
    assert np.count_nonzero(h[VIEWPOINT]) == 1


def test_plane_pcl_compat_scaled_viewpoint_cosine():
    points, normals = _plane(z=1.0)
    h = vfh(points, normals, pcl_compat=True)
    # PCL normalises (v, -1) with |v| = 1: cos = 1/sqrt(2), alpha = 0.854, bin 109.
    assert h[VIEWPOINT][109] == pytest.approx(100.0, rel=1e-6)
    assert np.count_nonzero(h[VIEWPOINT]) == 1
    assert h[F1][22] > 100 and h[F2][22] > 100 and h[F3][22] > 100


def test_cylinder_patch_spreads(rng):
    points, normals = _cylinder(rng, half_angle_deg=70.0)
    h = vfh(points, normals)
    for block in (F1, F2, F3):
        assert np.count_nonzero(h[block]) >= 5
    # cos between normal and view direction runs over [cos 70°, 1]: alpha in [0.67, 1].
    vp_hit = np.nonzero(h[VIEWPOINT])[0]
    assert vp_hit.min() >= int(128 * (np.cos(np.radians(72)) + 1) / 2)
    assert vp_hit.max() >= 125
    assert len(vp_hit) >= 20
    # Half the arc gives half the spread.
    narrow = vfh(*_cylinder(rng, half_angle_deg=35.0))
    assert np.count_nonzero(narrow[VIEWPOINT]) < len(vp_hit)


def test_size_component_centimetres_and_normalised():
    points = np.array([[-0.05, 0.0, 1.0], [0.05, 0.0, 1.0], [0.0, -0.05, 1.0], [0.0, 0.05, 1.0]])
    normals = np.tile([0.0, 0.0, -1.0], (4, 1))
    incr = 100.0 / 3
    h = vfh(points, normals, size_component=True)
    assert h[F4][5] == pytest.approx(4 * incr, rel=1e-6)  # 5 cm from the centroid
    h = vfh(points, normals, size_component=True, normalize_distances=True)
    assert h[F4][44] == pytest.approx(4 * incr, rel=1e-6)  # d / d_max = 1, clamped
    assert not vfh(points, normals)[F4].any()



@pytest.mark.parametrize("pcl_compat", [False, True])
def test_vfh_with_size_is_both_descriptors(rng, pcl_compat):
    """One pass gives the descriptor without the size block and the size block itself: the
    same bins as the two separate calls, and the 5 cm spacing of a cross in bin 5."""
    points = np.array([[-0.05, 0.0, 1.0], [0.05, 0.0, 1.0], [0.0, -0.05, 1.0], [0.0, 0.05, 1.0]])
    normals = np.tile([0.0, 0.0, -1.0], (4, 1))
    desc, size = vfh_with_size(points, normals, pcl_compat=pcl_compat)
    assert not desc[F4].any() and size[5] == pytest.approx(4 * 100.0 / 3, rel=1e-6)
    p = rng.normal(size=(200, 3)) * 0.03 + [0.0, 0.0, 1.2]
    n = rng.normal(size=(200, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    desc, size = vfh_with_size(p, n, pcl_compat=pcl_compat)
    np.testing.assert_array_equal(desc, vfh(p, n, pcl_compat=pcl_compat))
    np.testing.assert_array_equal(size, vfh(p, n, pcl_compat=pcl_compat, size_component=True)[F4])
    assert desc.dtype == size.dtype == np.float32 and size.sum() > 99.0

# ---------------------------------------------------------------- invariants
@pytest.mark.parametrize("pcl_compat", [False, True])
def test_block_sums(rng, pcl_compat):
    points, normals = _cylinder(rng, count=500)
    n = len(points)
    h = vfh(points, normals, pcl_compat=pcl_compat, size_component=True)
    for block in (F1, F2, F3, F4):
        assert h[block].sum() == pytest.approx(100.0 * n / (n - 1), rel=1e-4)
    assert h[VIEWPOINT].sum() == pytest.approx(100.0, rel=1e-4)


def test_point_on_centroid_is_skipped():
    # 9 points on a grid of exact binary fractions: the middle one is exactly the centroid.
    u, v = np.meshgrid([-0.125, 0.0, 0.125], [-0.125, 0.0, 0.125])
    points = np.stack([u.ravel(), v.ravel(), np.ones(9)], axis=1)
    normals = np.tile([0.0, 0.0, -1.0], (9, 1))
    h = vfh(points, normals)
    assert h[F1].sum() == pytest.approx(100.0 * 8 / 8, rel=1e-6)
    assert h[VIEWPOINT].sum() == pytest.approx(100.0, rel=1e-6)


def test_point_order_invariance(rng):
    points, normals = _cylinder(rng)
    perm = rng.permutation(len(points))
    a = vfh(points, normals)
    b = vfh(points[perm], normals[perm])
    np.testing.assert_allclose(a, b, rtol=0, atol=1e-4)
    # pcl_compat sums in float32 point by point, as PCL does, so a reordering may move a
    # pair across a bin edge: allow one such tie.
    a = vfh(points, normals, pcl_compat=True)
    b = vfh(points[perm], normals[perm], pcl_compat=True)
    assert np.abs(a - b).sum() <= 2 * 100.0 / (len(points) - 1) + 1e-3


def test_dtype_shape_and_float32_input(rng):
    points, normals = _cylinder(rng, count=200)
    for compat in (False, True):
        h = vfh(points.astype(np.float32), normals.astype(np.float32), pcl_compat=compat)
        assert h.shape == (308,) and h.dtype == np.float32
        assert np.isfinite(h).all() and (h >= 0).all()


def test_viewpoint_moves_viewpoint_block_only(rng):
    points, normals = _cylinder(rng, count=300)
    a = vfh(points, normals)
    b = vfh(points, normals, viewpoint=(0.5, 0.0, 0.0))
    np.testing.assert_array_equal(a[:180], b[:180])
    assert not np.array_equal(a[VIEWPOINT], b[VIEWPOINT])


def test_block_slices_cover_layout():
    covered = np.concatenate([np.arange(308)[s] for s in (F1, F2, F3, F4, VIEWPOINT)])
    np.testing.assert_array_equal(covered, np.arange(308))


# ---------------------------------------------------------------- errors
@pytest.mark.parametrize(
    "points, normals, match",
    [
        (np.zeros((0, 3)), np.zeros((0, 3)), "at least 2 points"),
        (np.zeros((1, 3)), np.array([[0, 0, -1.0]]), "at least 2 points"),
        (np.zeros((5, 3)), np.zeros((4, 3)), "does not match"),
        (np.zeros((5, 2)), np.zeros((5, 2)), r"shape \(N, 3\)"),
        (np.ones((3, 3)), np.array([[0, 0, -1.0], [np.nan, 0, 0], [0, 0, -1.0]]), "normals contain NaN"),
        (np.array([[0, 0, 1.0], [np.inf, 0, 1], [0, 1, 1]]), np.tile([0, 0, -1.0], (3, 1)), "points contain NaN"),
    ],
)
def test_bad_input_raises_one_line(points, normals, match):
    with pytest.raises(ValueError, match=match) as info:
        vfh(points, normals)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, InputError)


def test_bad_viewpoint():
    points, normals = _plane(n_side=4)
    with pytest.raises(ValueError, match="viewpoint"):
        vfh(points, normals, viewpoint=(0, 0))
