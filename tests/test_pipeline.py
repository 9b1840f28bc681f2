"""The recognition pipeline: hinge axis on an analytic door, parameter rules on a synthetic
cuboid, library round trip, and the whole pipeline on a few generated scans."""
from __future__ import annotations

import numpy as np
import pytest

from generators.config import load_config
from generators.dataset.generate import generate_dataset
from toolkit.cloud import PointCloud
from toolkit.errors import ConfigError
from toolkit.perception.cuboid import Cuboid
from toolkit.perception.door import DoorDetector
from toolkit.perception.lines import angle_between_lines, point_line_distances
from toolkit.recognition.pipeline import DoorPipeline, PipelineConfig, load_pipeline_config
from toolkit.perception.range_image import organize
from toolkit.recognition.library import VFHLibrary
from toolkit.recognition.parameters import PaperRule, TemplateRule, check_alpha, from_template, to_template
from toolkit.recognition.stages.features import mount_ends


def _rays(h=480, w=640, f=580.0):
    """(x/z, y/z) of every pixel's ray, each (h, w), for a centred principal point."""
    rows, cols = np.mgrid[0:h, 0:w]
    return (cols - w / 2) / f, (rows - h / 2) / f


def _scan(xn, yn, depth, colors) -> PointCloud:
    """Organised PointCloud of points at `depth` (h, w) along the rays, colours (h, w, 3)."""
    h, w = depth.shape
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    return PointCloud(pts, np.asarray(colors).reshape(-1, 3).astype(np.uint8), pixels=np.arange(h * w),
                      image_shape=(h, w))


def synthetic_door(h=480, w=640, f=580.0, z=1.5, half_width=0.4, x0=0.05):
    """Organised scan of a fronto-parallel door (x in [x0 - hw, x0 + hw]) on a darker wall
    2 cm behind it. Returns (PointCloud, left edge x, right edge x)."""
    xn, yn = _rays(h, w, f)
    door = np.abs(xn * z - x0) <= half_width
    depth = np.where(door, z, z + 0.02)
    col = np.where(door[..., None], [200, 180, 150], [90, 90, 90])
    return _scan(xn, yn, depth, col), x0 - half_width, x0 + half_width


def test_hinge_edges_on_a_synthetic_door():
    cloud, xl, xr = synthetic_door()
    door = DoorDetector().detect(cloud)
    assert door.normal @ np.array([0, 0, -1.0]) > 0.999  # toward the sensor
    for edge, x in ((door.left, xl), (door.right, xr)):
        assert edge is not None and not edge.clipped
        assert np.degrees(angle_between_lines(edge.direction, [0, -1, 0])) < 0.5
        assert edge.direction[1] < 0  # up in the image
        # The true edge line x = const, z = 1.5; pixel spacing here is 2.6 mm.
        d = point_line_distances(np.array([[x, 0.0, 1.5]]), edge.point, edge.direction)[0]
        assert d < 0.006


def flush_door_with_casing(h=480, w=640, f=580.0, z=1.6, half_width=0.42, x0=-0.03, casing=0.07,
                           proud=0.015, noise=0.002, seed=0):
    """Depth-only organised scan of a leaf flush with its wall, framed left and right by a
    casing `casing` wide standing `proud` out (all one colour: no colours given), with
    Gaussian depth noise. Returns (PointCloud, left edge x, right edge x)."""
    xn, yn = _rays(h, w, f)
    x = xn * z
    ring = (np.abs(x - x0) > half_width) & (np.abs(x - x0) <= half_width + casing)
    depth = np.where(ring, z - proud, z) + np.random.default_rng(seed).normal(0, noise, (h, w))
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    return (PointCloud(pts, None, pixels=np.arange(h * w), image_shape=(h, w)),
            x0 - half_width, x0 + half_width)


@pytest.mark.parametrize("scene", ["recessed", "flush"])
def test_hinge_edges_of_a_door_without_colours(scene):
    """Without colours the leaf is the plane piece between the walls: its edges as with
    colours (the casing's inner edges for a flush leaf)."""
    if scene == "recessed":
        cloud, xl, xr = synthetic_door()
        cloud = PointCloud(cloud.points, None, pixels=cloud.pixels, image_shape=cloud.image_shape)
        z = 1.5
    else:
        cloud, xl, xr = flush_door_with_casing()
        z = 1.6
    door = DoorDetector().detect(cloud)
    assert door.normal @ np.array([0, 0, -1.0]) > 0.999
    for edge, x in ((door.left, xl), (door.right, xr)):
        assert edge is not None and not edge.clipped
        assert np.degrees(angle_between_lines(edge.direction, [0, -1, 0])) < 1.0
        d = point_line_distances(np.array([[x, 0.0, z]]), edge.point, edge.direction)[0]
        assert d < 0.01


def test_door_region_joins_the_leaf_parts_a_bar_splits():
    # A bar 6 cm proud across the leaf's whole width cuts its colour region in two.
    from toolkit.perception.handle import HandleExtractor
    h, w, z, x0, hw = 480, 640, 1.5, 0.05, 0.4
    xn, yn = _rays(h, w)
    x, y = xn * z, yn * z
    leaf = np.abs(x - x0) <= hw
    bar = leaf & (np.abs(y - 0.1) <= 0.02)
    depth = np.where(bar, z - 0.06, np.where(leaf, z, z + 0.02))
    col = np.where(leaf[..., None], [200, 180, 150], [90, 90, 90])
    cloud = _scan(xn, yn, depth, np.where(bar[..., None], [60, 60, 60], col))
    above, below = leaf & (y < 0.05), leaf & (y > 0.15)
    for join in (False, True):
        door = DoorDetector(join_coplanar=join).detect(cloud)
        mask = np.repeat(np.repeat(door.region_mask, 4, axis=0), 4, axis=1)[:h, :w]
        covered = [mask[part].mean() for part in (above, below)]
        if not join:
            assert min(covered) < 0.05 < 0.9 < max(covered)  # the paper's largest region: one part
            continue
        assert min(covered) > 0.9
        handle = HandleExtractor(min_cluster_size=20).extract(cloud, door, cloud.organized_images())
        assert np.median(handle.heights) == pytest.approx(0.06, abs=0.005)
        assert np.ptp(handle.points[:, 0]) > 0.7 * (z - 0.06) / z


