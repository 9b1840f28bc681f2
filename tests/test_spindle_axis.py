"""The spindle axis of a lever or knob in the recognition result: the line through the rotation
centre, square to the door, signed so that a positive turn unlatches; against the generator's
ground truth, in another frame the same axis turned, null with a reason for fixed handles, and
read by the JSON contract, the evaluation, the planner and the ROS markers."""
from __future__ import annotations

import numpy as np
import pytest

from evaluation.contract import record_problem
from evaluation.errors import direction_error_deg, scan_errors
from generators.config import load_config
from generators.dataset.generate import generate_dataset
from toolkit.cloud import PointCloud
from toolkit.geometry.viewpoint import directions_from_sensor, from_matrix, from_sensor
from toolkit.io.mcap_scan import iter_scans
from toolkit.io.rosbag_write import SPINDLE_LENGTH, result_messages
from toolkit.planning.perception_input import DoorPercept
from toolkit.recognition.frames import recognize
from toolkit.recognition.library import VFHLibrary
from toolkit.recognition.pipeline import DEFAULT_LIBRARY, DoorPipeline

# The door-plane normal is a RANSAC fit to thousands of leaf points 1-2 m away (Kinect v1 noise
# about 4 mm there): the spindle, square to the leaf, within this of the true one.
AXIS_TOLERANCE_DEG = 2.0


def _scans(tmp_path_factory, handle_type: str, views: int):
    out = tmp_path_factory.mktemp(handle_type) / "ds"
    cfg = load_config("configs/datasets/demo.yaml", scenes=1, views=views, seed=11,
                      handles={"types": {handle_type: 1.0}}, sensor={"model": "kinect_v1"})
    generate_dataset(cfg, out)
    return list(iter_scans(next((out / "scenes").glob("*.mcap"))))


@pytest.fixture(scope="module")
def pipe():
    return DoorPipeline(library=VFHLibrary.load(DEFAULT_LIBRARY))


@pytest.fixture(scope="module")
def lever_scans(tmp_path_factory):
    return _scans(tmp_path_factory, "lever", 2)


def test_a_levers_spindle_axis_is_the_true_one(lever_scans, pipe):
    for scan in lever_scans:
        gt = scan.ground_truth
        assert gt["type"] == "lever" and gt["spindle_axis"] is not None
        res = pipe.run(scan.cloud())
        assert res.status == "ok" and res.type == "lever"
        axis = np.asarray(res.spindle_axis)
        assert np.linalg.norm(axis) == pytest.approx(1.0, abs=1e-12)
        # Square to the door: along the reported door normal.
        assert abs(axis @ np.asarray(res.door_plane_normal)) == pytest.approx(1.0, abs=1e-12)
        true = np.asarray(gt["spindle_axis"], float)
        angle = np.degrees(np.arccos(np.clip(abs(axis @ true) / np.linalg.norm(true), -1, 1)))
        assert angle <= AXIS_TOLERANCE_DEG
        # Signed as the ground truth's (a positive turn unlatches) when the hinge side is right.
        if res.hinge_side == gt["hinge_side"]:
            assert axis @ true > 0
        assert not any(m.startswith("spindle_axis") for m in res.missing)
        # The evaluation scores the same angle; the JSON record carries the axis and conforms.
        rec = res.to_json(scan.scan_id)
        assert rec["spindle_axis"] == res.spindle_axis and record_problem(rec) is None
        assert scan_errors(gt, rec)["err_spindle_axis_deg"] == pytest.approx(angle, abs=1e-6)


def test_the_spindle_axis_in_another_frame_is_the_same_axis_turned(lever_scans, pipe):
    scan = lever_scans[0]
    cloud = scan.cloud()
    ref = pipe.run(cloud)
    # A frame turned 0.7 rad about a tilted axis and moved 2 m: its pose as a viewpoint.
    k = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    T = np.eye(4)
    T[:3, :3] = np.eye(3) + np.sin(0.7) * K + (1 - np.cos(0.7)) * K @ K
    T[:3, 3] = [1.2, -0.4, 2.0]
    vp = from_matrix(T)
    moved = PointCloud(from_sensor(cloud.points, vp), cloud.colors, cloud.pixels, cloud.image_shape,
                       frame="map", sensor=cloud.sensor, viewpoint=vp)
    res, frame, _, _ = recognize(pipe, moved)
    assert frame == "map" and res.type == ref.type == "lever"
    # A direction turns with the frame and does not move with it.
    np.testing.assert_allclose(res.spindle_axis, T[:3, :3] @ np.asarray(ref.spindle_axis), atol=1e-9)
    np.testing.assert_allclose(res.spindle_axis, directions_from_sensor(np.asarray(ref.spindle_axis)[None], vp)[0],
                               atol=1e-9)
    true = T[:3, :3] @ np.asarray(scan.ground_truth["spindle_axis"], float)
    assert direction_error_deg(true, res.spindle_axis) <= AXIS_TOLERANCE_DEG
    # The turning axis itself, the line through the rotation centre, is the reference's line moved.
    np.testing.assert_allclose(res.rotation_center, from_sensor(np.asarray(ref.rotation_center)[None], vp)[0],
                               atol=1e-6)


