"""Which vertical edge of the door carries the hinges, from what the camera sees of the door
and its handle. All coordinates are in the camera optical frame (x right, y down, z
forward), metres.

- `side_from_edges`: the hinge is the vertical edge away from the handle (None without an
  edge in view within a leaf's width of the handle; `missing_hinge` gives the reasons the
  recognition reports); `upright_edges` leaves out edges that run across the leaf.
- `lever_hinge_from_mounting`: a lever points toward its hinge; its rosette or back plate,
  seen in colour at one end of the grip only, is at the latch.
- `lever_hinge`: the same read from the neck (the low-standing end, on the rosette).
- `push_bar_hinge`: a push bar is centred on the leaf, so edges say nothing; its two end
  housings do: the latch-side one holds the mechanism and is 12-22 cm long, the hinge-side
  one 5-9 cm. The housings are measured in a band of all the points standing proud of the
  door along the bar's line, not only in the handle cluster, which often holds the bar and
  one housing only (the depth-gated clustering cuts where a housing meets the bar); when
  no housing can be measured, the bar's reach either way from the leaf's middle.
- `push_bar_hinge_in_cluster`: the same widths read in the handle cluster alone, the
  fallback when the band shows no measurable housing.

Sides are "left" / "right" of the image.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..perception.leaf_bounds import CASING_INSIDE
from ..priors import prior

# World priors (toolkit/priors.py holds their meaning and source).
LATCH_EDGE_MAX = prior("door.latch_edge_max")
LEAF_MIN_WIDTH = prior("door.leaf_min_width")
LEAF_MAX_WIDTH = prior("door.leaf_max_width")
LATCH_HOUSING_MIN = prior("push_bar.latch_housing_min")
MAX_HOUSING = prior("push_bar.max_housing")
BAND_HALF_WIDTH = prior("push_bar.band_half_width")
BAND_REACH = prior("push_bar.band_reach")
BIN = 0.005  # m along the bar
MIN_BIN_POINTS = 3
SEGMENT_GAP_BINS = 4  # empty bins (2 cm) that still join the bar's run: holes of the sensor
RUN_GAP_BINS = 2  # low bins inside a housing's run of tall bins
MIN_RUN_BINS = 4  # a housing is at least 5 cm long; shorter runs are the bar's noise
SPAN_STEP = 0.006  # m: a housing stands out of the bar by >= 6 mm above and below
HEIGHT_STEP = 0.015  # m: a thin tube's depth is pulled toward the door; a housing's is not
BEYOND = 0.02  # m past a housing's outer end that must still be door for its width to count
SIDE_MARGIN = 0.01  # m inside the door's edges, as the handle stage's edge margin
MIN_REACH_DIFFERENCE = 0.01  # m: the latch side reaches >= 1.5 cm farther from the middle
STANDING_SHARE = 0.5  # of the handle's median height: a bar's or housing's front, not the leaf's noise
MOUNT_SHARE = 0.5  # off-colour share that marks the end with the rosette
MOUNT_CONTRAST = 0.3  # ... when the other end's share is lower by at least this


HANDLE_CLEARANCE = 0.005  # m: a strip this close to the handle's points is the handle, not a casing


def casing_offsets(door, centre: np.ndarray, handle_points: np.ndarray) -> list[tuple[tuple, float, float]]:
    """(strip, left side, right side) for each casing strip of the door (door.casings: (Edge,
    Edge) along its left and right sides), the sides as signed offsets (m, image-right
    positive) from the handle centre (3,) at its height; strips reaching within
    HANDLE_CLEARANCE of the handle's points (N, 3) are left out (a vertical pull bar stands
    proud too)."""
    out = []
    for strip in door.casings:
        a = door.across(strip[0])
        lo, hi = (float((e.point_at_height_of(centre) - centre) @ a) for e in strip)
        reach = (handle_points - centre) @ a
        if hi < float(reach.min()) - HANDLE_CLEARANCE or lo > float(reach.max()) + HANDLE_CLEARANCE:
            out.append((strip, lo, hi))
    return out


def leaf_within_casings(door, centre: np.ndarray, strips: list[tuple[tuple, float, float]]):
    """The door with each vertical edge taken from the casing strip nearest the handle
    (centre (3,); strips: casing_offsets of the door) on that side, where the strip lies
    between the handle and the edge found by at least CASING_INSIDE, or that edge is missing,
    clipped or on the handle's other side. A leaf the colour of its wall, recessed in it by less than
    the depth noise, merges with the wall into one region whose runs end at the wall's far
    end or where the data ends; the casing round the leaf, standing proud of both, marks the
    leaf's edge there."""
    edges = {"left": door.left, "right": door.right}
    for name, sign in (("left", -1.0), ("right", 1.0)):
        # The strip's side facing the handle: its right side for the leaf's left edge.
        near = [(-hi, strip[1]) if sign < 0 else (lo, strip[0]) for strip, lo, hi in strips]
        near = [c for c in near if c[0] > 0]
        if not near:
            continue
        dist, line = min(near, key=lambda c: c[0])
        e = edges[name]
        if e is not None and not e.clipped:
            found = sign * float((e.point_at_height_of(centre) - centre) @ door.across(e))
            # An edge on the handle's other side bounds a region that is not the handle's
            # leaf (the wall beside it, of its colour): the casing bounds the leaf.
            if 0 <= found <= dist + CASING_INSIDE:
                continue
        edges[name] = line
    if edges["left"] is door.left and edges["right"] is door.right:
        return door
    return replace(door, left=edges["left"], right=edges["right"])


