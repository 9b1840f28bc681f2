"""The Kinect model against its formulas, and the intrinsics against pybullet's renderer."""
import numpy as np
import pytest

from generators.config import SensorConfig
from generators.sensor import make_sensor
from generators.sensor.camera import Intrinsics
from generators.sensor.kinect import apply_kinect_noise, projector_shadow
from generators.sensor.kinect import axial_sigma, depth_noise, disparity_step, lateral_sigma_px

INTR = Intrinsics.from_sensor(make_sensor(SensorConfig()))


def _plane_depth(z):
    return np.full((INTR.height, INTR.width), z)


def test_axial_sigma_values_from_paper():
    # Nguyen et al.: 1.9 mm at 1 m... the spec quotes 1.9 mm at 1 m and 6.1 mm at 2 m.
    assert axial_sigma(np.array(1.0), np.array(0.3)) == pytest.approx(0.0012 + 0.0019 * 0.36)
    assert axial_sigma(np.array(2.0), np.array(0.3)) == pytest.approx(0.0012 + 0.0019 * 2.56)
    assert lateral_sigma_px(np.array(0.0)) == pytest.approx(0.8)
    # The extra term appears only beyond 60°.
    assert axial_sigma(np.array(1.0), np.radians(70)) > axial_sigma(np.array(1.0), np.radians(59))


@pytest.mark.parametrize("z", [1.0, 1.5, 2.0, 3.0])
def test_axial_noise_statistics_match_model(z):
    cfg = SensorConfig(lateral_noise=False, quantization=False, projector_shadow=False)
    rng = np.random.default_rng(0)
    out = apply_kinect_noise(_plane_depth(z), INTR, cfg, rng).astype(float) / 1000.0
    core = out[10:-10, 10:-10]
    expect = float(axial_sigma(np.array(z), np.array(0.0)))
    # ~280k samples: the std is known to well under 2 %; mm rounding adds 1/12 mm².
    measured = np.sqrt(max(core.var() - (0.001**2) / 12, 0))
    assert measured == pytest.approx(expect, rel=0.03)
    assert core.mean() == pytest.approx(z, abs=2e-4)


@pytest.mark.parametrize("z", [1.0, 2.0, 3.0])
def test_quantisation_steps(z):
    cfg = SensorConfig(axial_noise=False, lateral_noise=False, projector_shadow=False)
    out = apply_kinect_noise(np.linspace(z, z + 0.1, INTR.width)[None].repeat(4, 0), INTR, cfg,
                             np.random.default_rng(0)).astype(float) / 1000.0
    levels = np.unique(out[out > 0])
    steps = np.diff(levels)
    expect = disparity_step(z, INTR.fx, cfg.baseline, cfg.disparity_subpixel)  # ≈ 2.9 mm at 1 m
    assert expect == pytest.approx(z**2 / (8 * INTR.fx * 0.075))  # the Kinect's 7.5 cm baseline
    assert np.median(steps[:3]) == pytest.approx(expect, rel=0.15)


@pytest.mark.parametrize("z", [1.5, 2.0, 3.0])
def test_pipeline_noise_model_matches_the_generated_noise(z):
    # The handle stage's noise floor uses depth_noise: on a frontal plane with axial noise
    # and quantisation on, the measured spread must be what it predicts.
    cfg = SensorConfig(lateral_noise=False, projector_shadow=False)
    out = apply_kinect_noise(_plane_depth(z), INTR, cfg, np.random.default_rng(1)).astype(float) / 1000.0
    core = out[10:-10, 10:-10]
    assert core.std() == pytest.approx(float(depth_noise(z, INTR.fx, cfg.baseline, cfg.disparity_subpixel)), rel=0.1)


def test_range_limits_and_ideal_sensor():
    ideal = SensorConfig(axial_noise=False, lateral_noise=False, quantization=False, grazing_dropout=False,
                         projector_shadow=False)
    d = _plane_depth(1.2345)
    d[:, :100] = 0.5  # too near
    d[:, -100:] = 4.5  # too far
    out = apply_kinect_noise(d, INTR, ideal, np.random.default_rng(0))
    assert (out[:, :100] == 0).all() and (out[:, -100:] == 0).all()
    assert (out[:, 200:400] == 1234).all() or (out[:, 200:400] == 1235).all()


def test_projector_shadow_left_of_foreground():
    d = _plane_depth(2.0)
    d[:, 300:340] = 1.0  # a near post
    sh = projector_shadow(d, np.ones_like(d, bool), INTR.fx * 0.075)
    cols = np.flatnonzero(sh[100])
    # Shadow width on the background = f·b·(1/z_near - 1/z_far) pixels, just left of the post.
    width = INTR.fx * 0.075 * (1 / 1.0 - 1 / 2.0)
    assert cols.max() < 300 and cols.min() > 300 - width - 2
    assert len(cols) == pytest.approx(width, abs=2)


def test_grazing_incidence_dropout():
    # A floor seen at a grazing angle: far rows vanish beyond max_incidence.
    cfg = SensorConfig(axial_noise=False, lateral_noise=False, quantization=False, projector_shadow=False)
    rows = np.arange(INTR.height) - INTR.cy
    h = 0.3  # camera 0.3 m above a floor, looking horizontally
    with np.errstate(divide="ignore"):
        z = np.where(rows > 0, h * INTR.fy / np.maximum(rows, 1e-9), np.inf)
    d = np.repeat(z[:, None], INTR.width, 1)
    out = apply_kinect_noise(np.minimum(d, 3.9), INTR, cfg, np.random.default_rng(0))
    theta_row = np.arctan2(INTR.fy, rows)  # incidence on the floor for the centre column
    grazing = (rows > 2) & (theta_row > cfg.max_incidence + 0.02) & (d[:, 320] < 3.8) & (d[:, 320] > 0.85)
    assert grazing.any() and (out[grazing, 320] == 0).all()