def test_handle_touching_the_casing_is_cut_at_the_leaf_edge():
    # A push bar whose latch housing reaches the leaf's edge, where a casing strip 1.5 cm
    # proud runs the full image height: one connected piece, frame-like as a whole.
    from toolkit.perception.handle import HandleExtractor
    z, x0, hw = 1.5, 0.05, 0.4
    xn, yn = _rays()
    x, y = xn * z, yn * z
    leaf = np.abs(x - x0) <= hw
    casing = ~leaf & (np.abs(x - x0) <= hw + 0.05)
    bar = leaf & (x >= -0.25) & (x <= x0 + hw) & (np.abs(y - 0.1) <= 0.025)
    depth = np.where(leaf, z, z + 0.02)
    depth = np.where(casing, z - 0.015, depth)
    # The housing's rounded end falls from 6 cm to the casing's 1.5 cm over its last 3 cm,
    # so the bar, the housing and the casing are one surface for the 3-D clustering too.
    proud = 0.06 - np.clip((x - (x0 + hw - 0.03)) / 0.03, 0.0, 1.0) * 0.045
    depth = np.where(bar, z - proud, depth)
    col = np.where(leaf[..., None], [200, 180, 150], [90, 90, 90])
    cloud = _scan(xn, yn, depth, np.where(bar[..., None], [60, 60, 60], col))
    door = DoorDetector().detect(cloud)
    handle = HandleExtractor(min_cluster_size=20).extract(cloud, door, cloud.organized_images())
    hx, hy = handle.points[:, 0], handle.points[:, 1]
    bar_x = (-0.25 * (z - 0.06) / z, (x0 + hw) * (z - 0.06) / z)  # the bar's points are nearer
    assert np.ptp(hy) < 0.06 and abs(np.median(hy) - 0.1 * (z - 0.06) / z) < 0.01
    assert hx.min() > bar_x[0] - 0.01 and hx.max() < bar_x[1] + 0.005
    assert np.median(handle.heights) == pytest.approx(0.06, abs=0.005)
    assert len(handle.points) > 0.5 * bar.sum()


def _push_bar_scene(latch_left=True, left_edge=-0.42, right_edge=0.42, z=1.5, step=0.003, seed=0):
    """A fronto-parallel door (plane z = 1.5 m, camera frame) with a push bar 7 cm proud:
    bar 3 cm tall from x = -0.25 to 0.25 m at y = 0.1, end housings 7 cm tall centred on
    its ends, the latch one 16 cm long, the hinge one 7 cm. Returns the Door, the bar and
    hinge-housing points (a cluster that lost the latch housing) and all proud points
    inside the door's edges with their heights."""
    from toolkit.perception.door import Door, Edge
    rng = np.random.default_rng(seed)
    x, y = np.meshgrid(np.arange(-0.5, 0.5, step), np.arange(0.0, 0.2, step))
    x, y = x.ravel(), y.ravel()
    w_left, w_right = (0.16, 0.07) if latch_left else (0.07, 0.16)
    bar = (np.abs(x) <= 0.25) & (np.abs(y - 0.1) <= 0.015)
    left = (np.abs(x + 0.25) <= w_left / 2) & (np.abs(y - 0.1) <= 0.035)
    right = (np.abs(x - 0.25) <= w_right / 2) & (np.abs(y - 0.1) <= 0.035)
    proud = bar | left | right
    heights = 0.07 + rng.normal(0.0, 0.002, proud.sum())
    pts = np.column_stack([x[proud], y[proud], z - heights])
    up = np.array([0.0, -1.0, 0.0])
    edges = [Edge(np.array([ex, 0.0, z]), up.copy(), np.zeros((0, 3))) for ex in (left_edge, right_edge)]
    outline = np.array([[left_edge, -1, z], [right_edge, -1, z], [right_edge, 1, z], [left_edge, 1, z]], float)
    door = Door(np.array([0.0, 0.0, -1.0, z]), np.zeros((1, 3)), outline, None, 1, *edges)
    inside = door.inside(pts, 0.01)
    hinge_housing = right[proud] if latch_left else left[proud]
    cluster = pts[(bar[proud] | hinge_housing) & inside]
    return door, up, cluster, pts[inside], heights[inside]


@pytest.mark.parametrize("latch_left", [True, False])
def test_push_bar_hinge_from_both_housings_in_the_band(latch_left):
    # The cluster lost the latch housing; the band along the bar still measures both.
    from toolkit.recognition import hinge_side as hs
    from toolkit.recognition.parameters import handle_frame
    door, up, cluster, near, heights = _push_bar_scene(latch_left)
    cub = handle_frame(cluster, door.normal, up)
    expected = "right" if latch_left else "left"
    assert hs.push_bar_hinge(door, up, cub, cluster, near, heights) == expected
    # The cluster alone shows only the hinge housing: its width (7 cm) names it too.
    assert hs.push_bar_hinge_in_cluster(cub, cluster) == expected


def test_push_bar_hinge_ignores_a_housing_cut_by_the_door_edge():
    # The leaf's left edge cuts the 16 cm latch housing down to 5.5 cm, shorter than the
    # 7 cm hinge housing: only the housing the door goes on past is measured.
    from toolkit.recognition import hinge_side as hs
    from toolkit.recognition.parameters import handle_frame
    door, up, cluster, near, heights = _push_bar_scene(True, left_edge=-0.235)
    cub = handle_frame(cluster, door.normal, up)
    assert hs.push_bar_hinge(door, up, cub, cluster, near, heights) == "right"
    # Cut on the image border instead: the same.
    door, up, cluster, near, heights = _push_bar_scene(True)
    keep = near[:, 0] > -0.225
    border = near[keep][:, 0] < -0.22
    assert hs.push_bar_hinge(door, up, cub, cluster, near[keep], heights[keep], border) == "right"


