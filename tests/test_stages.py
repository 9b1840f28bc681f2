"""Each stage of the recogniser run alone, from its own config section, on an analytic scene
(a fronto-parallel door 1.5 m away with a 12 cm bar 5 cm proud), against the scene's truth."""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from toolkit.cloud import PointCloud
from toolkit.config import validate_model
from toolkit.errors import ConfigError, InputError
from toolkit.perception.config import DoorStageConfig, HandleStageConfig
from toolkit.perception.door import DoorDetector, NoDoorError
from toolkit.perception.handle import HandleExtractor
from toolkit.recognition import hinge_side as hs
from toolkit.recognition.config import PipelineConfig, load_pipeline_config, stage_sections
from toolkit.recognition.feature_schema import FEATURE_SCHEMA, N_COLOUR_FEATURES
from toolkit.recognition.library import VFHLibrary
from toolkit.recognition.matcher import UNKNOWN
from toolkit.recognition.pipeline import DoorPipeline
from toolkit.recognition.recognisers import RECOGNISERS
from toolkit.recognition.records import Observation
from toolkit.recognition.stages import (STAGE_REGISTRY, DepthRange, DoorStage, FeatureStage, HandleStage,
                                        HingeStage, NoiseStage, ParametersStage, PassThroughStage, RangeImageStage,
                                        RecognitionStage, ResolutionStage, build_stages)
from toolkit.sensors import NoiseModel

F, H, W, Z = 580.0, 480, 640, 1.5
LEAF_X0, LEAF_HALF = 0.05, 0.4  # m: the leaf spans x in [-0.35, 0.45] at depth Z
BAR = dict(x=(-0.30, -0.18), y=(0.09, 0.11), proud=0.05)  # m, camera frame at the leaf's depth
SECTIONS = stage_sections(PipelineConfig())


def _rays(h=H, w=W, f=F):
    rows, cols = np.mgrid[0:h, 0:w]
    return (cols - w / 2) / f, (rows - h / 2) / f


def _scene(h=H, w=W, f=F, colour=True):
    """Organised cloud of the door with its bar (colour: RGB or none)."""
    xn, yn = _rays(h, w, f)
    x, y = xn * Z, yn * Z
    leaf = np.abs(x - LEAF_X0) <= LEAF_HALF
    bar = leaf & (x >= BAR["x"][0]) & (x <= BAR["x"][1]) & (y >= BAR["y"][0]) & (y <= BAR["y"][1])
    depth = np.where(bar, Z - BAR["proud"], np.where(leaf, Z, Z + 0.02))
    pts = np.stack([xn * depth, yn * depth, depth], axis=-1).reshape(-1, 3)
    col = None
    if colour:
        col = np.where(leaf[..., None], [200, 180, 150], [90, 90, 90])
        col = np.where(bar[..., None], [60, 60, 60], col).reshape(-1, 3).astype(np.uint8)
    return PointCloud(pts, col, pixels=np.arange(h * w), image_shape=(h, w))


@pytest.fixture(scope="module")
def measured():
    """The scene through the stages up to the features, each stage built from its section."""
    cloud = _scene()
    scan = PassThroughStage(SECTIONS["pass_through"]).run(cloud)
    door = DoorStage(SECTIONS["door"]).run(scan.cloud, scan.images)
    handle = HandleStage(SECTIONS["handle"]).run(scan.cloud, door, scan.images)
    feats = FeatureStage(SECTIONS["features"]).run(scan.cloud, door, handle, scan.images)
    obs = Observation(door, handle, feats.cuboid, feats.descriptor, feats.vector, feats.up, scan.cloud,
                      feats.mount_ends, None)
    return scan, door, handle, feats, obs


def test_every_stage_is_registered_with_a_section():
    assert set(STAGE_REGISTRY) == set(SECTIONS)
    stages = build_stages(PipelineConfig())
    for name, stage in stages.items():
        assert stage.name == name and stage.config == SECTIONS[name]


