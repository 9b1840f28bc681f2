"""The noise gate: whether a handle cluster's shape stands out of the scan's depth noise, so
that its type can be told (else the pipeline answers unknown_handle with the reason).

A cluster is read when its standoff (95th percentile of its heights above the door) reaches
1 / max_noise_ratio σ, or when its bulk (the median of its heights) reaches min_median_sigmas
σ, σ the scan's depth noise at the handle's median depth. The tail alone cannot tell a handle
seen far off from noise: spatially correlated noise (active stereo) raises patches of the
leaf past the handle stage's floor, and a large patch has a few points out in its tail, where
a handle's grip has few points of its own. The bulk can: the points of a patch that crossed
the floor stand just past it, those of a handle at its grip.
"""
from __future__ import annotations

import numpy as np

from .config import NoiseConfig
from .records import Observation


def noise_ratio(obs: Observation) -> float:
    """The scan's depth noise sigma at the handle's median depth over the handle's standoff
    (95th percentile of its heights above the door): past a fraction of one, the handle's
    shape is lost in the noise. 0 when the noise is unknown."""
    sigma, standoff = obs.handle_noise()
    if sigma is None or len(obs.handle.heights) == 0:
        return 0.0
    return sigma / max(standoff, 1e-6)


def median_sigmas(obs: Observation) -> float:
    """The median of the handle's heights above the door over the scan's depth noise σ at the
    handle's median depth; inf when the noise is unknown or nil."""
    sigma, _ = obs.handle_noise()
    if not sigma or len(obs.handle.heights) == 0:
        return float("inf")
    return float(np.median(obs.handle.heights)) / sigma


def too_noisy(obs: Observation, config: NoiseConfig) -> str | None:
    """The unknown_handle reason when the handle's shape is lost in the depth noise (see the
    module), else None."""
    ratio = noise_ratio(obs)
    if ratio <= config.max_noise_ratio:
        return None
    bulk = median_sigmas(obs)
    if bulk >= config.min_median_sigmas:
        return None
    return (f"the depth noise at the handle is {ratio:.2f} of its standoff (above {config.max_noise_ratio:g}) "
            f"and its median height {bulk:.2f} sigma (under {config.min_median_sigmas:g}): its shape cannot be told")
