"""The noise gate (recognition.noise_gate) on synthetic stereo-like doors whose truth is known:
a lever standing under 4 σ of correlated depth noise is read, patches of that noise alone on a
leaf without a handle are not."""
import pytest

from test_handle_noise import stereo_like_door
from toolkit.recognition.noise_gate import noise_ratio, too_noisy
from toolkit.recognition.pipeline import DoorPipeline, load_pipeline_config

SIGMA = 0.024  # σ (m) at the leaf's 2 m: the lever's 6 cm are 2.5 σ


@pytest.fixture(scope="module")
def pipe():
    cfg = load_pipeline_config()
    noise = cfg.noise.model_copy(update={"source": "config", "coefficients": (0.0, 0.0, SIGMA / 4.0)})
    return DoorPipeline(cfg.model_copy(update={"noise": noise}))


def test_a_lever_under_4_sigma_of_correlated_noise_is_read(pipe):
    """Its standoff is under 4 σ (the standoff test alone called it unknown), its cluster lies
    on the lever, and its bulk and excess let it through."""
    cloud, lever = stereo_like_door(handle=True, seed=5, sigma=SIGMA)
    obs = pipe.observe(cloud)
    assert lever.reshape(-1)[obs.handle.pixels].mean() > 0.9
    assert noise_ratio(obs) > pipe.config.noise.max_noise_ratio
    assert too_noisy(obs, pipe.config.noise) is None


@pytest.mark.parametrize("seed", [3, 5, 7])
def test_patches_of_noise_alone_under_4_sigma_are_unknown(pipe, seed):
    """A leaf without a handle: what the handle stage returns is noise; under 4 σ of standoff the
    pipeline says its type cannot be told, whether the patch is large (its median at the floor)
    or small (its excess on few points)."""
    cloud, lever = stereo_like_door(handle=False, seed=seed, sigma=SIGMA)
    assert not lever.any()
    res = pipe.run(cloud)
    assert res.status == "unknown_handle" and res.type is None
    assert "of its standoff (above" in res.error and "cannot be told" in res.error
    assert "correlation is unknown" not in res.error