def test_push_bar_hinge_is_not_widened_by_the_leafs_noise_beside_a_housing():
    # A blob of the leaf's own noise, 1.2 cm proud (an iPhone-class scanner's noise is smooth
    # over its dot spacing), beside the 7 cm hinge housing and reaching 7 cm below the bar:
    # read as housing it would make that end 13.5 cm long, a latch housing, with the real
    # latch housing cut by the door's edge. It stands far lower than the bar: not a housing.
    from toolkit.recognition import hinge_side as hs
    from toolkit.recognition.parameters import handle_frame
    door, up, cluster, near, heights = _push_bar_scene(True, left_edge=-0.235)
    x, y = np.meshgrid(np.arange(0.15, 0.21, 0.003), np.arange(0.115, 0.17, 0.003))
    blob = np.column_stack([x.ravel(), y.ravel(), np.full(x.size, 1.5 - 0.012)])
    near, heights = np.vstack([near, blob]), np.r_[heights, np.full(len(blob), 0.012)]
    cub = handle_frame(cluster, door.normal, up)
    assert hs.push_bar_hinge(door, up, cub, cluster, near, heights) == "right"


def test_push_bar_hinge_on_points_too_sparse_to_bin_is_undecided():
    # 30 points 1 cm apart along the bar: no 5 mm bin holds enough for its percentiles.
    from toolkit.recognition import hinge_side as hs
    from toolkit.recognition.parameters import handle_frame
    door, up, cluster, _, _ = _push_bar_scene(True)
    cub = handle_frame(cluster, door.normal, up)
    c = cluster.mean(axis=0)
    near = c + np.outer(np.arange(-15, 15) * 0.01, [1.0, 0.0, 0.0])
    assert hs.push_bar_hinge(door, up, cub, cluster, near, np.full(len(near), 0.04)) is None


def test_push_bar_hinge_without_housings_is_undecided():
    from toolkit.recognition import hinge_side as hs
    from toolkit.recognition.parameters import handle_frame
    door, up, cluster, near, heights = _push_bar_scene(True)
    bar = np.abs(near[:, 1] - 0.1) <= 0.015
    bar &= np.abs(near[:, 0]) <= 0.2
    cub = handle_frame(near[bar], door.normal, up)
    assert hs.push_bar_hinge(door, up, cub, near[bar], near[bar], heights[bar]) is None


def test_push_bar_hinge_from_the_reach_either_side_of_the_leaf_middle():
    # No housing stands out of the bar (as tall as it), but the bar is centred on the leaf
    # and reaches 5 cm farther on the latch side (here image-right): the hinge is left.
    from toolkit.recognition import hinge_side as hs
    from toolkit.recognition.parameters import handle_frame
    door, up, cluster, near, heights = _push_bar_scene(True)
    bar = (np.abs(near[:, 1] - 0.1) <= 0.015) & (near[:, 0] >= -0.2) & (near[:, 0] <= 0.25)
    cub = handle_frame(near[bar], door.normal, up)
    assert hs.push_bar_hinge(door, up, cub, near[bar], near[bar], heights[bar]) == "left"
    # Mirrored: right.
    mirrored = near[bar] * [-1, 1, 1]
    cub = handle_frame(mirrored, door.normal, up)
    assert hs.push_bar_hinge(door, up, cub, mirrored, mirrored, heights[bar]) == "right"
    # With an edge out of view the leaf's middle is unknown.
    door.right.clipped = True
    assert hs.push_bar_hinge(door, up, cub, mirrored, mirrored, heights[bar]) is None


def test_end_relief_on_analytic_mountings():
    from toolkit.recognition.relief import end_relief
    # Door points on a 2 mm grid around a 14 cm handle (cuboid frame, centred): a rosette
    # 8 mm proud, 2.8 cm in radius, centred 1 cm inside the -axis-1 end; bare door elsewhere.
    t, s = np.meshgrid(np.arange(-0.12, 0.12, 0.002), np.arange(-0.05, 0.05, 0.002))
    local = np.column_stack([t.ravel(), s.ravel(), np.zeros(t.size)])
    rosette = np.hypot(local[:, 0] + 0.06, local[:, 1]) < 0.028
    heights = np.where(rosette, 0.008, 0.0)
    hi, lo = end_relief(local, heights, 0.14)
    assert hi > 0.5 and lo == 0.0
    # The same handle turned end for end: the same values.
    assert np.allclose(end_relief(local * [-1, 1, 1], heights, 0.14), [hi, lo])
    # A plate 3 mm proud under the whole handle: both ends raised alike.
    plate = (np.abs(local[:, 0]) < 0.09) & (np.abs(local[:, 1]) < 0.03)
    assert np.allclose(end_relief(local, np.where(plate, 0.003, 0.0), 0.14), 0.0)
    assert np.allclose(end_relief(local, np.where(plate, 0.005, 0.0), 0.14), 1.0)
    # The handle itself (3 cm and more proud) and points behind a gap are no mounting.
    assert np.allclose(end_relief(local, np.where(rosette, 0.05, 0.0), 0.14), 0.0)
    # An end out of view (too few points) has share 0.
    keep = local[:, 0] < 0.0
    assert end_relief(local[keep], heights[keep], 0.14)[1] == 0.0