def test_pass_through_keeps_exactly_the_depth_range():
    pts = np.array([[0, 0, 0.1], [0, 0, 0.3], [0, 0, 2.0], [0, 0, 4.5], [0, 0, 5.0]], float)
    given = SECTIONS["pass_through"].model_copy(update={"z_min": 0.3, "z_max": 4.5})
    out = PassThroughStage(given).run(PointCloud(pts))
    assert out.images is None and out.z_range == (0.3, 4.5)
    assert out.cloud.points[:, 2].tolist() == [0.3, 2.0, 4.5]
    # No configured range: the sensor record's working range, else every depth the data holds.
    rec = PassThroughStage(SECTIONS["pass_through"]).run(PointCloud(pts, sensor={"min_range": 0.2, "max_range": 3.0}))
    assert rec.z_range == (0.2, 3.0) and rec.cloud.points[:, 2].tolist() == [0.3, 2.0]
    assert len(PassThroughStage(SECTIONS["pass_through"]).run(PointCloud(pts)).cloud) == 5
    with pytest.raises(InputError, match="no finite points"):
        PassThroughStage(SECTIONS["pass_through"]).run(PointCloud(np.zeros((0, 3))))


def test_pass_through_of_an_organised_scan_keeps_its_image():
    cloud = _scene(60, W)  # the whole width: the leaf and the wall 2 cm behind it
    far = PassThroughStage(SECTIONS["pass_through"].model_copy(update={"z_max": Z + 0.01})).run(cloud)
    assert far.images is not None and far.images[0].shape == (60, W, 3)
    assert np.all(far.cloud.points[:, 2] <= Z + 0.01) and len(far.cloud) < len(cloud)


def test_range_image_organises_an_unorganised_grid():
    cloud = _scene(60, 80)
    loose = PointCloud(cloud.points, cloud.colors)
    out = RangeImageStage(SECTIONS["range_image"]).run(DepthRange(loose, None, (0.3, 4.5)))
    assert out.cloud.is_organized and out.images is not None
    # One ray per pixel: every point kept (a grid of rays maps one to one).
    assert len(out.cloud) == len(loose)
    assert RangeImageStage(SECTIONS["range_image"]).run(DepthRange(loose, None, (0.0, 4.5))).images is None


@pytest.mark.parametrize("f, expected", [(580.0, 1.0), (600.0, 1.0), (290.0, 0.5), (1160.0, 2.0)])
def test_resolution_scale_follows_the_focal_length(f, expected):
    cloud = _scene(120, 160, f)
    assert ResolutionStage(SECTIONS["resolution"]).run(cloud.organized_images()) == pytest.approx(expected)


def test_scaled_stages_scale_pixel_counts_only():
    door, handle = DoorStage(SECTIONS["door"]).scaled(0.5), HandleStage(SECTIONS["handle"]).scaled(0.5)
    assert door.config.stride == 2 and door.config.min_door_points == 75
    assert door.config.distance_threshold == SECTIONS["door"].distance_threshold
    assert handle.config.min_cluster_size == 5 and handle.config.cluster_tolerance == 0.02


def test_noise_stage_sources():
    record = NoiseModel((0.001, 0.0, 0.002), "sensor_record", "k").to_dict()
    cloud = _scene(40, 60)
    cloud.sensor = {"name": "k", "noise_model": record}
    got = NoiseStage(SECTIONS["noise"]).run(cloud, cloud.organized_images())
    assert got.source == "sensor_record" and float(got.sigma(1.0)) == pytest.approx(0.003)
    cfg = SECTIONS["noise"].model_copy(update={"source": "config", "coefficients": (0.002, 0.0, 0.0)})
    assert NoiseStage(cfg).run(cloud, None).source == "config"
    assert not NoiseStage(SECTIONS["noise"]).run(PointCloud(cloud.points), None).known


def test_noise_stage_measures_the_correlation_width_once_per_scan():
    """Depth noise averaged over a 5 x 5 box on a slanted plane: the stage's model carries the
    width (within 0.75 px), whatever the noise's source; no width for unknown noise."""
    from toolkit.sensors.noise_blobs import box_correlated_field
    h, w, f = 240, 320, 290.0
    rows, cols = np.mgrid[0:h, 0:w]
    xn, yn = (cols - w / 2) / f, (rows - h / 2) / f
    z = 2.0 / (1.0 + 0.4 * xn) + 0.008 * box_correlated_field(np.random.default_rng(5), (h, w), 5)
    cloud = PointCloud(np.stack([xn * z, yn * z, z], axis=-1).reshape(-1, 3), None, pixels=np.arange(h * w),
                       image_shape=(h, w))
    images = cloud.organized_images()
    estimated = NoiseStage(SECTIONS["noise"]).run(cloud, images)
    assert estimated.source == "estimate" and estimated.correlation_px == pytest.approx(5, abs=0.75)
    cfg = SECTIONS["noise"].model_copy(update={"source": "config", "coefficients": (0.0, 0.0, 0.002)})
    assert NoiseStage(cfg).run(cloud, images).correlation_px == estimated.correlation_px
    assert NoiseStage(SECTIONS["noise"]).run(PointCloud(cloud.points), None).correlation_px is None


