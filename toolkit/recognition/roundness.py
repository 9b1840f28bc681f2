"""Whether a handle piece's grip is round about a spindle, as a knob's is (`knob.round`,
toolkit/priors.py).

A knob is a body of revolution: the part of it standing proudest of the leaf (its cap) is as
wide every way across its spindle. A lever's grip runs away from its spindle, so its proudest
part is a bar. The classifier reads the whole cluster, in which a few-centimetre piece standing
lower (a plate, a piece of the leaf lifted by the noise) can stand beside the grip and make a
lever's cluster as wide as it is long; its VFH then looks like a knob's. Only the points standing
in the upper half of the cluster's heights are measured here, whose outline is the grip's.

The elongation is the difference of the grip's robust widths (between the `TAIL` and 1 - `TAIL`
quantiles) along its two in-plane principal axes. A round cap's widths differ only by what the
scan does to its outline: the depth noise moves each end of the longer width by up to
`SPAN_NOISE_K` sigma, as in the size gate, and the pixel grid samples each end to within a
pixel's footprint. A grip longer than wide by more than that is not a knob.
"""
from __future__ import annotations

import numpy as np

from ..priors import HANDLE_TYPES, types_with
from .size_gate import SPAN_NOISE_K

# The types whose grip is round about their spindle (`<type>.round`, toolkit/priors.py).
ROUND = types_with("round")
# The widths are read between these quantiles of the points' positions, so that a few stray
# points do not set them.
TAIL = 0.05
MIN_POINTS = 8


def grip_elongation(points: np.ndarray, heights: np.ndarray, normal: np.ndarray, tolerance: float = 0.0) -> float:
    """How much longer than wide the grip is (m): the difference of its widths along its two
    in-plane principal axes. points (N, 3) of the handle cluster (camera frame, m), heights (N,)
    their heights above the door (m), normal (3,) the door's unit normal; the grip is the points
    in the upper half of the heights' range (between their TAIL and 1 - TAIL quantiles), all of
    them when that range is within `tolerance` (m: heights a pixel's footprint apart are one
    level). NaN with fewer than MIN_POINTS grip points."""
    p = np.asarray(points, dtype=np.float64)
    h = np.asarray(heights, dtype=np.float64)
    if len(p) < MIN_POINTS or len(h) != len(p):
        return float("nan")
    lo, hi = np.quantile(h, [TAIL, 1.0 - TAIL])
    grip = p if hi - lo <= tolerance else p[h >= 0.5 * (lo + hi)]
    if len(grip) < MIN_POINTS:
        return float("nan")
    n = np.asarray(normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    q = grip - grip.mean(axis=0)
    q = q - np.outer(q @ n, n)
    _, vectors = np.linalg.eigh(q.T @ q)
    # The two largest principal directions lie in the plane (the third is the normal).
    along = q @ vectors[:, 2:0:-1]
    widths = np.quantile(along, 1.0 - TAIL, axis=0) - np.quantile(along, TAIL, axis=0)
    return float(widths[0] - widths[1])


def round_allows(elongation: float, sigma: float, footprint: float = 0.0,
                 types: tuple[str, ...] = HANDLE_TYPES) -> tuple[str, ...]:
    """The types among `types` a grip of this elongation (m, grip_elongation) allows at depth noise
    sigma (m) and pixel footprint (m, one pixel's size at the handle; NaN taken as 0): all of them,
    but the round types (knobs) when it is longer than wide by more than its two ends' noise and
    sampling, 2 (SPAN_NOISE_K sigma + footprint). A NaN elongation decides nothing."""
    foot = float(footprint) if np.isfinite(footprint) else 0.0
    margin = 2.0 * (SPAN_NOISE_K * max(float(sigma), 0.0) + max(foot, 0.0))
    if not np.isfinite(elongation) or elongation <= margin:
        return tuple(types)
    return tuple(t for t in types if t not in ROUND)
