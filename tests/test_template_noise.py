"""Template transfer between scans of different depth noise (recognition.parameters:
noise_depth, depth_curve, TemplateRule's noise), on synthetic grips whose grasp point is
known: the handle box's front face is a percentile of noisy depths, so it stands prouder the
noisier the scan. Camera optical frame, metres."""
import numpy as np

from toolkit.recognition.parameters import TemplateRule, depth_curve, handle_frame, noise_depth, to_template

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
    # The curve is learnt from a library whose entries span the sensors' noise ...
    spread = rng.uniform(0.0005, 0.02, 200)
    curve = depth_curve(_entries(spread, rng)[:, 2], spread, 5)
    assert curve[1][-1] < curve[1][0]  # a noisier face stands prouder: the point lies deeper behind it
    # ... and moves the offsets of quiet entries (1 mm) to a noisy query (15 mm).
    quiet = np.full(6, 0.001)
    gp_t = _entries(quiet, rng)
    pts, truth = _grip(0.015, rng)
    args = ("lever", _frame(pts), gp_t, gp_t, np.ones(6), np.full(6, 0.01), UP)
    kept = TemplateRule().apply(*args)
    moved = TemplateRule().apply(*args, noise=(quiet, 0.015, curve))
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
    curve = (np.array([0.002, 0.02]), np.array([-0.01, -0.03]))
    same = TemplateRule().apply(*args, noise=(np.full(4, 0.005), 0.005, curve)).grasp_point
    unknown = TemplateRule().apply(*args, noise=(np.full(4, np.nan), 0.02, curve)).grasp_point
    no_curve = TemplateRule().apply(*args, noise=(np.full(4, 0.001), 0.02, None)).grasp_point
    for p in (same, unknown, no_curve):
        np.testing.assert_allclose(p, kept, atol=1e-12)


def test_depth_curve_follows_a_bent_trend_and_refuses_too_few_entries():
    rng = np.random.default_rng(5)
    sigma = rng.uniform(0.001, 0.02, 800)
    # Steeper at low noise than at high, as a percentile of a rounded face's noisy depths.
    trend = -0.01 - 0.02 * (1.0 - np.exp(-sigma / 0.008))
    offsets = trend + rng.normal(0.0, 0.002, 800)
    offsets[:80] = 0.05  # a tenth of entries far off (a cluster that was not the handle)
    xs, ys = depth_curve(offsets, sigma, 8)
    np.testing.assert_allclose(ys, -0.01 - 0.02 * (1.0 - np.exp(-xs / 0.008)), atol=0.0015)
    assert depth_curve(offsets[:100], sigma[:100], 8) is None
    assert depth_curve(offsets, np.full(800, 0.004), 8) is None
    entry, query = noise_depth(np.array([0.0, np.nan, 0.5]), 0.01, (np.array([0.002, 0.02]), np.array([-0.01, -0.03])))
    # Read between the curve's points, held at its ends, zero where a noise is unknown.
    np.testing.assert_allclose(entry, [-0.01, 0.0, -0.03])
    q = -0.01 - 0.02 * 8 / 18
    np.testing.assert_allclose(query, [q, 0.0, q])
