"""The handle stage against spatially correlated depth noise (a stereo matcher's): the noise's
correlation width estimated from the scan, the noise-only bound's false-alarm rate, and blobs of
noise told apart from a handle on a synthetic door."""
import numpy as np
import pytest

from toolkit.cloud import PointCloud
from toolkit.perception.door import DoorDetector
from toolkit.perception.handle import HandleExtractor, NoHandleError, search_box
from toolkit.sensors import NoiseModel
from toolkit.sensors.estimate import correlation_width
from toolkit.sensors.noise_blobs import box_correlated_field, component_excess, noise_excess_bound

H, W, F = 480, 640, 580.0


def _rays():
    rows, cols = np.mgrid[0:H, 0:W]
    return (cols - W / 2) / F, (rows - H / 2) / F


@pytest.mark.parametrize("width", [1, 3, 5, 7])
def test_correlation_width_of_box_correlated_noise_on_a_slanted_plane(width):
    rng = np.random.default_rng(width)
    xn, yn = _rays()
    z = 2.0 / (1.0 + 0.4 * xn)  # a plane turned about the y axis: 1/z linear in the pixels
    z = z + 0.008 * box_correlated_field(rng, (H, W), width)
    pts = np.stack([xn * z, yn * z, z], axis=-1)
    assert correlation_width(pts, np.ones((H, W), bool)) == pytest.approx(width, abs=0.75)


def test_noise_excess_bound_holds_its_false_alarm_rate():
    """Fields of noise alone, drawn independently of the bound's own simulation, exceed the bound
    for their size in about alpha of the cases (binomial: 80 fields at alpha 0.2, sd 0.045)."""
    rng = np.random.default_rng(123)
    side, width, floor, alpha = 200, 5, 2.5, 0.2
    bound = noise_excess_bound(width, floor, side * side, alpha)
    hits = [component_excess(box_correlated_field(rng, (side, side), width), floor).max(initial=0.0) >= bound
            for _ in range(80)]
    assert 0.07 <= np.mean(hits) <= 0.35


def stereo_like_door(handle: bool, seed: int = 0, z=2.0, sigma=0.014, width=5, lever_size=(0.11, 0.018),
                     proud=0.06):
    """A fronto-parallel leaf 2 m away on a wall 2 cm behind it, depth noise of σ `sigma` (m)
    correlated over `width` px (a D4xx's matching window), optionally a lever `lever_size` (m, 11 x
    1.8 cm) standing `proud` (m, 6 cm: 4.3 σ). Returns (cloud, the lever's pixel mask)."""
    rng = np.random.default_rng(seed)
    xn, yn = _rays()
    x, y = xn * z, yn * z
    leaf = np.abs(x - 0.05) <= 0.4
    lever = handle & (x >= 0.15) & (x <= 0.15 + lever_size[0]) & (np.abs(y - 0.1) <= lever_size[1] / 2)
    depth = np.where(leaf, z - np.where(lever, proud, 0.0), z + 0.02)
    depth = depth + sigma * box_correlated_field(rng, (H, W), width)
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    col = np.where(leaf[..., None], [200, 180, 150], [90, 90, 90]).reshape(-1, 3).astype(np.uint8)
    return PointCloud(pts, col, pixels=np.arange(H * W), image_shape=(H, W)), lever


NOISE = NoiseModel((0.0, 0.0, 0.014 / 4.0), "config")  # σ(2 m) = 14 mm


@pytest.mark.parametrize("seed", [0, 1])
def test_noise_blobs_are_not_taken_for_the_handle(seed):
    """A lever 4.3 σ proud among blobs of correlated noise is found, and the noise test does not
    reject it."""
    cloud, lever = stereo_like_door(handle=True, seed=seed)
    door = DoorDetector().detect(cloud, noise=NOISE)
    found = HandleExtractor(min_cluster_size=20).extract(cloud, door, cloud.organized_images(), NOISE)
    on_lever = lever.reshape(-1)[found.pixels]
    assert on_lever.mean() > 0.9
    assert np.median(found.heights) == pytest.approx(0.06, abs=0.015)


