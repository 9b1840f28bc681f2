"""A door leaf's vertical edge lines from the ends of its row runs, fitted where the scan is
sure of them.

A run end is a pixel: its direction from the camera is exact, its depth carries the sensor's
noise (an active-stereo camera's σ reaches 1-2 cm at 2 m, as large as the casing's step). The
end points are therefore put on the door plane along their viewing rays before the line is
fitted, so that the depth noise moves them not at all and only the pixel grid (a pixel's
footprint at the plane) limits them; a 3-D fit of the raw points, whose scatter in depth
exceeds the line threshold, is left with a handful of inliers and may cross the leaf. A run
that ends at a pixel without a return (a hole, a stereo camera's occlusion band beside a
nearer casing) does not show where the leaf ends, so such ends are left out when enough
others remain. A line is an edge of the leaf only where the data beyond its run ends shows a
boundary (boundary_ends): a step off the plane, another region or a gap with data beyond it;
where the data ends, or the plane goes on past a run that correlated noise cut, the leaf goes
on out of view.

Frame: the camera optical frame (camera centre at the origin, metres); plane (4,) (a, b, c, d)
with unit normal, n.p + d = 0 on it.
"""
from __future__ import annotations

import numpy as np

from .lines import fit_line_3d_ransac
from .surface import to_plane_coordinates

EDGE_PX = 2.0  # pixels: a run end's jitter (edge fattening, the run test's noise) either way
HOLE_REACH_PX = 2  # a run end with no return within this many pixels beyond it is not an edge
MIN_SOLID_SHARE = 0.3  # fewer solid ends than this share of the rows: keep them all
INNER_RUN_SHARE = 0.5  # a run inside the data this share of the longest is taken before it
BOUNDARY_CORRELATIONS = 3.0  # noise correlation widths beyond a run end looked at for a boundary
BOUNDARY_SHARE = 0.5  # share of the pixels there that must show the boundary
BOUNDARY_ROWS = 0.5  # an edge whose ends show a boundary in fewer of its rows is no edge of the leaf


def onto_plane_along_rays(points: np.ndarray, plane: np.ndarray) -> np.ndarray:
    """(N, 3) the points where the viewing rays through points (N, 3) (from the origin, the
    camera centre) meet the plane (4,); NaN rows for rays parallel to the plane or meeting
    it behind the camera."""
    p = np.asarray(points, dtype=np.float64)
    n, d = np.asarray(plane[:3], dtype=np.float64), float(plane[3])
    denom = p @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -d / denom
    ok = np.isfinite(t) & (t > 0) & (np.abs(denom) > 1e-12 * np.linalg.norm(p, axis=1))
    return np.where(ok[:, None], p * np.where(ok, t, np.nan)[:, None], np.nan)


def pixel_pitch(points_rows: np.ndarray) -> float:
    """The angle (rad) one pixel spans, 1/f of a pinhole camera, from rows of an organised
    scan's points (R, W, 3) (NaN where invalid): the median step of x/z between horizontally
    adjacent valid pixels. NaN when no two adjacent pixels are valid."""
    p = np.asarray(points_rows)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.diff(p[..., 0].astype(np.float64) / p[..., 2].astype(np.float64), axis=1)
    s = np.abs(s[np.isfinite(s)])
    return float(np.median(s)) if len(s) else float("nan")


def solid_ends(valid_rows: np.ndarray, first: np.ndarray, last: np.ndarray,
               reach: int = HOLE_REACH_PX) -> tuple[np.ndarray, np.ndarray]:
    """(R,) bool each for the first and the last column of R rows' runs: True where every
    pixel within reach beyond the end (left of first, right of last), inside the image,
    has a return. valid_rows: (R, W) bool."""
    v = np.asarray(valid_rows, dtype=bool)
    r, w = v.shape
    rows = np.arange(r)
    left, right = np.ones(r, dtype=bool), np.ones(r, dtype=bool)
    for k in range(1, reach + 1):
        cl, cr = first - k, last + k
        left &= (cl < 0) | v[rows, np.clip(cl, 0, w - 1)]
        right &= (cr >= w) | v[rows, np.clip(cr, 0, w - 1)]
    return left, right


def edge_threshold(points: np.ndarray, pitch: float, floor: float) -> float:
    """The line-fit threshold (m) for edge points (N, 3) on the plane: EDGE_PX pixels'
    footprint at their median range, never below floor (m); floor alone for a NaN pitch."""
    if not np.isfinite(pitch) or len(points) == 0:
        return floor
    return max(floor, EDGE_PX * pitch * float(np.median(np.linalg.norm(points, axis=1))))


