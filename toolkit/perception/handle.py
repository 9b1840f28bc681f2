"""The handle of a scan: the points standing proud of the door plane inside the door
outline, cleaned, clustered, with normals (the paper's handle stage).

Camera optical frame throughout (x right, y down, z forward, metres).
1. candidates: points whose height above the door plane (toward the sensor) lies in
   [min_height, max_height] and whose projection falls inside the door outline;
2. StatisticalOutlierRemoval (PCL meanK / stddevMulThresh);
3. Euclidean clusters (organised: image adjacency gated by the 3-D distance); the handle is
   the largest one (organised scans with a known depth noise: the one standing farthest out
   of it, by its noise excess);
4. normals: organised pixel differences on the handle's image crop (PCA on k nearest
   neighbours for unorganised clouds), oriented toward the sensor.
"""
from __future__ import annotations

import functools
import heapq
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from ..cloud import PointCloud
from ..errors import DoorkitError
from .clustering import euclidean_cluster_extraction, euclidean_cluster_extraction_organized
from .cuboid import in_plane_axes
from ..sensors import NoiseModel
from ..sensors.estimate import correlation_width
from ..sensors.noise_blobs import noise_excess_bound
from .config import HandleStageConfig, with_overrides
from .door import Door
from .filters import statistical_outlier_removal
from .noise_excess import noise_excess
from .normals import estimate_normals, organized_normals


# Pieces of fewer pixels are taken whole: splitting them by depth (the gated clustering)
# costs more than it can change on a few hundred points.
SMALL_PIECE = 300
FALLBACK_DOMINANCE = 8  # outside the edges, the largest candidate outbids a deeper one 8 times smaller


