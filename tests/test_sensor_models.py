"""The depth-sensor registry: every model's noise against its frontal σ(z), and each effect
(stereo occlusion and left band, edge fattening, passive dropout; ToF flying pixels,
multipath, masks, dark surfaces) on analytic scenes whose answer is known."""
import json

import numpy as np
import pybullet as pb
import pytest

from generators.config import SensorConfig, load_config
from generators.sensor import SENSORS, make_sensor, scene_sensor
from generators.sensor.camera import FAR, NEAR, depth_from_buffer, look_at, pybullet_view_matrix, to_camera
from generators.sensor.stereo import StereoD4xx
from generators.sensor.tof import TimeOfFlight
from toolkit.errors import ConfigError

STEREO_OFF = dict(axial_noise=False, quantization=False, correlated_noise=False, occlusion_holes=False,
                  invalid_band=False, edge_fattening=False, grazing_dropout=False)
TOF_OFF = dict(axial_noise=False, flying_pixels=False, multipath=False, low_reflectance_dropout=False,
               fov_mask=False, grazing_dropout=False)

# Depths (m) inside each model's range where its frontal noise is checked.
FRONTAL = [("kinect_v1", 1.0), ("kinect_v1", 2.0), ("d435", 1.0), ("d435", 2.5), ("d435_640", 1.5),
           ("d455", 2.0), ("d455", 5.0), ("d405", 0.15), ("d405", 0.4), ("azure_kinect_nfov", 1.0),
           ("azure_kinect_nfov", 3.5), ("azure_kinect_wfov", 0.8), ("azure_kinect_wfov", 2.5), ("femto_bolt", 2.0)]


def _sensor(name, **kw):
    m = make_sensor(SensorConfig(**kw), name)
    return m, m.intrinsics()


def _rays(intr):
    cols, rows = np.meshgrid(np.arange(intr.width), np.arange(intr.height))
    return (cols - intr.cx) / intr.fx, (rows - intr.cy) / intr.fy


def _step_scene(intr, z_near, z_far, cols=(400, 460), rows=(200, 280)):
    d = np.full((intr.height, intr.width), z_far)
    d[rows[0]:rows[1], cols[0]:cols[1]] = z_near
    return d


def test_registry_lists_every_preset_and_rejects_unknown_names(tmp_path):
    assert set(SENSORS) == {"kinect_v1", "d435", "d435_640", "d455", "d405", "azure_kinect_nfov",
                            "azure_kinect_wfov", "femto_bolt", "iphone_lidar"}
    with pytest.raises(ValueError, match="unknown sensor model 'kinect_v9'; allowed: kinect_v1, d435"):
        make_sensor(SensorConfig(), "kinect_v9")
    for text, key in (("sensor: {model: kinect_v9}", "sensor.model"), ("sensor: {mix: {d999: 1}}", "sensor.mix"),
                      ("sensor: {mix: {d435: -1}}", "sensor.mix"), ("sensor: {flying: true}", "sensor.flying"),
                      ("sensor: {model: d405, min_range: 1.2}", "sensor")):
        p = tmp_path / "c.yaml"
        p.write_text(text)
        with pytest.raises(ConfigError) as e:
            load_config(p)
        assert "\n" not in str(e.value) and key in str(e.value), str(e.value)


def test_overrides_default_to_the_model_and_width_keeps_the_field_of_view():
    d435 = make_sensor(SensorConfig(), "d435")
    assert (d435.width, d435.height, d435.baseline) == (848, 480, 0.05)
    assert d435.focal_px == pytest.approx(424 / np.tan(np.radians(43.5)))  # 87° horizontal depth FOV
    half = make_sensor(SensorConfig(width=424, height=240), "d435")
    assert half.focal_px == pytest.approx(d435.focal_px / 2)
    assert make_sensor(SensorConfig(focal_px=400.0, baseline=0.06), "d435").baseline == 0.06
    intr = make_sensor(SensorConfig(), "azure_kinect_nfov").intrinsics()
    assert (intr.width, intr.height, intr.cx, intr.cy) == (640, 576, 320.0, 287.0)  # TinyRenderer's centre


