"""Minimal oriented bounding box of a point cluster (e.g. a door handle) with a
deterministic axis convention, and transforms between the camera and the cuboid frame.

Frame of a Cuboid: origin at `center`; columns of `rotation` are axes 1-3 sorted by extent,
longest first. Signs (camera optical frame x right, y down, z forward, sensor at the
viewpoint, default the origin):
- axis 3 (thinnest) points towards the viewpoint: axis3 . (viewpoint - center) >= 0;
- axis 1 (longest) points right-or-up: axis1 . (1, -1, 0) >= 0, so a horizontal lever's axis 1
  is +x (right) and a vertical bar's is -y (up);
- axis 2 = axis 3 x axis 1, so that the frame is right-handed (det = +1).
With this convention a key point written in the cuboid frame of one handle lands on the same
part of a similar handle seen in a similar pose.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from ..errors import InputError
from ..geometry.vectors import cross

_AXIS1_REFERENCE = np.array([1.0, -1.0, 0.0]) / np.sqrt(2.0)


@dataclass
class Cuboid:
    """center (3,) metres; rotation (3, 3) columns = unit axes 1-3 (longest first) in the
    points' frame; extents (3,) full side lengths in metres along those axes."""

    center: np.ndarray
    rotation: np.ndarray
    extents: np.ndarray

    def corners(self) -> np.ndarray:
        """(8, 3) corner points; corner i has sign (-1)^bit of i along each axis (bit 0 = axis 1)."""
        bits = (np.arange(8)[:, None] >> np.arange(3)) & 1
        local = (bits * 2 - 1) * (self.extents / 2.0)
        return self.to_world(local)

    def to_local(self, points: np.ndarray) -> np.ndarray:
        """Points (N, 3) or (3,) from the parent frame into the cuboid frame."""
        return (np.asarray(points, dtype=np.float64) - self.center) @ self.rotation

    def to_world(self, local: np.ndarray) -> np.ndarray:
        """Points (N, 3) or (3,) from the cuboid frame back into the parent frame."""
        return np.asarray(local, dtype=np.float64) @ self.rotation.T + self.center

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: points inside the box grown by margin metres on every side."""
        return np.all(np.abs(self.to_local(points)) <= self.extents / 2.0 + margin, axis=-1)


def canonical_axes(rotation: np.ndarray, extents: np.ndarray, center: np.ndarray,
                   viewpoint=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Sort the axes (columns) by extent, longest first, and apply the module's sign convention.
    Returns (rotation (3, 3), extents (3,))."""
    order = np.argsort(-np.asarray(extents), kind="stable")
    r = np.asarray(rotation, dtype=np.float64)[:, order]
    ext = np.asarray(extents, dtype=np.float64)[order]
    # Re-orthonormalise: the box solver's rotation is orthogonal only to ~1e-8.
    a1 = r[:, 0] / np.linalg.norm(r[:, 0])
    a3 = r[:, 2] - (r[:, 2] @ a1) * a1
    a3 /= np.linalg.norm(a3)
    if a3 @ (np.asarray(viewpoint, dtype=np.float64) - center) < 0:
        a3 = -a3
    if a1 @ _AXIS1_REFERENCE < 0:
        a1 = -a1
    return np.column_stack([a1, cross(a3, a1), a3]), ext


def in_plane_axes(points: np.ndarray, normal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(along, across): the principal directions, unit (3,), of points (N, 3) projected on
    the plane of unit normal (3,); along has the larger spread, both are normal to it."""
    q = np.asarray(points, dtype=np.float64)
    q = q - q.mean(axis=0)
    q -= np.outer(q @ normal, normal)
    _, vecs = np.linalg.eigh(q.T @ q)  # ascending: the normal (no spread left), across, along
    return vecs[:, 2], vecs[:, 1]


def fit_cuboid(points: np.ndarray, viewpoint=(0.0, 0.0, 0.0), robust: bool = False) -> Cuboid:
    """Minimal-volume oriented bounding box of (N >= 4, 3) points (metres).

    Uses Open3D's minimal OBB (OrientedBoundingBox.create_from_points_minimal: one box face
    flush with a convex-hull face, the smallest over all faces). robust: let Open3D jitter
    the points so the hull exists for degenerate (e.g. planar) inputs; it is also used as a
    fallback when the plain hull fails. Axes follow the module's convention relative to
    `viewpoint` (3,).
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 4:
        raise InputError(f"fit_cuboid needs (N >= 4, 3) points, got {points.shape}")
    vec = o3d.utility.Vector3dVector(points)
    try:
        obb = o3d.geometry.OrientedBoundingBox.create_from_points_minimal(vec, robust=robust)
    except RuntimeError:
        obb = o3d.geometry.OrientedBoundingBox.create_from_points_minimal(vec, robust=True)
    center = np.asarray(obb.center, dtype=np.float64)
    rotation, extents = canonical_axes(np.asarray(obb.R), np.asarray(obb.extent), center, viewpoint)
    return Cuboid(center=center, rotation=rotation, extents=extents)


def transfer_points(points: np.ndarray, source: Cuboid, target: Cuboid, scale: bool = False) -> np.ndarray:
    """Carry points (N, 3) attached to `source` onto `target`: express them in the source
    cuboid frame and map them out of the target one. scale: also stretch by the extent ratios
    per axis (for handles of different size)."""
    local = source.to_local(points)
    if scale:
        local = local * (target.extents / np.where(source.extents > 0, source.extents, 1.0))
    return target.to_world(local)