def _leaf_beyond(strips: list[tuple[tuple, float, float]]) -> tuple[float, tuple, tuple] | None:
    """(sign, nearest, next) when all casing strips (casing_offsets) stand on one side of the
    handle (sign -1 image-left, +1 image-right) and the two nearest it are at least a leaf's
    width apart (door.leaf_min_width): the strips' (Edge, Edge) nearest the handle and next."""
    if len(strips) < 2:
        return None
    for sign in (-1.0, 1.0):
        # Each strip's near and far side as distances from the handle, on this side only.
        span = sorted((sorted((sign * lo, sign * hi)), k) for k, (_, lo, hi) in enumerate(strips))
        if span[0][0][0] > 0:
            if span[1][0][0] - span[0][0][1] >= LEAF_MIN_WIDTH:
                return sign, strips[span[0][1]][0], strips[span[1][1]][0]
            return None
    return None


def handle_off_leaf(strips: list[tuple[tuple, float, float]]) -> bool:
    """True when all casing strips (casing_offsets: offsets from the handle centre) stand on
    one side of the handle and the two nearest it are at least a leaf's width apart
    (door.leaf_min_width): the two casings of one leaf, with the handle cluster beyond them
    on the wall. The hinge is then not read from that cluster."""
    return _leaf_beyond(strips) is not None


def leaf_beyond(strips: list[tuple[tuple, float, float]]) -> tuple | None:
    """(left, right) Edge lines of the leaf between the two casings handle_off_leaf finds beyond
    the handle (the sides of the two strips facing each other), or None when it finds none."""
    found = _leaf_beyond(strips)
    if found is None:
        return None
    sign, near, far = found
    return (far[1], near[0]) if sign < 0 else (near[1], far[0])


def side_from_edges(door, centre: np.ndarray) -> str | None:
    """The hinge is the vertical edge away from the handle centre (3,). With one edge found,
    its distance tells which one it is. Edges clipped by the image border (the leaf goes on
    out of view) are not edges, nor are edges farther from the handle than any leaf is wide
    (door.leaf_max_width); with none in view, None: the data cannot decide."""
    dist = {}
    for name, e in (("left", door.left), ("right", door.right)):
        if e is not None and not e.clipped:
            d = abs((centre - e.point) @ door.across(e))
            if d <= LEAF_MAX_WIDTH:  # farther, the edge bounds no leaf that holds the handle
                dist[name] = d
    other = {"left": "right", "right": "left"}
    if len(dist) == 2:
        return "left" if dist["left"] >= dist["right"] else "right"
    if len(dist) == 1:
        (name, d), = dist.items()
        return other[name] if d < LATCH_EDGE_MAX else name
    return None


