"""Type-specific corrections of the parameter rules' points, from the handle's own points.

- knob: the centre moved across the door onto the axis of revolution fitted to the knob's
  points, its height above the door averaged with the widest slice's (knob_on_axis);
- push bar: the grasp point moved along the bar to the middle between the door's two edges
  and to the middle between its end housings (push_bar_centre).

Camera optical frame, metres.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..perception.cuboid import Cuboid
from ..perception.door import Door
from ..perception.handle import HandleCluster
from ..perception.ray_smoothing import smooth_along_rays
from ..perception.revolution import revolution_axis, widest_height
from ..perception.surface import to_plane_coordinates
from .hinge_side import LATCH_HOUSING_MIN, cluster_housings

KNOB_AXIS_AGREEMENT = 0.02  # m
# m: within it the template's height and the widest slice's are averaged (the template's
# errs with the library's knob shapes, by ~10 mm on knobs larger than the library's, the
# slice's with the knob's own view); beyond it they are not taken for one knob.
KNOB_WIDEST_AGREEMENT = 0.02
PUSH_BAR_CENTRE_AGREEMENT = 0.08  # m
PUSH_BAR_HOUSING_AGREEMENT = 0.02  # m: edges' and housings' middles averaged within it


def knob_revolution(door: Door, handle: HandleCluster, ray_neighbours: int = 0):
    """(axis point (3,) in the door plane, widest slice's height above the door (m)) of the
    knob's revolution fit (camera frame), or None when the fit fails. With ray_neighbours
    the axis is fitted to the points smoothed along their rays over that many neighbours
    (smooth_along_rays): the slices of a knob seen from one side lean toward the sensor by a
    share of the depth noise. The widest slice's height stays the raw points' own, the one
    the library's widest_offset was measured on."""
    try:
        uv, origin, u, v = to_plane_coordinates(handle.points, door.plane)
        centre, radii, slice_heights = revolution_axis(uv, handle.heights)
        if ray_neighbours:
            smooth = smooth_along_rays(handle.points, ray_neighbours)
            suv, _, _, _ = to_plane_coordinates(smooth, door.plane, (origin, u, v))
            centre, _, _ = revolution_axis(suv, door.heights(smooth))
    except InputError:
        return None
    return origin + centre[0] * u + centre[1] * v, widest_height(radii, slice_heights)


def knob_on_axis(door: Door, handle: HandleCluster, params, widest_offsets: np.ndarray | None = None,
                 widest_footprints: np.ndarray | None = None, pixel_pitch: float = float("nan"),
                 ray_neighbours: int = 0) -> None:
    """Move a knob's centre (rotation centre = grasp point of params, a HandleParameters,
    in place) across the door onto the axis of revolution fitted to its points; the
    template's in-plane position leans toward the side the sensor sees. Its height above the
    door is the template's, averaged with the widest slice's height less the templates'
    median widest_offset when they have one and the two agree within KNOB_WIDEST_AGREEMENT
    (two estimates with independent errors: the template's follows the library's knob
    shapes, the slice's the knob's own). On a knob seen finer than the entries were
    (finer_than_templates; a close view), the slice's alone, each offset scaled by one
    pixel's footprint at the knob (its depth times pixel_pitch, rad) over the footprint it
    was measured at (widest_footprints, m), since the templates' heights were learnt at
    coarser footprints only; within the entries' footprints the offsets are taken as
    measured (there they follow the view's angle and noise as much as the footprint). Left
    as it is when the fit fails or lands more than KNOB_AXIS_AGREEMENT away (a cluster that
    is not all knob). ray_neighbours: as knob_revolution's."""
    fit = knob_revolution(door, handle, ray_neighbours)
    if fit is None:
        return
    axis_point, widest = fit
    gp = params.grasp_point
    height = float(gp @ door.normal + door.plane[3])
    footprint = float(gp[2]) * pixel_pitch
    finer = finer_than_templates(widest_footprints, footprint)
    offsets = scaled_offsets(widest_offsets, widest_footprints if finer else None, footprint)
    if len(offsets):
        other = widest - float(np.median(offsets))
        if finer:
            height = other
        elif abs(other - height) < KNOB_WIDEST_AGREEMENT:
            height = 0.5 * (height + other)
    moved = axis_point + height * door.normal
    if np.linalg.norm(moved - gp) > KNOB_AXIS_AGREEMENT:
        return
    params.grasp_point = moved
    params.rotation_center = moved.copy()


def scaled_offsets(offsets: np.ndarray | None, footprints: np.ndarray | None, footprint: float) -> np.ndarray:
    """The finite widest-slice offsets (m), each scaled by footprint / the footprint it was
    measured at (m per pixel at the knob) where both are known. The slice's lean grows with
    the spacing of the points on the knob (the silhouette's last pixels are lost): the
    library's offsets, measured at 1-2 m, overstate it at a wrist camera's 0.2-0.6 m."""
    off = np.asarray([] if offsets is None else offsets, dtype=np.float64)
    fp = np.full(len(off), np.nan) if footprints is None else np.asarray(footprints, dtype=np.float64)
    known = np.isfinite(fp) & (fp > 0) & np.isfinite(footprint) & (footprint > 0)
    scale = np.where(known, footprint / np.where(known, fp, 1.0), 1.0)
    off = off * scale
    return off[np.isfinite(off)]


def finer_than_templates(footprints: np.ndarray | None, footprint: float) -> bool:
    """Whether the knob's pixel footprint (m) is finer than any the matched entries were
    measured at: their template heights were never learnt at that resolution, while the
    widest slice only gets sharper."""
    fp = np.asarray([] if footprints is None else footprints, dtype=np.float64)
    fp = fp[np.isfinite(fp)]
    return bool(len(fp)) and np.isfinite(footprint) and footprint < float(fp.min())


def knob_widest_offset(door: Door, handle: HandleCluster, centre: np.ndarray) -> float:
    """How far (m) the widest slice of the knob's revolution fit stands above the height
    of its true centre (3,) (camera frame); NaN when the fit fails."""
    fit = knob_revolution(door, handle)
    if fit is None:
        return float("nan")
    return fit[1] - float(np.asarray(centre) @ door.normal + door.plane[3])


def push_bar_centre(door: Door, cub: Cuboid, grasp: np.ndarray, points: np.ndarray | None = None) -> np.ndarray:
    """Push bars are centred on the leaf, and on their end housings (the bar's middle is
    halfway between the housings' middles, whatever their widths). Move the grasp point (3,)
    along the bar to the middle between the door's two edges, when both are found and that
    middle lies within PUSH_BAR_CENTRE_AGREEMENT of the cluster's centre (a wrong edge moves
    it far off; the cluster alone is off-centre by the unequal end housings or a housing out
    of view); then, when the handle points (N, 3) show both housings (housing_middle), to
    that middle, or to the mean of the two middles when they agree within
    PUSH_BAR_HOUSING_AGREEMENT (the edges' errors and the housings' are independent)."""
    a1 = cub.rotation[:, 0]
    if door.left is not None and door.right is not None:
        mid = (door.left.point_at_height_of(grasp) + door.right.point_at_height_of(grasp)) / 2.0
        if abs((mid - cub.center) @ a1) <= PUSH_BAR_CENTRE_AGREEMENT:
            grasp = grasp + ((mid - grasp) @ a1) * a1
    housings = None if points is None else housing_middle(cub, points)
    if housings is None:
        return grasp
    t = float((grasp - cub.center) @ a1)
    target = 0.5 * (t + housings) if abs(housings - t) < PUSH_BAR_HOUSING_AGREEMENT else housings
    return grasp + (target - t) * a1


def housing_middle(cub: Cuboid, points: np.ndarray) -> float | None:
    """Along the cuboid's axis 1 (m from its centre), the middle between the middles of a
    push bar's two end housings seen in its points (N, 3), or None unless both are seen and
    one is short enough for the hinge side's (under the latch housing's least width: two
    long spans are the bar's own points taken for housings)."""
    plus, minus = cluster_housings(cub, points)
    if plus is None or minus is None or min(plus[1] - plus[0], minus[1] - minus[0]) >= LATCH_HOUSING_MIN:
        return None
    return 0.25 * (plus[0] + plus[1] + minus[0] + minus[1])