def test_end_colour_on_analytic_mountings():
    from toolkit.recognition.relief import end_colour
    # Door points on a 2 mm grid around a 14 cm handle, as above; the leaf is wood-coloured.
    t, s = np.meshgrid(np.arange(-0.12, 0.12, 0.002), np.arange(-0.05, 0.05, 0.002))
    local = np.column_stack([t.ravel(), s.ravel(), np.zeros(t.size)])
    heights = np.zeros(len(local))
    wood, metal = np.array([140, 95, 55]), np.array([150, 150, 155])
    rosette = np.hypot(local[:, 0] + 0.06, local[:, 1]) < 0.028
    colors = np.where(rosette[:, None], metal, wood)
    hi, lo = end_colour(local, heights, colors, 0.14)
    assert hi > 0.5 and lo == 0.0
    assert np.allclose(end_colour(local * [-1, 1, 1], heights, colors, 0.14), [hi, lo])
    # A metal plate under the whole handle: both ends alike, however thin it is.
    plate = (np.abs(local[:, 0]) < 0.09) & (np.abs(local[:, 1]) < 0.03)
    both = end_colour(local, heights, np.where(plate[:, None], metal, wood), 0.14)
    assert both[0] == pytest.approx(both[1], abs=0.05) and both[1] > 0.5
    # Colour differences under the threshold (shading, sensor noise) are the door's own.
    assert np.allclose(end_colour(local, heights, np.where(rosette[:, None], wood + 12, wood), 0.14), 0.0)
    # No reference door around: nothing can be told.
    inner = np.abs(local[:, 1]) < 0.03
    assert np.allclose(end_colour(local[inner], heights[inner], colors[inner], 0.14), 0.0)


def _door_with(objects, h=480, w=640, f=580.0, z=1.5):
    """Organised scan of the synthetic door with objects standing proud: a list of
    (mask function of camera x, y -> bool, height above the leaf in m)."""
    xn, yn = _rays(h, w, f)
    x, y = xn * z, yn * z
    leaf = np.abs(x - 0.05) <= 0.4
    proud = np.zeros((h, w))
    for inside, height in objects:
        proud = np.where(inside(x, y), height, proud)
    depth = np.where(leaf, z - proud, z + 0.02)
    return _scan(xn, yn, depth, np.where(leaf[..., None], [200, 180, 150], [90, 90, 90]))


def test_handle_stage_passes_over_objects_larger_than_a_handle():
    from toolkit.perception.handle import HandleExtractor
    lever = (lambda x, y: (x >= 0.15) & (x <= 0.28) & (np.abs(y - 0.1) <= 0.01), 0.055)
    # A box 20 x 20 cm standing 8 cm in front of the leaf: more points than the lever,
    # but wider across than any handle.
    box = (lambda x, y: (np.abs(x + 0.15) <= 0.1) & (np.abs(y + 0.1) <= 0.1), 0.08)
    # A ramp rising 30 cm from the leaf over 3 cm of y (a floor or wall seen obliquely):
    # the height band cuts a thin strip out of it, its higher part on one side.
    slope = lambda x, y: (np.abs(x + 0.15) <= 0.1) & (y > 0.05)
    ramp_height = lambda x, y: np.clip((y - 0.05) * 10.0, 0.0, 0.3)
    for extra in ([box], []):
        cloud = _door_with([lever, *extra])
        door = DoorDetector().detect(cloud)
        handle = HandleExtractor(min_cluster_size=20).extract(cloud, door, cloud.organized_images())
        assert np.median(handle.heights) == pytest.approx(0.055, abs=0.005)
        assert handle.points[:, 0].min() > 0.14 * (1.5 - 0.055) / 1.5
    he = HandleExtractor()
    cloud = _door_with([lever])
    images = cloud.organized_images()
    door = DoorDetector().detect(cloud)
    hgt = images[0] @ door.plane[:3].astype(np.float32) + door.plane[3]
    xn, yn = _rays()
    x, y = xn * 1.5, yn * 1.5
    rr, cc = np.nonzero(lever[0](x, y))
    assert he.raised_border(rr, cc, hgt, images[1]) < 0.05
    ramp = np.where(slope(x, y), ramp_height(x, y), 0.0).astype(np.float32)
    strip = slope(x, y) & (ramp >= 0.01) & (ramp <= 0.15)
    rr, cc = np.nonzero(strip)
    assert he.raised_border(rr, cc, hgt + ramp, images[1]) > 0.35
    # A fragment of the box's face (the clustering splits a noisy face): ringed by the box.
    face = np.where(box[0](x, y), np.float32(0.08), np.float32(0.0))
    rr, cc = np.nonzero((np.abs(x + 0.15) <= 0.015) & (np.abs(y + 0.1) <= 0.05))
    assert he.raised_border(rr, cc, hgt + face, images[1]) > 0.9


def test_end_relief_of_an_organised_scan_is_that_of_its_points():
    # A lever on a rosette on the synthetic door: the image-window path and the unorganised
    # path see the same points, the rosette at one end of the grip only.
    from toolkit.perception.handle import HandleCluster, HandleExtractor
    from toolkit.recognition.parameters import handle_frame
    h, w, z = 480, 640, 1.2
    xn, yn = _rays(h, w)
    x, y = xn * z, yn * z
    leaf = np.abs(x - 0.05) <= 0.4
    grip = (x >= -0.12) & (x <= 0.0) & (np.abs(y - 0.1) <= 0.01)
    rosette = np.hypot(x, y - 0.1) < 0.028
    proud = np.where(grip, 0.055, np.where(rosette, 0.008, 0.0))
    depth = np.where(leaf, z - proud, z + 0.02)
    col = np.where(leaf[..., None], [200, 180, 150], [90, 90, 90])
    col = np.where(rosette[..., None], [150, 150, 155], col)  # metal on a wooden leaf
    cloud = _scan(xn, yn, depth, np.where(grip[..., None], [60, 60, 60], col))
    images = cloud.organized_images()
    door = DoorDetector().detect(cloud)
    handle = HandleExtractor().extract(cloud, door, images)
    up = np.array([0.0, -1.0, 0.0])
    cub = handle_frame(handle.points, door.normal, up)
    pipe = DoorPipeline()
    margin = pipe.config.handle.edge_margin
    organised = mount_ends(cloud, door, handle, cub, margin, images)
    loose = HandleCluster(handle.points, handle.normals, handle.heights, None)
    assert np.allclose(organised, mount_ends(cloud, door, loose, cub, margin))
    # Axis 1 points image-right: the rosette (x = 0) is at its +end, the grip's root.
    assert cub.rotation[0, 0] > 0
    assert organised[0, 1] > 0.5 and organised[0, 0] == 0.0  # raised at the rosette's end only
    assert organised[1, 1] > 0.5 and organised[1, 0] == 0.0  # and off the leaf's colour there only
    organised = np.concatenate([organised[0, ::-1], organised[1, ::-1]])
    feats = pipe.observe(cloud).features
    assert feats.shape == (308 + 45 + 5 + 5,)
    assert feats[-5] < 0.05  # the grip lies across the door
    assert np.allclose(feats[-4:], organised)
    # Without colours the colour shares are 0, the shape ones unchanged.
    bare = PointCloud(cloud.points, None, pixels=cloud.pixels, image_shape=(h, w))
    plain = mount_ends(bare, door, handle, cub, margin, bare.organized_images())
    assert np.allclose(plain[0], organised[1::-1]) and np.isnan(plain[1]).all()



