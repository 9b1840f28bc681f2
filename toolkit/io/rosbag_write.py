"""ROS 2 outputs: recognition results as a ROS 2 MCAP, doorkit scans as rosbag2 folders.

Results (`ResultsWriter`, one .mcap file, profile "ros2", CDR messages with their standard
ros2msg definitions, the header's library "doorkit-ros" so the output policy knows it), per
recognised frame and stamped with the input message's time:
- /doorkit/markers visualization_msgs/MarkerArray: a DELETEALL, then the handle box (CUBE),
  rotation centre and grasp point (SPHERE), finger points (SPHERE_LIST), spindle axis (ARROW
  from the rotation centre along it, SPINDLE_LENGTH long), hinge axis (ARROW, 1 m either side
  of its point) and a text label (type, score), those the record has;
- /doorkit/grasp geometry_msgs/PoseStamped: the grasp point, oriented by the handle box's
  axes (identity when there is no box), for frames with a grasp point;
- /doorkit/result std_msgs/String: the JSON record.

Scans (`write_scene_bag`): one rosbag2 folder (metadata.yaml + MCAP storage) per scene, views
1 s apart: depth Image 16UC1 and colour Image rgb8 (frame camera_optical), CameraInfo,
organised PointCloud2 (x y z FLOAT64, packed rgb), /tf world → camera_optical, the ground
truth JSON on /ground_truth and the sensor record on /doorkit/sensor (std_msgs/String).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import BinaryIO, Iterable

import numpy as np
from mcap.writer import Writer
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Bag2Writer

from toolkit.geometry.tf import matrix_to_quat
from toolkit.io import ros_messages as rm

__all__ = ["ResultsWriter", "result_messages", "write_scene_bag", "LIBRARY", "MARKERS", "GRASP", "RESULT"]

LIBRARY = "doorkit-ros"
MARKERS, GRASP, RESULT = "/doorkit/markers", "/doorkit/grasp", "/doorkit/result"
T = rm.TYPES
POINT_MARKER = 0.02  # m: sphere diameter of the rotation centre and grasp point
FINGER_MARKER = 0.012  # m
AXIS_HALF_LENGTH = 1.0  # m: the hinge axis arrow reaches this far either side of its point
SPINDLE_LENGTH = 0.1  # m: the spindle axis arrow, drawn from the rotation centre
COLOURS = {"box": (0.2, 0.6, 1.0, 0.5), "rotation_center": (1.0, 0.5, 0.0, 1.0), "grasp_point": (0.1, 0.9, 0.1, 1.0),
           "finger_points": (0.9, 0.9, 0.1, 1.0), "hinge_axis": (1.0, 0.1, 0.1, 1.0), "spindle_axis": (1.0, 0.0, 1.0, 1.0),
           "label": (1.0, 1.0, 1.0, 1.0)}


class ResultsWriter:
    """Writes results to the binary stream f (see the module docstring); `finish()` ends the file."""

    def __init__(self, f: BinaryIO):
        self._w = Writer(f)
        self._w.start(profile="ros2", library=LIBRARY)
        self._channels: dict[str, int] = {}

    def _write(self, topic: str, msgtype: str, msg, log_ns: int) -> None:
        if topic not in self._channels:
            msgdef, _ = rm.STORE.generate_msgdef(msgtype, ros_version=2)
            sid = self._w.register_schema(name=msgtype, encoding="ros2msg", data=msgdef.encode())
            self._channels[topic] = self._w.register_channel(topic=topic, message_encoding="cdr", schema_id=sid)
        self._w.add_message(self._channels[topic], log_time=log_ns, publish_time=log_ns,
                            data=bytes(rm.STORE.serialize_cdr(msg, msgtype)))

    def add(self, record: dict, frame: str, stamp_ns: int, box: tuple | None = None) -> None:
        """One frame's results (see result_messages), stamped stamp_ns."""
        for topic, msgtype, msg in result_messages(record, frame, stamp_ns, box):
            self._write(topic, msgtype, msg, stamp_ns)

    def finish(self) -> None:
        self._w.finish()


