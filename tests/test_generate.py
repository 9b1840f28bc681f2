"""Dataset generation end to end: ground truth against the rendered pixels, MCAP round trip
and Rerun import, determinism across worker counts, resume after a kill, damaged files."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from generators.config import load_config
from generators.dataset.generate import generate_dataset
from generators.scene.urdf import LABELS
from toolkit.io.mcap_scan import iter_scans, read_attachments, summarize

CFG = dict(scenes=4, views=2, seed=11)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ds1")
    generate_dataset(load_config("configs/datasets/demo.yaml", **CFG), out, workers=1)
    return out


def _scans(out: Path):
    df = pd.read_parquet(out / "manifest.parquet")
    return {s.scan_id: s for f in sorted(df["file"].unique()) for s in iter_scans(out / f)}


def test_layout_and_manifest(dataset):
    assert (dataset / "dataset.yaml").is_file()
    df = pd.read_parquet(dataset / "manifest.parquet")
    assert len(df) == CFG["scenes"] * CFG["views"]
    assert set(df["split"]) <= {"train", "val", "test", "test_unseen"}
    assert df["scan_id"].is_unique
    for col in ("handle_type", "substyle", "door.width", "camera_distance", "gt.grasp_point", "color.contrast"):
        assert col in df.columns
    # Sampled parameters stay inside the configured ranges.
    assert df["door.width"].between(0.75, 1.10).all() and df["handle.mounting_height"].between(0.85, 1.10).all()
    assert df["camera_distance"].between(1.0, 2.2).all() and (df["camera_yaw"].abs() <= 0.5236 + 1e-9).all()
    # The dataset card: the counts of the manifest, the config hash of dataset.yaml.
    import yaml
    card = (dataset / "README.md").read_text()
    meta = yaml.safe_load((dataset / "dataset.yaml").read_text())
    assert f"config hash: `{meta['config_hash']}`" in card
    assert f"{df['scene_id'].nunique()} scenes, {len(df)} scans" in card
    for split, sub in df.groupby("split"):
        assert f"| {split} | {sub['scene_id'].nunique()} | {len(sub)} |" in card


def test_ground_truth_projects_onto_rendered_pixels(dataset):
    """The grasp point lies on handle pixels; the hinge edge lies on a door boundary; depth fits."""
    for scan in _scans(dataset).values():
        gt, K = scan.ground_truth, scan.K
        assert gt["frame"] == "camera_optical"
        g = np.array(gt["grasp_point"])
        u, v = K[0, 0] * g[0] / g[2] + K[0, 2], K[1, 1] * g[1] / g[2] + K[1, 2]
        r, c = int(round(v)), int(round(u))
        win = scan.labels[max(r - 4, 0):r + 5, max(c - 4, 0):c + 5]
        assert (win == LABELS["handle"]).any(), f"{scan.scan_id}: no handle pixel near the projected grasp point"
        # The measured depth of handle pixels near the grasp point is within the grip's size
        # plus sensor noise of the grasp point's depth.
        near = (win == LABELS["handle"]) & (scan.depth_mm[max(r - 4, 0):r + 5, max(c - 4, 0):c + 5] > 0)
        if near.any():
            dz = np.abs(scan.depth_mm[max(r - 4, 0):r + 5, max(c - 4, 0):c + 5][near] / 1000.0 - g[2])
            assert np.median(dz) < 0.04
        # Door axis point: door pixels on one side, not-door on the other, within a few pixels.
        a = np.array(gt["door_axis_point"])
        u, v = K[0, 0] * a[0] / a[2] + K[0, 2], K[1, 1] * a[1] / a[2] + K[1, 2]
        row = scan.labels[int(round(v))]
        door_cols = np.flatnonzero(row == LABELS["door"])
        edge = door_cols.min() if gt["hinge_side"] == "left" else door_cols.max()
        assert abs(edge - u) <= 3.0, f"{scan.scan_id}: hinge edge at column {edge}, ground truth at {u:.1f}"
        # Directions are unit vectors and the plane normal faces the camera.
        n = np.array(gt["door_plane_normal"])
        assert np.linalg.norm(n) == pytest.approx(1.0) and np.dot(n, gt["door_plane_point"]) < 0
        assert np.array(gt["finger_points"]).shape == (3, 3)


def test_handle_frame_consistency(dataset):
    for scan in _scans(dataset).values():
        gt = scan.ground_truth
        T = np.array(gt["camera"]["T_world_camera"])
        w = np.array(gt["world"]["grasp_point"])
        c = np.array(gt["grasp_point"])
        assert np.allclose(T[:3, :3] @ c + T[:3, 3], w, atol=1e-9)
        up = np.array(gt["door_axis_direction"])
        assert np.allclose(T[:3, :3] @ up, [0, 0, 1], atol=1e-9)
        if gt["type"] in ("lever", "knob"):
            assert gt["rotation_center"] is not None
        else:
            assert gt["rotation_center"] is None


def test_mcap_round_trip_and_contents(dataset):
    f = sorted((dataset / "scenes").glob("*.mcap"))[0]
    s = summarize(f)
    assert s.ok
    assert s.topics["/camera/depth"]["schema"] == "foxglove.RawImage"
    assert s.topics["/camera/calibration"]["schema"] == "foxglove.CameraCalibration"
    assert s.topics["/tf"]["schema"] == "foxglove.FrameTransform"
    assert all(s.topics[t]["count"] == CFG["views"] for t in ("/camera/depth", "/camera/rgb", "/camera/labels", "/tf"))
    meta = json.loads(s.metadata["scene"]["spec"])
    assert meta["scene_id"] == f.stem
    att = read_attachments(f)
    assert "scene.urdf" in att and any(k.startswith("meshes/") for k in att)
    scans = list(iter_scans(f))
    assert [sc.view for sc in scans] == list(range(CFG["views"]))
    sc = scans[0]
    assert sc.depth_mm.dtype == np.uint16 and sc.depth_mm.shape == (480, 640)
    assert sc.rgb.shape == (480, 640, 3) and sc.labels.shape == (480, 640)
    # The pose in /tf equals the one in the ground truth.
    assert np.allclose(sc.T_world_camera, np.array(sc.ground_truth["camera"]["T_world_camera"]), atol=1e-6)
    cloud = sc.cloud()
    assert len(cloud) == int((sc.depth_mm > 0).sum()) and np.isfinite(cloud.points).all()


def test_urdf_attachment_rebuilds_scene(dataset, tmp_path):
    """The attached URDF and meshes load in pybullet and render the same label image."""
    import pybullet as pb

    from generators.sensor.camera import Intrinsics, pybullet_view_matrix, FAR, NEAR
    from generators.config import SensorConfig
    from generators.sensor import make_sensor

    f = sorted((dataset / "scenes").glob("*.mcap"))[0]
    for name, data in read_attachments(f).items():
        p = tmp_path / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_bytes(data)
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(tmp_path / "scene.urdf"), useFixedBase=True, physicsClientId=cid)
        sc = next(iter_scans(f))
        intr = Intrinsics.from_sensor(make_sensor(SensorConfig()))
        proj = pb.computeProjectionMatrixFOV(np.degrees(intr.fov_vertical), intr.width / intr.height, NEAR, FAR)
        _, _, _, _, seg = pb.getCameraImage(640, 480, pybullet_view_matrix(sc.T_world_camera), proj,
                                            renderer=pb.ER_TINY_RENDERER, flags=pb.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
                                            physicsClientId=cid)
        seg = np.asarray(seg).reshape(480, 640)
        names = {-1: pb.getBodyInfo(body, physicsClientId=cid)[0].decode()}
        for j in range(pb.getNumJoints(body, physicsClientId=cid)):
            names[j] = pb.getJointInfo(body, j, physicsClientId=cid)[12].decode()
        link = np.where(seg >= 0, (seg >> 24) - 1, -2)
        handle_px = np.isin(link, [j for j, n in names.items() if n == "handle"])
        assert (handle_px == (sc.labels == LABELS["handle"])).mean() > 0.999
    finally:
        pb.disconnect(cid)


def test_rerun_imports_generated_mcap(dataset, tmp_path):
    import rerun as rr

    f = sorted((dataset / "scenes").glob("*.mcap"))[0]
    rrd = tmp_path / "scene.rrd"
    exe = Path(sys.executable).with_name("rerun")
    env = dict(os.environ, RERUN_ANALYTICS="false")
    r = subprocess.run([str(exe), "mcap", "convert", str(f), "-o", str(rrd)], capture_output=True, text=True,
                       timeout=120, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    arch = rr.chunk.RrdReader(str(rrd)).store().schema().archetypes()
    for a in ("rerun.archetypes.Image", "rerun.archetypes.Transform3D", "rerun.archetypes.Pinhole"):
        assert a in arch


def test_same_data_with_two_workers(dataset, tmp_path):
    out2 = tmp_path / "ds2"
    generate_dataset(load_config("configs/datasets/demo.yaml", **CFG), out2, workers=2)
    a, b = _scans(dataset), _scans(out2)
    assert a.keys() == b.keys()
    for k in a:
        assert np.array_equal(a[k].depth_mm, b[k].depth_mm)
        assert np.array_equal(a[k].rgb, b[k].rgb)
        assert a[k].ground_truth == b[k].ground_truth
    ma = pd.read_parquet(dataset / "manifest.parquet")
    mb = pd.read_parquet(out2 / "manifest.parquet")
    pd.testing.assert_frame_equal(ma, mb)
    assert (dataset / "README.md").read_bytes() == (out2 / "README.md").read_bytes()


def test_resume_after_kill(dataset, tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "toolkit.cli.main", "generate", "configs/datasets/demo.yaml", "--out", str(out),
           "--scenes", str(CFG["scenes"]), "--views", str(CFG["views"]), "--seed", str(CFG["seed"])]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list((out / ".progress").glob("*.json"))) < 1:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    done = list((out / ".progress").glob("*.json"))
    assert 1 <= len(done) < CFG["scenes"], "the kill should land mid-run"
    assert not (out / "manifest.parquet").exists()
    # Every file under its final name is a complete MCAP; partial ones only under .tmp names.
    for f in (out / "scenes").glob("*.mcap"):
        assert summarize(f).ok
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 1 and "--resume" in r.stderr
    r = subprocess.run(cmd + ["--resume"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert not list((out / "scenes").glob(".*.tmp"))
    a, b = _scans(dataset), _scans(out)
    assert a.keys() == b.keys()
    assert all(np.array_equal(a[k].depth_mm, b[k].depth_mm) for k in a)


def test_resume_refuses_another_generator_version(tmp_path):
    import yaml
    from generators import __version__
    from toolkit.errors import DoorkitError
    cfg = load_config("configs/datasets/demo.yaml", **CFG)
    out = tmp_path / "old"
    out.mkdir()
    meta = {"name": cfg.name, "generator_version": "0.0.1", "config_hash": cfg.config_hash()}
    (out / "dataset.yaml").write_text(yaml.safe_dump(meta))
    with pytest.raises(DoorkitError, match=f"version 0.0.1 on disk, {__version__} now"):
        generate_dataset(cfg, out, resume=True)


def test_damaged_mcap_reported(dataset, tmp_path):
    f = sorted((dataset / "scenes").glob("*.mcap"))[0]
    data = f.read_bytes()
    bad = tmp_path / "truncated.mcap"
    bad.write_bytes(data[: len(data) * 2 // 3])
    s = summarize(bad)
    assert not s.ok and s.problem
    r = subprocess.run([sys.executable, "-m", "toolkit.cli.main", "inspect", str(bad)], capture_output=True, text=True)
    assert r.returncode != 0
    lines = [l for l in r.stderr.splitlines() if l.strip()]
    assert len(lines) == 1 and "damaged" in lines[0] and "recoverable" in lines[0]
    flipped = tmp_path / "flipped.mcap"
    arr = bytearray(data)
    arr[len(arr) // 2] ^= 0xFF
    flipped.write_bytes(bytes(arr))
    assert not summarize(flipped).ok
    tiny = tmp_path / "tiny.mcap"
    tiny.write_bytes(data[:5])
    assert not summarize(tiny).ok


def test_inspect_and_export(dataset, tmp_path):
    r = subprocess.run([sys.executable, "-m", "toolkit.cli.main", "inspect", str(dataset)], capture_output=True, text=True)
    assert r.returncode == 0 and "total" in r.stdout
    out = tmp_path / "export"
    r = subprocess.run([sys.executable, "-m", "toolkit.cli.main", "export", str(dataset), "--format", "pcd", "--out", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    from toolkit.cli.export import EXPORT_KEYS
    from toolkit.io.pcd import read_pcd

    scans = _scans(dataset)
    for sid, sc in scans.items():
        gt = json.loads((out / f"{sid}.json").read_text())
        assert tuple(gt) == EXPORT_KEYS
        cloud = read_pcd(out / f"{sid}.pcd")
        assert len(cloud) == int((sc.depth_mm > 0).sum()) and cloud.colors is not None
        assert "binary" in (out / f"{sid}.pcd").read_bytes()[:300].decode(errors="ignore")
        assert np.allclose(np.sort(cloud.points[:, 2]), np.sort(sc.cloud().points[:, 2]), atol=1e-6)


def test_push_bars_are_on_push_doors_alone():
    """Panic exit hardware (EN 1125) is fitted on the face the door opens away from: in 200
    scenes of the standard config no push bar is on a pull door, and the other handle types
    still open either way, about half and half (push_probability 0.5)."""
    from generators.scene.spec import sample_scene
    specs = [sample_scene(load_config("configs/datasets/standard.yaml"), i) for i in range(200)]
    bars = [s for s in specs if s.handle["type"] == "push_bar"]
    assert len(bars) == 50  # one type in every block of four scenes
    assert [s.scene_id for s in bars if s.door["opening"] != "push"] == []
    others = [s.door["opening"] for s in specs if s.handle["type"] != "push_bar"]
    assert 0.38 < others.count("pull") / len(others) < 0.62


def test_push_bar_side_leaves_the_other_scenes_as_drawn():
    """The push bar's side is set after the draws, so every other scene (and every draw but a
    push bar's opening) is the scene generator 0.4.0 made: checked against the stored specs
    of the standard dataset where it is at hand."""
    from mcap.reader import make_reader

    from generators.scene.spec import sample_scene

    def stored(scene_id):
        with open(root / "scenes" / f"{scene_id}.mcap", "rb") as f:
            spec = next(m for m in make_reader(f).iter_metadata() if m.name == "scene").metadata["spec"]
        return json.loads(spec) if isinstance(spec, str) else spec
    root = Path(__file__).resolve().parents[1] / "datasets" / "standard"
    if not (root / "scenes" / "s000000.mcap").is_file():
        pytest.skip("datasets/standard is not at hand")
    cfg = load_config("configs/datasets/standard.yaml")
    flipped = 0
    for i in range(8):
        new, old = sample_scene(cfg, i).to_dict(), stored(f"s{i:06d}")
        if old["handle"]["type"] == "push_bar" and old["door"]["opening"] == "pull":
            flipped += 1
            old["door"]["opening"] = "push"
        assert json.loads(json.dumps(new)) == json.loads(json.dumps(old)), old["scene_id"]
    assert flipped == 1  # s000005 was a push bar on a pull door


def test_bench_make_refuses_a_benchmark_of_another_generator(tmp_path, capsys):
    """doorkit-demo-v2 is the data of generator 0.4.0: this generator (0.5.0 on, push bars on
    push doors alone) cannot make it, and says so before generating anything."""
    from generators import __version__
    from toolkit.cli.main import main
    assert __version__ != "0.4.0"
    assert main(["bench", "make", "doorkit-demo-v2", "--out", str(tmp_path / "demo")]) == 1
    err = capsys.readouterr().err
    assert "generator 0.4.0" in err and __version__ in err, err
    assert not (tmp_path / "demo" / "manifest.parquet").exists()