def _mounted_grip(mount):
    """A horizontal grip 12 cm long, 5.5 cm proud, on the synthetic door 1.2 m away, with a
    metal mounting 8 mm proud where mount(x, y) holds: (cloud, door, handle, cuboid, images)."""
    from toolkit.perception.handle import HandleExtractor
    from toolkit.recognition.parameters import handle_frame
    h, w, z = 480, 640, 1.2
    xn, yn = _rays(h, w)
    x, y = xn * z, yn * z
    leaf = np.abs(x - 0.05) <= 0.4
    grip = (x >= -0.12) & (x <= 0.0) & (np.abs(y - 0.1) <= 0.01)
    plate = mount(x, y)
    depth = np.where(leaf, z - np.where(grip, 0.055, np.where(plate, 0.008, 0.0)), z + 0.02)
    col = np.where(leaf[..., None], [200, 180, 150], [90, 90, 90])
    col = np.where(plate[..., None], [150, 150, 155], col)
    cloud = _scan(xn, yn, depth, np.where(grip[..., None], [60, 60, 60], col))
    images = cloud.organized_images()
    door = DoorDetector().detect(cloud)
    handle = HandleExtractor().extract(cloud, door, images)
    return cloud, door, handle, handle_frame(handle.points, door.normal, np.array([0.0, -1.0, 0.0])), images


def test_mounting_at_the_ends_is_read_when_the_door_edges_miss_the_handle():
    # A pull bar stands on a plate that runs past both its ends, a lever on a rose at one end
    # (its root, x = 0). With the leaf's left edge found right of the handle (the edges of a
    # noisy scan can be misplaced; the handle stage keeps such a handle), the ends are still
    # read where they are, as with the true edges: both ends mounted for the bar, one for the
    # lever, where cutting at the misplaced edge left them no points (NaN: a bare door).
    from dataclasses import replace
    from toolkit.recognition.stages.features import edges_hold
    margin = DoorPipeline().config.handle.edge_margin
    kinds = {"pull_plate": lambda x, y: (x >= -0.145) & (x <= 0.025) & (np.abs(y - 0.1) <= 0.03),
             "lever_rose": lambda x, y: np.hypot(x, y - 0.1) < 0.028}
    for kind, mount in kinds.items():
        cloud, door, handle, cub, images = _mounted_grip(mount)
        assert door.left is not None and cub.rotation[0, 0] > 0  # axis 1 image-right: x = 0 at +end
        assert edges_hold(door, handle, margin)
        true = mount_ends(cloud, door, handle, cub, margin, images)
        moved = replace(door, left=replace(door.left, point=door.left.point + np.array([0.45, 0.0, 0.0])))
        assert not edges_hold(moved, handle, margin)  # the leaf's left edge now at x = +0.10
        got = mount_ends(cloud, moved, handle, cub, margin, images)
        assert np.isfinite(got).all() and np.allclose(got, true)
        if kind == "pull_plate":
            assert (got > 0.8).all()  # raised and off the leaf's colour at both ends
        else:
            assert (got[:, 1] > 0.5).all() and (got[:, 0] == 0.0).all()  # at the root's end only

def test_alpha_is_enforced():
    assert check_alpha(0.3) == 0.3
    for bad in (0.2, 0.5, 0.1, 0.7):
        with pytest.raises(ConfigError):
            check_alpha(bad)
    cub = Cuboid(np.zeros(3), np.eye(3), np.array([0.1, 0.02, 0.05]))
    with pytest.raises(ConfigError):
        PaperRule(alpha=0.55).apply("lever", cub)


def test_paper_rule_on_a_synthetic_lever_cuboid():
    # Axis 1 toward the hinge (free end at +x), axis 3 the door normal toward the sensor.
    cub = Cuboid(np.array([0.0, 0.0, 1.0]), np.eye(3), np.array([0.12, 0.02, 0.06]))
    rule = PaperRule(alpha=0.3, offsets={"lever": {"along": 0.01, "depth": 0.03, "grip_depth": 0.01}})
    p = rule.apply("lever", cub)
    length = 0.12 - 0.01
    np.testing.assert_allclose(p.rotation_center, [-0.06 + 0.01, 0.0, 1.0 + 0.03 - 0.03])
    np.testing.assert_allclose(p.grasp_point, [0.06 - 0.3 * length, 0.0, 1.0 + 0.03 - 0.01])
    assert p.length == pytest.approx(length)
    fixed = rule.apply("pull_handle", cub)
    assert fixed.rotation_center is None