def _handle_or_none(extractor, cloud, door, images):
    try:
        return extractor.extract(cloud, door, images, NOISE)
    except NoHandleError as e:
        return str(e)


def test_a_door_of_noise_alone_has_no_handle():
    """On doors of noise alone the stage without the noise test returns a blob of correlated noise
    as the handle (the confident wrong answer) on most doors; with the test it says on all but
    about alpha of them that nothing stands out of the noise. (With the door plane as RANSAC's
    1 cm inliers left it, tilted by up to a degree, one side of the leaf stood a σ proud and its
    blobs passed on 2 of these 3 doors.)"""
    old, new = [], []
    for seed in (3, 4, 5):
        cloud, _ = stereo_like_door(handle=False, seed=seed)
        door = DoorDetector(plane_refit_iterations=1).detect(cloud, noise=NOISE)
        images = cloud.organized_images()
        old.append(_handle_or_none(HandleExtractor(min_cluster_size=20, noise_alpha=None), cloud, door, images))
        new.append(_handle_or_none(HandleExtractor(min_cluster_size=20), cloud, door, images))
    assert sum(not isinstance(r, str) for r in old) >= 2
    assert sum(not isinstance(r, str) for r in new) <= 1
    assert any(isinstance(r, str) and "depth noise" in r for r in new)


def test_noise_excess_is_measured_from_the_surface_around_the_piece():
    """A 6 x 8 px piece 5 σ above the door plane on a casing 1 σ proud: (5 − 1 − 2.5) σ over its
    48 pixels; the same piece on the door itself: (5 − 2.5) σ each."""
    from toolkit.perception.noise_excess import noise_excess
    sigma, z = 0.01, 2.0
    noise = NoiseModel((sigma, 0.0, 0.0), "config")
    points = np.zeros((40, 40, 3))
    points[..., 2] = z
    rr, cc = np.mgrid[15:21, 10:18]
    rr, cc = rr.ravel(), cc.ravel()
    for surface, want in ((1.0, 48 * 1.5), (0.0, 48 * 2.5)):
        height = np.full((40, 40), surface * sigma)
        height[rr, cc] = 5.0 * sigma
        assert noise_excess(rr, cc, points, height, noise, 2.5) == pytest.approx(want, rel=1e-9)


def test_handle_stage_takes_the_correlation_width_of_the_noise_model():
    """A model carrying the scan's width is used as it is: NaN (not measurable) switches the
    noise test off, as noise_alpha None does; the width measured on the window gives what a
    model without one gets (the stage measures it there itself)."""
    cloud, _ = stereo_like_door(handle=False, seed=3)
    door = DoorDetector().detect(cloud, noise=NOISE)
    images = cloud.organized_images()
    box = search_box(door, images[1].shape)
    width = correlation_width(images[0][box], images[1][box])
    assert width is not None

    def outcome(extractor, noise):
        try:
            return extractor.extract(cloud, door, images, noise).pixels.tolist()
        except NoHandleError as e:
            return str(e)
    stage = HandleExtractor(min_cluster_size=20)
    assert outcome(stage, NOISE.with_correlation(None)) == outcome(HandleExtractor(min_cluster_size=20, noise_alpha=None), NOISE)
    assert outcome(stage, NOISE.with_correlation(width)) == outcome(stage, NOISE)


def stereo_like_pull(seed: int, proud=0.04, sigma=0.014, width=5, z=2.0, bar_width=0.04):
    """A leaf 2 m away as in stereo_like_door with an upright pull bar 0.5 m long and `bar_width`
    (m) wide standing `proud` (m) out of it: at 2.9 σ its pixels cross a 2.5 σ floor only in
    patches, ringed by the rest of the bar. Returns (cloud, the bar's pixel mask)."""
    rng = np.random.default_rng(seed)
    xn, yn = _rays()
    x, y = xn * z, yn * z
    leaf = np.abs(x - 0.05) <= 0.4
    bar = (np.abs(x - 0.25) <= bar_width / 2) & (np.abs(y) <= 0.25)
    depth = np.where(leaf, z - np.where(bar, proud, 0.0), z + 0.02)
    depth = depth + sigma * box_correlated_field(rng, (H, W), width)
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    col = np.where(leaf[..., None], [200, 180, 150], [90, 90, 90]).reshape(-1, 3).astype(np.uint8)
    return PointCloud(pts, col, pixels=np.arange(H * W), image_shape=(H, W)), bar