def _grow8(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool: the pixels of mask and their 8 neighbours (a 3 x 3 dilation by shifted
    copies, ten times faster than ndimage's on a 300 k-pixel window; the square is a row of
    three then a column of three, four ORs instead of nine)."""
    h, w = mask.shape
    p = np.pad(mask, 1)
    rows = p[:, :w] | p[:, 1:w + 1]
    rows |= p[:, 2:]
    out = rows[:h] | rows[1:h + 1]
    out |= rows[2:]
    return out


def _pieces(mask: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(H, W) int labels of the 8-connected pieces of mask (H, W) bool, 0 elsewhere. Pixels
    without a return (valid False: the sensor's dropout on a dark or glancing grip) bridge the
    pixels of mask either side of them, but carry no label themselves."""
    pieces, _ = ndimage.label(mask | (_grow8(mask) & ~valid), structure=np.ones((3, 3), bool))
    pieces[~mask] = 0
    return pieces


def _best_first(items: list, measure, most_of):
    """The items in decreasing measure(item), largest first between equals (items: (rows, cols)
    clusters), measuring only as many as it takes: most_of(items) -> (N,), upper bounds on their
    measures, cheaper; an item is given out once its measure reaches every unmeasured item's bound."""
    bounds = sorted(zip(most_of(items).tolist(), (len(it[0]) for it in items), range(len(items))), reverse=True)
    measured: list[tuple[float, int, int]] = []
    j = 0
    while j < len(bounds) or measured:
        while j < len(bounds) and (not measured or -measured[0][0] < bounds[j][0]):
            i = bounds[j][2]
            heapq.heappush(measured, (-measure(items[i]), -len(items[i][0]), i))
            j += 1
        yield items[heapq.heappop(measured)[2]]


class NoHandleError(DoorkitError):
    """Nothing handle-like stands out of the door."""


@dataclass
class HandleCluster:
    """points (N, 3), normals (N, 3) unit toward the sensor, heights (N,) metres above the
    door plane, pixels (N,) linear image indices or None. clipped: the handle runs out of
    view at the image's border (a clipped candidate: its visible span is only a lower bound)."""

    points: np.ndarray
    normals: np.ndarray
    heights: np.ndarray
    pixels: np.ndarray | None
    clipped: bool = False


# Sides of an image window, in the order of open_sides' flags.
NO_OPEN_SIDES = (False, False, False, False)  # top, bottom, left, right


def open_sides(door: Door, box: tuple[slice, slice], shape: tuple[int, int]) -> tuple[bool, bool, bool, bool]:
    """(top, bottom, left, right): the window `box` of an image of `shape` (H, W) ends at that
    side of the image, and the door's region reaches the image's side there too: the leaf runs
    out of view on that side, so what stops at the window's border there may stop at the end
    of the view, not past the leaf (as it does at a window side inside the image, where the
    window holds the leaf with a margin). All False without a region (door.region_mask, on the
    strided grid: its last row and column hold the image's last)."""
    m = door.region_mask
    if m is None or not m.any():
        return NO_OPEN_SIDES
    h, w = shape
    rows, cols = box
    return (rows.start == 0 and bool(m[0].any()), rows.stop == h and bool(m[-1].any()),
            cols.start == 0 and bool(m[:, 0].any()), cols.stop == w and bool(m[:, -1].any()))


def _along_border(rr, cc, shape, side: int) -> tuple[np.ndarray, np.ndarray]:
    """(along, depth_in) pixel coordinates of (rows rr, cols cc) of an (H, W) image for one
    of its sides (0 top, 1 bottom, 2 left, 3 right): the position along that side and the
    distance in from it (0 on the side)."""
    h, w = shape
    if side == 0:
        return cc, rr
    if side == 1:
        return cc, h - 1 - rr
    if side == 2:
        return rr, cc
    return rr, w - 1 - cc


def _from_border(along, inward, shape, side: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the pixels at (along, inward) of one side of an (H, W) image: the
    inverse of _along_border."""
    h, w = shape
    if side == 0:
        return inward, along
    if side == 1:
        return h - 1 - inward, along
    if side == 2:
        return along, inward
    return along, w - 1 - inward


BORDER_BAND = 3  # px in from the image's side in which a piece's contact and the leaf beside it are read
CONTACT_GAP = 2  # px either side of the contact left out of the leaf beside it (the bar's mixed edge pixels)


def search_box(door: Door, shape: tuple[int, int], margin: float = 0.15) -> tuple[slice, slice]:
    """Image window (rows, cols slices) of the door's colour region grown by `margin` of its
    size on each side (at least 16 px): a handle stands at most 15 cm proud, so seen at an
    angle it projects a little beyond the leaf, never far. The whole image without a region."""
    h, w = shape
    if door.region_mask is None or not door.region_mask.any():
        return slice(0, h), slice(0, w)
    s = door.stride
    rows = np.flatnonzero(door.region_mask.any(axis=1))
    cols = np.flatnonzero(door.region_mask.any(axis=0))
    r0, r1 = rows[0] * s, (rows[-1] + 1) * s
    c0, c1 = cols[0] * s, (cols[-1] + 1) * s
    mr = max(16, int(margin * (r1 - r0)))
    mc = max(16, int(margin * (c1 - c0)))
    return slice(max(r0 - mr, 0), min(r1 + mr, h)), slice(max(c0 - mc, 0), min(c1 + mc, w))


class HandleExtractor:
    """Handle points of a scan given its Door (see the module docstring).

    Constructed from a HandleStageConfig (None: its defaults, the one source of them), with
    keyword overrides validated against it; the fields:

    min_height, max_height: band above the door plane, metres (1-15 cm).
    sor_mean_k, sor_stddev: StatisticalOutlierRemoval meanK and stddevMulThresh.
    cluster_tolerance: metres between neighbouring points of one cluster.
    min_cluster_size: points; smaller clusters are ignored.
    normal_step: pixel offset of the organised normals; normal_k: k of PCA normals.
    min_peak_height: metres; the handle cluster's 95th-percentile height must reach it.
    edge_margin: metres; candidates closer than this to a door edge are dropped (the
        casing next to the leaf stands 1-2 cm proud too); past an edge that stops short of
        the casing beyond it, the casing's side facing the leaf is the bound
        (Door.within_casings).
    max_depth_change: metres, organised normals do not difference across larger jumps.
    noise_k: organised scans: a pixel counts as proud only above noise_k times the scan's
        depth noise σ(z) at its range (the NoiseModel given to extract), and never below
        min_height.
    noise_k_weak: organised scans: the weak floor of a hysteresis, in σ. A candidate that fails
        only for its raised border is taken again with the pixels joined to it above this
        floor (and min_height): where the noise floor stands far above min_height a grip
        crosses it only in patches, each ringed by the rest of the grip. None: not retried.
    max_vertical_extent, max_horizontal_extent: metres; longer components are casing or
        frame parts, not handles (a push bar spans at most ~0.9 m).
    max_width: metres; a component wider than this across its own length, in the door
        plane, is an object in front of the door (a push bar's housing, the widest part of
        any handle, stays under ~10 cm).
    max_raised_border: organised scans: a component with more than this share of its
        image border raised (see raised_border) is part of something larger, not a handle.
    noise_alpha: organised scans with a known noise model: a component whose excess over the
        noise floor (Σ height/σ − noise_k over its pixels) is below what the scan's noise alone,
        correlated over the width measured on the scan (the NoiseModel's correlation_px, from
        the noise stage; measured on the window when the model has none: toolkit.sensors.
        estimate.correlation_width), reaches with probability noise_alpha in the window is taken for
        noise (toolkit.sensors.noise_blobs); None: no such test.
    """

    def __init__(self, config: HandleStageConfig | None = None, **overrides):
        # config holds every parameter and its default (HandleStageConfig); keyword
        # overrides are validated against it.
        self.config = with_overrides(config, HandleStageConfig, overrides, "HandleExtractor")
        for name, value in self.config.model_dump().items():
            setattr(self, name, value)

    def candidates(self, cloud: PointCloud, door: Door) -> np.ndarray:
        """Indices (M,) into cloud of the points in the height band inside the outline."""
        height = door.heights(cloud.points)
        idx = np.flatnonzero((height >= self.min_height) & (height <= self.max_height))
        if len(idx) == 0:
            return idx
        return idx[door.inside(cloud.points[idx], self.edge_margin)]

    def _pick(self, clusters: list[np.ndarray], heights) -> np.ndarray:
        # The largest cluster reaching min_peak_height: flat blobs just above the band's
        # floor are noise or a rosette alone, not a graspable handle.
        for c in clusters:
            if np.percentile(heights(c), 95) >= self.min_peak_height:
                return c
        raise NoHandleError("no handle: no cluster of handle points")

    def noise_floor(self, z: np.ndarray, noise: NoiseModel | None, k: float | None = None) -> np.ndarray:
        """Height (m) a pixel at depth z (m) must exceed to count as proud of the door:
        k (default noise_k) times the scan's depth noise σ(z) there, at least min_height."""
        if noise is None:
            return np.full(np.shape(z), self.min_height)
        return noise.threshold(z, self.min_height, self.noise_k if k is None else k)

    def _reaches_out(self, rr, cc, pts_img, shape, runs_out=None) -> bool:
        """True for a piece that touches the window's border (the handle is in view: that
        is frame or wall) or is longer than a handle can be. runs_out(rr, cc, side) -> bool
        (_runs_out_test): whether the piece, touching that side of the window, parts the leaf
        running out of view there; a piece doing so at every side it touches is a clipped
        candidate. None: no side is open."""
        h, w = shape
        touch = (rr.min() == 0, rr.max() == h - 1, cc.min() == 0, cc.max() == w - 1)
        # What touches two sides spans the view: a casing from top to bottom, or, close up, a
        # push bar crossing the leaf from one side of the image to the other. Only the bar
        # parts the leaf at every side it touches (a casing has the wall on one side of it).
        if any(touch) and (runs_out is None or not all(runs_out(rr, cc, side) for side in range(4) if touch[side])):
            return True
        p = pts_img[rr, cc]
        return bool(np.ptp(p[:, 1]) > self.max_vertical_extent or np.ptp(p[:, 0]) > self.max_horizontal_extent)

    def _split_piece(self, pts_img, sl, mask, size) -> list[tuple[np.ndarray, np.ndarray]]:
        """Clusters (rows, cols) of one 8-connected piece (mask over the window slice sl):
        the piece itself when small, else its 3-D gated clusters."""
        if size < SMALL_PIECE:
            rr, cc = np.nonzero(mask)
            return [(rr + sl[0].start, cc + sl[1].start)]
        # float32 as it is: the clustering compares the points in float32 (organized_features).
        crop = pts_img[sl]
        cw = sl[1].stop - sl[1].start
        out = []
        for cl in euclidean_cluster_extraction_organized(crop, mask, self.cluster_tolerance, self.min_cluster_size):
            rr, cc = np.divmod(cl, cw)
            out.append((rr + sl[0].start, cc + sl[1].start))
        return out

    def _trim_to_leaf(self, rr, cc, pts_img, height, door: Door) -> list[tuple[np.ndarray, np.ndarray]]:
        """The clusters of a piece left once its pixels outside the leaf's edges (and within
        edge_margin of them) are dropped; none when no edge was found."""
        keep = door.between_edges(pts_img[rr, cc].astype(np.float64), self.edge_margin)
        if keep.all():
            return []  # nothing to cut (no usable edge, or all inside): it failed as it is
        rr, cc = rr[keep], cc[keep]
        if len(rr) < self.min_cluster_size:
            return []
        sl = (slice(rr.min(), rr.max() + 1), slice(cc.min(), cc.max() + 1))
        mask = np.zeros((sl[0].stop - sl[0].start, sl[1].stop - sl[1].start), dtype=bool)
        mask[rr - sl[0].start, cc - sl[1].start] = True
        parts, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
        sizes = np.bincount(parts.ravel())
        out = []
        for lab in np.flatnonzero(sizes[1:] >= self.min_cluster_size) + 1:
            piece = parts == lab
            if np.nanmax(height[sl][piece]) >= self.min_peak_height:
                out += self._split_piece(pts_img, sl, piece, int(sizes[lab]))
        return out

    def _organized_component(self, pts_img: np.ndarray, valid: np.ndarray, door: Door,
                             noise: NoiseModel | None = None) -> np.ndarray:
        """Linear pixel indices of the handle component of an organised scan."""
        h, w = valid.shape
        box = search_box(door, (h, w))
        rr, cc = self._component_in(pts_img[box], valid[box], door, noise, open_sides(door, box, (h, w)), box)
        return (rr + box[0].start) * w + (cc + box[1].start)

    def _runs_out_test(self, height, valid, pts_img, door: Door, noise: NoiseModel | None, sides, box,
                       pieces=None):
        """runs_out(rr, cc, side) -> bool for pieces (rows, cols of the window) touching one
        side of it (0 top, 1 bottom, 2 left, 3 right): True where that side is open (sides,
        open_sides: the image's side, where the leaf runs out of view) and the piece parts
        the leaf there, as a handle running out of view does, not a strip along the border (a
        casing or wall beyond the leaf's edge). At the border (BORDER_BAND px in), the piece
        (1) runs in from the border farther than it is wide along it, (2) stands a handle's
        standoff proud (median height min_peak_height), and (3) has the leaf on both sides
        along the border: most of the pixels over its own width beyond each end of its
        contact (CONTACT_GAP px off) lie in the door's region, on the plane within the noise
        floor. The contact is that of the whole proud piece the cluster is part of (pieces: the
        window's _pieces labels; None: the cluster's own): a bar running out over its end housing
        or bracket, which the gated clustering parts from it by depth, has that beside it, not
        the leaf. height, valid: the window's (H, W) heights (m) and finite mask; box: the
        window's place in the image (rows, cols slices), for the door's region. None when no
        side is open."""
        if not any(sides):
            return None
        shape = valid.shape
        s, region = door.stride, door.region_mask

        def runs_out(rr, cc, side) -> bool:
            if not sides[side]:
                return False
            along, inward = _along_border(rr, cc, shape, side)
            at = inward < BORDER_BAND
            if np.median(height[rr[at], cc[at]]) < self.min_peak_height:
                return False
            n_along = shape[1] if side < 2 else shape[0]
            if pieces is not None:
                a, d = np.meshgrid(np.arange(n_along), np.arange(BORDER_BAND), indexing="ij")
                r, c = _from_border(a.ravel(), d.ravel(), shape, side)
                labs = pieces[rr[at], cc[at]]
                along = np.concatenate([along[at], a.ravel()[np.isin(pieces[r, c], labs[labs > 0])]])
            else:
                along = along[at]
            a0, a1 = int(along.min()), int(along.max())
            width = a1 - a0 + 1
            if inward.max() + 1 <= width:
                return False
            for lo, hi in ((a0 - CONTACT_GAP - width, a0 - CONTACT_GAP), (a1 + 1 + CONTACT_GAP, a1 + 1 + CONTACT_GAP + width)):
                lo, hi = max(lo, 0), min(hi, n_along)
                if hi - lo < max(1, width // 2):
                    return False  # the image ends beside the piece: no leaf on that side
                a, d = np.meshgrid(np.arange(lo, hi), np.arange(BORDER_BAND), indexing="ij")
                r, c = _from_border(a.ravel(), d.ravel(), shape, side)
                ok = valid[r, c]
                z = pts_img[r, c, 2]
                with np.errstate(invalid="ignore"):
                    on_plane = ok & (np.abs(height[r, c]) < self.noise_floor(z, noise))
                in_region = region[np.minimum((r + box[0].start) // s, region.shape[0] - 1),
                                   np.minimum((c + box[1].start) // s, region.shape[1] - 1)]
                if np.count_nonzero(on_plane & in_region) <= 0.5 * len(r):
                    return False
            return True
        return runs_out

    def _component_in(self, pts_img: np.ndarray, valid: np.ndarray, door: Door,
                      noise: NoiseModel | None = None, sides=NO_OPEN_SIDES,
                      box: tuple[slice, slice] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) of the handle component inside an image window that holds the door;
        what touches the window's border is frame or wall, not a handle, but on the window's
        open sides (sides: top, bottom, left, right; open_sides) a piece parting the leaf
        that runs out of view there (_runs_out_test). box: the window's place in the image
        (rows, cols slices; None: the whole image)."""
        h, w = valid.shape
        a, b, c, d = door.plane.astype(np.float32)
        # Strided products: the window is a view, and a matrix product would copy it.
        height = pts_img[..., 0] * a + pts_img[..., 1] * b + pts_img[..., 2] * c + d
        with np.errstate(invalid="ignore"):
            band = valid & (height >= self.min_height) & (height <= self.max_height)
        # The noise floor rises with range: evaluate it only where the fixed floor passed.
        r, c = np.nonzero(band)
        z, hr = pts_img[r, c, 2], height[r, c]
        low = hr < self.noise_floor(z, noise)
        regrow = self._regrow(band, valid, r, c, z, hr, low, noise)
        band[r[low], c[low]] = False
        # No morphological opening: at 2 m a lever's grip is only ~5 px tall and holed by
        # the sensor, so the door's isolated noise pixels are left to the size filter.
        # Plain 8-connected pieces first (cheap), the 3-D gated clustering only inside the
        # bounding box of each piece large enough to matter.
        # Pieces are sized and kept by their band pixels only (_pieces).
        pieces = _pieces(band, valid)
        # Sized on the band's own pixels (the only labelled ones), not the whole window.
        sizes = np.bincount(pieces[r[~low], c[~low]], minlength=1)
        sizes[0] = 0
        big = np.flatnonzero(sizes >= self.min_cluster_size)
        boxes = ndimage.find_objects(pieces, max_label=int(big[-1]) if len(big) else 0)
        clusters = []
        for lab in big:
            sl = boxes[lab - 1]
            mask = pieces[sl] == lab
            if np.nanmax(height[sl][mask]) < self.min_peak_height:
                continue  # no part of it stands out far enough to be a handle
            clusters += self._split_piece(pts_img, sl, mask, int(sizes[lab]))
        if not clusters:
            raise NoHandleError("no handle: nothing stands out of the door plane")
        above, rank = self._noise_test(pts_img, height, noise, self._noise_bound(pts_img, valid, noise),
                                        (r[~low], c[~low], z[~low], hr[~low]))
        # Candidates are judged in _select's order: the first that passes every test is the
        # handle. Where the noise test applies they are ranked by how far they stand out of the
        # noise, not by size: a door plane tilted within RANSAC's inlier band lifts one side of
        # the leaf a σ out of the noise, and its blobs join into pieces larger than the handle
        # that barely cross the noise floor.
        if box is None:
            box = (slice(0, h), slice(0, w))
        runs_out = self._runs_out_test(height, valid, pts_img, door, noise, sides, box, pieces)
        found = self._select(clusters, pts_img, door, height, valid, keep=above, regrow=regrow, runs_out=runs_out,
                             rank=rank)
        if found is None:
            clusters = [rc for rc in clusters if above(rc)]
            if not clusters:
                raise NoHandleError("no handle: nothing stands out of the door beyond what its depth noise raises")
            # A push bar's housing or a handle near the edge can touch the casing beside
            # the leaf, which runs to the image border: cut such pieces at the leaf's
            # edges and look again (only now: a cut casing strip must not outbid a handle).
            cut = []
            for rr, cc in clusters:
                if self._reaches_out(rr, cc, pts_img, (h, w)):
                    cut += self._trim_to_leaf(rr, cc, pts_img, height, door)
            # Largest first here: the cut pieces are frame and casing, which stand well out of
            # the noise, as a handle does.
            found = self._select(cut, pts_img, door, height, valid, keep=above, regrow=regrow, runs_out=runs_out)
        if found is None:
            raise NoHandleError("no handle: no cluster of handle points")
        return found

    def _regrow(self, band, valid, r, c, z, hr, low, noise: NoiseModel | None):
        """regrow((rows, cols)) -> (rows, cols) | None: the cluster with every pixel joined to it
        (the pieces of _pieces) above the weak floor; None when that adds nothing or the weak
        floor is the noise floor everywhere (both at min_height). None instead of the function
        without a noise model or weak floor. The weak floor is evaluated and its pieces labelled
        on the first call only: most scans never ask."""
        if self.noise_k_weak is None or noise is None or not low.any():
            return None

        @functools.cache
        def weak_pieces() -> np.ndarray | None:
            """_pieces of the pixels above the weak floor, None where it is the noise floor."""
            weak = hr < self.noise_floor(z, noise, self.noise_k_weak)
            if np.array_equal(weak, low):
                return None
            # (r, c) are the band's pixels: the caller clears band's low ones after this.
            above = np.zeros(band.shape, bool)
            above[r[~weak], c[~weak]] = True
            return _pieces(above, valid)

        def regrow(rc):
            pieces = weak_pieces()
            if pieces is None:
                return None
            labs = np.unique(pieces[rc])
            labs = labs[labs > 0]
            if len(labs) == 0:
                return None
            rr, cc = np.nonzero(np.isin(pieces, labs))
            return (rr, cc) if len(rr) > len(rc[0]) else None
        return regrow

    def _noise_bound(self, pts_img, valid, noise: NoiseModel | None) -> float | None:
        """The excess (σ·pixels) a component must reach to stand out of the window's correlated
        depth noise (see noise_alpha), or None when there is no such test: the noise unknown
        or nil, or its correlation not measurable."""
        if self.noise_alpha is None or noise is None or not noise.known or not any(noise.coefficients):
            return None
        width = noise.correlation_px
        if width is None:  # not measured on the scan (a model given by hand): on this window
            width = correlation_width(pts_img, valid)
        if width is None or not np.isfinite(width):
            return None
        return noise_excess_bound(width, self.noise_k, int(np.count_nonzero(valid)), self.noise_alpha)

    def _noise_test(self, pts_img, height, noise: NoiseModel | None, bound: float | None, band=None):
        """(keep, rank): keep((rows, cols)) -> bool, the cluster's noise_excess reaches bound
        (always True when bound is None); rank: (excess, most_of), excess((rows, cols)) -> float,
        that noise_excess (σ·pixels), and most_of(clusters) -> (N,) float, cheaper upper bounds
        on the excesses of a list of clusters (None instead of the pair when bound is None).
        band: (rows, cols, z, heights) of the window's pixels in the height band above the noise
        floor, the only pixels of a cluster with an excess (those a cluster is regrown over lie
        below it): their excess with the surface at 0 bounds a cluster's from above (the surface
        is never below 0). A cluster whose upper bound is below `bound` is given that bound
        instead of its measure: it fails keep either way, and ranks below every cluster that
        passes. Each cluster is measured once however often it is asked about."""
        if bound is None:
            return (lambda rc: True), None
        upper = None
        if band is not None:
            r, c, z, hr = band
            upper = np.zeros(height.shape)
            upper[r, c] = np.clip(hr / np.maximum(noise.sigma(z.astype(np.float64)), 1e-9) - self.noise_k, 0.0, None)
        seen: dict[int, tuple[np.ndarray, float]] = {}

        def excess(rc) -> float:
            hit = seen.get(id(rc[0]))
            if hit is None or hit[0] is not rc[0]:
                bounded = None if upper is None else most(rc)
                if bounded is not None and bounded < bound:
                    hit = (rc[0], bounded)
                else:
                    hit = (rc[0], noise_excess(rc[0], rc[1], pts_img, height, noise, self.noise_k))
                seen[id(rc[0])] = hit
            return hit[1]

        def most(rc) -> float:
            return float(upper[rc].sum()) if upper is not None else excess(rc)

        def most_of(clusters) -> np.ndarray:
            if upper is None or not clusters:
                return np.array([excess(rc) for rc in clusters])
            sizes = np.array([len(rr) for rr, _ in clusters])
            rows = np.concatenate([rr for rr, _ in clusters])
            cols = np.concatenate([cc for _, cc in clusters])
            return np.add.reduceat(upper[rows, cols], np.concatenate([[0], np.cumsum(sizes)[:-1]]))
        return (lambda rc: excess(rc) >= bound), (excess, most_of)

    def raised_border(self, rr, cc, height, valid) -> float:
        """Share of the pixels bordering a piece (rows rr, cols cc of the window; 2 px
        wide) that stand at least half as high as the piece's median height (or above
        max_height, if that is lower). height: (H, W) metres above the door plane, NaN
        where there is no point; valid: (H, W) bool, the pixels with a point. A handle is
        ringed by its door (and a mounting under 1.2 cm); a high border means the piece is
        a slice of something larger: a box face fragmented by the clustering, a wall seen
        obliquely, cut out by the height band."""
        h, w = valid.shape
        r0, r1 = max(rr.min() - 2, 0), min(rr.max() + 3, h)
        c0, c1 = max(cc.min() - 2, 0), min(cc.max() + 3, w)
        piece = np.zeros((r1 - r0, c1 - c0), dtype=bool)
        piece[rr - r0, cc - c0] = True
        win = height[r0:r1, c0:c1]
        ring = ndimage.binary_dilation(piece, np.ones((5, 5), bool)) & ~piece & valid[r0:r1, c0:c1]
        n = np.count_nonzero(ring)
        if n == 0:
            return 0.0
        level = min(0.5 * float(np.median(win[piece])), self.max_height)
        with np.errstate(invalid="ignore"):
            return np.count_nonzero(win[ring] > level) / n

    def _width(self, p: np.ndarray, door: Door) -> float:
        """Extent (m) of points (N, 3) across their principal direction in the door plane."""
        _, across = in_plane_axes(p, door.normal)
        lo, hi = np.percentile((p - p.mean(axis=0)) @ across, [1, 99])
        return float(hi - lo)

    def _judge(self, rr, cc, pts_img, door: Door, height, valid, keep, runs_out=None) -> str | None:
        """Whether a cluster can be the handle: None (not), "border" (it fails the raised-border
        test alone), "inside" (it passes every test) or "outside" (every one but the centre's
        lying inside the leaf's edges). runs_out: see _reaches_out."""
        if self._reaches_out(rr, cc, pts_img, pts_img.shape[:2], runs_out):
            return None
        p = pts_img[rr, cc].astype(np.float64)
        if np.percentile(door.heights(p), 95) < self.min_peak_height:
            return None
        centre = p.mean(axis=0, keepdims=True)
        if not door.within_outline(centre)[0]:
            return None
        if self._width(p, door) > self.max_width:
            return None
        if keep is not None and not keep((rr, cc)):
            return None
        if height is not None and self.raised_border(rr, cc, height, valid) > self.max_raised_border:
            return "border"
        # The casing stands proud too, but just outside the leaf's edges; a handle's
        # centre is a few centimetres inside them. Edges can be wrong, so a component
        # that fails only this test is kept as a fallback. An edge that stops short of the
        # casing beyond it (drawn through a knob near the latch edge) bounds nothing: the
        # casing does (the centre is inside the outline already).
        m = self.edge_margin
        inside = door.within_casings(p, m) if door.casings else door.inside(centre, m)[0]
        return "inside" if inside else "outside"

    def _select(self, clusters, pts_img, door: Door, height=None, valid=None,
                keep=None, regrow=None, runs_out=None, rank=None) -> tuple[np.ndarray, np.ndarray] | None:
        """The handle among candidate clusters ((rows, cols) in the window), or None.
        height, valid: the window's heights above the door (m) and finite-pixel mask, for
        the raised-border test (the costliest, so the last). keep: an optional further
        test keep((rows, cols)) -> bool (the noise test), asked before the raised border.
        regrow: _regrow's function, for the clusters failing the raised border alone.
        runs_out: _runs_out_test's function, for clusters touching the window's open sides.
        rank: (measure, most_of) of _noise_test, candidates are judged highest measure first (the
        noise excess; _best_first); None: largest first."""
        if rank is None:
            order = sorted(clusters, key=lambda rc: -len(rc[0]))
        else:
            order = _best_first(clusters, *rank)
        fallback = largest = None
        for rr, cc in order:
            verdict = self._judge(rr, cc, pts_img, door, height, valid, keep, runs_out)
            if verdict == "border" and regrow is not None:
                grown = regrow((rr, cc))
                if grown is not None:
                    rr, cc = grown
                    verdict = self._judge(rr, cc, pts_img, door, height, valid, keep, runs_out)
            if verdict is None or verdict == "border":
                continue
            if verdict == "inside":
                return rr, cc
            hh = door.heights(pts_img[rr, cc].astype(np.float64))
            if largest is None or len(rr) > len(largest[0]):
                largest = (rr, cc)
            # Among those, prefer what has depth to it: a handle spans from its mounting to
            # its grip, a casing strip is a flat plateau.
            spread = float(np.percentile(hh, 95) - np.percentile(hh, 5))
            if fallback is None or spread > fallback[0]:
                fallback = (spread, (rr, cc))
        if fallback is None:
            return None
        # Unless the deepest is a crumb beside a far larger candidate (a grip seen from the
        # front is shallow; an edge through its long plate put both outside).
        if len(largest[0]) >= FALLBACK_DOMINANCE * len(fallback[1][0]):
            return largest
        return fallback[1]

    def extract(self, cloud: PointCloud, door: Door, images=None, noise: NoiseModel | None = None) -> HandleCluster:
        """The handle cluster. images: cloud.organized_images() for organised clouds.
        noise: the scan's depth noise σ(z), which raises the proud test's floor with range
        (None: min_height alone). Raises NoHandleError."""
        if cloud.is_organized and images is not None:
            pts_img, valid = images[0], images[1]
            h, w = valid.shape
            pix = self._organized_component(pts_img, valid, door, noise)
            # Only a clipped candidate reaches the image's border (_reaches_out holds the rest).
            r_, c_ = np.divmod(pix, w)
            clipped = bool(r_.min() == 0 or r_.max() == h - 1 or c_.min() == 0 or c_.max() == w - 1)
            flat = pts_img.reshape(-1, 3)
            keep = statistical_outlier_removal(flat[pix].astype(np.float64), self.sor_mean_k, self.sor_stddev)
            pix = pix[keep]
            rows, cols = np.divmod(pix, w)
            r0, r1 = max(rows.min() - 4, 0), min(rows.max() + 5, h)
            c0, c1 = max(cols.min() - 4, 0), min(cols.max() + 5, w)
            crop = pts_img[r0:r1, c0:c1].astype(np.float64)
            normals, ok = organized_normals(crop, np.isfinite(crop).all(axis=2), step=self.normal_step,
                                            max_depth_change=self.max_depth_change)
            rr, cc = rows - r0, cols - c0
            good = ok[rr, cc]
            pts, nrm = crop[rr, cc], normals[rr, cc]
            if good.mean() < 0.9:
                # A thin or distant grip is only a few pixels tall: pixel differences fail
                # on most of it, PCA over its nearest points does not.
                nrm, _ = estimate_normals(pts, k=min(self.normal_k, len(pts) - 1))
                good = np.isfinite(nrm).all(axis=1)
            pts, nrm, pix = pts[good], nrm[good], pix[good]
        else:
            idx = self.candidates(cloud, door)
            if len(idx) < self.min_cluster_size:
                raise NoHandleError("no handle: nothing stands out of the door plane")
            keep = statistical_outlier_removal(cloud.points[idx], self.sor_mean_k, self.sor_stddev)
            sub = cloud.points[idx[keep]]
            clusters = euclidean_cluster_extraction(sub, self.cluster_tolerance, self.min_cluster_size)
            pts = sub[self._pick(clusters, lambda c: door.heights(sub[c]))]
            nrm, _ = estimate_normals(pts, k=self.normal_k)
            good = np.isfinite(nrm).all(axis=1)
            pts, nrm, pix, clipped = pts[good], nrm[good], None, False
        if len(pts) < self.min_cluster_size:
            raise NoHandleError("no handle: the handle cluster has too few points with normals")
        return HandleCluster(pts, nrm, door.heights(pts), pix, clipped)