@pytest.mark.parametrize("handle_type, reason", [("push_bar", "spindle_axis: a push bar has no spindle")])
def test_a_fixed_handle_has_no_spindle_axis_and_says_why(tmp_path_factory, pipe, handle_type, reason):
    (scan,) = _scans(tmp_path_factory, handle_type, 1)
    assert scan.ground_truth["spindle_axis"] is None
    res = pipe.run(scan.cloud())
    assert res.status == "ok" and res.type == handle_type
    assert res.spindle_axis is None and res.rotation_center is None and reason in res.missing
    rec = res.to_json(scan.scan_id)
    assert rec["spindle_axis"] is None and reason in rec["missing"] and record_problem(rec) is None


def test_contract_takes_records_with_and_without_a_spindle_axis():
    base = {"scan": "a", "frame": "camera_optical", "status": "ok", "type": "lever",
            "rotation_center": [0.0, 0.0, 1.0]}
    assert record_problem(base) is None  # a record written before the field
    assert record_problem(dict(base, spindle_axis=[0.0, 0.0, -1.0])) is None
    assert record_problem(dict(base, spindle_axis=None)) is None
    assert "spindle_axis" in record_problem(dict(base, spindle_axis=[0.0, 0.0, 0.0]))
    assert "spindle_axis" in record_problem(dict(base, spindle_axis=[0.0, 1.0]))


def test_planner_signs_a_records_spindle_axis_by_the_hinge_side():
    # Door facing the camera (normal toward it, -z); a lever's record with a spindle axis signed
    # for a left hinge, read with the hinge on the right: the planner turns it about -normal.
    n = np.array([0.0, 0.0, -1.0])
    rec = {"status": "ok", "type": "lever", "grasp_point": [0.1, 0.0, 1.0], "rotation_center": [0.0, 0.0, 1.0],
           "door_plane_point": [0.0, 0.0, 1.05], "door_plane_normal": n.tolist(),
           "door_axis_point": [0.8, 0.0, 1.05], "door_axis_direction": [0.0, -1.0, 0.0],
           "spindle_axis": n.tolist()}
    up = np.array([0.0, -1.0, 0.0])
    left = DoorPercept.from_json(dict(rec, hinge_side="left")).completed(up)
    right = DoorPercept.from_json(dict(rec, hinge_side="right")).completed(up)
    np.testing.assert_allclose(left.spindle_axis, n)
    np.testing.assert_allclose(right.spindle_axis, -n)
    # No side in the record: the hinge axis right of the grasp point, as the robot sees it.
    derived = DoorPercept.from_json(rec).completed(up)
    assert derived.hinge_side == "right"
    np.testing.assert_allclose(derived.spindle_axis, -n)


def test_ros_markers_draw_the_spindle_axis_from_the_rotation_centre():
    rec = {"status": "ok", "type": "knob", "rotation_center": [0.1, 0.2, 0.9], "spindle_axis": [0.0, 0.0, -2.0],
           "grasp_point": [0.1, 0.2, 0.9]}
    (_, _, markers), *_ = result_messages(rec, "camera_optical", 0)
    (m,) = [m for m in markers.markers if m.ns == "spindle_axis"]
    ends = [[p.x, p.y, p.z] for p in m.points]
    np.testing.assert_allclose(ends, [[0.1, 0.2, 0.9], [0.1, 0.2, 0.9 - SPINDLE_LENGTH]], atol=1e-12)
    rec.pop("spindle_axis")
    (_, _, markers), *_ = result_messages(rec, "camera_optical", 0)
    assert not [m for m in markers.markers if m.ns == "spindle_axis"]
