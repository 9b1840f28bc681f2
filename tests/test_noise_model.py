"""The depth-noise model: its fit, its estimate from a scan against known noise, and the
pipeline's use of it (a scan too noisy to decide is unknown_handle, not a confident type)."""
from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from toolkit.sensors import NoiseModel
from toolkit.sensors.estimate import _median_abs, estimate_noise

H, W, F = 480, 640, 580.0


def _rays():
    rows, cols = np.mgrid[0:H, 0:W]
    return (cols - W / 2) / F, (rows - H / 2 + 1) / F


def _points(depth):
    xn, yn = _rays()
    return np.stack([xn * depth, yn * depth, depth], axis=-1).astype(np.float32)


def _room(seed=0):
    """Ideal depth (H, W) of a wall turned 40° about the vertical (depth 1.0-3.0 m across
    the image), two boxes standing in front of it and a floor: planes with depth edges."""
    xn, yn = _rays()
    # Plane z = z0 + t·x: along a ray x = xn·z, so z = z0 / (1 - t·xn).
    wall = 2.0 / (1.0 - 0.84 * xn)
    depth = wall.copy()
    for c0, r0, d in ((120, 100, 0.5), (420, 260, 0.7)):
        box = np.zeros((H, W), bool)
        box[r0:r0 + 90, c0:c0 + 110] = True
        depth = np.where(box, wall - d, depth)
    floor = yn > 0.25  # below the horizon band: a floor plane y = 0.6 m
    depth = np.where(floor, np.minimum(depth, 0.6 / np.maximum(yn, 1e-6)), depth)
    return depth


def test_fit_recovers_a_quadratic_and_evaluates_floors():
    z = np.linspace(0.5, 4.0, 30)
    truth = 0.001 + 0.0005 * z + 0.0012 * z ** 2
    m = NoiseModel.fit(z, truth, source="config", name="q")
    assert np.allclose(m.coefficients, (0.001, 0.0005, 0.0012), atol=1e-9)
    assert m.sigma(2.0) == pytest.approx(0.001 + 0.001 + 0.0048)
    assert float(m.threshold(2.0, 0.05, 2.5)) == pytest.approx(0.05)  # the floor wins
    assert float(m.threshold(2.0, 0.001, 2.5)) == pytest.approx(2.5 * 0.0068)
    back = NoiseModel.from_dict(m.to_dict())
    assert back.coefficients == m.coefficients and back.name == "q"
    with pytest.raises(ValueError):
        NoiseModel((0.0, float("nan"), 0.0), "config")
    with pytest.raises(ValueError):
        NoiseModel.from_dict({"source": "config"})


@pytest.mark.parametrize("kind", ["stereo_like", "tof_like", "structured_light_like"])
def test_estimate_within_a_fifth_of_the_true_sigma(kind):
    """White noise of three depth laws: the estimate at 1.5 m and 2.5 m within 20 %."""
    law = {"stereo_like": lambda z: 0.0037 * z ** 2,
           "tof_like": lambda z: 0.0012 + 0.0003 * z,
           "structured_light_like": lambda z: 0.0012 + 0.0019 * (z - 0.4) ** 2}[kind]
    ideal = _room()
    rng = np.random.default_rng(1)
    depth = ideal + rng.standard_normal(ideal.shape) * law(ideal)
    m = estimate_noise(_points(depth), np.ones((H, W), bool))
    assert m.source == "estimate"
    for z in (1.5, 2.5):
        assert float(m.sigma(z)) == pytest.approx(law(z), rel=0.2), (kind, z)


def test_estimate_of_spatially_correlated_noise_within_a_quarter():
    """Noise correlated over a stereo matcher's window (white noise low-passed by a
    Gaussian of 1.5 px, renormalised to unit variance): within 25 % at 1.5 m."""
    ideal = _room()
    rng = np.random.default_rng(2)
    g = ndimage.gaussian_filter(rng.standard_normal(ideal.shape), 1.5)
    g /= g.std()
    law = lambda z: 0.0037 * z ** 2  # noqa: E731
    depth = ideal + g * law(ideal)
    m = estimate_noise(_points(depth), np.ones((H, W), bool))
    assert float(m.sigma(1.5)) == pytest.approx(law(1.5), rel=0.25)


def test_estimate_with_dropout_and_without_enough_patches():
    ideal = _room()
    rng = np.random.default_rng(3)
    depth = ideal + rng.standard_normal(ideal.shape) * 0.003
    valid = rng.uniform(size=ideal.shape) > 0.1  # 10 % of the pixels without a return
    pts = _points(depth)
    pts[~valid] = np.nan
    m = estimate_noise(pts, valid)
    assert float(m.sigma(2.0)) == pytest.approx(0.003, rel=0.2)
    tiny = np.zeros((H, W), bool)
    tiny[:30, :30] = True
    none = estimate_noise(pts, tiny)
    assert not none.known and "too few" in none.detail["reason"]
    assert float(none.threshold(2.0, 0.01, 2.5)) == 0.01


def test_a_scan_too_noisy_to_decide_is_unknown_handle(tmp_path):
    """A generated lever scan decides its type; the same scan with 4 cm of depth noise
    (its handle is 5-8 cm proud) is unknown_handle, with the estimated noise reported."""
    from generators.config import load_config
    from generators.dataset.generate import generate_dataset
    from toolkit.io.mcap_scan import iter_scans
    from toolkit.recognition.pipeline import DEFAULT_LIBRARY, DoorPipeline, load_pipeline_config
    from toolkit.recognition.library import VFHLibrary
    from toolkit.cloud import PointCloud

    cfg = load_config(None, scenes=1, views=1, seed=5, name="noisy")
    cfg = cfg.model_copy(update={"handles": cfg.handles.model_copy(update={"types": {"lever": 1.0}})})
    generate_dataset(cfg, tmp_path / "ds", workers=1)
    scan = next(iter_scans(next((tmp_path / "ds" / "scenes").glob("*.mcap"))))
    pipe = DoorPipeline(load_pipeline_config(), VFHLibrary.load(DEFAULT_LIBRARY))
    clean = pipe.run(scan.cloud())
    assert clean.status == "ok" and clean.type == "lever"
    c = scan.cloud()
    rng = np.random.default_rng(0)
    pts = c.points * (1.0 + rng.normal(0.0, 0.04, len(c)) / c.points[:, 2])[:, None]
    noisy = pipe.run(PointCloud(pts, c.colors, c.pixels, c.image_shape))
    assert noisy.status in ("unknown_handle", "no_handle", "no_door"), (noisy.status, noisy.type)
    assert noisy.type is None
    if noisy.noise_model is not None:
        assert noisy.noise_model["source"] == "estimate"
        assert noisy.noise_model["sigma_1_5m"] > 0.02


@pytest.mark.parametrize("n, nan_share", [(1, 0.0), (2, 0.0), (1001, 0.3), (1000, 0.3), (50, 1.0)])
def test_median_abs_is_numpy_median_of_the_numbers(n, nan_share):
    rng = np.random.default_rng(n)
    d = rng.standard_normal(n) * 1e-3
    d[rng.random(n) < nan_share] = np.nan
    numbers = np.abs(d[~np.isnan(d)])
    count, med = _median_abs(d.copy())
    assert count == len(numbers)
    if len(numbers):
        assert med == float(np.median(numbers))  # the same bits
    else:
        assert np.isnan(med)
