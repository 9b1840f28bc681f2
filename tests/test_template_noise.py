"""Template transfer between scans of different depth noise (recognition.parameters:
noise_depth, depth_slope, TemplateRule's noise), on synthetic grips whose grasp point is
known: the handle box's front face is a percentile of noisy depths, so it stands prouder the
noisier the scan. Camera optical frame, metres."""
import numpy as np
import pytest

from toolkit.recognition.parameters import TemplateRule, depth_slope, handle_frame, noise_depth, to_template

DOOR_Z = 1.6  # m, the door plane's depth in front of the sensor
NORMAL = np.array([0.0, 0.0, -1.0])  # the door's normal, toward the sensor
UP = np.array([0.0, -1.0, 0.0])
TOWARD_HINGE = np.array([1.0, 0.0, 0.0])
FRONT_PERCENTILE = 90.0  # the pipeline's default front face


def _grip(sigma, rng, length=0.13, standoff=0.06, radius=0.01):
    """The sensor-facing half of a straight round grip across the door, each point's depth
    with Gaussian noise of sigma (m): (points (N, 3), grasp point on the grip's axis)."""
    x = np.linspace(0.0, length, 60)
    a = np.linspace(-np.pi / 2, np.pi / 2, 15)
    xx, aa = np.meshgrid(x, a)
    z = DOOR_Z - standoff - radius * np.cos(aa) + rng.normal(0.0, sigma, size=aa.shape)
    pts = np.column_stack([xx.ravel(), (radius * np.sin(aa)).ravel(), z.ravel()])
    return pts, np.array([0.7 * length, 0.0, DOOR_Z - standoff])


def _frame(points):
    return handle_frame(points, NORMAL, UP, TOWARD_HINGE, "door_aligned", FRONT_PERCENTILE)


def _entries(sigmas, rng):
    out = []
    for s in sigmas:
        pts, gp = _grip(s, rng)
        out.append(to_template(_frame(pts), gp, UP))
    return np.array(out)


def test_offsets_learnt_at_low_noise_carry_over_to_a_noisy_scan():
    rng = np.random.default_rng(3)
    # The slope is learnt from a library whose entries span the sensors' noise ...
    spread = rng.uniform(0.0005, 0.02, 80)
    slope = depth_slope(_entries(spread, rng)[:, 2], spread)
    assert slope < 0  # a noisier face stands prouder: the point lies deeper behind it
    # ... and moves the offsets of quiet entries (1 mm) to a noisy query (15 mm).
    quiet = np.full(6, 0.001)
    gp_t = _entries(quiet, rng)
    pts, truth = _grip(0.015, rng)
    args = ("lever", _frame(pts), gp_t, gp_t, np.ones(6), np.full(6, 0.01), UP)
    kept = TemplateRule().apply(*args)
    moved = TemplateRule().apply(*args, noise=(quiet, 0.015, slope))
    # As measured at 1 mm, the offset puts the grasp point proud of the grip by ~1 sigma.
    assert abs((kept.grasp_point - truth) @ NORMAL) > 0.008
    assert abs((moved.grasp_point - truth) @ NORMAL) < 0.003
    assert np.linalg.norm(moved.grasp_point - truth) < 0.004


def test_same_noise_or_unknown_noise_keeps_the_offsets():
    rng = np.random.default_rng(4)
    gp_t = _entries(np.full(4, 0.005), rng)
    pts, _ = _grip(0.005, rng)
    args = ("lever", _frame(pts), gp_t, gp_t, np.ones(4), np.full(4, 0.01), UP)
    kept = TemplateRule().apply(*args).grasp_point
    same = TemplateRule().apply(*args, noise=(np.full(4, 0.005), 0.005, -1.2)).grasp_point
    unknown = TemplateRule().apply(*args, noise=(np.full(4, np.nan), 0.02, -1.2)).grasp_point
    np.testing.assert_allclose(same, kept, atol=1e-12)
    np.testing.assert_allclose(unknown, kept, atol=1e-12)


def test_depth_slope_is_robust_and_refuses_too_few_entries():
    rng = np.random.default_rng(5)
    sigma = rng.uniform(0.001, 0.02, 200)
    offsets = -0.01 - 1.1 * sigma + rng.normal(0.0, 0.002, 200)
    offsets[:20] = 0.05  # a tenth of entries far off (a cluster that was not the handle)
    assert depth_slope(offsets, sigma) == pytest.approx(-1.1, abs=0.15)
    assert np.isnan(depth_slope(offsets[:5], sigma[:5]))
    assert np.isnan(depth_slope(offsets, np.full(200, 0.004)))
    entry, query = noise_depth(np.array([0.002, np.nan]), 0.01, -1.0)
    np.testing.assert_allclose(entry, [-0.002, 0.0])
    np.testing.assert_allclose(query, [-0.01, 0.0])