def fit_edge_line(points: np.ndarray, plane: np.ndarray, threshold: float, solid: np.ndarray | None = None,
                  rng: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The edge line through run-end points (N, 3) (camera frame): the points put on the
    plane along their rays (onto_plane_along_rays), the solid ones (solid (N,) bool, see
    solid_ends; all when fewer than MIN_SOLID_SHARE of them or None), a RANSAC line with
    threshold (m) and its least-squares refit. Returns (point (3,), unit direction (3,) in
    the plane, pointing up in the image (-y), support (M, 3) the inliers on the plane), or
    None for fewer than 5 usable points."""
    q = onto_plane_along_rays(points, plane)
    use = np.isfinite(q).all(axis=1)
    if solid is not None and np.count_nonzero(use & solid) >= max(5, MIN_SOLID_SHARE * np.count_nonzero(use)):
        use &= solid
    q = q[use]
    if len(q) < 5:
        return None
    point, direction, inl = fit_line_3d_ransac(q, threshold, max_iterations=200, rng=rng)
    n = np.asarray(plane[:3], dtype=np.float64)
    direction = direction - (direction @ n) * n
    direction /= np.linalg.norm(direction)
    if direction[1] > 0:  # up in the image is -y
        direction = -direction
    return point, direction, q[inl]


def column_line(points: np.ndarray, plane: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The line of one image column's points (N, 3) on the plane (4,): put on the plane along
    their rays (onto_plane_along_rays), which leaves them on the line where the plane meets the
    column's plane of rays, whatever their depth noise; (point (3,), unit direction (3,) up in
    the image (-y), the points on the plane (M, 3)), or None for fewer than 5 usable points."""
    q = onto_plane_along_rays(points, plane)
    q = q[np.isfinite(q).all(axis=1)]
    if len(q) < 5:
        return None
    point = q.mean(axis=0)
    direction = np.linalg.svd(q - point, full_matrices=False)[2][0]
    return point, (-direction if direction[1] > 0 else direction), q


def longest_runs(on: np.ndarray, passable: np.ndarray | None = None, data_ends: tuple | None = None,
                 min_share: float = INNER_RUN_SHARE) -> tuple[np.ndarray, np.ndarray]:
    """Per row of on (R, W) bool, the first and last column of its longest run of True (the
    leftmost of equally long ones), a run going on across passable (R, W) pixels (holes in
    the data: they neither belong to the run nor end it) and its ends trimmed to True
    pixels. data_ends: (first (R,), last (R,)) columns where each row's data begins and
    ends; a run reaching neither, at least min_share of the row's longest, is taken before
    longer runs that reach one (a wall of the leaf's colour and plane runs on to where the
    data ends; a leaf in view has both its edges). (first (R,), last (R,)); last = first -
    1 = -1 for a row without a run."""
    on = np.asarray(on, dtype=bool)
    r, w = on.shape
    first = np.zeros(r, dtype=np.int64)
    last = np.full(r, -1, dtype=np.int64)
    run_row, run_start, run_stop = _row_runs(on)
    if passable is not None:
        # Runs of on | passable holding a True pixel, trimmed to their first and last True
        # pixel: those of the runs of on inside them (keys row * (w + 1) + column, row-major).
        ext_row, ext_start, ext_stop = _row_runs(on | np.asarray(passable, dtype=bool))
        on_start_key = run_row * (w + 1) + run_start
        on_stop_key = run_row * (w + 1) + run_stop
        ext_start_key, ext_stop_key = ext_row * (w + 1) + ext_start, ext_row * (w + 1) + ext_stop
        i = np.searchsorted(on_start_key, ext_start_key)
        has = i < len(on_start_key)
        has[has] = on_start_key[i[has]] < ext_stop_key[has]
        j = np.searchsorted(on_stop_key, ext_stop_key[has], side="right") - 1
        run_row, run_start, run_stop = ext_row[has], run_start[i[has]], run_stop[j]
    if len(run_row) == 0:
        return first, last
    length = run_stop - run_start
    outer = np.zeros(len(run_row), dtype=bool)
    if data_ends is not None:
        d0, d1 = (np.asarray(a)[run_row] for a in data_ends)
        longest = np.zeros(r, dtype=np.int64)
        np.maximum.at(longest, run_row, length)
        outer = (run_start <= d0 + 1) | (run_stop - 1 >= d1 - 1) | (length < min_share * longest[run_row])
    order = np.lexsort((run_start, -length, outer, run_row))
    head = order[np.r_[True, run_row[order][1:] != run_row[order][:-1]]]
    first[run_row[head]] = run_start[head]
    last[run_row[head]] = run_stop[head] - 1
    return first, last


def _row_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The runs of True of each row of mask (R, W) bool, in row-major order: (row, first
    column, column after the last) (M,) int64 each."""
    r, w = mask.shape
    p = np.zeros((r, w + 2), dtype=bool)
    p[:, 1:w + 1] = mask
    # Each row's changes alternate start, stop (the padding is False at both ends).
    row, col = np.nonzero(p[:, 1:] != p[:, :-1])
    return row[0::2], col[0::2], col[1::2]


def vertical_mean_rows(image: np.ndarray, valid: np.ndarray, rows: np.ndarray, size: int) -> np.ndarray:
    """(len(rows), W) float32 the mean of image (H, W) over its valid (H, W) pixels in the
    `size` rows centred on each of rows (clipped at the image's top and bottom); NaN where a
    column has no valid pixel there. A leaf's edges run close to the image's columns, so
    this averages a correlated depth noise (a stereo matcher's window) along them without
    moving them; size 1 returns the rows themselves."""
    v = np.asarray(valid, dtype=bool) & np.isfinite(image)
    x = np.where(v, np.asarray(image, dtype=np.float32), np.float32(0.0))
    h, w = x.shape
    a = np.clip(np.asarray(rows) - (size - 1) // 2, 0, h)
    b = np.clip(np.asarray(rows) + size // 2 + 1, 0, h)
    cs = np.zeros((h + 1, w), np.float32)
    np.cumsum(x, axis=0, out=cs[1:])
    cn = np.zeros((h + 1, w), np.int32)
    np.cumsum(v, axis=0, dtype=np.int32, out=cn[1:])
    n = (cn[b] - cn[a]).astype(np.float32)  # counts, exact in float32
    total = cs[b] - cs[a]
    # A float32 quotient is the float64 quotient of the same operands rounded to float32
    # (double rounding is harmless for a division at twice the precision plus two bits).
    return np.divide(total, n, out=np.full_like(total, np.nan), where=n > 0)


def plane_heights_rows(points: np.ndarray, valid: np.ndarray, plane: np.ndarray, rows: np.ndarray, size: int,
                       window: np.ndarray, pad: int) -> np.ndarray:
    """(len(rows), W) float32 heights (m) above the plane (4,) of an organised scan's points
    (H, W, 3) (valid (H, W)) at rows, each the vertical_mean_rows over `size` rows; computed
    only in the columns where window (len(rows), W) bool holds a pixel, widened by pad
    pixels either side, NaN outside them."""
    h, w = valid.shape
    out = np.full((len(rows), w), np.nan, dtype=np.float32)
    cols = np.flatnonzero(np.asarray(window).any(axis=0))
    if len(cols) == 0:
        return out
    c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + 1 + pad, w)
    with np.errstate(invalid="ignore"):
        z = points[:, c0:c1] @ plane[:3].astype(np.float32) + np.float32(plane[3])
    out[:, c0:c1] = vertical_mean_rows(z, valid[:, c0:c1], rows, size)
    return out


def band_extremes(points: np.ndarray, plane: np.ndarray, band: float) -> tuple[np.ndarray, np.ndarray]:
    """The leftmost and rightmost of door points (N, 3) in each band of `band` metres of plane
    height (plane_basis: u image-right, v up for a door facing the camera): the edge points
    of an unorganised cloud, ((B, 3), (B, 3)) in band order."""
    uv, _, _, _ = to_plane_coordinates(points, plane)
    key = np.floor(uv[:, 1] / band).astype(np.int64)
    order = np.lexsort((uv[:, 0], key))
    key_s = key[order]
    starts = np.flatnonzero(np.r_[True, key_s[1:] != key_s[:-1]])
    ends = np.r_[starts[1:], len(order)] - 1
    return points[order[starts]], points[order[ends]]


def boundary_window(correlation_px: float | None, median_px: int) -> int:
    """Pixels beyond a run end looked at for the leaf's boundary (boundary_ends): three
    correlation widths of the scan's depth noise (a correlated bump that broke the run is
    then a minority of the window), never fewer than two median-filter widths."""
    c = correlation_px if correlation_px is not None and np.isfinite(correlation_px) else 1.0
    return int(max(2 * median_px, np.ceil(BOUNDARY_CORRELATIONS * c)))


def boundary_ends(height: np.ndarray, valid: np.ndarray, first: np.ndarray, last: np.ndarray,
                  threshold: np.ndarray | float, window: int, filter_px: int = 1,
                  other: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(R,) bool each for the first and the last column of R rows' runs: True where the data
    beyond the end shows a boundary of the leaf, False where it shows none (the data ends
    there, or it goes on in the plane: the run was cut by noise, not by the leaf's edge).
    In the `window` columns beyond the end (left of first, right of last), inside the image:
    at least BOUNDARY_SHARE of the valid pixels off the plane by more than threshold (a
    casing, a wall, the room behind an open leaf), or at least BOUNDARY_SHARE of them without
    a return and a valid pixel farther along the row (a gap or an occlusion band, not the
    data's end). height: (R, W) heights (m) above the plane (NaN where unknown); valid: (R, W)
    bool; threshold: scalar or (R, W) metres; rows without a run (last < first) get False.
    filter_px: width of the horizontal filter the heights went through; a pixel whose filter
    reached a pixel without a return is not used (its height is partly the filler's).
    other: (R, W) bool, valid pixels of another region than the leaf's (a colour change: a
    casing or wall of another colour), counted as off the plane; None: none."""
    h = np.asarray(height)
    if not np.issubdtype(h.dtype, np.floating):
        h = h.astype(np.float64)
    v = np.asarray(valid, dtype=bool) & np.isfinite(h)
    rad = filter_px // 2
    if rad > 0:
        p = np.pad(v, ((0, 0), (rad, rad)))
        v = np.logical_and.reduce([p[:, i:i + v.shape[1]] for i in range(2 * rad + 1)])
        v &= np.asarray(valid, dtype=bool)
    r, w = v.shape
    # The heights and thresholds compared in their own precision (exact: a float32 value
    # converts exactly); a scalar threshold as a float64 one.
    thr = np.asarray(threshold) if isinstance(threshold, np.ndarray) else np.float64(threshold)
    with np.errstate(invalid="ignore"):
        off = v & (np.abs(h) > thr)
    if other is not None:
        off |= v & np.asarray(other, dtype=bool)
    # A valid pixel at or beyond a column: the row's first valid pixel is at or left of it
    # (for the left end), its last at or right of it (for the right end).
    any_v = v.any(axis=1)
    first_v = np.where(any_v, np.argmax(v, axis=1), w)
    last_v = np.where(any_v, w - 1 - np.argmax(v[:, ::-1], axis=1), -1)
    rows = np.arange(r)
    k = np.arange(1, window + 1)
    out = []
    for end, step in ((first, -1), (last, 1)):
        cols = end[:, None] + step * k[None, :]
        inside = (cols >= 0) & (cols < w)
        cc = np.clip(cols, 0, w - 1)
        vv, oo = v[rows[:, None], cc] & inside, off[rows[:, None], cc] & inside
        n_in = inside.sum(axis=1)
        n_valid = vv.sum(axis=1)
        tail = cc[:, -1] + step
        more = (tail >= 0) & (tail < w) & ((first_v <= tail) if step < 0 else (last_v >= tail))
        with np.errstate(invalid="ignore", divide="ignore"):
            step_off = (n_valid > 0) & (oo.sum(axis=1) >= BOUNDARY_SHARE * n_valid)
            gap = (n_in > 0) & (n_in - n_valid >= BOUNDARY_SHARE * n_in) & more
        out.append((step_off | gap) & (last >= first))
    return out[0], out[1]


def run_threshold(z: np.ndarray | None, noise, base: float, k: float):
    """The on-plane threshold of the leaf-run test (m): `base`, widened to k σ(z) of the scan's
    noise model where that is known (depth z (R, W) m, NaN where unknown). Far away a
    structured-light or stereo sensor's disparity steps cut a turned leaf into bands that no
    median removes, so the test widens with the noise at each pixel."""
    if k <= 0 or z is None or noise is None or not noise.known:
        return base
    return noise.threshold(np.where(np.isfinite(z), z, 1.0), base, k)


def column_profile(height: np.ndarray, min_share: float = 0.5) -> np.ndarray:
    """(W,) float64 the median over rows of heights (R, W) (m above the plane, NaN where
    unknown), NaN for a column known in fewer than min_share of the rows. A leaf's edges and
    its casing run close to the image's columns, so the median over the leaf's rows brings a
    casing a centimetre proud out of a depth noise of that size."""
    h = np.asarray(height, dtype=np.float64)
    n = np.isfinite(h).sum(axis=0)
    out = np.full(h.shape[1], np.nan)
    cols = np.flatnonzero(n >= max(1.0, min_share * h.shape[0]))
    if len(cols):
        # np.nanmedian's value, from one sort (NaN sorts last) instead of its per-column path.
        srt = np.sort(h[:, cols], axis=0)
        k = n[cols]
        out[cols] = 0.5 * (srt[(k - 1) // 2, np.arange(len(cols))] + srt[k // 2, np.arange(len(cols))])
    return out


def _box_means(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # Cumulative sums and counts of the finite values of v (W,), for means over [a, b).
    ok = np.isfinite(v)
    return np.r_[0.0, np.cumsum(np.where(ok, v, 0.0))], np.r_[0, np.cumsum(ok)]


def casing_ridges(profile: np.ndarray, px_per_m: float, min_width: float, max_width: float, side: float,
                  threshold: float, min_share: float = 0.5) -> list[tuple[int, int, float]]:
    """Strips of a column profile (W,) (m above the plane, NaN unknown) standing proud of the
    surface on both sides: (first column, last column, height m over the mean of its two
    sides) of each, highest first and not overlapping. A strip is min_width to max_width
    (m, px_per_m pixels per metre at the plane) across; its mean must exceed the mean of the `side` metres beyond either of its
    ends by threshold (m): a casing stands proud of the wall beside it and of the leaf it
    surrounds, whichever of the two lies deeper. Each mean needs min_share of its columns
    known."""
    p = np.asarray(profile, dtype=np.float64)
    w = len(p)
    cs, cn = _box_means(p)
    s = max(2, int(round(side * px_per_m)))
    widths = np.arange(max(2, int(round(min_width * px_per_m))), max(3, int(round(max_width * px_per_m))) + 1)
    # Every (width, first column) whose side bands [c - s, c) and [c + k, c + k + s) fit in
    # the profile, widths first and columns rising within each (the order ties keep).
    kk, c = np.nonzero((np.arange(w) >= s) & (np.arange(w) + widths[:, None] + s <= w))
    k = widths[kk]

    def mean(lo, hi, n):
        cnt = cn[hi] - cn[lo]
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(cnt >= min_share * n, (cs[hi] - cs[lo]) / cnt, np.nan)

    mid = mean(c, c + k, k)
    left, right = mean(c - s, c, s), mean(c + k, c + k + s, s)
    with np.errstate(invalid="ignore"):
        hit = np.flatnonzero(mid - np.fmax(left, right) > threshold)
    # Ranked by the step over both sides' mean: a strip's true extent leaves no part of
    # it in either side band, where the step over the higher side alone may tie.
    rank = mid[hit] - 0.5 * (left[hit] + right[hit])
    best = list(zip(c[hit].tolist(), (c[hit] + k[hit] - 1).tolist(), rank.tolist()))
    best.sort(key=lambda r: -r[2])
    # A bytearray: hundreds of candidates per profile, and a slice test of a numpy array costs
    # more than the test itself.
    taken = bytearray(w)
    out = []
    for c0, c1, h in best:
        if 1 not in taken[c0:c1 + 1]:
            taken[c0:c1 + 1] = b"\x01" * (c1 + 1 - c0)
            out.append((c0, c1, h))
    return out


def proud_stretch(step: np.ndarray, threshold: float) -> tuple[int, int] | None:
    """The rows (first, last) of the stretch where a strip stands proudest, from its step
    over its sides per row (R,) (m, NaN unknown): the run of rows maximising the sum of
    step - threshold (unknown rows count zero), so rows of noise below the threshold inside a
    proud stretch do not cut it while a long flush stretch ends it. None when no row exceeds
    the threshold."""
    gain = np.nan_to_num(np.asarray(step, dtype=np.float64) - threshold, nan=0.0)
    if not (gain > 0).any():
        return None
    # Kadane's maximum subarray: the best run ending at each row, and the best of them.
    best, run, first = -np.inf, 0.0, 0
    out = (0, 0)
    for i, g in enumerate(gain.tolist()):
        if run <= 0:
            run, first = g, i
        else:
            run += g
        if run > best:
            best, out = run, (first, i)
    return out
