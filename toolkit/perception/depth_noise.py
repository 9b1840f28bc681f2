"""Depth noise of a structured-light sensor (Kinect v1), as measured by Nguyen, Izadi and
Lovell (2012), "Modeling Kinect sensor noise for improved 3D reconstruction and tracking".

The generator draws its scan noise from these functions and the pipeline sets its
thresholds from them, so the two cannot drift apart. Depths z in metres along the optical
axis, incidence angles theta in radians between the ray and the surface normal.
"""
from __future__ import annotations

import numpy as np

#: Kinect v1 defaults: focal length (px) of the 640x480 depth image, projector-camera
#: baseline (m), disparity resolution (1/8 px).
KINECT_FOCAL_PX = 580.0
KINECT_BASELINE = 0.075
KINECT_DISPARITY_SUBPIXEL = 8


def axial_sigma(z: np.ndarray, theta: np.ndarray | float = 0.0) -> np.ndarray:
    """σz (m) of Nguyen et al.: 0.0012 + 0.0019 (z - 0.4)², plus their term beyond 60°."""
    z = np.asarray(z)
    theta = np.asarray(theta)
    s = 0.0012 + 0.0019 * (z - 0.4) ** 2
    if theta.ndim == 0 and theta <= np.radians(60):
        return s  # one angle below the oblique regime: no per-pixel term to evaluate
    with np.errstate(divide="ignore", invalid="ignore"):
        extra = 0.0001 / np.sqrt(np.maximum(z, 1e-6)) * theta**2 / np.maximum(np.pi / 2 - theta, 1e-3) ** 2
    return s + np.where(theta > np.radians(60), extra, 0.0)


def lateral_sigma_px(theta: np.ndarray) -> np.ndarray:
    """σL (pixels) of Nguyen et al.: 0.8 + 0.035 θ/(π/2 - θ)."""
    return 0.8 + 0.035 * theta / np.maximum(np.pi / 2 - theta, 1e-3)


def disparity_step(z: np.ndarray, focal_px: float = KINECT_FOCAL_PX, baseline: float = KINECT_BASELINE,
                   subpixel: int = KINECT_DISPARITY_SUBPIXEL) -> np.ndarray:
    """Depth (m) between two adjacent disparity levels at depth z: z² / (f·b·subpixel),
    from z = f·b / d with d quantised to 1/subpixel pixel."""
    z = np.asarray(z)
    return z * z / (focal_px * baseline * subpixel)


def depth_noise(z: np.ndarray, focal_px: float = KINECT_FOCAL_PX, baseline: float = KINECT_BASELINE,
                subpixel: int = KINECT_DISPARITY_SUBPIXEL) -> np.ndarray:
    """Standard deviation (m) of a frontal surface's measured depth at z: the axial σ and
    the quantisation step's uniform error (step / √12) combined."""
    step = disparity_step(z, focal_px, baseline, subpixel)
    sigma = axial_sigma(z)
    return np.sqrt(sigma * sigma + step * step / 12.0)


def noise_threshold(z: np.ndarray, floor: float, k: float, focal_px: float = KINECT_FOCAL_PX,
                    baseline: float = KINECT_BASELINE, subpixel: int = KINECT_DISPARITY_SUBPIXEL) -> np.ndarray:
    """A distance test (m) at depth z (m) that widens with the sensor: k times depth_noise
    there, never below floor."""
    return np.maximum(floor, k * depth_noise(z, focal_px, baseline, subpixel))
