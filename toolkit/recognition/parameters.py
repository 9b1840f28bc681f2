"""Opening parameters of a recognised handle from its cuboid: the paper's rule and the
template-transfer rule.

Handle frame (a Cuboid, camera optical frame, metres): axis 3 = the door normal toward the
sensor, axis 1 = the longest in-plane direction of the handle points, axis 2 = axis 3 x
axis 1. Signs: a handle lying across the door (|axis1 . toward_hinge| >= |axis1 . up|) has
axis 1 toward the hinge edge, so a lever's free end is at +axis 1 and its spindle at
-axis 1 whatever the door's hand; an upright handle has axis 1 up. Extents are the side
lengths of the points' bounding box in that frame.

Paper's rule: the rotation centre is the cuboid end nearer the spindle plus a type offset,
the grasp point the other end minus alpha * length (0.2 < alpha < 0.5), fixed handles and
knobs take central points. Template rule: library entries store their ground-truth points
in their own handle frame, normalised by the extents along axes 1-2 (the axis-2 value
signed along world up) and as an offset from the front face along axis 3; the values of
the matched entries (median over them) are mapped onto the query's frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, InputError
from ..geometry.vectors import cross
from ..perception.cuboid import Cuboid, fit_cuboid, in_plane_axes

FIXED_TYPES = ("pull_handle", "push_bar")
ALPHA_RANGE = (0.2, 0.5)


def check_alpha(alpha: float) -> float:
    """alpha must lie strictly inside (0.2, 0.5), the paper's range."""
    alpha = float(alpha)
    if not ALPHA_RANGE[0] < alpha < ALPHA_RANGE[1]:
        raise ConfigError(f"alpha = {alpha}: must satisfy {ALPHA_RANGE[0]} < alpha < {ALPHA_RANGE[1]}")
    return alpha