def test_door_stage_finds_the_plane_and_edges(measured):
    _, door, _, _, _ = measured
    assert door.normal @ np.array([0.0, 0.0, -1.0]) > 0.999
    assert abs(door.heights(np.array([[0.0, 0.0, Z]]))[0]) < 0.003  # a point of the leaf lies on the plane
    for edge, x in ((door.left, LEAF_X0 - LEAF_HALF), (door.right, LEAF_X0 + LEAF_HALF)):
        assert edge is not None and abs(edge.point[0] / edge.point[2] * Z - x) < 0.01
    with pytest.raises(NoDoorError):
        DoorStage(SECTIONS["door"]).require_points(PointCloud(np.ones((10, 3))))


def test_handle_stage_extracts_the_bar(measured):
    _, _, handle, _, _ = measured
    assert np.median(handle.heights) == pytest.approx(BAR["proud"], abs=0.004)
    scale = (Z - BAR["proud"]) / Z  # the bar's points are nearer, along the same rays
    assert np.ptp(handle.points[:, 0]) == pytest.approx((BAR["x"][1] - BAR["x"][0]) * scale, abs=0.01)


def test_feature_stage_cuboid_up_and_named_blocks(measured):
    _, _, _, feats, _ = measured
    assert feats.up @ np.array([0.0, -1.0, 0.0]) > 0.999
    scale = (Z - BAR["proud"]) / Z
    assert feats.cuboid.extents[0] == pytest.approx((BAR["x"][1] - BAR["x"][0]) * scale, abs=0.01)
    assert feats.vector.shape == (FEATURE_SCHEMA.width,) and feats.descriptor.shape == (308,)
    assert feats.vector[FEATURE_SCHEMA.columns("uprightness")][0] < 0.05  # the bar lies across the door
    extents = feats.vector[FEATURE_SCHEMA.columns("extents")] / 10.0  # decimetres
    assert np.allclose(extents, feats.cuboid.extents, atol=1e-6)


def test_feature_schema_drops_colour_by_name():
    assert FEATURE_SCHEMA.names[-1] == "mount_colour" and N_COLOUR_FEATURES == 2
    full = FEATURE_SCHEMA.present(FEATURE_SCHEMA.width)
    assert FEATURE_SCHEMA.leading_width(FEATURE_SCHEMA.without_source(full, "colour")) == 308 + 45 + 5 + 1 + 2
    assert FEATURE_SCHEMA.present(308 + 45 + 5) == ("vfh", "vfh_size", "extents", "standoff")
    with pytest.raises(ValueError, match="block boundary"):
        FEATURE_SCHEMA.present(310)


def _library(obs: Observation, n: int = 4) -> VFHLibrary:
    """Two types: 'pull_handle' entries equal to the observation, 'knob' entries far from it."""
    rng = np.random.default_rng(0)
    far = rng.uniform(0, 10, (n, 308)).astype(np.float32)
    desc = np.vstack([np.repeat(obs.descriptor[None], n, axis=0), far])
    feats = np.vstack([np.repeat(obs.features[None], n, axis=0),
                       rng.uniform(0, 3, (n, len(obs.features))).astype(np.float32)])
    labels = np.array(["pull_handle"] * n + ["knob"] * n)
    nan3 = np.full((2 * n, 3), np.nan)
    return VFHLibrary(desc, feats, labels, np.array([f"s{i}" for i in range(2 * n)]), nan3,
                      np.zeros((2 * n, 3)), np.ones(2 * n), np.full(2 * n, 0.015), {}, np.full(2 * n, np.nan))


@pytest.mark.parametrize("method", sorted(RECOGNISERS))
def test_recognition_stage_names_the_nearest_type(measured, method):
    *_, obs = measured
    cfg = SECTIONS["recognition"].model_copy(update={"method": method, "classifier": "random_forest"})
    got = RecognitionStage(cfg, _library(obs)).run(obs)
    assert got.label == "pull_handle" and 0.5 < got.score <= 1.0
    rejecting = cfg.model_copy(update={"reject_threshold": 0.0})
    far = Observation(obs.door, obs.handle, obs.cuboid, obs.descriptor[::-1].copy(), obs.features, obs.up)
    assert RecognitionStage(rejecting, _library(obs)).run(far).label == UNKNOWN