def _step_m(m, z):
    """The output's quantisation step (m) at depth z: disparity levels or millimetres."""
    if hasattr(m, "disparity_subpixel"):
        return max(z * z / (m.focal_px * m.baseline * m.disparity_subpixel), 0.001)
    return 0.001


@pytest.mark.parametrize("name, z", FRONTAL)
def test_frontal_noise_matches_frontal_sigma(name, z):
    m, intr = _sensor(name)
    # A frontal plane at z, ramped across the columns by four quantisation steps so the
    # surface samples every offset to the steps (frontal_sigma is the σ averaged over them).
    ramp = 4 * _step_m(m, z) * (np.arange(intr.width) / intr.width - 0.5)
    d = z + np.repeat(ramp[None], intr.height, 0)
    out = m.apply(d, intr, np.random.default_rng(3)).astype(float) / 1000.0
    ok = out > 0
    err = (out - d)[ok]
    # 50k-400k samples; the stereo noise is correlated over 5x5 pixels, leaving ≥ 10k
    # independent ones: the std is known to ~1 %. 5 % also covers the σ's change along the
    # ramp and the Gaussian-plus-rounding approximation of the quantisation.
    assert ok.mean() > 0.5
    assert err.std() == pytest.approx(float(m.frontal_sigma(z)), rel=0.05)
    assert err.mean() == pytest.approx(0.0, abs=max(2e-4, 0.05 * float(m.frontal_sigma(z))))
    # The record's fitted model follows frontal_sigma to a few per cent over the range.
    assert float(m.noise_model().sigma(z)) == pytest.approx(float(m.frontal_sigma(z)), rel=0.05)


@pytest.mark.parametrize("name", sorted(SENSORS))
def test_same_seed_same_output_and_record_is_json(name):
    m, intr = _sensor(name)
    d = _step_scene(intr, 0.9 * m.max_range / 2, m.max_range / 2 + 0.1, cols=(200, 260), rows=(150, 250))
    rgb = np.random.default_rng(0).integers(40, 220, d.shape + (3,)).astype(np.uint8)  # textured
    a = m.apply(d, intr, np.random.default_rng(5), rgb)
    b = m.apply(d, intr, np.random.default_rng(5), rgb)
    c = m.apply(d, intr, np.random.default_rng(6), rgb)
    assert a.dtype == np.uint16 and a.shape == d.shape
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    rec = json.loads(json.dumps(m.record()))
    assert rec["name"] == name and rec["family"] == m.family
    for k in ("width", "height", "fx", "fy", "cx", "cy", "min_range", "max_range"):
        assert k in rec
    assert rec["noise_model"]["source"] == "sensor_record" and rec["noise_model"]["name"] == name


@pytest.mark.parametrize("name, z_near, z_far", [("d435", 1.0, 2.0), ("d455", 1.2, 3.0), ("d405", 0.2, 0.45)])
def test_stereo_occlusion_band_left_of_near_edges(name, z_near, z_far):
    m, intr = _sensor(name, **dict(STEREO_OFF, occlusion_holes=True))
    out = m.apply(_step_scene(intr, z_near, z_far), intr, np.random.default_rng(0))
    width = m.focal_px * m.baseline * (1 / z_near - 1 / z_far)  # f·b·(1/z1 - 1/z2) px
    for r in (200, 240, 279):
        holes = np.flatnonzero(out[r] == 0)
        assert holes.max() == 399  # just left of the near box: the right imager is to the right
        # A pixel counts as hidden once it is half a pixel behind the occluder's edge.
        assert width - 1.5 <= len(holes) <= width
    assert (out[100] > 0).all() and (out[240, 400:] > 0).all()


@pytest.mark.parametrize("z", [0.5, 1.0, 2.0])
def test_stereo_invalid_band_at_the_left_edge(z):
    m, intr = _sensor("d435", **dict(STEREO_OFF, invalid_band=True))
    out = m.apply(np.full((intr.height, intr.width), z), intr, np.random.default_rng(0))
    band = m.focal_px * m.baseline / z  # f·b/Z px (Intel D400 datasheet, invalid depth band)
    assert band == pytest.approx(m.invalid_band_px(z))
    cols = np.flatnonzero((out == 0).all(axis=0))
    assert cols.min() == 0 and len(cols) == int(np.ceil(band)) and (out[:, cols.max() + 1:] > 0).all()


