"""ROS bags as `doorkit recognize` inputs, and its results as a ROS 2 MCAP (`--out`).

A SCAN that is a ROS bag (toolkit.io.rosbag_read.is_ros_bag) is read by BagReader: each
depth message of the chosen topic is one scan named BAG@TOPIC#INDEX, in its sensor's
optical frame. `--frame F` gives the records back in F (points and directions transformed
through the bag's TF tree at the message's stamp). The noise model: `--sensor` when given,
else the sensor record a doorkit-exported bag carries, else the one sensor model that the
CameraInfo (image size, focal length) and the driver's frame and topic names
(rosbag_read.DRIVER_NAMES) agree on, else the estimate from the scan.
"""
from __future__ import annotations

import argparse
from contextlib import contextmanager
from typing import Iterator

from toolkit.errors import InputError
from toolkit.recognition.fields import DIRECTION_FIELDS as DIRECTION_KEYS
from toolkit.recognition.fields import POINT_FIELDS as POINT_KEYS


def add_arguments(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("ROS bags (SCAN: a rosbag2 folder, its .mcap or .db3, or a ROS 1 .bag)")
    g.add_argument("--topic", action="append", default=None, metavar="T",
                   help="depth topic to read (PointCloud2 or depth Image; repeatable); default: the bag's one "
                        "depth source")
    when = g.add_mutually_exclusive_group()
    when.add_argument("--every", type=int, default=1, metavar="N", help="every N-th depth message (default 1)")
    when.add_argument("--at", type=float, default=None, metavar="TIME",
                      help="the first depth message at or after TIME seconds from the bag's start")
    g.add_argument("--frame", default=None, metavar="F",
                   help="give the results in TF frame F (default: the sensor's optical frame)")
    g.add_argument("--sensor-frame", default=None, metavar="F",
                   help="the optical frame a cloud recorded in another frame is taken into (default: the TF "
                        "tree's one frame named *optical*)")
    g.add_argument("--out", default=None, metavar="RESULTS.mcap",
                   help="also write the results as ROS 2 messages (markers, grasp pose, JSON) to a new MCAP")


class BagSession:
    """The bag options of one `doorkit recognize` run, and its --out writer."""

    def __init__(self, args: argparse.Namespace):
        self.topics, self.every, self.at = args.topic, args.every, args.at
        self.frame, self.sensor_frame, self.out = args.frame, args.sensor_frame, args.out
        self.sensor, self.force = args.sensor, args.force
        if self.every < 1:
            raise InputError(f"--every {self.every}: must be at least 1")
        self._writer = None
        self._frame = None
        self.written = 0

    @staticmethod
    def handles(spec: str) -> bool:
        from toolkit.io.rosbag_read import is_ros_bag
        return is_ros_bag(spec)

    def check(self, specs: list[str]) -> None:
        """Before any work: --out may be written and bag options have a bag to apply to."""
        bags = [s for s in specs if self.handles(s)]
        used = [o for o, v in (("--topic", self.topics), ("--at", self.at), ("--frame", self.frame),
                               ("--sensor-frame", self.sensor_frame), ("--out", self.out)) if v]
        if self.every != 1:
            used.append("--every")
        if used and not bags:
            raise InputError(f"{used[0]} applies to ROS bags; no SCAN here is one")
        if self.out:
            from toolkit.io.output import check_output_file
            check_output_file(self.out, "ros_results", specs, self.force, "--out")

    @contextmanager
    def writing(self) -> Iterator[None]:
        """The --out file is open inside the block and renamed into place after it."""
        if not self.out:
            yield
            return
        from toolkit.io.output import replacing
        from toolkit.io.rosbag_write import ResultsWriter
        with replacing(self.out) as tmp, open(tmp, "wb") as f:
            self._writer = ResultsWriter(f)
            try:
                yield
            finally:
                self._writer.finish()
                self._writer = None

    def inputs(self, spec: str) -> Iterator[tuple[str, object]]:
        """(scan name, PointCloud) per depth message, or (name, InputError) for one that cannot be used."""
        from toolkit.io.rosbag_read import BagReader
        for fr in BagReader(spec, self.topics, self.sensor_frame, self.every, self.at).frames():
            self._frame = fr
            if fr.error is not None:
                yield fr.name, InputError(fr.error)
                continue
            if self.sensor is None:
                _noise_of_named_sensor(fr.cloud)
            yield fr.name, fr.cloud

    def finish(self, cloud, result, record: dict, pipeline) -> dict:
        """The record of the last input in --frame, and written to --out."""
        fr = self._frame
        if fr is None or fr.cloud is not cloud:
            return record
        T = None
        if self.frame and record["status"] != "error":
            try:
                T = fr.transform_to(self.frame)
            except InputError as e:
                record.update(status="error", error=str(e))
            else:
                record = transform_record(record, T, self.frame)
        if self._writer is not None:
            from toolkit.viz import stage_observation
            obs = stage_observation(pipeline, cloud, result)
            box = None if obs is None else _box(obs.cuboid, T)
            self._writer.add(record, record["frame"] if T is not None else cloud.frame, fr.stamp_ns, box)
            self.written += 1
        return record


def transform_record(record: dict, T, frame: str) -> dict:
    """The record with its points and directions mapped by T (4, 4) into `frame`."""
    import numpy as np

    from toolkit.geometry.tf import apply
    out = dict(record, frame=frame)
    for k in POINT_KEYS:
        if record.get(k) is not None:
            out[k] = apply(T, record[k]).tolist()
    if record.get("finger_points") is not None:
        out["finger_points"] = apply(T, np.asarray(record["finger_points"])).tolist()
    for k in DIRECTION_KEYS:
        if record.get(k) is not None:
            out[k] = (np.asarray(T)[:3, :3] @ np.asarray(record[k], float)).tolist()
    return out


def _box(cuboid, T) -> tuple:
    import numpy as np

    from toolkit.geometry.tf import apply
    if T is None:
        return cuboid.center, cuboid.rotation, cuboid.extents
    return apply(T, cuboid.center), np.asarray(T)[:3, :3] @ cuboid.rotation, cuboid.extents


FOCAL_AGREEMENT = 0.05  # a CameraInfo's fx within 5 % of a sensor model's: that model's camera


def _noise_of_named_sensor(cloud) -> None:
    """The noise model of the sensor the bag says, into the cloud's sensor record: the sensor
    models whose image size and focal length match the CameraInfo's, narrowed by the driver's
    names; a single candidate, else none (the noise is then estimated from the scan)."""
    rec = cloud.sensor
    if not rec or rec.get("noise_model"):
        return
    from generators.sensor import SENSORS, make_sensor
    named, cam = rec.get("name"), rec.get("camera")
    if cam is not None:
        fits = [n for n in SENSORS if _camera_fits(make_sensor(None, n).intrinsics(), cam)]
        name = named if named in fits else fits[0] if len(fits) == 1 else None
    else:
        name = named if named in SENSORS else None
    if name is not None:
        model = make_sensor(None, name).noise_model()
        cloud.sensor = dict(rec, name=name, noise_model=model.to_dict())


def _camera_fits(intr, cam: dict) -> bool:
    return (intr.width, intr.height) == (cam["width"], cam["height"]) and \
        abs(cam["fx"] / intr.fx - 1.0) <= FOCAL_AGREEMENT