def test_recogniser_is_chosen_by_a_registered_name():
    with pytest.raises(ConfigError, match="unknown recogniser 'svm'"):
        validate_model({"recognition": {"method": "svm"}}, PipelineConfig, "c.yaml")


def test_hinge_stage_takes_the_edge_away_from_the_handle(measured):
    *_, obs = measured
    hinge = HingeStage(SECTIONS["hinge"]).run(obs, "pull_handle")
    # The bar is 5-17 cm from the left edge (x = -0.35), 63-75 cm from the right one.
    assert hinge.side == "right" and hinge.edge is obs.door.right


def test_hinge_stage_reads_a_lever_from_the_door_edges_before_its_mounting(measured):
    *_, obs = measured
    # The mounting's colour at the grip's one end that makes the handle point left, as a knob's
    # rosette or a pull handle's post taken for a lever's can: the edges say right (the handle
    # is 5-17 cm from the left edge), and they decide.
    shares = next(s for s in ([0.0, 0.9], [0.9, 0.0])
                  if hs.lever_hinge_from_mounting(obs.cuboid, np.array(s)) == "left")
    ends = np.array([[0.0, 0.0], shares])
    hinge = HingeStage(SECTIONS["hinge"]).run(replace(obs, mount_ends=ends), "lever")
    assert hinge.side == "right" and hinge.edge is obs.door.right
    # Without an edge in view the mounting is all there is.
    blind = replace(obs, door=replace(obs.door, left=None, right=None), mount_ends=ends)
    assert HingeStage(SECTIONS["hinge"]).run(blind, "lever").side == "left"


def test_parameters_stage_paper_rule_on_the_bar(measured):
    *_, obs = measured
    stage = ParametersStage(SECTIONS["parameters"])
    hinge = HingeStage(SECTIONS["hinge"]).run(obs, "pull_handle")
    p = stage.run(obs, "pull_handle", hinge, np.array([], dtype=np.int64))
    assert set(p.rules) == {"paper"} and p.chosen is p.rules["paper"]
    scale = (Z - BAR["proud"]) / Z
    centre = np.array([np.mean(BAR["x"]) * scale, np.mean(BAR["y"]) * scale, Z - BAR["proud"]])
    # A pull handle is grasped at its middle on the front face (within 1 cm: the box's front at
    # its 90th percentile, the edge pixels).
    assert np.linalg.norm(p.chosen.grasp_point - centre) < 0.01
    assert p.chosen.rotation_center is None and p.finger_points.shape == (3, 3)
    # The hinge axis: the right edge's line, at the grasp point's height.
    assert abs(p.door_axis_point[0] / p.door_axis_point[2] * Z - (LEAF_X0 + LEAF_HALF)) < 0.01


def test_replay_of_a_stored_observation_equals_the_run(measured):
    *_, obs = measured
    pipe = DoorPipeline(load_pipeline_config(), _library(obs))
    run = pipe.run(_scene()).to_json("s")
    replay = pipe.recognise(pipe.observe(_scene())).to_json("s")
    run.pop("timing_ms"), replay.pop("timing_ms")
    assert run == replay and run["type"] == "pull_handle"


def test_estimators_take_their_defaults_from_the_config_classes():
    assert HandleExtractor().min_cluster_size == HandleStageConfig().min_cluster_size == 20
    assert vars(DoorDetector())["stride"] == DoorStageConfig().stride
    assert HandleExtractor(min_cluster_size=5).min_cluster_size == 5
    with pytest.raises(ConfigError, match="min_cluster_sise"):
        HandleExtractor(min_cluster_sise=5)


def test_push_bar_median3_is_numpy_nanmedian_of_each_bin_and_its_neighbours():
    import warnings
    from toolkit.recognition.hinge_side import _median3
    rng = np.random.default_rng(5)
    for n in (1, 2, 3, 17, 60):
        for empty in (0.0, 0.3, 0.7, 1.0):
            v = np.round(rng.random(n) * 0.05, 3)  # repeated values too
            v[rng.random(n) < empty] = np.nan
            pad = np.r_[v[:1], v, v[-1:]]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                want = np.nanmedian(np.lib.stride_tricks.sliding_window_view(pad, 3), axis=1)
            want[np.isnan(v)] = np.nan
            assert np.array_equal(_median3(v), want, equal_nan=True)  # the same bits