def result_messages(record: dict, frame: str, stamp_ns: int, box: tuple | None = None) -> list[tuple[str, str, object]]:
    """(topic, message type, message) of one frame's results (the module docstring's list).
    record: the recognition record, its points in `frame`; box: (centre (3,), rotation (3, 3)
    columns = axes, extents (3,)) of the handle in `frame`, or None. A live node publishes
    these (serialised with ros_messages.STORE.serialize_cdr) as they are."""
    header = rm.make_header(frame, stamp_ns)
    rot = _proper(box[1]) if box is not None else np.eye(3)
    markers = [_marker(header, "clear", 0, 3, (0, 0, 0), np.eye(3), (0, 0, 0), "label")]
    if box is not None:
        markers.append(_marker(header, "handle_box", 0, 1, box[0], rot, box[2], "box"))
    for key in ("rotation_center", "grasp_point"):
        if record.get(key) is not None:
            markers.append(_marker(header, key, 0, 2, record[key], np.eye(3), (POINT_MARKER,) * 3, key))
    if record.get("finger_points"):
        markers.append(_marker(header, "finger_points", 0, 7, (0, 0, 0), np.eye(3), (FINGER_MARKER,) * 3,
                               "finger_points", points=record["finger_points"]))
    if record.get("rotation_center") is not None and record.get("spindle_axis") is not None:
        p, d = np.asarray(record["rotation_center"], float), np.asarray(record["spindle_axis"], float)
        markers.append(_marker(header, "spindle_axis", 0, 0, (0, 0, 0), np.eye(3), (0.006, 0.012, 0.02),
                               "spindle_axis", points=[p, p + SPINDLE_LENGTH * d / np.linalg.norm(d)]))
    if record.get("door_axis_point") is not None and record.get("door_axis_direction") is not None:
        p, d = np.asarray(record["door_axis_point"]), np.asarray(record["door_axis_direction"])
        ends = [p - AXIS_HALF_LENGTH * d, p + AXIS_HALF_LENGTH * d]
        markers.append(_marker(header, "hinge_axis", 0, 0, (0, 0, 0), np.eye(3), (0.01, 0.02, 0.04),
                               "hinge_axis", points=ends))
    anchor = record.get("grasp_point") or (box[0] if box is not None else None)
    if anchor is not None:
        text = f"{record.get('type') or record.get('status')}"
        if record.get("score") is not None:
            text += f" {record['score']:.2f}"
        m = _marker(header, "label", 0, 9, anchor, np.eye(3), (0, 0, 0.04), "label")
        m.text = text
        markers.append(m)
    out = [(MARKERS, "visualization_msgs/msg/MarkerArray", T["visualization_msgs/msg/MarkerArray"](
        markers=markers))]
    if record.get("grasp_point") is not None:
        out.append((GRASP, "geometry_msgs/msg/PoseStamped",
                    T["geometry_msgs/msg/PoseStamped"](header=header, pose=_pose(record["grasp_point"], rot))))
    out.append((RESULT, "std_msgs/msg/String", T["std_msgs/msg/String"](data=json.dumps(record))))
    return out


def _proper(R) -> np.ndarray:
    """R with its third column flipped when it is a reflection (a box has no handedness)."""
    R = np.array(R, dtype=np.float64)
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    return R


def _point(p):
    return T["geometry_msgs/msg/Point"](x=float(p[0]), y=float(p[1]), z=float(p[2]))


def _pose(position, R):
    q = matrix_to_quat(R)
    return T["geometry_msgs/msg/Pose"](position=_point(position), orientation=T["geometry_msgs/msg/Quaternion"](
        x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])))


