"""The depth noise σ(z) of an organised scan, estimated from the scan alone.

A scan of a room is mostly planar (door leaf, wall, floor, casing faces), and on a plane the
inverse depth 1/z is exactly linear in the pixel coordinates. The second difference of 1/z
over three pixels `lag` apart along a row or a column, q(u-lag) - 2q(u) + q(u+lag), is
therefore zero on a plane whatever its slant, and on a noisy plane it has variance 6·σ_q²
once the noise at pixels `lag` apart is uncorrelated (a stereo matcher correlates its noise
over its window, a few pixels: a short lag would see only part of it). Multiplied by z² it
is in depth units. Per band of depth, the median of its absolute value gives σ(z) robustly
(samples across a depth edge or a handle are large and few); σ(z) = c0 + c2·z² is then
fitted to the bands. This is what lets a PCD from an unknown camera get thresholds of its
own noise.
"""
from __future__ import annotations

import numpy as np

from .noise import NoiseModel

MAD_TO_SIGMA = 1.4826  # Gaussian σ per median absolute value of a zero-mean variable
SECOND_DIFFERENCE_VAR = 6.0  # Var(a - 2b + c) / σ² for independent a, b, c


def _sampled_inverse_depth(depth: np.ndarray, valid: np.ndarray, step: int
                           ) -> tuple[np.ndarray, np.ndarray] | None:
    """(every step-th row, every step-th column transposed) of 1/z (NaN without a return),
    from the valid pixels' corner on; None without a valid pixel. Only those rows and
    columns are sampled by second_differences: 1/z is computed on them alone."""
    rows, cols = np.flatnonzero(valid.any(axis=1)), np.flatnonzero(valid.any(axis=0))
    if len(rows) == 0:
        return None
    # The sampling grid starts at the valid pixels' corner, not the image's: the same scan
    # delivered unorganised and projected back to a cropped range image samples the same
    # pixels and gets the same estimate.
    depth, valid = depth[rows[0]:, cols[0]:], valid[rows[0]:, cols[0]:]

    def inverse(d, v):
        d = np.asarray(d, np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            q = 1.0 / d  # what the pixels without a return give is overwritten
        q[~(v & (d > 0))] = np.nan
        return q
    return inverse(depth[::step], valid[::step]), np.ascontiguousarray(inverse(depth[:, ::step], valid[:, ::step]).T)


def _second_difference_images(q_rows: np.ndarray, q_cols: np.ndarray, lag: int, step: int
                              ) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(middle 1/z, second difference of 1/z)] per direction, images of the samples `lag`
    apart on every `step`-th pixel of _sampled_inverse_depth's images (NaN where a pixel has
    no return); a direction too short for the lag is left out."""
    out = []
    for img in (q_rows, q_cols):
        if img.shape[1] <= 2 * lag:
            continue
        a, b, c = img[:, : -2 * lag : step], img[:, lag:-lag:step], img[:, 2 * lag :: step]
        out.append((b, a - 2.0 * b + c))
    return out


def _second_differences_of(q_rows: np.ndarray, q_cols: np.ndarray, lag: int, step: int
                           ) -> tuple[np.ndarray, np.ndarray]:
    """second_differences from _sampled_inverse_depth's images."""
    zs, es = [], []
    for b, d in _second_difference_images(q_rows, q_cols, lag, step):
        ok = np.isfinite(d)
        z = 1.0 / b[ok]
        zs.append(z)
        es.append(np.abs(d[ok]) * z * z)
    if not zs:
        return np.empty(0), np.empty(0)
    return np.concatenate(zs), np.concatenate(es)


def second_differences(depth: np.ndarray, valid: np.ndarray, lag: int = 12, step: int = 4
                       ) -> tuple[np.ndarray, np.ndarray]:
    """(z (M,), e (M,)): depth (m) at each sample's middle pixel and |second difference of
    1/z| · z² (m), over triplets `lag` pixels apart along rows and along columns, on every
    `step`-th pixel. depth: (H, W) z (m) along the optical axis; valid: (H, W) bool."""
    q = _sampled_inverse_depth(depth, valid, step)
    if q is None:
        return np.empty(0), np.empty(0)
    return _second_differences_of(*q, lag, step)