def test_stereo_edge_fattening_spreads_the_foreground():
    m, intr = _sensor("d435", **dict(STEREO_OFF, edge_fattening=True))
    out = m.apply(_step_scene(intr, 1.0, 2.0), intr, np.random.default_rng(0))
    k = m.fattening_px
    assert (out[199 - k + 1:281 + k - 1, 400 - k:460 + k] == 1000).all()
    assert (out[240, :400 - k] == 2000).all() and (out[240, 460 + k:] == 2000).all()


def test_stereo_without_projector_loses_dark_and_textureless_surfaces():
    rng = np.random.default_rng(0)
    flat = np.full((480, 848, 3), 140, np.uint8)
    textured = rng.integers(60, 200, (480, 848, 3)).astype(np.uint8)
    dark = textured // 20
    for name, projector, rgb, lost in (("d435", True, flat, False), ("d435", False, flat, True),
                                       ("d435", False, textured, False), ("d435", False, dark, True),
                                       ("d405", True, dark, True),  # the D405 has no projector
                                       ("d405", True, flat, False)):  # but real surfaces' texture
        m, intr = _sensor(name, **dict(STEREO_OFF, projector=projector))
        out = m.apply(np.full((480, 848), 0.3), intr, np.random.default_rng(0), rgb)
        assert (out == 0).mean() == (pytest.approx(1.0) if lost else pytest.approx(0.0)), (name, projector)


def test_stereo_surface_texture_decides_passive_matching_on_flat_colours():
    flat = np.full((480, 848, 3), 140, np.uint8)
    for texture, lost in ((0.0, True), (0.009, True), (0.011, False), (0.02, False)):
        m, intr = _sensor("d405", **dict(STEREO_OFF, surface_texture=texture))
        out = m.apply(np.full((480, 848), 0.3), intr, np.random.default_rng(0), flat)
        assert (out == 0).mean() == (pytest.approx(1.0) if lost else pytest.approx(0.0)), texture


@pytest.mark.parametrize("z", [0.12, 0.3, 0.55, 0.9])
def test_d405_returns_a_flat_painted_leaf_at_close_range_with_its_own_noise(z):
    # The close-range scans' leaves: one flat colour, no projector. Every pixel right of the
    # invalid band f·b/z comes back, with the σ of frontal_sigma(z), across the model's range.
    m, intr = _sensor("d405")
    assert m.min_range == pytest.approx(0.0638, abs=1e-4)  # f·b/126; datasheet 70 mm at 848x480
    assert m.max_range == pytest.approx(0.01 * m.focal_px * m.baseline / m.subpixel_rms, abs=1e-3)
    ramp = 4 * _step_m(m, z) * (np.arange(intr.width) / intr.width - 0.5)
    d = z + np.repeat(ramp[None], intr.height, 0)
    rgb = np.full((480, 848, 3), 150, np.uint8)
    out = m.apply(d, intr, np.random.default_rng(4), rgb).astype(float) / 1000.0
    band = int(np.ceil(m.invalid_band_px(z))) + 1
    assert (out[:, band:] > 0).mean() > 0.999
    err = (out - d)[out > 0]
    assert err.std() == pytest.approx(float(m.frontal_sigma(z)), rel=0.05)
    assert err.mean() == pytest.approx(0.0, abs=max(2e-4, 0.05 * float(m.frontal_sigma(z))))


def test_d405_range_ends_where_its_error_reaches_one_percent():
    m, intr = _sensor("d405", **STEREO_OFF)
    rgb = np.full((480, 848, 3), 150, np.uint8)
    for z, kept in ((0.06, False), (0.07, True), (0.98, True), (1.03, False)):
        out = m.apply(np.full((480, 848), z), intr, np.random.default_rng(0), rgb)
        assert (out > 0).all() == kept and (out == 0).all() == (not kept), z
    noisy, _ = _sensor("d405")  # σz(max_range) with the disparity noise (and its steps) on
    assert float(noisy.frontal_sigma(m.max_range)) == pytest.approx(0.01 * m.max_range, rel=0.02)


