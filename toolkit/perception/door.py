"""The door leaf of a scan: colour region, plane, outline and hinge axis (the paper's
door stage).

Steps, all in the camera optical frame (x right, y down, z forward, metres):
1. colour-based region growing (RegionGrowingRGB) on a strided copy of the organised image
   (pixel neighbourhoods instead of a k-d tree); the largest region is the door;
2. RANSAC plane of the region's points (threshold 0.01 m), normal oriented toward the sensor;
3. the door points at full resolution: pixels of the (dilated) region lying on the plane;
4. outline: convex or concave hull of the projected points;
5. the two vertical edges: per image row the extreme door pixel on each side, a RANSAC
   3-D line through each side's edge points, its direction made parallel to the plane and
   pointing up in the image (-y). The hinge axis is the edge away from the handle;
6. casings (organised scans): strips standing proud on both sides in the median height profile
   of the leaf's rows (door_edges.casing_ridges), the lines along their two sides; where the
   leaf merges with a wall of its colour they mark its edges (recognition.hinge_side). An
   upright pull bar over more than half the rows in view makes such a strip too; one proud
   over less than a pull handle's length with the leaf flush beyond its ends is left out.
A depth-only organised scan (no colours) takes plane regions instead of colour regions in
step 1 (`plane_regions`: connected pieces of RANSAC planes, the on-plane test widened with
the sensor's depth noise); the rest is the same. Unorganised clouds are normally projected
to a range image first (`range_image`); with that switched off they go through a voxel grid
and the k-d-tree region growing, and the edges are taken per 2 cm band of plane height.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np
from matplotlib.path import Path as PolygonPath

from ..cloud import PointCloud
from ..errors import DoorkitError
from ..geometry.vectors import cross
from ..priors import prior
from ..sensors import NoiseModel
from .config import DoorStageConfig, with_overrides
from .door_edges import (BOUNDARY_ROWS, band_extremes, boundary_ends, boundary_window, casing_ridges,
                         column_line, column_profile, edge_threshold, fit_edge_line, longest_runs, pixel_pitch,
                         plane_heights_rows, proud_stretch, run_threshold, solid_ends)
from .filters import grid_colours, row_median_filter, voxel_grid
from .leaf_bounds import CASING_INSIDE, leaf_stretch
from .morphology import dilate4, fill_holes, row_binary_closing
from .plane_regions import plane_regions
from .ransac import orient_normal_towards, refit_plane, segment_plane
from .region_growing import region_growing_rgb, region_growing_rgb_organized
from .surface import concave_hull, convex_hull_2d, plane_frame, strip_width, to_plane_coordinates


class NoDoorError(DoorkitError):
    """No door-like plane was found in the scan."""


@dataclass
class Edge:
    """A vertical door edge: point (3,) on the line, unit direction (3,) pointing up in the
    image (-y side), the fitted edge points (M, 3), and `clipped` True when the data beyond
    most of its run ends shows no boundary of the leaf (door_edges.boundary_ends: the data
    ends there, or the plane goes on past a run cut by noise): the real edge is out of view,
    and the line is no edge of the leaf."""

    point: np.ndarray
    direction: np.ndarray
    support: np.ndarray
    clipped: bool = False

    def point_at_height_of(self, q: np.ndarray) -> np.ndarray:
        """The point of the line at the height of q (3,): its foot along the direction."""
        return self.point + ((np.asarray(q) - self.point) @ self.direction) * self.direction


@dataclass
class Door:
    """plane (4,) (a, b, c, d), unit normal toward the sensor (n.p + d > 0 in front);
    region_mask (h, w) bool on the strided grid (stride `stride`) with holes filled;
    points (N, 3) door points at full resolution; outline (M, 3) hull vertices on the plane;
    left, right: the image-left and image-right edges (Edge or None); casings: per casing
    strip found, (Edge, Edge) along its image-left and image-right sides (not clipped; empty
    for an unorganised cloud)."""

    plane: np.ndarray
    points: np.ndarray
    outline: np.ndarray
    region_mask: np.ndarray | None
    stride: int
    left: Edge | None
    right: Edge | None
    casings: tuple = ()

    @property
    def normal(self) -> np.ndarray:
        return self.plane[:3]

    def within_outline(self, points: np.ndarray) -> np.ndarray:
        """(N,) bool: the projection of points (N, 3) onto the plane lies inside the outline."""
        # The plane's frame and the outline's polygon are kept for the plane and outline they
        # were made from: the stages ask about a few points at a time, many times over.
        key = (np.asarray(self.plane).tobytes(), np.asarray(self.outline).tobytes())
        cached = getattr(self, "_outline_path", None)
        if cached is None or cached[0] != key:
            frame = plane_frame(self.plane)
            outline_uv, *_ = to_plane_coordinates(self.outline, self.plane, frame)
            cached = self._outline_path = (key, frame, PolygonPath(outline_uv))
        uv, *_ = to_plane_coordinates(points, self.plane, cached[1])
        return cached[2].contains_points(uv)

    def inside(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: the projection of points (N, 3) lies inside the outline and at least
        `margin` metres inside both vertical edges (those that were found)."""
        # The edges first: a few products, where the outline's polygon test is the costly one.
        ok = self.between_edges(points, margin)
        ok[ok] = self.within_outline(np.asarray(points)[ok])
        return ok

    def between_edges(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: points (N, 3) lie at least `margin` metres inside both vertical edges
        (those found and not clipped by the image border), measured in the door plane."""
        points = np.asarray(points, dtype=np.float64)
        ok = np.ones(len(points), dtype=bool)
        for edge, sign in ((self.left, 1.0), (self.right, -1.0)):
            if edge is not None and not edge.clipped:
                ok &= sign * ((points - edge.point) @ self.across(edge)) > margin
        return ok

    def within_casings(self, points: np.ndarray, margin: float = 0.0) -> bool:
        """Whether a piece (points (N, 3)) has its centre at least margin metres inside each
        found vertical edge (as between_edges), or, outside one, lies whole at least margin
        metres on the leaf's side of the casing strip beyond that edge with no strip in between:
        the leaf runs on to its casing there, and the edge, drawn where the leaf's row runs stop
        short of it (a handle or the depth noise cutting them), is no boundary of the leaf. A
        piece reaching onto the casing strip is the casing's."""
        points = np.atleast_2d(np.asarray(points, dtype=np.float64))
        centre = points.mean(axis=0)
        for edge, sign in ((self.left, 1.0), (self.right, -1.0)):
            if edge is None or edge.clipped:
                continue
            a = sign * self.across(edge)  # toward the leaf's inside
            off = float((centre - edge.point) @ a)
            if off > margin:
                continue
            # Offsets toward the leaf's inside of each strip's two sides at the piece's height.
            sides = [sorted(((float((e.point_at_height_of(centre) - edge.point) @ a), e) for e in strip),
                            key=lambda o: o[0]) for strip in self.casings]
            behind = [hi for lo, hi in sides if hi[0] < off]
            if not behind:
                return False
            hi, side = max(behind, key=lambda o: o[0])
            # Each point against the strip's side at its own height: an edge fitted askew (a few
            # rows' run ends) would tilt a long piece's offsets from it past the casing.
            clear = float(np.min([(q - side.point_at_height_of(q)) @ a for q in points]))
            near = hi + clear  # the piece's end toward the casing
            if clear < margin or any(lo[0] < 0 and h[0] > near for lo, h in sides):
                return False
        return True

    def across(self, edge: Edge) -> np.ndarray:
        """Unit in-plane vector perpendicular to `edge`, pointing image-right (3,)."""
        a = cross(edge.direction, self.plane[:3])
        return a if a[0] >= 0 else -a

    def heights(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (N,) of points from the plane, metres, positive toward the sensor."""
        return np.asarray(points) @ self.plane[:3] + self.plane[3]

    def is_bounded_leaf(self) -> bool:
        """Both vertical edges found, neither clipped, and the door's points spanning a leaf's
        width across them (`door.leaf_min_width` to `door.leaf_max_width`, toolkit/priors.py):
        a region bounded in view as a leaf is, not a wall beside it whose far side the data
        happens to end on (a wall is wider than any leaf)."""
        if any(e is None or e.clipped for e in (self.left, self.right)) or not len(self.points):
            return False
        width = float(np.ptp(self.points @ self.across(self.left)))
        return prior("door.leaf_min_width") <= width <= prior("door.leaf_max_width")

    def on_plane_of(self, other: "Door", noise: NoiseModel, floor: float, k: float) -> bool:
        """Whether this door's points lie on `other`'s plane: their median height over it within
        k σ of the depth noise at their median depth, never under floor (m). A plane fitted to
        one surface holds the median of that surface's points; the leaf recessed behind its wall
        or standing proud of it is another surface, off the wall's plane by the recess."""
        if not len(self.points):
            return False
        h = float(np.median(other.heights(self.points)))
        return abs(h) <= float(noise.threshold(float(np.median(self.points[:, 2])), floor, k))


def bounded_door(door: Door, left: Edge, right: Edge, grid: np.ndarray, outline: str = "convex",
                 alpha: float = 0.1) -> Door:
    """The door with the vertical edges left and right (Edge, camera frame), its region the cells
    of the strided grid (grid (h, w, 3) points of door.stride's grid, camera frame, NaN where
    invalid) between them on the rows of door.region_mask (all rows for an empty one), its points the edges' fitted points
    and its outline their hull (outline "convex" or "concave" with ConcaveHull alpha, m)."""
    leaf = replace(door, left=left, right=right)
    rows = np.flatnonzero(door.region_mask.any(axis=1))
    cells = np.isfinite(grid).all(axis=2)
    if len(rows):
        cells[:rows[0]] = False
        cells[rows[-1] + 1:] = False
    cells[cells] = leaf.between_edges(grid[cells].astype(np.float64))
    points = np.concatenate([left.support, right.support])
    hull = concave_hull(points, door.plane, alpha) if outline == "concave" else convex_hull_2d(points, door.plane)
    return replace(leaf, points=points, outline=hull, region_mask=cells)


CASING_SIDE_BAND = 0.04  # m beyond a casing strip either side: the surfaces it stands proud of
# Half the smallest step a casing makes: the profile's mean over a strip blurs at its sides.
CASING_STEP_SHARE = 0.5
FLUSH_ROWS = 3  # sampled rows of flush leaf beyond each end of a proud stretch: a bar's end, not noise
PLANE_NOISE_K = 2.0  # depth-only scans: a cell is on a plane within this many sigma of noise


class DoorDetector:
    """Finds the door leaf and its vertical edges (see the module docstring).

    Constructed from a DoorStageConfig (None: its defaults, the one source of them), with
    keyword overrides validated against it; the fields:

    stride: pixel step of the grid used for region growing (1 = full resolution).
    distance_threshold, point_color_threshold, region_color_threshold, min_cluster_size:
        RegionGrowingRGB parameters (metres, RGB units, points on the strided grid).
    neighbor_gate: metres between adjacent pixels' points for them to be linked.
    plane_threshold: RANSAC distance threshold (m), the paper's 0.01.
    plane_iterations: RANSAC max iterations.
    plane_refit_k, plane_refit_iterations: organised scans with a known noise model: the
        RANSAC plane is refit (PCA) plane_refit_iterations times on the region's points within
        plane_refit_k times the depth noise σ(z) of it (at least plane_threshold). Where σ
        exceeds the RANSAC threshold, its inliers are a thin slice of the noisy leaf around
        the hypothesis, and their refit keeps the hypothesis's tilt: a few tenths of a degree,
        a σ across the leaf, which sinks the handle's side of the leaf under the proud test's
        floor and lifts the other side's noise above it. A refit that moves the plane by
        plane_threshold or more at RANSAC's inliers' centroid is not taken. 0 iterations: no refit.
    outline: "convex" or "concave"; concave_alpha: ConcaveHull alpha (m).
    edge_row_step: full-resolution rows between two edge samples.
    edge_line_threshold: RANSAC threshold (m) of the edge line fits.
    edge_plane_threshold: metres; a pixel belongs to the leaf's row run when its
        median-filtered height above the plane is below this.
    edge_smooth_rows: the heights are first averaged over this many rows (door_edges.
        vertical_mean_rows), along the leaf's near-vertical edges;
    edge_median_px: width of that horizontal median filter; edge_gap_px: holes of up to
        this many pixels inside a run are closed.
    min_run_fraction: rows whose leaf run is shorter than this share of the median run are
        not part of the leaf.
    voxel_size: voxel grid leaf (m) used for unorganised clouds.
    min_door_points: fewer door points than this is "no door".
    colour_window: organised scans: each grid cell's colour is the mean of the valid pixels
        of the colour_window x colour_window block at the cell's sample pixel (a camera's
        noise of 5-7 grey levels on a dark leaf breaks single pixels' links at
        point_color_threshold; the mean of four halves it); 1 takes the sample pixel alone.
    join_coplanar: organised scans: colour regions of the door's colour (depth-only scans:
        plane regions) lying in its plane above or below the door's region join it (a push
        bar across the whole leaf cuts the leaf's region in two).
    edge_noise_k: when > 0, the leaf-run test admits edge_noise_k times the scan's depth
        noise σ(z) (the NoiseModel given to detect) where that exceeds edge_plane_threshold.
    """

    def __init__(self, config: DoorStageConfig | None = None, **overrides):
        # config holds every parameter and its default (DoorStageConfig); keyword
        # overrides are validated against it.
        self.config = with_overrides(config, DoorStageConfig, overrides, "DoorDetector")
        for name, value in self.config.model_dump(exclude={"hinge_offset"}).items():
            setattr(self, name, value)

    # -- stages -------------------------------------------------------------------------
    def detect(self, cloud: PointCloud, images=None, colour: bool = True, noise: NoiseModel | None = None) -> Door:
        """The Door of `cloud` (camera optical frame). images: optional output of
        cloud.organized_images(). colour: False finds an organised scan's leaf by its
        geometry alone (plane regions) even when it has colours. noise: the scan's depth
        noise σ(z), which widens the on-plane tests (None: the fixed thresholds alone).
        Raises NoDoorError."""
        noise = NoiseModel.none() if noise is None else noise
        if cloud.is_organized:
            pts_img, valid, col_img = images if images is not None else cloud.organized_images()
            return self._detect_organized(pts_img, valid, col_img if colour else None, noise)
        return self._detect_unorganized(cloud)

    def _plane(self, pts: np.ndarray, noise: NoiseModel | None = None) -> np.ndarray:
        if len(pts) < max(3, self.min_door_points // (self.stride ** 2)):
            raise NoDoorError("no door: the largest colour region is too small")
        model, inliers = segment_plane(pts, self.plane_threshold, self.plane_iterations, rng=0)
        if len(inliers) < max(3, self.min_door_points // (self.stride ** 2)):
            raise NoDoorError("no door: no plane in the largest colour region")
        if noise is not None and noise.known and self.plane_refit_k > 0 and self.plane_refit_iterations > 0:
            refit = refit_plane(pts, model, noise.threshold(pts[:, 2], self.plane_threshold, self.plane_refit_k),
                                self.plane_refit_iterations)
            # A region holding a second surface within the band (a wall of the leaf's colour
            # a few cm behind it) pulls the refit off the leaf: it may turn the plane, not move it.
            if abs(pts[inliers].mean(axis=0) @ refit[:3] + refit[3]) < self.plane_threshold:
                model = refit
        return orient_normal_towards(model)

    def _detect_organized(self, pts_img, valid, col_img, noise: NoiseModel) -> Door:
        s = self.stride
        p_s, v_s = pts_img[::s, ::s], valid[::s, ::s]
        c_s = None if col_img is None else grid_colours(col_img, valid, s, self.colour_window)
        if c_s is None:
            # The plane test widens with the depth noise: at 2 m a 1 cm band holds only about
            # 85 % of a flat leaf's cells, and the opening would then shred it.
            z = np.where(v_s, p_s[..., 2], 1.0)
            tol = noise.threshold(z, self.plane_threshold, PLANE_NOISE_K)
            labels = plane_regions(p_s, v_s, self.plane_threshold, min_size=self.min_cluster_size,
                                   max_iterations=self.plane_iterations, tolerance=tol)
        else:
            labels = region_growing_rgb_organized(
                c_s, v_s, p_s, self.distance_threshold, self.point_color_threshold,
                self.region_color_threshold, self.min_cluster_size, neighbor_distance_gate=self.neighbor_gate)
        if not (labels >= 0).any():
            raise NoDoorError("no door: region growing found no region")
        door_label = self._door_label(labels, v_s, points=p_s)
        region = labels == door_label
        plane = self._plane(p_s[region].astype(np.float64), noise)
        if self.join_coplanar:
            region = self._join_coplanar(labels, door_label, plane, p_s, c_s)
        # Full resolution: pixels of the region's cells (grown by one cell so the edges are
        # not cut at the cell size); on them, the leaf of every sampled row.
        filled = fill_holes(region)
        grown = dilate4(filled)
        h, w = valid.shape
        step = self.edge_row_step
        rows = np.arange(0, h, step)
        up = np.repeat(grown[rows // s], s, axis=1)[:, :w]
        sub = pts_img[::step]  # the rows `rows`, as views
        reach = boundary_window(noise.correlation_px, self.edge_median_px)
        height = plane_heights_rows(pts_img, valid, plane, rows, self.edge_smooth_rows, up,
                                    self.edge_median_px + self.edge_gap_px + 2 + reach)
        v_all = valid[::step]
        data_ends = (np.argmax(v_all, axis=1), w - 1 - np.argmax(v_all[:, ::-1], axis=1))
        first, last, bound_l, bound_r = self._leaf_runs(height, up & v_all, sub[..., 2], noise, up & ~v_all,
                                                        data_ends, v_all, reach)
        length = last - first + 1
        # Rows crossing the door have long runs; short ones are noise on the casing or the
        # lining above the leaf and would stretch the outline.
        ok = length >= max(3.0, self.min_run_fraction * np.median(length[length > 0])) if (length > 0).any() \
            else length > 0
        if ok.sum() < 5:
            raise NoDoorError("no door: too few rows of the door plane")
        rows, first, last = rows[ok], first[ok], last[ok]
        ends = np.concatenate([pts_img[rows, first], pts_img[rows, last]]).astype(np.float64)
        # An edge is clipped unless the data beyond most of its run ends shows the leaf's
        # boundary (door_edges.boundary_ends): where the leaf runs on to where the data ends
        # (the image's border, a stereo camera's invalid band, a time-of-flight camera's mask,
        # a close view whose far side is out of range), or on in the plane past a run cut by
        # correlated noise, the line is no edge of the leaf.
        v_rows = valid[rows]
        pitch = pixel_pitch(sub[::8])
        solid_l, solid_r = solid_ends(v_rows, first, last)
        left = self._fit_edge(pts_img[rows, first].astype(np.float64), plane,
                              bool(np.mean(bound_l[ok]) < BOUNDARY_ROWS), pitch, solid_l)
        right = self._fit_edge(pts_img[rows, last].astype(np.float64), plane,
                               bool(np.mean(bound_r[ok]) < BOUNDARY_ROWS), pitch, solid_r)
        outline = self._outline(ends, plane)
        casings = self._casings(height[ok], pts_img, rows, plane, pitch, sub[ok][..., 2])
        return self._within_casings(Door(plane, ends, outline, filled, s, left, right, casings), p_s)

    def _within_casings(self, door: Door, grid: np.ndarray) -> Door:
        """The door bounded by the casing strips round its leaf where its region runs past them
        (leaf_bounds.leaf_stretch: a leaf merged with a wall of its colour into one region):
        each edge outside the leaf's stretch (or clipped, or missing) becomes the side of the
        casing facing the leaf; the region becomes the grid cells (grid (h, w, 3) points of the
        strided image, camera frame) between the new edges on the region's rows, the outline and
        points the edges' lines. Unchanged when no casing was found or they bound the region."""
        if not door.casings:
            return door
        ref = np.median(door.points, axis=0)
        across = door.across(door.casings[0][0])

        def offset(e: Edge) -> float:
            return float((e.point_at_height_of(ref) - ref) @ across)

        strips = [(offset(lo), offset(hi)) for lo, hi in door.casings]
        found = tuple(e is not None and not e.clipped for e in (door.left, door.right))
        run = (-np.inf if door.left is None else offset(door.left), np.inf if door.right is None else offset(door.right))
        pick = leaf_stretch(strips, run, found)
        if pick is None:
            return door
        (lo, i0), (hi, i1) = pick
        mid = 0.5 * (lo + hi)

        def side(i: int, edge: Edge | None, keep: bool, facing: int) -> Edge:
            """The stretch's end: a found edge (i -1 left, -2 right), else strip i's side facing
            the leaf, unless the edge found lies inside its half of the stretch (keep): that edge
            is the leaf's own boundary and stays."""
            if i < 0:
                return (door.left, door.right)[-1 - i]
            return edge if keep else door.casings[i][facing]

        left = side(i0, door.left, found[0] and lo - CASING_INSIDE <= run[0] <= mid, 1)
        right = side(i1, door.right, found[1] and mid <= run[1] <= hi + CASING_INSIDE, 0)
        if left is door.left and right is door.right:
            return door
        return bounded_door(door, left, right, grid, self.outline, self.concave_alpha)

    def _casings(self, height: np.ndarray, pts_img: np.ndarray, rows: np.ndarray, plane: np.ndarray,
                 pitch: float, depth: np.ndarray) -> tuple:
        """The casing strips standing proud on both sides in the column profile of the leaf's
        rows (door_edges.casing_ridges): height (R, W) m above the plane at rows (R,) of the
        organised points pts_img (H, W, 3); depth (R, W) their z (m). Returns a tuple of
        (Edge, Edge) per strip, the lines along its left and its right side (camera frame)."""
        known = depth[np.isfinite(height) & np.isfinite(depth)]
        z = float(np.median(known)) if len(known) else np.nan
        if not (np.isfinite(pitch) and np.isfinite(z) and pitch > 0 and z > 0):
            return ()
        threshold = CASING_STEP_SHARE * prior("door.casing_min_step")
        px_per_m = 1.0 / (pitch * z)
        ridges = casing_ridges(column_profile(height), px_per_m, prior("door.casing_min_width"),
                               prior("door.casing_max_width"), CASING_SIDE_BAND, threshold)
        side = max(2, int(round(CASING_SIDE_BAND * px_per_m)))
        out = []
        for c0, c1, _ in ridges:
            if self._pull_bar(height, pts_img, rows, plane, (c0, c1), side, threshold):
                continue
            pair = [column_line(pts_img[rows, c].astype(np.float64), plane) for c in (c0, c1)]
            if pair[0] is not None and pair[1] is not None:
                out.append(tuple(Edge(*line) for line in pair))
        return tuple(out)

    @staticmethod
    def _pull_bar(height: np.ndarray, pts_img: np.ndarray, rows: np.ndarray, plane: np.ndarray,
                  cols: tuple[int, int], side: int, threshold: float) -> bool:
        """Whether the strip of columns cols (first, last) of the leaf's heights (R, W) (m above
        the plane at rows (R,) of pts_img (H, W, 3)) is an upright pull bar, not a casing: it
        stands proud (door_edges.proud_stretch, by threshold m over the mean of the side
        pixels beyond either side) over a stretch shorter than any pull handle
        (pull_handle.max_length), there as far as a pull handle's grip stands out
        (pull_handle.min_standoff, more than a casing), with the leaf flush beyond both its
        ends, where a casing runs the leaf's full height. The median over rows that found the strip brings out a bar
        covering over half of the leaf's rows in view as well as a casing."""
        c0, c1 = cols
        with np.errstate(invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # rows without data: NaN
            mid = np.nanmean(height[:, c0:c1 + 1], axis=1)
            beside = np.fmax(np.nanmean(height[:, max(0, c0 - side):c0], axis=1),
                             np.nanmean(height[:, c1 + 1:c1 + 1 + side], axis=1))
        step = mid - beside
        stretch = proud_stretch(step, threshold)
        if stretch is None:
            return False
        i, j = stretch
        inside = step[i:j + 1]
        # The strip's mean over its width blurs a bar's grip at its sides as a casing's.
        if not np.nanmedian(inside) > CASING_STEP_SHARE * prior("pull_handle.min_standoff"):
            return False
        for beyond in (step[:i], step[j + 1:]):
            known = beyond[np.isfinite(beyond)]
            if len(known) < FLUSH_ROWS or np.median(known) > threshold:
                return False
        line = column_line(pts_img[rows[i:j + 1], (c0 + c1) // 2].astype(np.float64), plane)
        if line is None:
            return False
        along = line[2] @ line[1]
        return float(along.max() - along.min()) < prior("pull_handle.max_length")

    @staticmethod
    def _door_label(labels, valid=None, min_share: float = 0.15, points=None) -> int:
        """The door's region among the colour regions (H, W) of the strided image.

        The paper takes the largest region. From a few metres away the wall beside the door
        is larger, so the largest region that reaches neither the left nor the right border
        of the image is taken instead (the leaf's two edges are in view; the wall on either
        side and the floor reach a border), if it has at least min_share of the largest
        region's points; else the largest region (e.g. a door merged with a wall of its
        colour). A border is where the data ends: a stereo camera's invalid band along its
        left side or a time-of-flight camera's circular mask keep the wall off the image's
        own border, so the first and last valid cells of each row (valid (H, W)) count as
        border cells too, for a region that holds them in at least two rows. Given the grid's
        points (H, W, 3) m, it skips regions narrower than a casing (close up, only the leaf
        reaches the borders).
        """
        counts = np.bincount(labels[labels >= 0])
        order = np.argsort(-counts, kind="stable")
        on_left = set(np.unique(labels[:, 0]).tolist())
        on_right = set(np.unique(labels[:, -1]).tolist())
        if valid is not None:
            rows = np.flatnonzero(valid.any(axis=1))
            first = np.argmax(valid[rows], axis=1)
            last = valid.shape[1] - 1 - np.argmax(valid[rows, ::-1], axis=1)
            for side, cols in ((on_left, first), (on_right, last)):
                labs, n = np.unique(labels[rows, cols], return_counts=True)
                side.update(labs[n >= 2].tolist())
        for lab in order:
            if counts[lab] < min_share * counts[order[0]]:
                break
            if lab in on_left or lab in on_right:
                continue
            if points is None or not strip_width(points[labels == lab]) < prior("door.casing_max_width"):
                return int(lab)
        return int(order[0])

    def _join_coplanar(self, labels: np.ndarray, door_label: int, plane: np.ndarray, pts: np.ndarray,
                       colors: np.ndarray) -> np.ndarray:
        """(H, W) bool mask of the door's region and of the regions that continue it: mean
        colour within region_color_threshold of the door region's, inside the door region's
        column range for at least half their width, touching no side of the image (left or
        right) that the door's region does not touch itself, and in the door's plane (median
        distance under plane_threshold). labels, pts, colors:
        the strided grid's region labels (-1 none), points (m) and RGB (None: a depth-only
        scan, whose regions are plane pieces; the colour test is left out)."""
        region = labels == door_label
        ok = labels >= 0
        lab = labels[ok]
        n = int(lab.max()) + 1
        counts = np.bincount(lab, minlength=n)
        big = counts >= self.min_cluster_size
        big[door_label] = False
        if not big.any():
            return region
        if colors is None:
            near = np.ones(n, dtype=bool)
        else:
            # Sums of 8-bit values, exact in float64 in any order: bincount converts them itself.
            rgb = colors[ok]
            mean = np.stack([np.bincount(lab, rgb[:, k], minlength=n) for k in range(3)], axis=1) / np.maximum(counts, 1)[:, None]
            near = np.linalg.norm(mean - mean[door_label], axis=1) < self.region_color_threshold
        cand = np.flatnonzero(big & near)
        # A region reaching a side of the image is the wall beyond the leaf's edge there,
        # unless the door's region reaches that side too: the leaf runs out of view on that
        # side, and a region of its colour and plane there is more of it (a push bar seen
        # close parts the leaf in two halves that both run out of view).
        for col in (0, -1):
            if not region[:, col].any():
                cand = cand[~np.isin(cand, labels[:, col])]
        if len(cand) == 0:
            return region
        cols = np.flatnonzero(region.any(axis=0))
        c0, c1 = cols[0], cols[-1]
        for r in cand:
            m = labels == r
            rc = np.flatnonzero(m.any(axis=0))
            if min(rc[-1], c1) - max(rc[0], c0) < 0.5 * (rc[-1] - rc[0]):
                continue
            d = pts[m].astype(np.float64) @ plane[:3] + plane[3]
            if np.median(np.abs(d)) < self.plane_threshold:
                region |= m
        return region

    def _leaf_runs(self, height: np.ndarray, allowed: np.ndarray, depth: np.ndarray | None = None,
                   noise: NoiseModel | None = None, holes: np.ndarray | None = None,
                   data_ends: tuple | None = None, valid: np.ndarray | None = None,
                   reach: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Per row of `height` (R, W) (m above the plane; NaN: off it), the first and last column
        of its longest run of on-plane pixels (leftmost of equal runs; last = first - 1 if none),
        after a row median filter (so a tight threshold parts the leaf from a casing 1-2 cm
        proud of it) and closing gaps up to edge_gap_px. depth (R, W) z (m) and noise σ(z): the
        noise-aware threshold (door_edges.run_threshold). holes (R, W): region pixels without a
        return, which runs cross; data_ends (first (R,), last (R,)): runs inside them go first
        (door_edges.longest_runs). valid (R, W) and reach > 0: the data beyond each end tested for
        the leaf's boundary (door_edges.boundary_ends), pixels outside `allowed` off the leaf.
        Returns first, last (R,) and two (R,) bools: the first / last end shows a boundary."""
        r, w = height.shape
        first = np.zeros(r, dtype=np.int64)
        last = np.full(r, -1, dtype=np.int64)
        bound_l, bound_r = np.zeros(r, dtype=bool), np.zeros(r, dtype=bool)
        rows = np.flatnonzero(allowed.any(axis=1))
        if len(rows) == 0:
            return first, last, bound_l, bound_r
        # Only the window of allowed pixels, padded by more than the filters reach: the
        # median and closing results inside it are those of the whole row.
        cols = np.flatnonzero(allowed.any(axis=0))
        pad = self.edge_median_px + self.edge_gap_px + 2 + reach
        c0, c1 = max(cols[0] - pad, 0), min(cols[-1] + 1 + pad, w)
        # Consecutive rows (the usual case) as views of the window, others gathered.
        at = slice(rows[0], rows[-1] + 1) if rows[-1] - rows[0] + 1 == len(rows) else rows
        sub_h, sub_a = height[at, c0:c1], allowed[at, c0:c1]
        known = np.isfinite(sub_h)
        sub_h = np.where(known, sub_h, 1.0)
        smooth = row_median_filter(sub_h, self.edge_median_px)
        threshold = run_threshold(None if depth is None else depth[at, c0:c1], noise,
                                  self.edge_plane_threshold, self.edge_noise_k)
        on = sub_a & (np.abs(smooth) < threshold)
        if self.edge_gap_px > 0:
            on = row_binary_closing(on, self.edge_gap_px + 1) & sub_a | on
        ends = None if data_ends is None else (data_ends[0][rows] - c0, data_ends[1][rows] - c0)
        f, l = longest_runs(on, None if holes is None else holes[at, c0:c1], ends)
        found = l >= f
        first[rows[found]] = f[found] + c0
        last[rows[found]] = l[found] + c0
        if valid is not None and reach > 0:
            seen = valid[at, c0:c1] & known
            bl, br = boundary_ends(smooth, seen, f, l, threshold, reach, self.edge_median_px, ~sub_a)
            bound_l[rows], bound_r[rows] = bl & found, br & found
        return first, last, bound_l, bound_r

    def _detect_unorganized(self, cloud: PointCloud) -> Door:
        pts, cols = voxel_grid(cloud.points, self.voxel_size, cloud.colors)
        if len(pts) < 3:
            raise NoDoorError("no door: too few points")
        if cols is not None:
            labels = region_growing_rgb(pts, cols, self.distance_threshold, self.point_color_threshold,
                                        self.region_color_threshold, self.min_cluster_size)
            if not (labels >= 0).any():
                raise NoDoorError("no door: region growing found no region")
            region = labels == int(np.argmax(np.bincount(labels[labels >= 0])))
        else:
            region = np.ones(len(pts), dtype=bool)
        old_stride, self.stride = self.stride, 1
        try:
            plane = self._plane(pts[region])
        finally:
            self.stride = old_stride
        on = np.abs(cloud.points @ plane[:3] + plane[3]) < self.plane_threshold
        door_pts = cloud.points[on]
        if len(door_pts) < self.min_door_points // 4:
            raise NoDoorError("no door: too few points on the door plane")
        left, right = self._edges_bands(door_pts, plane)
        return Door(plane, door_pts, self._outline(door_pts, plane), None, 1, left, right)

    # -- outline and edges --------------------------------------------------------------
    def _outline(self, pts: np.ndarray, plane: np.ndarray) -> np.ndarray:
        if self.outline == "concave":
            return concave_hull(pts, plane, self.concave_alpha)
        return convex_hull_2d(pts, plane)

    def _fit_edge(self, pts: np.ndarray, plane: np.ndarray, clipped: bool, pitch: float = float("nan"),
                  solid: np.ndarray | None = None) -> Edge | None:
        """The Edge through run-end points (N, 3) on the plane (door_edges.fit_edge_line); pitch:
        the angle (rad) of one pixel (NaN: unknown), solid (N,): ends not at a hole."""
        fit = fit_edge_line(pts, plane, edge_threshold(pts, pitch, self.edge_line_threshold), solid)
        return None if fit is None else Edge(*fit, clipped)

    def _edges_bands(self, door_pts: np.ndarray, plane: np.ndarray, band: float = 0.02):
        left, right = band_extremes(door_pts, plane, band)
        return self._fit_edge(left, plane, False), self._fit_edge(right, plane, False)
