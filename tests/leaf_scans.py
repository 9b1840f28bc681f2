"""Synthetic organised scans of a door leaf seen square-on, shared by the recognition-rule tests:
the answer is known by construction, so the tests compare against it and not against the code."""
from __future__ import annotations

import numpy as np

from toolkit.cloud import PointCloud

LEAF, WALL, METAL, GRIP = [200, 180, 150], [90, 90, 90], [150, 150, 155], [60, 60, 60]
H, W, F, Z = 480, 640, 580.0, 1.2  # a VGA pinhole (focal 580 px) 1.2 m from the leaf


def leaf_grid() -> tuple[np.ndarray, np.ndarray]:
    """Each pixel's (x, y) on the leaf plane z = Z, camera optical frame (m), shapes (H, W)."""
    rows, cols = np.mgrid[0:H, 0:W]
    return (cols - W / 2) / F * Z, (rows - H / 2) / F * Z


def leaf_scan(grip: np.ndarray, mount: np.ndarray, grip_proud: float = 0.055,
              mount_proud: float = 0.008, mount_colour: bool = True) -> PointCloud:
    """The scan of a leaf (|x - 0.05| <= 0.4 m) in front of a wall 2 cm behind it, with a grip
    `grip_proud` and a mounting `mount_proud` in front of it; grip and mount are (H, W) masks
    from `leaf_grid`. The mounting is metal-coloured unless `mount_colour` is False (the leaf's
    own colour)."""
    x, _ = leaf_grid()
    leaf = np.abs(x - 0.05) <= 0.4
    depth = np.where(leaf, Z - np.where(grip, grip_proud, np.where(mount, mount_proud, 0.0)), Z + 0.02)
    col = np.where(leaf[..., None], LEAF, WALL)
    if mount_colour:
        col = np.where(mount[..., None], METAL, col)
    col = np.where(grip[..., None], GRIP, col)
    rows, cols = np.mgrid[0:H, 0:W]
    xn, yn = (cols - W / 2) / F, (rows - H / 2) / F
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    return PointCloud(pts, col.reshape(-1, 3).astype(np.uint8), pixels=np.arange(H * W), image_shape=(H, W))


class FixedRecogniser:
    """A stand-in classifier that answers every handle with the same probabilities over
    (knob, lever, pull_handle, push_bar): a rule's test gives it the wrong answer to overrule."""

    TYPES = np.array(["knob", "lever", "pull_handle", "push_bar"])

    def __init__(self, library, proba):
        self.library, self.proba = library, np.asarray(proba, dtype=float)

    def predict(self, d, f, colour=True):
        return self.TYPES[[int(self.proba.argmax())]], np.array([self.proba.max()])

    def predict_proba(self, d, f, colour=True):
        return self.TYPES, self.proba[None]