OFF_LEAF = "the handle cluster lies beyond the leaf's casings, on the wall"
NO_LEAF_EDGE = ("no door edge in view bounds the handle's leaf: the edges run across it (its top or bottom, "
                "a shadow) or lie farther from the handle than a leaf is wide")


def upright_edges(door, up: np.ndarray, min_cos: float):
    """The door (perception.door.Door) without the vertical edges found whose direction lies
    farther from up (3,) than min_cos (|cos| of the angle) allows: a line along the leaf's top
    or bottom, or along a shadow, tells no hinge side, and read as one it gives a side by
    chance. The same door when every edge found is upright."""
    drop = {name: e is not None and abs(float(e.direction @ up)) < min_cos
            for name, e in (("left", door.left), ("right", door.right))}
    if not any(drop.values()):
        return door
    return replace(door, **{name: None for name, d in drop.items() if d})


def missing_hinge(door, side: str | None, edge, reason: str | None = None) -> list[str]:
    """The "key: reason" entries (Recognition.missing) for a hinge side (None: undecided,
    for `reason` when given) and a hinge edge (None: not in view) that the scan cannot give."""
    out = []
    if side is None:
        out.append("hinge_side: " + (reason or "no door edge in view and the handle's shape does not tell"))
    if edge is None:
        seen = any(e is not None and not e.clipped for e in (door.left, door.right))
        out.append("door_axis: " + ("the hinge-side door edge is not in view" if seen else "no door edge in view"))
    return out


def _side_of(direction: np.ndarray) -> str:
    # An in-plane direction toward the hinge, read as the image side it points to.
    return "right" if direction[0] > 0 else "left"


def lever_hinge_from_mounting(cuboid, colour_shares: np.ndarray) -> str | None:
    """The hinge side of a lever from its mounting's colour at the two ends of the grip.
    colour_shares: (2,) relief.colour_shares at the cuboid's -axis-1 and +axis-1 ends. The
    rosette is on the spindle, at the latch end; None unless exactly one end shows it."""
    c = np.asarray(colour_shares, dtype=np.float64)
    if not np.isfinite(c).all() or c.max() < MOUNT_SHARE or c.max() - c.min() < MOUNT_CONTRAST:
        return None
    return _side_of(cuboid.rotation[:, 0] if c[0] > c[1] else -cuboid.rotation[:, 0])


def lever_hinge(cuboid, points: np.ndarray, heights: np.ndarray) -> str | None:
    """A lever points toward its hinge: its neck (the low-standing end, on the rosette) is
    on the latch side. points (N, 3), heights (N,) above the door. None when the cluster
    shows no clear neck."""
    t = cuboid.to_local(points)[:, 0]
    e = cuboid.extents[0]
    if e < 0.06:
        return None
    ends = (t - t.min()) / e
    low = heights < 0.5 * np.percentile(heights, 95)
    n_lo = np.count_nonzero(low & (ends < 0.3))
    n_hi = np.count_nonzero(low & (ends > 0.7))
    if max(n_lo, n_hi) < 5 or abs(n_lo - n_hi) < 0.5 * max(n_lo, n_hi):
        return None
    # The neck end is the latch; the free end, toward the hinge, is the other end.
    return _side_of(cuboid.rotation[:, 0] if n_lo > n_hi else -cuboid.rotation[:, 0])


