"""Kinect v1 depth noise (Nguyen, Izadi, Lovell 2012) applied to an ideal depth image.

The noise model itself lives in toolkit.perception.depth_noise, shared with the pipeline's
thresholds. Every effect is switched by SensorConfig; with all switches off the output is the ideal
depth rounded to millimetres inside the working range.
"""
from __future__ import annotations

import numpy as np

from generators.config import SensorConfig
from toolkit.perception.depth_noise import axial_sigma, lateral_sigma_px

from .camera import Intrinsics


def incidence_angle(points: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(H, W) angle (rad, float32) between the viewing ray and the surface normal.

    points: (H, W, 3) optical-frame points of the ideal depth; normals from central
    differences of neighbouring pixels, so depth edges give large angles (no return there,
    as on the real sensor).
    """
    p = points.astype(np.float32, copy=False)
    dx = np.empty_like(p)
    dy = np.empty_like(p)
    np.subtract(p[:, 2:], p[:, :-2], out=dx[:, 1:-1])
    np.subtract(p[2:, :], p[:-2, :], out=dy[1:-1, :])
    dx[:, 0] = dx[:, -1] = 0.0
    dy[0, :] = dy[-1, :] = 0.0
    # n = dx × dy, written out: np.cross on (H, W, 3) is several times slower.
    nx = dx[..., 1] * dy[..., 2] - dx[..., 2] * dy[..., 1]
    ny = dx[..., 2] * dy[..., 0] - dx[..., 0] * dy[..., 2]
    nz = dx[..., 0] * dy[..., 1] - dx[..., 1] * dy[..., 0]
    dot = np.abs(nx * p[..., 0] + ny * p[..., 1] + nz * p[..., 2])
    den = np.sqrt((nx * nx + ny * ny + nz * nz) * (p[..., 0] ** 2 + p[..., 1] ** 2 + p[..., 2] ** 2))
    ok = valid & (den > 0)
    cos = np.ones_like(dot)
    np.divide(dot, den, out=cos, where=ok)
    return np.arccos(np.clip(cos, 0.0, 1.0))


def projector_shadow(depth: np.ndarray, valid: np.ndarray, fb: float) -> np.ndarray:
    """(H, W) True where the IR projector (baseline to the right, +x) cannot light the pixel.

    A pixel at column u and depth z is lit from projector column u - f·b/z. Scanning each
    row from the right, a pixel whose projector column is beyond the smallest one seen to
    its right is hidden from the projector by a nearer surface.
    """
    h, w = depth.shape
    with np.errstate(divide="ignore"):
        up = np.where(valid, np.arange(w)[None, :] - fb / np.where(valid, depth, 1.0), np.inf)
    rmin = np.minimum.accumulate(up[:, ::-1], axis=1)[:, ::-1]
    right_min = np.full_like(up, np.inf)
    right_min[:, :-1] = rmin[:, 1:]
    return valid & (up > right_min + 0.5)


def apply_kinect_noise(depth: np.ndarray, intr: Intrinsics, cfg: SensorConfig, rng: np.random.Generator) -> np.ndarray:
    """Ideal metric depth (H, W), metres (≥ 9 m, ≤ 0 or inf: nothing) → uint16 millimetres, 0 = no return.

    The random draws are the same whatever the switches, so turning one effect off does
    not change the others.
    """
    ideal = np.asarray(depth, np.float64)
    valid = (ideal > 0) & np.isfinite(ideal) & (ideal < 9.0)
    z = np.where(valid, ideal, 0.0).astype(np.float32)
    theta = incidence_angle(intr.backproject(z), valid)
    scale = np.float32(cfg.noise_scale)
    h, w = z.shape
    g_u = rng.standard_normal((h, w), dtype=np.float32)
    g_v = rng.standard_normal((h, w), dtype=np.float32)
    g_z = rng.standard_normal((h, w), dtype=np.float32)

    if cfg.lateral_noise and scale > 0:
        # Each pixel reports the depth of a neighbour displaced by N(0, σL) pixels.
        sig = lateral_sigma_px(theta) * scale
        cols = np.clip(np.arange(w, dtype=np.int32)[None, :] + np.rint(g_u * sig).astype(np.int32), 0, w - 1)
        rows = np.clip(np.arange(h, dtype=np.int32)[:, None] + np.rint(g_v * sig).astype(np.int32), 0, h - 1)
        lin = rows * w + cols
        z, valid, theta = z.ravel()[lin], valid.ravel()[lin], theta.ravel()[lin]

    drop = ~valid
    if cfg.grazing_dropout:
        drop |= theta > cfg.max_incidence
    if cfg.projector_shadow:
        drop |= projector_shadow(ideal, ideal < 9.0, intr.fx * cfg.baseline)

    if cfg.axial_noise and scale > 0:
        z = z + g_z * axial_sigma(z, theta).astype(np.float32) * scale
    if cfg.quantization:
        fb = np.float32(intr.fx * cfg.baseline)
        sub = np.float32(cfg.disparity_subpixel)
        disp = np.rint(fb / np.maximum(z, 1e-6) * sub)
        z = fb * sub / np.maximum(disp, 1.0)
    drop |= (z < cfg.min_range) | (z > cfg.max_range)
    mm = np.rint(z * 1000.0)
    mm[drop] = 0
    return mm.astype(np.uint16)