def test_tof_flying_pixels_only_at_edges_and_between_fg_and_bg():
    m, intr = _sensor("azure_kinect_nfov", **dict(TOF_OFF, flying_pixels=True))
    d = _step_scene(intr, 1.0, 2.5)
    out = m.apply(d, intr, np.random.default_rng(1)).astype(float) / 1000.0
    changed = np.abs(out - d) > 0.0006
    near_edge = np.zeros_like(changed)
    near_edge[198:282, 398:462] = True
    near_edge[202:278, 402:458] = False
    assert changed.any() and not (changed & ~near_edge).any()
    fly = changed & (out > 0)
    assert fly.sum() > 20 and (out[fly] >= 1.0 - 1e-3).all() and (out[fly] <= 2.5 + 1e-3).all()
    assert ((out[fly] > 1.01) & (out[fly] < 2.49)).mean() > 0.8  # interpolated, not fg or bg
    assert (changed & (out == 0)).sum() > 20  # and some mixed pixels invalidated


def test_tof_illumination_masks():
    m, intr = _sensor("azure_kinect_wfov", **dict(TOF_OFF, fov_mask=True))
    out = m.apply(np.full((512, 512), 1.0), intr, np.random.default_rng(0))
    x, y = np.meshgrid(np.arange(512) - intr.cx, np.arange(512) - intr.cy)
    r = np.hypot(x, y)
    assert (out[r < 250] > 0).all() and (out[r > 258] == 0).all()  # the 120° circle, radius 256 px
    assert (out > 0).mean() == pytest.approx(np.pi / 4, abs=0.01)
    m, intr = _sensor("azure_kinect_nfov", **dict(TOF_OFF, fov_mask=True))
    out = m.apply(np.full((576, 640), 1.0), intr, np.random.default_rng(0))
    c = intr.fy * np.tan(np.radians(32.5))  # half the 65° vertical field of interest
    assert (out[int(intr.cy), :] > 0).all()  # the hexagon's corners: both ends of the centre row
    assert (out[0] == 0).all() and (out[-1] == 0).all() and out[int(intr.cy + c) - 2, 320] > 0
    assert out[0, 0] == out[-1, -1] == out[int(intr.cy - c / 2), 5] == 0


@pytest.mark.parametrize("concave", [True, False])
def test_tof_multipath_bias_only_near_a_concave_crease(concave):
    m, intr = _sensor("azure_kinect_nfov", **dict(TOF_OFF, multipath=True))
    rx, _ = _rays(intr)
    # Two faces meeting in a vertical crease on the optical axis, at 2 m there: a valley
    # (concave, faces turned 27° toward the camera) or a ridge (convex).
    d = 2.0 / (1.0 + (0.5 if concave else -0.5) * np.abs(rx))
    bias = m.apply(d, intr, np.random.default_rng(0)).astype(float) / 1000.0 - d
    reach = m.multipath_length * intr.fx / 2.0  # px from the crease
    far = np.abs(np.arange(intr.width) - intr.cx) > reach + 2
    assert np.abs(bias[:, far]).max() <= 0.0005 + 1e-9  # rounding to mm only
    if concave:
        at = bias[:, int(intr.cx) - 1:int(intr.cx) + 2].max(axis=1)
        assert at.min() == pytest.approx(m.multipath_bias, abs=0.0011)
        assert (bias[:, ~far] > -0.0006).all()
        assert bias[300, int(intr.cx + reach / 2)] == pytest.approx(m.multipath_bias / 2, abs=0.0012)
    else:
        assert np.abs(bias).max() <= 0.0005 + 1e-9
    flat = m.apply(np.full(d.shape, 2.0), intr, np.random.default_rng(0))
    assert (flat == 2000).all()