def cluster_housings(cuboid, points: np.ndarray) -> tuple[tuple | None, tuple | None]:
    """The end housings seen in the handle cluster (N, 3) of a push bar: ((first, last)
    along the cuboid's axis 1, m) of the housing on its + and its - side, None where none is
    measured. Housing points are those standing out of the bar's band across it (the bar's
    spread in its middle fifth); their 5th-95th percentiles along the bar, robust to stray
    points, give the housing's span; a span of MAX_HOUSING or more is not a housing."""
    x = cuboid.to_local(points)
    t, s = x[:, 0], x[:, 1]
    e1 = cuboid.extents[0]
    mid = np.abs(t) < 0.2 * e1
    s0 = np.median(s[mid]) if mid.any() else np.median(s)
    bar = np.percentile(np.abs(s[mid] - s0), 90) if mid.sum() > 5 else 0.0
    tall = np.abs(s - s0) > bar + 0.005

    def span(sel):
        if np.count_nonzero(sel) < 10:
            return None
        lo, hi = float(np.percentile(t[sel], 5)), float(np.percentile(t[sel], 95))
        return (lo, hi) if hi - lo < MAX_HOUSING else None

    return span(tall & (t > 0)), span(tall & (t < 0))


def push_bar_hinge_in_cluster(cuboid, points: np.ndarray) -> str:
    """Hinge side from the end housings seen in the handle cluster (N, 3) alone: the
    shorter one is at the hinge; with one housing, its width against LATCH_HOUSING_MIN."""
    # Widths in metres, not point counts (the nearer housing has more pixels).
    plus, minus = (None if h is None else h[1] - h[0] for h in cluster_housings(cuboid, points))
    if plus is not None and minus is not None:
        hinge_plus = plus < minus
    elif plus is not None or minus is not None:
        w, on_plus = (plus, True) if plus is not None else (minus, False)
        hinge_plus = on_plus == (w < LATCH_HOUSING_MIN)
    else:
        hinge_plus = True  # no housing seen: the side is arbitrary
    return _side_of(cuboid.rotation[:, 0] if hinge_plus else -cuboid.rotation[:, 0])


def _runs(mask: np.ndarray, gap: int) -> list[tuple[int, int]]:
    """(first, last) index of the runs of True in mask, joining runs split by <= gap False."""
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return []
    cut = np.flatnonzero(np.diff(idx) > gap + 1)
    return list(zip(np.r_[idx[0], idx[cut + 1]].tolist(), np.r_[idx[cut], idx[-1]].tolist()))


def _median3(v: np.ndarray) -> np.ndarray:
    # Median over each bin and its two neighbours, ignoring empty (NaN) bins; empty stays empty.
    # np.nanmedian's value, without its masked arrays: the middle of three numbers, the mean
    # of two, the one (each as (low + high) / 2, as it computes them).
    pad = np.r_[v[:1], v, v[-1:]]
    a, b, c = pad[:-2], pad[1:-1], pad[2:]
    three = ~(np.isnan(a) | np.isnan(b) | np.isnan(c))
    with np.errstate(invalid="ignore"):
        mid = np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))
    low = np.where(three, mid, np.fmin(np.fmin(a, b), c))
    high = np.where(three, mid, np.fmax(np.fmax(a, b), c))
    out = (low + high) / 2.0
    out[np.isnan(v)] = np.nan
    return out


def _bar_axis(door, up: np.ndarray, cuboid) -> np.ndarray:
    """Unit direction along the bar, toward image-right: the cuboid's long axis when it lies
    across the door (it follows the bar's tilt in the image), else the door's horizontal
    (the cluster was a housing alone)."""
    n = door.normal
    right = np.cross(up, n)
    right /= np.linalg.norm(right)
    a1 = cuboid.rotation[:, 0]
    return a1 * np.sign(a1 @ right) if abs(a1 @ right) > 0.9 else right


