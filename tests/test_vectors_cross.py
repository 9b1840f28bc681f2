"""geometry.vectors.cross against the definition of the cross product and np.cross."""
import numpy as np
import pytest

from toolkit.geometry.vectors import cross


def test_cross_of_the_axes():
    x, y, z = np.eye(3)
    np.testing.assert_array_equal(cross(x, y), z)
    np.testing.assert_array_equal(cross(y, z), x)
    np.testing.assert_array_equal(cross(z, x), y)
    np.testing.assert_array_equal(cross(y, x), -z)


@pytest.mark.parametrize("shapes", [((3,), (3,)), ((50, 3), (50, 3)), ((50, 3), (3,)), ((7, 9, 3), (7, 9, 3))])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_cross_is_np_cross_bit_for_bit(shapes, dtype):
    rng = np.random.default_rng(0)
    a, b = (rng.normal(size=s).astype(dtype) for s in shapes)
    got = cross(a, b)
    want = np.cross(a, b)
    assert got.dtype == want.dtype and got.shape == want.shape
    np.testing.assert_array_equal(got, want)
    # Perpendicular to both, |a x b| = |a||b| sin(angle): the definition, not np.cross.
    tol = 1e-12 if dtype == np.float64 else 1e-4
    assert np.abs(np.sum(got * a, axis=-1)).max() < tol * 10 and np.abs(np.sum(got * b, axis=-1)).max() < tol * 10
    na, nb = np.linalg.norm(a, axis=-1), np.linalg.norm(b, axis=-1)
    cos = np.sum(a * b, axis=-1) / (na * nb)
    np.testing.assert_allclose(np.linalg.norm(got, axis=-1), na * nb * np.sqrt(1 - cos ** 2), rtol=tol * 100, atol=tol)