def _marker(header, ns: str, mid: int, kind: int, position, R, scale, colour: str, points=()):
    r, g, b, a = COLOURS[colour]
    return T["visualization_msgs/msg/Marker"](
        header=header, ns=ns, id=mid, type=kind, action=3 if ns == "clear" else 0, pose=_pose(position, R),
        scale=T["geometry_msgs/msg/Vector3"](x=float(scale[0]), y=float(scale[1]), z=float(scale[2])),
        color=T["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=a),
        lifetime=T["builtin_interfaces/msg/Duration"](sec=0, nanosec=0), frame_locked=False,
        points=[_point(p) for p in points], colors=[], texture_resource="",
        texture=T["sensor_msgs/msg/CompressedImage"](header=header, format="", data=np.zeros(0, np.uint8)),
        uv_coordinates=[], text="", mesh_resource="",
        mesh_file=T["visualization_msgs/msg/MeshFile"](filename="", data=np.zeros(0, np.uint8)),
        mesh_use_embedded_materials=False)


CAMERA_FRAME, WORLD_FRAME = "camera_optical", "world"
DEPTH_TOPIC, COLOUR_TOPIC, INFO_TOPIC, CLOUD_TOPIC = ("/camera/depth/image_raw", "/camera/color/image_raw",
                                                      "/camera/depth/camera_info", "/camera/depth/points")
GT_TOPIC, SENSOR_TOPIC = "/ground_truth", "/doorkit/sensor"
VIEW_PERIOD_NS = 1_000_000_000


def write_scene_bag(path: str | Path, scans: Iterable, sensor: dict | None = None) -> int:
    """Write the scans (toolkit.io.mcap_scan.Scan, one scene's views) as a new rosbag2 folder
    at path (which must not exist); the number of views written."""
    with Bag2Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP) as w:
        con = {}
        for topic, kind in ((SENSOR_TOPIC, "std_msgs/msg/String"), ("/tf", "tf2_msgs/msg/TFMessage"),
                            (INFO_TOPIC, "sensor_msgs/msg/CameraInfo"), (COLOUR_TOPIC, "sensor_msgs/msg/Image"),
                            (DEPTH_TOPIC, "sensor_msgs/msg/Image"), (CLOUD_TOPIC, "sensor_msgs/msg/PointCloud2"),
                            (GT_TOPIC, "std_msgs/msg/String")):
            con[topic] = (w.add_connection(topic, kind, typestore=rm.STORE), kind)

        def put(topic, msg, t):
            c, kind = con[topic]
            w.write(c, t, rm.STORE.serialize_cdr(msg, kind))

        if sensor is not None:
            put(SENSOR_TOPIC, T["std_msgs/msg/String"](data=json.dumps(sensor)), VIEW_PERIOD_NS - 1)
        n = 0
        for scan in scans:
            t = VIEW_PERIOD_NS * (scan.view + 1)
            if scan.T_world_camera is not None:
                put("/tf", T["tf2_msgs/msg/TFMessage"](transforms=[
                    rm.make_transform(WORLD_FRAME, CAMERA_FRAME, scan.T_world_camera, t)]), t)
            shape = scan.depth_mm.shape
            put(INFO_TOPIC, rm.make_camera_info(scan.K, shape, CAMERA_FRAME, t), t)
            if scan.rgb is not None:
                put(COLOUR_TOPIC, rm.make_image(scan.rgb, "rgb8", CAMERA_FRAME, t), t)
            put(DEPTH_TOPIC, rm.make_image(scan.depth_mm.astype(np.uint16), "16UC1", CAMERA_FRAME, t), t)
            cloud = scan.cloud()
            img, _valid, colours = cloud.organized_images()
            pts = np.full((shape[0] * shape[1], 3), np.nan)
            pts[cloud.pixels] = cloud.points
            put(CLOUD_TOPIC, rm.pack_cloud(pts, None if colours is None else colours.reshape(-1, 3),
                                           organised=shape, coord_type="f8", frame=CAMERA_FRAME, stamp=t), t)
            if scan.ground_truth is not None:
                put(GT_TOPIC, T["std_msgs/msg/String"](data=json.dumps(scan.ground_truth)), t)
            n += 1
    return n