def _bin_percentiles(bins: np.ndarray, values: np.ndarray, n_bins: int, qs) -> np.ndarray:
    """(len(qs), n_bins) percentiles qs (0-100, numpy's linear rule) of values (N,) per bin
    index bins (N,) in [0, n_bins); NaN for bins of fewer than MIN_BIN_POINTS values. One
    sort for all bins instead of a percentile call per bin."""
    order = np.lexsort((values, bins))
    v = values[order]
    counts = np.bincount(bins, minlength=n_bins)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    ok = counts >= MIN_BIN_POINTS
    n, first = counts[ok], starts[ok]
    out = np.full((len(qs), n_bins), np.nan)
    for i, q in enumerate(qs):
        pos = q / 100.0 * (n - 1)
        lo = np.floor(pos).astype(np.int64)
        hi = np.minimum(lo + 1, n - 1)
        out[i, ok] = v[first + lo] + (v[first + hi] - v[first + lo]) * (pos - lo)
    return out


def push_bar_hinge(door, up: np.ndarray, cuboid, handle_points: np.ndarray, near_points: np.ndarray,
                   near_heights: np.ndarray, near_border: np.ndarray | None = None) -> str | None:
    """Hinge side of a push bar from its two end housings, measured in a band along the bar.

    door: the Door; up (3,): world up; cuboid: the handle cluster's frame; handle_points
    (N, 3) the cluster; near_points (M, 3), near_heights (M,): the points near the handle
    standing proud of the door (above the noise floor) and inside its edges; near_border (M,)
    bool: the point lies on the image border (a housing there may go on out of view), or
    None for an unorganised cloud.

    Along the bar (5 mm bins) the band's vertical spread (and 90th-percentile height) is
    that of the bar except over the housings, which stand out above and below it. The run
    of occupied bins around the cluster is the bar with its housings; a run of tall bins at
    either end of it is a housing, its length the housing's width. A width counts only when
    the door goes on past the housing's outer end (else it may be cut by the door's edge or
    the image): with two, the shorter is the hinge's; with one, its width against
    LATCH_HOUSING_MIN; a cut housing already longer than that is the latch's.
    The bar is centred on the leaf, so when the whole run is in view between two door
    edges, the end reaching less far from the leaf's middle is the hinge's (the latch
    housing overhangs the bar's end by 3-7 cm more). That reading decides when no housing
    can be measured; when it contradicts the housings, the housings in the handle cluster
    decide (push_bar_hinge_in_cluster). Else None.
    """
    ax = _bar_axis(door, up, cuboid)
    n = door.normal
    sx = np.cross(n, ax)
    t, s = near_points @ ax, near_points @ sx
    th, sh = handle_points @ ax, handle_points @ sx
    tc, s0 = float(np.median(th)), float(np.median(sh))
    sel = (np.abs(s - s0) < BAND_HALF_WIDTH) & (t > th.min() - BAND_REACH) & (t < th.max() + BAND_REACH)
    if np.count_nonzero(sel) < 20:
        return None
    t, s, h = t[sel], s[sel] - s0, near_heights[sel]
    border = np.zeros(len(t), bool) if near_border is None else np.asarray(near_border)[sel]

    def door_goes_on(t_end: float, end: int) -> bool:
        # The door is there BEYOND past t_end on the bar's line (end: -1 / +1 along ax).
        q = (t_end + end * BEYOND) * ax + s0 * sx
        q = q - (q @ n + door.plane[3]) * n
        return bool(door.inside(q[None], SIDE_MARGIN)[0])

    lo = t.min()
    b = ((t - lo) / BIN).astype(np.int64)
    nb = int(b.max()) + 1
    # 2nd-98th percentiles: a few stray pixels do not make a bin tall. The spread is read on
    # the points standing at least STANDING_SHARE of the handle's height: the leaf's own depth
    # noise stands proud of the door too, low, and a blob of it beside the bar (an iPhone-class
    # scanner's noise is smooth over its dot spacing, in blobs a centimetre proud) would widen
    # the bar's spread there as a housing does.
    standing = h >= STANDING_SHARE * float(np.median(door.heights(handle_points)))
    s02, s98 = _bin_percentiles(b[standing], s[standing], nb, (2.0, 98.0))
    span = s98 - s02
    h90 = _bin_percentiles(b, h, nb, (90.0,))[0]
    occupied = np.isfinite(h90)
    span, h90 = _median3(span), _median3(h90)
    segments = _runs(occupied, SEGMENT_GAP_BINS)
    if not segments:
        return None  # points too sparse along the bar for any bin's percentiles
    ic = int(np.clip((tc - lo) / BIN, 0, nb - 1))
    seg = min(segments, key=lambda g: 0 if g[0] <= ic <= g[1] else min(abs(g[0] - ic), abs(g[1] - ic)))
    inside = np.zeros(nb, bool)
    inside[seg[0]:seg[1] + 1] = True
    # Most of the run is bar (50-75 cm against two housings of 5-22 cm).
    bar_span, bar_h = np.nanmedian(span[inside]), np.nanmedian(h90[inside])
    tall = inside & occupied & ((span > bar_span + SPAN_STEP) | (h90 > bar_h + HEIGHT_STEP))
    runs = [g for g in _runs(tall, RUN_GAP_BINS) if g[1] - g[0] + 1 >= MIN_RUN_BINS]
    widths = {}  # +1 / -1 end of the bar: (width m, cut)
    for end, g in ((-1, runs[0]), (1, runs[-1])) if runs else ():
        if (g[0] - seg[0] if end < 0 else seg[1] - g[1]) > 2:
            continue  # not at the end of the bar: a bump along it, not a housing
        in_run = (b >= g[0]) & (b <= g[1])
        m = in_run & ((span[b] > bar_span + SPAN_STEP) | (h90[b] > bar_h + HEIGHT_STEP))
        tt = t[m]
        w = float(np.percentile(tt, 99) - np.percentile(tt, 1)) if len(tt) > 10 else (g[1] - g[0] + 1) * BIN
        cut = bool(border[in_run].any()) or not door_goes_on(tt.min() if end < 0 else tt.max(), end)
        widths[end] = (w, cut)
    full = {e: w for e, (w, cut) in widths.items() if not cut}
    housings = None
    if len(full) == 2 and runs[0] != runs[-1]:
        housings = _side_of((1 if full[1] < full[-1] else -1) * ax)
    else:
        votes = set()
        for e, (w, cut) in widths.items():
            if w >= LATCH_HOUSING_MIN:
                votes.add(-e)  # the latch housing: the hinge is at the other end
            elif not cut:
                votes.add(e)
        if len(votes) == 1:
            housings = _side_of(votes.pop() * ax)
    in_run = (b >= seg[0]) & (b <= seg[1])
    reach = _reach_from_middle(door, cuboid.center, ax, t[in_run], border[in_run], door_goes_on)
    if housings is None:
        return reach
    if reach is not None and reach != housings:
        # Two readings disagree (a flat bar's housings stand out of it by millimetres):
        # the housings seen in the handle cluster decide.
        return push_bar_hinge_in_cluster(cuboid, handle_points)
    return housings


def _reach_from_middle(door, centre: np.ndarray, ax: np.ndarray, t: np.ndarray, border: np.ndarray,
                       door_goes_on) -> str | None:
    """Hinge side from how far the bar with its housings (points' t along ax, metres) reaches
    either way from the middle between the two door edges; None unless both edges are found
    and in view and both ends of the run are seen with door beyond them."""
    if door.left is None or door.right is None or door.left.clipped or door.right.clipped:
        return None
    t_lo, t_hi = np.percentile(t, 0.5), np.percentile(t, 99.5)
    for t_end, end in ((t_lo, -1), (t_hi, 1)):
        at_end = (t < t_end + 0.01) if end < 0 else (t > t_end - 0.01)
        if border[at_end].any() or not door_goes_on(t_end, end):
            return None
    middle = (door.left.point_at_height_of(centre) + door.right.point_at_height_of(centre)) / 2.0
    reach_lo, reach_hi = middle @ ax - t_lo, t_hi - middle @ ax
    if abs(reach_lo - reach_hi) < MIN_REACH_DIFFERENCE:
        return None
    return _side_of((1 if reach_hi < reach_lo else -1) * ax)