def test_template_round_trip_and_scaling():
    a = Cuboid(np.array([0.1, 0.2, 1.0]), np.eye(3), np.array([0.1, 0.02, 0.05]))
    b = Cuboid(np.array([0.0, 0.0, 2.0]), np.eye(3), np.array([0.2, 0.04, 0.05]))
    p = np.array([0.13, 0.2, 1.01])
    np.testing.assert_allclose(from_template(a, to_template(a, p)), p)
    q = from_template(b, to_template(a, p))
    np.testing.assert_allclose(q, [0.06, 0.0, 2.01])
    t = to_template(a, p)[None].repeat(3, 0)
    out = TemplateRule().apply("lever", b, t, t, np.ones(3), np.full(3, 0.01))
    np.testing.assert_allclose(out.grasp_point, q)
    # Signed along world up, a point above the centre stays above it on a cuboid whose
    # axes 1 and 2 are turned over (the same handle on a door of the other hand).
    up = np.array([0.0, 1.0, 0.0])
    c = Cuboid(b.center, np.diag([-1.0, -1.0, 1.0]), b.extents)
    lift = np.array([0.0, 0.005, 0.0])
    assert to_template(b, b.center + lift)[1] == -to_template(c, c.center + lift)[1]  # unsigned: turned over
    assert to_template(b, b.center + lift, up)[1] == to_template(c, c.center + lift, up)[1] == 0.125
    above = to_template(a, a.center + lift, up)
    np.testing.assert_allclose(from_template(c, above, up), c.center + 2 * lift)  # extent 2 is twice a's
    np.testing.assert_allclose(from_template(a, above, up), a.center + lift)


def test_config_rejects_unknown_keys(tmp_path):
    bad = tmp_path / "p.yaml"
    bad.write_text("door:\n  strid: 3\n")
    with pytest.raises(ConfigError, match="door.strid"):
        load_pipeline_config(bad)
    bad.write_text("parameters:\n  alpha: 0.6\n")
    with pytest.raises(ConfigError, match="parameters.alpha"):
        load_pipeline_config(bad)
    assert isinstance(load_pipeline_config(), PipelineConfig)