def handle_frame(points: np.ndarray, door_normal: np.ndarray, up: np.ndarray,
                 toward_hinge: np.ndarray | None = None, method: str = "door_aligned",
                 front_percentile: float = 100.0) -> Cuboid:
    """The handle's cuboid in the module's frame (see the module docstring).

    points: (N >= 4, 3) handle points. door_normal: (3,) unit, toward the sensor. up: (3,)
    world up in the camera frame. toward_hinge: (3,) in-plane direction from the handle to
    the hinge edge, or None (then axis 1 of a handle across the door points image-right).
    method: "door_aligned" (axis 3 = door normal, axis 1 = in-plane principal direction) or
    "obb" (fit_cuboid's minimal box; its axis nearest the door normal becomes axis 3).
    front_percentile: the front face (the box's end along axis 3) at this percentile of the
    points' axis-3 coordinates; below 100 the box ignores the farthest-proud noise of a
    depth sensor, whose maximum over hundreds of points stands ~2 sigma out.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or len(p) < 4:
        raise InputError(f"handle_frame needs (N >= 4, 3) points, got {p.shape}")
    n = np.asarray(door_normal, dtype=np.float64)
    n = n / np.linalg.norm(n)
    if method == "obb":
        box = fit_cuboid(p)
        k3 = int(np.argmax(np.abs(box.rotation.T @ n)))
        rest = [k for k in range(3) if k != k3]
        k1 = max(rest, key=lambda k: box.extents[k])
        a3 = box.rotation[:, k3] * np.sign(box.rotation[:, k3] @ n)
        a1 = box.rotation[:, k1]
    elif method == "door_aligned":
        a3 = n
        along, _ = in_plane_axes(p, n)
        a1 = along - (along @ n) * n
    else:
        raise ConfigError(f"cuboid method must be door_aligned or obb, got {method!r}")
    a1 /= np.linalg.norm(a1)
    u = np.asarray(up, dtype=np.float64)
    across = toward_hinge if toward_hinge is not None else cross(u, n)  # image-right
    across = np.asarray(across, dtype=np.float64)
    ref = across if abs(a1 @ across) >= abs(a1 @ u) * np.linalg.norm(across) / np.linalg.norm(u) else u
    if a1 @ ref < 0:
        a1 = -a1
    rot = np.column_stack([a1, cross(a3, a1), a3])
    local = p @ rot
    lo, hi = local.min(axis=0), local.max(axis=0)
    if front_percentile < 100.0:
        hi[2] = np.percentile(local[:, 2], front_percentile)
    return Cuboid(center=rot @ ((lo + hi) / 2.0), rotation=rot, extents=hi - lo)


def _up_sign(cuboid: Cuboid, up: np.ndarray | None) -> float:
    # Axis 2 = axis 3 x axis 1 turns over with axis 1 (toward the hinge): measured along
    # world up instead, a template means the same on a left- and a right-hinged door.
    if up is None:
        return 1.0
    return 1.0 if cuboid.rotation[:, 1] @ np.asarray(up, dtype=np.float64) >= 0 else -1.0


def to_template(cuboid: Cuboid, point: np.ndarray | None, up: np.ndarray | None = None) -> np.ndarray:
    """Template coordinates (3,) of a point: fractions of extents 1-2 from the centre, and
    metres behind the front face along axis 3. NaN for a missing point. up: (3,) world up
    in the cuboid's parent frame; when given, the axis-2 fraction is signed along it
    (axis 2 turned to have a non-negative up component)."""
    if point is None:
        return np.full(3, np.nan)
    x = cuboid.to_local(np.asarray(point, dtype=np.float64))
    e = np.where(cuboid.extents > 0, cuboid.extents, 1.0)
    return np.array([x[0] / e[0], _up_sign(cuboid, up) * x[1] / e[1], x[2] - cuboid.extents[2] / 2.0])


def from_template(cuboid: Cuboid, t: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """Inverse of to_template (with the same `up` convention) on another cuboid: (3,) point
    in the parent frame."""
    t = np.asarray(t, dtype=np.float64)
    e = cuboid.extents
    return cuboid.to_world(np.array([t[0] * e[0], _up_sign(cuboid, up) * t[1] * e[1], t[2] + e[2] / 2.0]))


@dataclass
class HandleParameters:
    """rotation_center (3,) or None (fixed handles), grasp_point (3,), length (m),
    grip_axis (3,) unit, grip_radius (m); all in the camera optical frame."""

    rotation_center: np.ndarray | None
    grasp_point: np.ndarray
    length: float
    grip_axis: np.ndarray
    grip_radius: float


class PaperRule:
    """The paper's cuboid rule.

    alpha: grasp point at the free end minus alpha * length (0.2 < alpha < 0.5).
    offsets: per handle type {"along": m, "depth": m, "grip_depth": m}: "along" from the
        cuboid's spindle-side end to the spindle (levers) and from the length of the cuboid
        to the handle's length (fixed handles); "depth" from the front face to the rotation
        centre (knobs: to the grip centre); "grip_depth" from the front face to the grasp
        point.
    """

    def __init__(self, alpha: float, offsets: dict | None = None):  # the config's parameters section
        self.alpha = alpha
        self.offsets = offsets or {}

    def _off(self, handle_type: str, key: str) -> float:
        return float(self.offsets.get(handle_type, {}).get(key, 0.0))

    def apply(self, handle_type: str, cuboid: Cuboid) -> HandleParameters:
        alpha = check_alpha(self.alpha)
        c, r, e = cuboid.center, cuboid.rotation, cuboid.extents
        a1, a2, a3 = r[:, 0], r[:, 1], r[:, 2]
        front = c + a3 * e[2] / 2.0
        grip_point = front - a3 * self._off(handle_type, "grip_depth")
        if handle_type == "lever":
            spindle_end = -e[0] / 2.0 + self._off(handle_type, "along")
            length = e[0] / 2.0 - spindle_end
            rc = front - a3 * self._off(handle_type, "depth") + a1 * spindle_end
            gp = grip_point + a1 * (e[0] / 2.0 - alpha * length)
            return HandleParameters(rc, gp, float(length), a1, float(e[1] / 2.0))
        if handle_type == "knob":
            gp = front - a3 * self._off(handle_type, "depth")
            return HandleParameters(gp, gp.copy(), float(max(e[0], e[1])), -a2, float(max(e[0], e[1]) / 2.0))
        length = e[0] - self._off(handle_type, "along")
        radius = 0.02 if handle_type == "push_bar" else float(min(e[1], e[2]) / 2.0)
        return HandleParameters(None, grip_point, float(length), a1, radius)


class TemplateRule:
    """Template transfer: median of the matched entries' template coordinates (see the
    module docstring) mapped onto the query cuboid, with three corrections where a fraction
    or an offset learnt on the entries does not carry over to a handle of another size
    (lever_hub, knob_depth) or seen through other noise (noise_depth)."""

    def apply(self, handle_type: str, cuboid: Cuboid, rc_t: np.ndarray, gp_t: np.ndarray,
              length_ratio: np.ndarray, grip_radius: np.ndarray, up: np.ndarray | None = None,
              entry_extents: np.ndarray | None = None, size_range: tuple[float, float] | None = None,
              noise: tuple[np.ndarray, float, float] | None = None) -> HandleParameters:
        """rc_t, gp_t: (k, 3) template coordinates of the matched entries (NaN rows for
        fixed handles); length_ratio: (k,) handle length / extent 1; grip_radius (k,) m;
        up: the world up the templates were signed by (see to_template), or None;
        entry_extents: (k, 3) the entries' own cuboid extents (m), or None (no correction);
        size_range: (lo, hi) m, the library's knob sizes (knob_size), or None;
        noise: (the entries' depth noise σ (k,) m, the query's σ m, the type's depth_curve),
        or None (the offsets taken as measured; see noise_depth)."""
        rc_t, gp_t = np.array(rc_t, dtype=np.float64), np.array(gp_t, dtype=np.float64)
        if entry_extents is not None and handle_type == "lever":
            rc_t, gp_t = lever_hub(rc_t, gp_t, np.asarray(entry_extents, dtype=np.float64), float(cuboid.extents[0]))
        shift = None
        if noise is not None:
            shift = noise_depth(*noise)
            rc_t[:, 2] -= shift[0]
            gp_t[:, 2] -= shift[0]
        if size_range is not None and handle_type == "knob":
            rc_t, gp_t = knob_depth(rc_t, gp_t, float(knob_size(cuboid.extents)), size_range)
        if shift is not None:
            rc_t[:, 2] += shift[1]
            gp_t[:, 2] += shift[1]
        gp = from_template(cuboid, np.nanmedian(gp_t, axis=0), up)
        rc = None
        if handle_type not in FIXED_TYPES and np.isfinite(rc_t).any():
            rc = from_template(cuboid, np.nanmedian(rc_t, axis=0), up)
        a1 = cuboid.rotation[:, 0] if handle_type != "knob" else -cuboid.rotation[:, 1]
        length = float(np.median(length_ratio) * cuboid.extents[0])
        return HandleParameters(rc, gp, length, a1, float(np.median(grip_radius)))


def lever_hub(rc_t: np.ndarray, gp_t: np.ndarray, entry_extents: np.ndarray,
              length: float) -> tuple[np.ndarray, np.ndarray]:
    """A lever's templates (k, 3) rewritten for a query cuboid of extent `length` (m) along
    axis 1. The hub (where the neck enters the grip) stands a distance from the grip's root
    end (-axis 1) set by the neck and the grip's rounded root, not by the lever's length, so
    it keeps each entry's distance in metres; the grasp point keeps its fraction of the span
    from the hub to the free end (the grasp is a share of the length beyond the spindle).
    entry_extents: (k, 3) m. As a fraction of the whole box, a hub learnt on long levers
    lands past the spindle of a short one."""
    rc_t, gp_t = rc_t.copy(), gp_t.copy()
    e = entry_extents[:, 0]
    hub = (rc_t[:, 0] + 0.5) * e  # metres from the root end
    share = ((gp_t[:, 0] + 0.5) * e - hub) / np.where(e - hub > 0, e - hub, np.nan)
    ok = np.isfinite(hub) & (hub < length) & np.isfinite(share)
    rc_t[ok, 0] = hub[ok] / length - 0.5
    gp_t[ok, 0] = (hub[ok] + share[ok] * (length - hub[ok])) / length - 0.5
    return rc_t, gp_t


def knob_size(extents: np.ndarray) -> np.ndarray:
    """A knob's in-plane size (m): the larger of its cuboid's extents (3,) or (k, 3) along
    axes 1-2; () or (k,)."""
    e = np.asarray(extents, dtype=np.float64)
    return np.maximum(e[..., 0], e[..., 1])


def knob_depth(rc_t: np.ndarray, gp_t: np.ndarray, size: float,
               size_range: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
    """Knob templates (k, 3) with their depths behind the front face scaled by the knob's
    size (m) over the nearest end of the library's size range (m) when it lies outside it:
    a knob's widest section stands behind its front in proportion to its size (a ball's by
    its radius), which the entries' offsets, all learnt on smaller (or larger) knobs, miss.
    Within the range the entries' offsets are kept, as measured on similar knobs."""
    lo, hi = size_range
    if not (np.isfinite(size) and 0 < lo <= hi):
        return rc_t, gp_t
    scale = size / min(max(size, lo), hi)
    rc_t, gp_t = rc_t.copy(), gp_t.copy()
    rc_t[:, 2] *= scale
    gp_t[:, 2] *= scale
    return rc_t, gp_t


