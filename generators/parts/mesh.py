"""Small mesh primitives for handle hardware (metres), built with trimesh.

Pure functions; the solids they return are watertight `trimesh.Trimesh` objects with
outward normals, the outlines (N, 2) arrays. Triangle counts stay in the hundreds to low
thousands: scenes are rendered many times per dataset, and real hardware is smooth enough
that finer tessellation buys nothing at depth-sensor resolution.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

Caps = tuple[str, str]


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _outward(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    # Constructions below fix the winding only up to a global flip; a negative signed
    # volume means the normals point inward.
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def hull(points: np.ndarray) -> trimesh.Trimesh:
    """Convex hull of (N, 3) points, as a watertight mesh."""
    return _outward(trimesh.convex.convex_hull(np.asarray(points, float)))


# --- 2-D outlines ---------------------------------------------------------------------

def circle(radius: float, segments: int = 24) -> np.ndarray:
    """(segments, 2) counter-clockwise points on a circle about the origin."""
    t = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    return radius * np.column_stack([np.cos(t), np.sin(t)])


def rounded_rect(width: float, height: float, radius: float, corner_segments: int = 4) -> np.ndarray:
    """Counter-clockwise outline of a width × height rectangle (centred) with corner radius."""
    r = float(np.clip(radius, 1e-5, 0.5 * min(width, height) - 1e-6))
    hx, hy = 0.5 * width - r, 0.5 * height - r
    pts = []
    for k, (cx, cy) in enumerate([(hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy)]):
        t = np.linspace(0.0, 0.5 * np.pi, corner_segments + 1) + k * 0.5 * np.pi
        pts.append(np.column_stack([cx + r * np.cos(t), cy + r * np.sin(t)]))
    return np.concatenate(pts)


# --- solids of revolution about z -----------------------------------------------------

def revolve(profile: np.ndarray, sections: int = 32) -> trimesh.Trimesh:
    """Solid of revolution about the z axis.

    profile: (N, 2) points (radius, z), running from the axis (r = 0) outward and back to
    the axis; endpoints are forced onto the axis so the result is closed.
    """
    p = np.asarray(profile, float).copy()
    p[[0, -1], 0] = 0.0
    keep = np.r_[True, np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9]
    return _outward(trimesh.creation.revolve(p[keep], sections=sections))


def tapered_cylinder(r0: float, r1: float, z0: float, z1: float, *, chamfer: float = 0.0,
                     sections: int = 24) -> trimesh.Trimesh:
    """Cylinder along z from z0 (radius r0) to z1 (radius r1), the top edge chamfered."""
    c = float(np.clip(chamfer, 0.0, 0.5 * min(r1, z1 - z0)))
    prof = [(0.0, z0), (r0, z0), (r1, z1 - c)]
    if c > 0:
        prof.append((r1 - c, z1))
    prof.append((0.0, z1))
    return revolve(np.array(prof), sections)


def arc2d(center: Sequence[float], r: float, a0: float, a1: float, segments: int = 5) -> np.ndarray:
    """(segments + 1, 2) points of a circular arc about `center` from angle a0 to a1 (rad),
    in the (radius, z) plane of a profile; used to fillet profile corners."""
    t = np.linspace(a0, a1, segments + 1)
    return np.column_stack([center[0] + r * np.cos(t), center[1] + r * np.sin(t)])


# --- boxes and plates -----------------------------------------------------------------

def rounded_box(extents: Sequence[float], radius: float, center: Sequence[float] = (0, 0, 0),
                subdivisions: int = 1) -> trimesh.Trimesh:
    """Box with all edges filleted by `radius`: hull of eight corner spheres. Convex."""
    e = np.asarray(extents, float)
    r = float(np.clip(radius, 1e-4, 0.5 * e.min() - 1e-6))
    sphere = trimesh.creation.icosphere(subdivisions=subdivisions, radius=r).vertices
    h = 0.5 * e - r
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    pts = (corners[:, None, :] + sphere[None]).reshape(-1, 3)
    return hull(pts + np.asarray(center, float))


def rounded_slab(width: float, height: float, thickness: float, corner_radius: float,
                 bevel: float, center_xy: Sequence[float] = (0.0, 0.0), z0: float = 0.0,
                 corner_segments: int = 4) -> trimesh.Trimesh:
    """Plate lying on z = z0 with a rounded-rectangle outline (width along x, height along
    y) and its front edge bevelled by `bevel` (a 45-degree chamfer). Convex."""
    b = float(np.clip(bevel, 0.0, 0.6 * thickness))
    outline = rounded_rect(width, height, corner_radius, corner_segments)
    inner = rounded_rect(width - 2 * b, height - 2 * b, max(corner_radius - b, 1e-4), corner_segments)
    rings = [np.column_stack([outline, np.full(len(outline), z)]) for z in (z0, z0 + thickness - b)]
    rings.append(np.column_stack([inner, np.full(len(inner), z0 + thickness)]))
    pts = np.concatenate(rings)
    pts[:, :2] += np.asarray(center_xy, float)
    return hull(pts)


# --- swept tubes ----------------------------------------------------------------------

def rounded_polyline(points: Sequence[Sequence[float]], bend_radius: float,
                     quarter_segments: int = 6) -> tuple[np.ndarray, list[int]]:
    """Replace each interior corner of a 3-D polyline by a circular arc of `bend_radius`
    (shrunk where the adjacent segments are too short).

    Returns the dense path (N, 3) and, per corner, the index of the arc's middle point
    (where the path is split into convex collision pieces).
    """
    p = np.asarray(points, float)
    out, mids = [p[0]], []
    for k in range(1, len(p) - 1):
        d0, d1 = _unit(p[k] - p[k - 1]), _unit(p[k + 1] - p[k])
        theta = float(np.arccos(np.clip(d0 @ d1, -1.0, 1.0)))
        if theta < 1e-6:
            continue
        room = 0.5 * min(np.linalg.norm(p[k] - p[k - 1]), np.linalg.norm(p[k + 1] - p[k]))
        t = min(bend_radius * np.tan(0.5 * theta), room)
        r = t / np.tan(0.5 * theta)
        a = p[k] - d0 * t
        n = _unit(d1 - (d1 @ d0) * d0)
        n_seg = max(2, int(np.ceil(theta / (0.5 * np.pi) * quarter_segments)))
        phi = np.linspace(0.0, theta, n_seg + 1)
        arc = a + r * (np.sin(phi)[:, None] * d0 + (1 - np.cos(phi))[:, None] * n)
        for i, q in enumerate(arc):
            if np.linalg.norm(q - out[-1]) > 1e-9:
                out.append(q)
            if i == n_seg // 2:
                mids.append(len(out) - 1)
    if np.linalg.norm(p[-1] - out[-1]) > 1e-9:
        out.append(p[-1])
    return np.array(out), mids


def arclength(path: np.ndarray) -> np.ndarray:
    """(N,) cumulative length along a polyline, starting at 0."""
    return np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))]


def _frames(path: np.ndarray, up: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    # Rotation-minimising frames (parallel transport) keep a non-round section from
    # twisting around bends.
    seg = np.diff(path, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    tan = np.vstack([seg[:1], seg[:-1] + seg[1:], seg[-1:]])
    tan /= np.linalg.norm(tan, axis=1, keepdims=True)
    u = np.empty_like(tan)
    u[0] = _unit(up - (up @ tan[0]) * tan[0])
    for i in range(1, len(tan)):
        axis = np.cross(tan[i - 1], tan[i])
        s, c = np.linalg.norm(axis), float(tan[i - 1] @ tan[i])
        prev = u[i - 1]
        if s > 1e-12:
            k = axis / s
            prev = prev * c + np.cross(k, prev) * s + k * (k @ prev) * (1 - c)
        u[i] = _unit(prev - (prev @ tan[i]) * tan[i])
    return tan, u, np.cross(tan, u)


def sweep(section: np.ndarray, path: np.ndarray, *, up: Sequence[float], scale=None,
          caps: Caps = ("flat", "round"), cap_segments: int = 4,
          pieces: Sequence[tuple[int, int]] | None = None) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """Sweep a closed 2-D `section` (M, 2, star-shaped about its origin) along `path`.

    The section's first coordinate runs along `up` (projected off the path tangent), the
    second along tangent × up. scale: None, (N,) or (N, 2) per-point factors (tapers).
    caps: per end, "flat" (a flat face) or "round" (a dome as deep as the half section).
    pieces: inclusive path-index ranges; each becomes one convex collision hull (end caps
    go with the first / last piece). Returns (visual mesh, collision hulls).
    """
    sec = np.asarray(section, float)
    path = np.asarray(path, float)
    n = len(path)
    sc = np.ones((n, 2)) if scale is None else np.broadcast_to(
        np.asarray(scale, float).reshape(n, -1), (n, 2))
    tan, u, v = _frames(path, np.asarray(up, float))

    def ring(i: int, offset: float, f: float) -> np.ndarray:
        loc = sec * sc[i] * f
        return path[i] + offset * tan[i] + loc[:, :1] * u[i] + loc[:, 1:] * v[i]

    half = 0.5 * np.ptp(sec, axis=0).mean()
    rings, tips = [ring(i, 0.0, 1.0) for i in range(n)], []
    start, end = [], []
    for side, i, sign in ((0, 0, -1.0), (1, n - 1, 1.0)):
        if caps[side] == "round":
            depth = half * sc[i].mean()
            phi = np.linspace(0.0, 0.5 * np.pi, cap_segments + 1)[1:-1]
            dome = [ring(i, sign * depth * np.sin(a), np.cos(a)) for a in phi]
            tip = path[i] + sign * depth * tan[i]
        else:
            dome, tip = [], path[i]
        (start if side == 0 else end).extend(dome)
        tips.append(tip)
    all_rings = start[::-1] + rings + end
    m, k = len(sec), len(all_rings)
    verts = np.vstack(all_rings + [tips[0][None], tips[1][None]])
    j = np.arange(m)
    faces = []
    for r in range(k - 1):
        a, b = r * m + j, (r + 1) * m + j
        a1, b1 = r * m + (j + 1) % m, (r + 1) * m + (j + 1) % m
        faces += [np.column_stack([a, b, b1]), np.column_stack([a, b1, a1])]
    t0, t1 = k * m, k * m + 1
    # The end fans wound as the side quads are (both face one way for either orientation
    # of the section), so that the signed volume tells which way the whole mesh faces.
    faces.append(np.column_stack([np.full(m, t0), j, (j + 1) % m]))
    faces.append(np.column_stack([np.full(m, t1), (k - 1) * m + (j + 1) % m, (k - 1) * m + j]))
    mesh = _outward(trimesh.Trimesh(verts, np.vstack(faces), process=False))

    hulls = []
    for lo, hi in pieces or [(0, n - 1)]:
        pts = list(rings[lo:hi + 1])
        if lo == 0:
            pts += start + [tips[0][None]]
        if hi == n - 1:
            pts += end + [tips[1][None]]
        hulls.append(hull(np.vstack(pts)))
    return mesh, hulls


def split_pieces(n: int, cuts: Sequence[int]) -> list[tuple[int, int]]:
    """Inclusive index ranges covering 0..n-1, cut at the given indices (shared by the two
    neighbouring pieces so that the hulls overlap without gaps)."""
    bounds = [0, *sorted(cuts), n - 1]
    return [(a, b) for a, b in zip(bounds[:-1], bounds[1:]) if b > a]