def test_tof_dark_surfaces_drop_out_with_depth():
    m, intr = _sensor("femto_bolt", **dict(TOF_OFF, low_reflectance_dropout=True))
    rgb = np.full((576, 640, 3), 200, np.uint8)
    rgb[:, :320] = 15  # luma 5.9 %
    near = m.apply(np.full((576, 640), 1.0), intr, np.random.default_rng(0), rgb)
    far = m.apply(np.full((576, 640), 3.5), intr, np.random.default_rng(0), rgb)
    # The floor is 15 % at 3.86 m, falling as z²: 1.0 % at 1 m, 12 % at 3.5 m.
    assert (near > 0).all() and (far[:, :320] == 0).all() and (far[:, 320:] > 0).all()


def test_scene_sensor_draws_from_the_mix_on_its_own_stream():
    cfg = SensorConfig(mix={"kinect_v1": 1, "d435": 1, "azure_kinect_nfov": 1})
    names = [scene_sensor(cfg, 11, i).name for i in range(60)]
    assert names == [scene_sensor(cfg, 11, i).name for i in range(60)]
    assert set(names) == {"kinect_v1", "d435", "azure_kinect_nfov"}
    assert {scene_sensor(SensorConfig(mix={"d455": 1}), 0, i).name for i in range(5)} == {"d455"}
    assert scene_sensor(SensorConfig(model="femto_bolt"), 0, 3).name == "femto_bolt"


@pytest.mark.parametrize("name", ["kinect_v1", "d435", "azure_kinect_nfov", "azure_kinect_wfov", "iphone_lidar"])
def test_intrinsics_match_renderer_at_each_resolution(name):
    """Corners of a box rendered by pybullet land on the pixels K predicts (±0.5 px) at the
    model's resolution (TinyRenderer's cy = H/2 - 1 holds for every size), and the depth at the
    face centre is that point's optical-frame z (±3 mm)."""
    intr = make_sensor(SensorConfig(), name).intrinsics()
    cid = pb.connect(pb.DIRECT)
    try:
        half = [0.2, 0.01, 0.15]
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half, physicsClientId=cid)
        vis = pb.createVisualShape(pb.GEOM_BOX, halfExtents=half, rgbaColor=[1, 0, 0, 1], physicsClientId=cid)
        pb.createMultiBody(0, col, vis, basePosition=[0.1, 0, 1.0], physicsClientId=cid)
        T = look_at(np.array([0.0, -1.5, 1.1]), np.array([0.05, 0.0, 1.05]))
        proj = pb.computeProjectionMatrixFOV(np.degrees(intr.fov_vertical), intr.width / intr.height, NEAR, FAR)
        _, _, _, buf, seg = pb.getCameraImage(intr.width, intr.height, pybullet_view_matrix(T), proj,
                                              renderer=pb.ER_TINY_RENDERER, physicsClientId=cid)
        rows, cols = np.nonzero(np.asarray(seg).reshape(intr.height, intr.width) == 0)
        depth = depth_from_buffer(np.asarray(buf).reshape(intr.height, intr.width))
        corners = np.array([[0.1 + sx * 0.2, -0.01, 1.0 + sz * 0.15] for sx in (-1, 1) for sz in (-1, 1)])
        uv = intr.project(to_camera(T, corners))
        lo, hi = uv.min(0), uv.max(0)
        # The extreme covered pixel centres lie inside the projected outline, less than one
        # pixel from its edge: a principal point off by one pixel fails this.
        for got_lo, got_hi, a in ((cols.min(), cols.max(), 0), (rows.min(), rows.max(), 1)):
            assert lo[a] - 0.05 <= got_lo < lo[a] + 1.0
            assert hi[a] - 1.0 < got_hi <= hi[a] + 0.05
        c = to_camera(T, np.array([[0.1, -0.01, 1.0]]))[0]
        u, v = intr.project(c[None])[0]
        assert depth[int(round(v)), int(round(u))] == pytest.approx(c[2], abs=0.003)
    finally:
        pb.disconnect(cid)


def test_model_classes_reject_bad_parameters():
    with pytest.raises(ValueError, match="min_range"):
        StereoD4xx(name="x", width=64, height=48, focal_px=50.0, min_range=2.0, max_range=1.0)
    with pytest.raises(ValueError, match="mask"):
        TimeOfFlight(name="x", width=64, height=48, focal_px=50.0, min_range=0.5, max_range=1.0, mask="square")