def noise_depth(entry_sigma: np.ndarray, sigma: float, curve: tuple[np.ndarray, np.ndarray] | None) -> tuple[np.ndarray, np.ndarray]:
    """(the share (k,) m of each entry's depth offset that its own noise made, the share the
    query's noise makes) for templates measured behind a front face that stands prouder of
    the handle the noisier the scan (the face is a percentile of noisy depths, so an offset
    learnt at one σ misses a handle seen at another). curve: depth_curve's (σ (b,), offset
    (b,)) of the type, read between its points and held at its ends. entry_sigma: (k,) m;
    sigma: the query's (m). Zero where either σ or the curve is unknown: the offset is kept
    as measured."""
    e = np.asarray(entry_sigma, dtype=np.float64)
    known = np.isfinite(e) & np.isfinite(sigma) & (curve is not None)
    if not known.any():
        return np.zeros(len(e)), np.zeros(len(e))
    xs, ys = curve
    return (np.where(known, np.interp(np.where(known, e, 0.0), xs, ys), 0.0),
            np.where(known, float(np.interp(sigma, xs, ys)), 0.0))


def depth_curve(offsets: np.ndarray, sigma: np.ndarray, bins: int) -> tuple[np.ndarray, np.ndarray] | None:
    """How a type's template depth offsets (n,) m follow its entries' depth noise σ (n,) m:
    the median σ and the median offset of each of `bins` bins of equal count along σ. Medians,
    as the handles' own offsets spread and a few clusters are not the handle; the handles are
    drawn whatever the sensor, so what follows σ is the noise's. None with fewer than 20
    entries per bin with both known, or when σ does not vary."""
    y, x = np.asarray(offsets, dtype=np.float64), np.asarray(sigma, dtype=np.float64)
    ok = np.isfinite(y) & np.isfinite(x)
    if ok.sum() < 20 * bins or np.ptp(x[ok]) <= 0:
        return None
    order = np.argsort(x[ok], kind="stable")
    parts = np.array_split(order, bins)
    xs = np.array([np.median(x[ok][p]) for p in parts])
    ys = np.array([np.median(y[ok][p]) for p in parts])
    return xs, ys