def estimate_noise(points: np.ndarray, valid: np.ndarray, lag: int = 12, step: int = 4, band: float = 0.25,
                   min_samples: int = 200) -> NoiseModel:
    """σ(z) of an organised scan (see the module docstring). points: (H, W, 3) optical frame
    (m), only z is used; valid: (H, W) bool. lag, step: see second_differences; band: width
    (m) of the depth bands; min_samples: bands with fewer samples are left out.
    Returns a NoiseModel with source "estimate", or NoiseModel.none(reason) when no band
    has enough samples."""
    z, e = second_differences(points[..., 2], valid, lag, step)
    keep = np.isfinite(z) & (z > 0)
    z, e = z[keep], e[keep]
    if len(z) < min_samples:
        return NoiseModel.none("too few pixels with a return to estimate the depth noise")
    order = np.argsort(z, kind="stable")
    z, e = z[order], e[order]
    edges = np.arange(np.floor(z[0] / band) * band, z[-1] + band, band)
    cuts = np.searchsorted(z, edges)
    zs, ss, ns = [], [], []
    for i0, i1 in zip(cuts[:-1], cuts[1:]):
        if i1 - i0 < min_samples:
            continue
        zs.append(float(np.median(z[i0:i1])))
        ss.append(MAD_TO_SIGMA * float(np.median(e[i0:i1])) / np.sqrt(SECOND_DIFFERENCE_VAR))
        ns.append(i1 - i0)
    if not zs:
        return NoiseModel.none("no depth band with enough pixels to estimate the depth noise")
    zs, ss, ns = np.asarray(zs), np.asarray(ss), np.asarray(ns, np.float64)
    if not np.any(ss > 0):
        # Rendered or filtered depth with no measurable noise: the fixed floors alone apply.
        return NoiseModel((0.0, 0.0, 0.0), "estimate", detail={"bands": len(zs), "samples": int(ns.sum()),
                                                               "reason": "no measurable depth noise"})
    zs, ss, ns = zs[ss > 0], ss[ss > 0], ns[ss > 0]
    terms = (0, 2) if len(zs) >= 2 and np.ptp(zs) > band else (0,)
    return NoiseModel.fit(zs, ss, weights=ns, terms=terms, source="estimate",
                          detail={"bands": len(zs), "samples": int(ns.sum()), "lag_px": lag})


def _median_abs(d: np.ndarray) -> tuple[int, float]:
    """(count, median) of |d| over the entries of d (M,) that are not NaN (second differences of
    finite 1/z, never infinite; d is overwritten):
    np.median's value over them (the middle one, or the mean of the two middle ones), without
    gathering them first: the NaN sort after every number in a partition."""
    np.abs(d, out=d)
    n = len(d) - int(np.count_nonzero(np.isnan(d)))
    if n == 0:
        return 0, float("nan")
    kth = [n // 2 - 1, n // 2] if n % 2 == 0 else [n // 2]
    d.partition(kth)
    return n, float(np.mean(d[kth[0]:kth[-1] + 1]))


def box_profile(width: float, lags: np.ndarray) -> np.ndarray:
    """(L,) σ of the second difference at each lag over its σ at an uncorrelated lag, for noise
    averaged over a box `width` pixels wide (correlation along a row 1 − d/width for d < width);
    width and lags broadcast ((K, 1) widths: (K, L) profiles)."""
    width = np.maximum(np.asarray(width, np.float64), 1e-9)

    def rho(d):
        return np.clip(1.0 - d / width, 0.0, None)
    return np.sqrt((SECOND_DIFFERENCE_VAR - 8.0 * rho(lags) + 2.0 * rho(2.0 * lags)) / SECOND_DIFFERENCE_VAR)


def correlation_width(points: np.ndarray, valid: np.ndarray, max_lag: int = 8, reference_lag: int = 12,
                      step: int = 4, min_samples: int = 200) -> float | None:
    """Width (pixels) of the box over which the scan's depth noise is correlated (1: white), or
    None with too few samples. The median |second difference| of 1/z grows with the lag while the
    three pixels share noise (see the module docstring), and stays flat once they do not; its
    ratio to the value at reference_lag (uncorrelated) at lags 1..max_lag is fitted with
    box_profile over widths 1..reference_lag. points: (H, W, 3) optical frame (m), only z is used;
    valid: (H, W) bool."""
    q = _sampled_inverse_depth(points[..., 2], valid, step)
    if q is None:
        return None
    med = {}
    for lag in (reference_lag, *range(1, max_lag + 1)):
        # In inverse-depth units (|second difference of 1/z|), so that near and far samples
        # of one lag are alike.
        n, m = _median_abs(np.concatenate([d.ravel() for _, d in _second_difference_images(*q, lag, step)] or
                                          [np.empty(0)]))
        if n < min_samples:
            return None
        med[lag] = m
    if med[reference_lag] <= 0:
        return None
    lags = np.arange(1, max_lag + 1, dtype=np.float64)
    ratio = np.array([med[int(d)] for d in lags]) / med[reference_lag]
    ratio = np.log(np.clip(ratio, 1e-3, None))
    widths = np.arange(1.0, reference_lag + 0.25, 0.25)
    # All widths at once: (widths, lags) profiles.
    misfit = np.sum((ratio - np.log(box_profile(widths[:, None], lags))) ** 2, axis=1)
    return float(widths[int(np.argmin(misfit))])