@pytest.fixture(scope="module")
def tiny_dataset(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    generate_dataset(load_config("configs/datasets/demo.yaml", scenes=8, views=1), out)
    return out


@pytest.fixture(scope="module")
def tiny_library(tiny_dataset):
    from evaluation.library_build import build_library
    return build_library(tiny_dataset, split=None)


def test_library_save_load_round_trip(tiny_library, tiny_dataset, tmp_path):
    path = tiny_library.save(tmp_path / "lib.npz")
    back = VFHLibrary.load(path)
    for k in ("descriptors", "features", "labels", "scan_ids", "length_ratio"):
        np.testing.assert_array_equal(getattr(back, k), getattr(tiny_library, k))
    np.testing.assert_array_equal(np.isnan(back.rc_template), np.isnan(tiny_library.rc_template))
    np.testing.assert_array_equal(back.widest_offset, tiny_library.widest_offset)
    # Knob entries carry the widest slice's offset (a few mm), the others none.
    knob = tiny_library.labels == "knob"
    assert knob.any() and np.isnan(tiny_library.widest_offset[~knob]).all()
    assert np.nanmax(np.abs(tiny_library.widest_offset[knob])) < 0.02
    # ... and one pixel's footprint at the knob's centre: its camera z over the focal length.
    np.testing.assert_array_equal(back.widest_footprint, tiny_library.widest_footprint)
    assert np.isnan(tiny_library.widest_footprint[~knob]).all()
    from toolkit.io.mcap_scan import read_scan
    for i in np.flatnonzero(knob):
        scene, view = tiny_library.scan_ids[i].rsplit("_v", 1)
        scan = read_scan(tiny_dataset / "scenes" / f"{scene}.mcap", int(view))
        assert tiny_library.widest_footprint[i] == pytest.approx(
            scan.ground_truth["grasp_point"][2] / scan.K[0, 0], rel=0.02)
    # Every entry carries the depth noise at its handle: its sensor's recorded noise model
    # at the handle's depth, to the few centimetres between the grasp point and the
    # handle points' median depth.
    np.testing.assert_array_equal(back.handle_sigma, tiny_library.handle_sigma)
    from toolkit.sensors.noise import NoiseModel
    for i in range(len(tiny_library.labels)):
        scene, view = tiny_library.scan_ids[i].rsplit("_v", 1)
        scan = read_scan(tiny_dataset / "scenes" / f"{scene}.mcap", int(view))
        recorded = NoiseModel.from_dict(scan.sensor["noise_model"]).sigma(scan.ground_truth["grasp_point"][2])
        assert tiny_library.handle_sigma[i] == pytest.approx(float(recorded), rel=0.15)
    assert back.provenance == tiny_library.provenance
    assert back.summary() == tiny_library.summary()
    # A library written before the offsets existed loads with NaN offsets.
    import zipfile
    old = tmp_path / "old.npz"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(old, "w") as dst:
        for item in src.namelist():
            if item not in ("widest_offset.npy", "widest_footprint.npy", "handle_sigma.npy"):
                dst.writestr(item, src.read(item))
    assert np.isnan(VFHLibrary.load(old).widest_offset).all() and np.isnan(VFHLibrary.load(old).widest_footprint).all()
    assert np.isnan(VFHLibrary.load(old).handle_sigma).all()
    # Arrays of mismatched lengths: one clear error naming the file.
    from toolkit.errors import InputError
    with np.load(path) as z:
        arrays = dict(z)
    arrays["widest_offset"] = arrays["widest_offset"][:-1]
    bad = tmp_path / "bad.npz"
    np.savez(bad, **arrays)
    with pytest.raises(InputError, match="bad.npz: inconsistent library arrays"):
        VFHLibrary.load(bad)


def test_pipeline_on_generated_scans(tiny_dataset, tiny_library):
    """Scans seen by the library (the paper's k-NN on itself; a calibrated SVC on two
    entries per type means nothing): detection, type and geometry tolerances (type right on
    >= 70 % of the detected scans, grasp point within 5 cm and door normal within 5 degrees
    on the median, hinge direction within 2 degrees)."""
    from evaluation.library_build import iter_dataset_scans
    cfg = load_pipeline_config()
    cfg = cfg.model_copy(update={"recognition": cfg.recognition.model_copy(update={"method": "vfh_nn"})})
    pipe = DoorPipeline(cfg, tiny_library)
    hits, gp_err, n_err, hinge = [], [], [], []
    for _, scan in iter_dataset_scans(tiny_dataset):
        res = pipe.run(scan.cloud())
        gt = scan.ground_truth
        assert res.status in ("ok", "no_door", "no_handle", "unknown_handle")
        assert "total" in res.timing_ms
        if res.status != "ok":
            continue
        hits.append(res.type == gt["type"])
        gp_err.append(np.linalg.norm(np.subtract(res.grasp_point, gt["grasp_point"])))
        n_err.append(np.degrees(angle_between_lines(res.door_plane_normal, gt["door_plane_normal"])))
        if res.door_axis_direction is not None:
            hinge.append(np.degrees(angle_between_lines(res.door_axis_direction, gt["door_axis_direction"])))
    assert len(hits) >= 4
    assert np.mean(hits) >= 0.7
    assert np.median(gp_err) < 0.05
    assert np.median(n_err) < 5.0
    assert np.median(hinge) < 2.0


def test_bad_clouds_give_status_not_traceback(tiny_library):
    pipe = DoorPipeline(load_pipeline_config(), tiny_library)
    empty = PointCloud(np.empty((0, 3)))
    with pytest.raises(Exception) as exc:
        pipe.run(empty)
    assert "no finite points" in str(exc.value)
    flat = PointCloud(np.random.default_rng(0).normal(size=(50, 3)))
    assert pipe.run(flat).status in ("no_door", "no_handle")


def test_built_in_defaults_match_the_shipped_config():
    """An installed package without configs/ behaves exactly like the repository's config."""
    from toolkit.recognition.pipeline import DEFAULT_CONFIG, PipelineConfig, load_pipeline_config

    assert load_pipeline_config(DEFAULT_CONFIG) == PipelineConfig()


@pytest.fixture(scope="module")
def fresh_scans(tmp_path_factory):
    """Scans of scenes the shipped library never saw (their own seed), 16 scenes, one view."""
    out = tmp_path_factory.mktemp("fresh")
    generate_dataset(load_config("configs/datasets/standard.yaml", scenes=16, views=1, seed=90210), out)
    from evaluation.library_build import iter_dataset_scans
    return [scan for _, scan in iter_dataset_scans(out)]


def test_shipped_library_on_unseen_scenes(fresh_scans):
    """The default pipeline with the shipped library on new scenes: the handle is found in at
    least 14 of 16 scans, its type right in at least 13, the grasp point within 12 mm and
    the hinge side right on at least 13."""
    from toolkit.recognition.pipeline import DEFAULT_LIBRARY

    pipe = DoorPipeline(load_pipeline_config(), VFHLibrary.load(DEFAULT_LIBRARY))
    ok = right = side = 0
    gp_err = []
    for scan in fresh_scans:
        gt = scan.ground_truth
        res = pipe.run(scan.cloud())
        if res.status != "ok":
            continue
        ok += 1
        right += res.type == gt["type"]
        side += res.hinge_side == gt["hinge_side"]
        gp_err.append(np.linalg.norm(np.subtract(res.grasp_point, gt["grasp_point"])))
    assert ok >= 14 and right >= 13 and side >= 13
    assert np.median(gp_err) < 0.012


def test_bin_percentiles_match_numpy():
    from toolkit.recognition.hinge_side import MIN_BIN_POINTS, _bin_percentiles
    rng = np.random.default_rng(0)
    bins = rng.integers(0, 40, 2000)
    values = rng.normal(size=2000)
    out = _bin_percentiles(bins, values, 45, (2.0, 50.0, 98.0))
    for i in range(45):
        sel = values[bins == i]
        for row, q in zip(out, (2.0, 50.0, 98.0)):
            if len(sel) >= MIN_BIN_POINTS:
                assert row[i] == pytest.approx(np.percentile(sel, q), abs=1e-12)
            else:
                assert np.isnan(row[i])


@pytest.mark.slow
def test_unorganised_scans_are_recognised_as_organised_ones(fresh_scans):
    """The same scans as unorganised clouds in a shuffled order (a PCD saved without NaNs)
    give the organised result, and with half a pixel of noise across the rays the handle
    is still found in at least 13 of 16 scans, its type right in at least 12 and the grasp
    point within 15 mm on the median."""
    from toolkit.recognition.pipeline import DEFAULT_LIBRARY

    pipe = DoorPipeline(load_pipeline_config(), VFHLibrary.load(DEFAULT_LIBRARY))
    rng = np.random.default_rng(7)
    ok = right = 0
    gp_err = []
    for scan in fresh_scans[:8]:
        cloud = scan.cloud()
        order = rng.permutation(len(cloud))
        # Neither carries the file's sensor record (a PCD from elsewhere does not): both
        # estimate their noise, the unorganised one on its range image.
        bare = PointCloud(cloud.points, cloud.colors, cloud.pixels, cloud.image_shape)
        a, b = pipe.run(bare), pipe.run(PointCloud(cloud.points[order], cloud.colors[order]))
        assert (a.status, a.type, a.hinge_side) == (b.status, b.type, b.hinge_side)
        if a.status == "ok":
            # The range image is the valid pixels' bounding box: the same image exactly
            # when returns reach the image's borders (Kinect), else a crop of it (a stereo
            # camera's invalid left band, a time-of-flight camera's mask), whose strided
            # door grid then samples other pixels: results agree within a few mm.
            same_image = organize(PointCloud(cloud.points, cloud.colors)).image_shape == cloud.image_shape
            atol = 1e-9 if same_image else 0.005
            assert np.allclose(a.grasp_point, b.grasp_point, atol=atol), (scan.scan_id, same_image)
    for scan in fresh_scans:
        cloud, gt = scan.cloud(), scan.ground_truth
        p = cloud.points.copy()
        p[:, :2] += rng.normal(0, 0.5 / 580.0, (len(p), 2)) * p[:, 2:3]
        res = pipe.run(PointCloud(p, cloud.colors))
        if res.status != "ok":
            continue
        ok += 1
        right += res.type == gt["type"]
        gp_err.append(np.linalg.norm(np.subtract(res.grasp_point, gt["grasp_point"])))
    assert ok >= 13 and right >= 12
    assert np.median(gp_err) < 0.015


def test_scans_without_colours_leave_the_colour_cue_out(fresh_scans):
    """A depth-only cloud is classified without the colour columns (not with their shares
    imputed): the handle is found in at least 13 of 16 scans and its type right in at least
    12."""
    from toolkit.recognition.pipeline import DEFAULT_LIBRARY, N_COLOUR_FEATURES

    lib = VFHLibrary.load(DEFAULT_LIBRARY)
    pipe = DoorPipeline(load_pipeline_config(), lib)
    ok = right = 0
    for scan in fresh_scans:
        cloud, gt = scan.cloud(), scan.ground_truth
        res = pipe.run(PointCloud(cloud.points, None, cloud.pixels, cloud.image_shape))
        ok += res.status == "ok"
        right += res.type == gt["type"]
    assert ok >= 13 and right >= 12
    width = lib.features.shape[1]
    assert ("combined", "svc", width - N_COLOUR_FEATURES) in lib._cache
    assert ("combined", "svc", width) not in lib._cache


def test_a_camera_of_half_the_resolution_gets_scaled_stages(fresh_scans):
    """Every other row and column of the scans (a camera of half the resolution): the
    stages' pixel counts scale with the image's focal length against the config's
    reference (door grid stride 4 at 580 px: 2 for a half-resolution Kinect, 1 for the
    stereo and time-of-flight cameras' ~210 px), and the handle is found in at least 14 of
    16 scans, its type right in at least 12, the grasp point within 15 mm on the median."""
    from toolkit.recognition.pipeline import DEFAULT_LIBRARY

    cfg = load_pipeline_config()
    pipe = DoorPipeline(cfg, VFHLibrary.load(DEFAULT_LIBRARY))
    ok = right = 0
    gp_err = []
    for scan in fresh_scans:
        cloud, gt = scan.cloud(), scan.ground_truth
        h, w = cloud.image_shape
        r, c = np.divmod(cloud.pixels, w)
        k = (r % 2 == 0) & (c % 2 == 0)
        small = PointCloud(cloud.points[k], cloud.colors[k], (r[k] // 2) * (w // 2) + c[k] // 2, (h // 2, w // 2))
        f_half = scan.K[0, 0] / 2.0
        expected = max(1, int(round(cfg.door.stride * f_half / cfg.resolution.reference_focal_px)))
        assert pipe._stages_for(small.organized_images())[0].stride == expected
        res = pipe.run(small)
        if res.status != "ok":
            continue
        ok += 1
        right += res.type == gt["type"]
        gp_err.append(np.linalg.norm(np.subtract(res.grasp_point, gt["grasp_point"])))
    at_reference = [s for s in fresh_scans if abs(s.K[0, 0] / cfg.resolution.reference_focal_px - 1) < 0.05]
    assert at_reference, "the standard mix holds a sensor at the reference focal length"
    assert pipe._stages_for(at_reference[0].cloud().organized_images())[0] is pipe.door_detector
    assert ok >= 14 and right >= 12
    assert np.median(gp_err) < 0.015


def test_handle_outside_wrong_edges_outbids_a_deeper_crumb():
    """No candidate inside the edges (an edge drawn through the handle's plate): the
    deepest candidate is taken, unless the largest dwarfs it (FALLBACK_DOMINANCE)."""
    from toolkit.perception.handle import FALLBACK_DOMINANCE, HandleExtractor

    class Door:  # plane z = 1.5 facing the sensor, every point in the outline, none inside
        normal = np.array([0.0, 0.0, -1.0])
        plane = np.array([0.0, 0.0, -1.0, 1.5])
        casings = ()  # no casing found: the edges bound the leaf

        def heights(self, p):
            return 1.5 - np.asarray(p)[:, 2]

        def within_outline(self, p):
            return np.ones(len(p), bool)

        def inside(self, p, margin=0.0):
            return np.zeros(len(p), bool)

    h, w = 60, 80
    rows, cols = np.mgrid[0:h, 0:w]
    pts = np.stack([cols * 0.003, rows * 0.003, np.full((h, w), 1.5)], axis=-1)
    height = np.zeros((h, w))
    bar = (rows >= 20) & (rows < 24) & (cols >= 10) & (cols < 60)  # 200 px, shallow: 4.5-5 cm
    height[bar] = np.where(cols[bar] % 2 == 0, 0.045, 0.05)
    peg = (rows >= 40) & (rows < 45) & (cols >= 30) & (cols < 35)  # 25 px, deep: 1-7 cm
    height[peg] = np.linspace(0.01, 0.07, 25)
    pts[..., 2] -= height
    valid = np.ones((h, w), bool)
    clusters = [np.nonzero(bar), np.nonzero(peg)]
    he = HandleExtractor()
    assert len(clusters[0][0]) >= FALLBACK_DOMINANCE * len(clusters[1][0])
    rr, cc = he._select(clusters, pts, Door(), height, valid)
    assert len(rr) == 200  # the bar, though the peg has more depth to it
    small_bar = (rows >= 20) & (rows < 22) & (cols >= 10) & (cols < 50)  # 80 px: not dwarfing
    height2 = np.where(bar & ~small_bar, 0.0, height)
    pts2 = pts.copy()
    pts2[..., 2] = 1.5 - height2
    rr, cc = he._select([np.nonzero(small_bar), np.nonzero(peg)], pts2, Door(), height2, valid)
    assert len(rr) == 25  # the deeper one