def _vertical_extent(found) -> float:
    return 0.0 if isinstance(found, str) else float(np.ptp(found.points[:, 1]))


@pytest.mark.parametrize("seed", [0, 1])
def test_a_grip_crossing_the_noise_floor_in_patches_is_taken_whole(seed):
    """Hysteresis: seeded above the 2.5 σ floor and grown over the pixels above 1.5 σ, the bar comes
    out over most of its 0.5 m and nearly all on it; cut at the floor alone (noise_k_weak None) it
    falls apart into patches, none of which spans 60 % of the bar."""
    cloud, bar = stereo_like_pull(seed)
    door = DoorDetector().detect(cloud, noise=NOISE)
    images = cloud.organized_images()
    whole = _handle_or_none(HandleExtractor(min_cluster_size=20), cloud, door, images)
    patches = _handle_or_none(HandleExtractor(min_cluster_size=20, noise_k_weak=None), cloud, door, images)
    assert not isinstance(whole, str), whole
    assert bar.reshape(-1)[whole.pixels].mean() > 0.9
    assert _vertical_extent(whole) > 0.4
    assert _vertical_extent(patches) < 0.3


@pytest.mark.parametrize("seed", [0, 1, 4])
def test_door_plane_is_level_under_noise_wider_than_the_ransac_threshold(seed):
    """σ = 14 mm against RANSAC's 1 cm threshold: the plane refit on the points within the noise
    (once) lies on the leaf, to 0.25° and 3 mm at its sides 0.4 m from the middle (a quarter σ; RANSAC's
    own inliers keep its hypothesis's tilt, 0.6-1.2° and 4-11 mm on these seeds)."""
    cloud, _ = stereo_like_door(handle=True, seed=seed)
    door = DoorDetector(plane_refit_iterations=1).detect(cloud, noise=NOISE)
    assert np.degrees(np.arccos(abs(door.normal[2]))) < 0.25
    sides = door.heights(np.array([[-0.35, 0.0, 2.0], [0.45, 0.0, 2.0]]))
    assert np.abs(sides).max() < 0.003


def test_the_handle_is_the_candidate_standing_farthest_out_of_the_noise():
    """A lever 8 x 1.5 cm standing 4.5 σ proud beside a larger piece of leaf, 10 x 7 cm, that only
    just crosses the 2.5 σ noise floor (2.5-3 σ, scattered like the tail of the leaf's noise where
    a tilted door plane lifts it): the stage takes the lever, not the larger piece. The scene is
    otherwise noise-free, the noise model carrying the correlation width a D4xx's matcher leaves."""
    z, sigma = 2.0, 0.014
    cloud, lever = stereo_like_door(handle=True, seed=0, z=z, sigma=0.0, lever_size=(0.08, 0.015),
                                    proud=4.5 * sigma)
    xn, yn = _rays()
    patch = (np.abs(xn * z + 0.15) <= 0.05) & (np.abs(yn * z + 0.2) <= 0.035)
    rng = np.random.default_rng(7)
    lift = sigma * (2.5 + 0.5 * rng.random((H, W)))
    depth = np.where(patch, z - lift, cloud.points[:, 2].reshape(H, W))
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    cloud = PointCloud(pts, cloud.colors, pixels=np.arange(H * W), image_shape=(H, W))
    assert np.count_nonzero(patch) > 3 * np.count_nonzero(lever)
    noise = NOISE.with_correlation(5.0)
    door = DoorDetector().detect(cloud, noise=noise)
    found = HandleExtractor(min_cluster_size=20).extract(cloud, door, cloud.organized_images(), noise)
    assert lever.reshape(-1)[found.pixels].mean() > 0.9
    assert np.median(found.heights) == pytest.approx(4.5 * sigma, abs=0.01)
