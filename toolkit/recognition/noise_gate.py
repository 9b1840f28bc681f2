"""The noise gate: whether a handle cluster's shape stands out of the scan's depth noise, so
that its type can be told (else the pipeline answers unknown_handle with the reason).

A cluster is read when its standoff (95th percentile of its heights above the door) reaches
1 / max_noise_ratio σ, σ the scan's depth noise at the handle's median depth. Under that it is
read only when it is more than a patch of the leaf raised by spatially correlated noise (an
active stereo camera's), which the standoff alone cannot tell: a large patch has a few points
out in its tail, a far handle's grip few points of its own. Two things tell them apart. The
bulk: the points of a large patch stand at the floor they crossed, a handle's at its grip, so
the median height must reach min_median_sigmas σ. The excess over that floor (Σ (height/σ −
min_median_sigmas) over the cluster's points, σ·points): a small patch stands as high as a
handle but on few points, so the excess must reach what noise alone, correlated over the
noise model's correlation width, reaches anywhere on the scan with probability gate_alpha
(toolkit.sensors.noise_blobs). A noise model without a measured correlation width leaves the
standoff alone to decide.
"""
from __future__ import annotations

import numpy as np

from ..sensors.noise_blobs import noise_excess_bound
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


def too_noisy(obs: Observation, config: NoiseConfig) -> str | None:
    """The unknown_handle reason when the handle's shape is lost in the depth noise (see the
    module), else None. The search for the excess bound is the scan's points (obs.cloud), or
    the cluster's own points for an observation stored without its cloud."""
    ratio = noise_ratio(obs)
    if ratio <= config.max_noise_ratio:
        return None
    sigma, _ = obs.handle_noise()
    floor = config.min_median_sigmas
    z = obs.handle.heights / sigma
    bulk = float(np.median(z))
    lost = (f"the depth noise at the handle is {ratio:.2f} of its standoff (above {config.max_noise_ratio:g})")
    if bulk < floor:
        return f"{lost} and its median height {bulk:.2f} sigma (under {floor:g}): its shape cannot be told"
    width = obs.noise.correlation_px
    if width is None or not np.isfinite(width):
        return f"{lost} and the noise's correlation is unknown: its shape cannot be told"
    excess = float(np.clip(z - floor, 0.0, None).sum())
    search = len(obs.cloud) if obs.cloud is not None else len(z)
    bound = noise_excess_bound(width, floor, search, config.gate_alpha)
    if excess < bound:
        return (f"{lost} and its excess over {floor:g} sigma ({excess:.1f} sigma x points) is one noise alone "
                f"reaches (bound {bound:.1f}): its shape cannot be told")
    return None
