"""Depth frames of a recorded ROS bag, streamed: clouds in their sensor's optical frame.

A bag is a rosbag2 folder (metadata.yaml with MCAP or sqlite3 storage), one of its .mcap or
.db3 files alone, or a ROS 1 .bag; rosbags opens them all with the message definitions the
bag carries and reads their messages, but for MCAP storage, whose messages
toolkit.io.rosbag_mcap streams without copies (the same messages in the same order). The
depth source is a sensor_msgs/PointCloud2 topic, or a depth sensor_msgs/Image topic (16UC1
mm, 32FC1 m) with the CameraInfo of the same frame and, when one is recorded, the colour
Image registered to it (same frame and size). With no topic named, the bag must hold
exactly one depth source; with several, `BagReader` lists them.

The TF tree (tf2_msgs/TFMessage on /tf and /tf_static) is read first (it is small); a
cloud in another frame (base_link, map) is then taken into its sensor's optical frame: the
frame named by `sensor_frame`, else the one frame of the tree named *optical*. Frames keep
the tree, so a caller can give results back in any frame of it (`BagFrame.transform_to`).

A message that cannot be used (a cloud without x/y/z, a CameraInfo of another size, a
missing transform) becomes a BagFrame with `error` set and the rest of the bag is read; a
bag that cannot be opened is an InputError, one whose data is damaged a last error frame.
An MCAP cut short (a recording killed: no summary, no footer, cut inside a record) is read
as far as its records are whole (toolkit.io.rosbag_recover), and a last error frame says
where it ends and after how many complete messages.
"""
from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Generator, Iterator

import numpy as np
from rosbags.highlevel import AnyReader, AnyReaderError

from toolkit.cloud import PointCloud
from toolkit.errors import InputError
from toolkit.geometry.tf import TransformError, TransformTree, apply, frame_name
from toolkit.io import ros_messages as rm
from toolkit.io import rosbag_mcap, rosbag_recover
from toolkit.io.mcap_scan import depth_m_to_cloud

__all__ = ["is_ros_bag", "BagReader", "BagFrame", "DepthSource", "sensor_hint"]

CLOUD, IMAGE, INFO, TF = ("sensor_msgs/msg/PointCloud2", "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo",
                          "tf2_msgs/msg/TFMessage")
DEPTH_ENCODINGS = ("16UC1", "mono16", "32FC1")
SENSOR_TOPIC = "/doorkit/sensor"  # std_msgs/String: the JSON sensor record of a bag doorkit exported
COLOUR_SLACK_NS = 20_000_000  # a colour image within 20 ms of the depth image is its frame's
# REP 105's frames of the robot and the world: a cloud in one of them is never in its
# sensor's optical frame, whatever the TF tree holds.
BODY_FRAMES = ("base_link", "base_footprint", "odom", "map", "world", "earth")
MAX_PENDING = 8  # depth images held while their CameraInfo / colour image is awaited

# Which driver a bag's frame and topic names come from, and the sensor model in
# generators.sensor that driver's camera is: the names each driver publishes by default
# (realsense2_camera: *_depth_optical_frame with .../depth/image_rect_raw and
# aligned_depth_to_color; Azure_Kinect_ROS_Driver: depth_camera_link, /depth_to_rgb;
# openni(2)_camera for the Kinect v1: /depth_registered). First match wins.
DRIVER_NAMES = (
    (("aligned_depth_to_color", "image_rect_raw", "realsense"), "d435"),
    (("depth_camera_link", "depth_to_rgb", "rgb_to_depth", "azure"), "azure_kinect_nfov"),
    (("depth_registered", "openni", "kinect"), "kinect_v1"),
)


def is_ros_bag(path: str | Path) -> bool:
    """Whether path names a ROS bag: a folder with metadata.yaml, a .db3 or .bag file, or an
    .mcap file whose header profile is "ros2" (doorkit's scene files have none) or that ends
    before its profile."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    if p.suffix.lower() in (".db3", ".bag"):
        return True
    if p.suffix.lower() != ".mcap" or not p.is_file():
        return False
    with open(p, "rb") as f:
        head = f.read(64)
    if len(head) < 25 and rosbag_recover.MAGIC.startswith(head[:8]) and head[8:9] in (b"", b"\x01"):
        return True  # cut inside its header, before the profile: the bag reader's one line says so
    try:
        if not head.startswith(rosbag_recover.MAGIC) or head[8] != 0x01:
            return False
        (n,) = struct.unpack_from("<I", head, 17)
        return head[21:21 + n] == b"ros2"
    except (IndexError, struct.error):
        return False


def sensor_hint(names: list[str]) -> str | None:
    """The sensor model (a generators.sensor name) a driver's frame and topic names say, or None."""
    text = " ".join(names).lower()
    for keys, model in DRIVER_NAMES:
        if any(k in text for k in keys):
            return model
    return None


@dataclass
class DepthSource:
    """A depth topic of the bag: kind "cloud" (PointCloud2) or "depth" (Image), its frame,
    and for a depth image the CameraInfo and registered colour topics (or None)."""

    topic: str
    kind: str
    frame: str = ""
    encoding: str = ""
    info_topic: str | None = None
    colour_topic: str | None = None

    def describe(self) -> str:
        return f"{self.topic} ({'PointCloud2' if self.kind == 'cloud' else 'Image ' + self.encoding})"


@dataclass
class BagFrame:
    """One depth message. name: "BAG@TOPIC#INDEX"; stamp_ns: its header stamp; log_ns: the
    bag's receive time; cloud: in the optical frame `cloud.frame` (None when error is set);
    source_frame: the message's own frame; tree: the bag's transforms."""

    name: str
    index: int
    stamp_ns: int
    log_ns: int
    source_frame: str
    cloud: PointCloud | None = None
    error: str | None = None
    tree: TransformTree = field(default_factory=TransformTree, repr=False)

    def transform_to(self, frame: str) -> np.ndarray:
        """(4, 4) T_frame_optical at this message's stamp; InputError naming the frames."""
        try:
            return self.tree.lookup(frame, self.cloud.frame, self.stamp_ns)
        except TransformError as e:
            raise InputError(str(e)) from None


class BagReader:
    """The depth frames of a bag (see the module docstring).

    path: the bag. topics: depth topics to read (None: the one depth source). sensor_frame:
    the optical frame clouds are taken into (None: see the module docstring). every: every
    N-th message of the source; at: seconds from the bag's start, the first message at or
    after it alone.
    """

    def __init__(self, path: str | Path, topics: list[str] | None = None, sensor_frame: str | None = None,
                 every: int = 1, at: float | None = None):
        self.path = Path(path)
        self.topics, self.sensor_frame, self.every, self.at = topics, sensor_frame, max(1, int(every)), at
        self._record: dict | None = None

    def _open(self) -> AnyReader:
        if not self.path.exists():
            raise InputError(f"{self.path}: bag not found")
        try:
            reader = AnyReader([self.path], default_typestore=rm.STORE)
            reader.open()
        except Exception as e:  # rosbags' or a storage backend's own error (sqlite, lz4, yaml, mcap)
            try:  # an MCAP cut short (no footer): its whole records (rosbag_recover)
                reader = rosbag_recover.open_truncated(self.path, rm.STORE)
            except Exception as e2:
                e = e2
                reader = None
            if reader is None:
                if cut := rosbag_recover.sqlite_cut(self.path):
                    raise InputError(f"{self.path}: truncated sqlite3 storage ({cut}); SQLite reads no "
                                     f"message of a database cut short") from None
                raise InputError(f"{self.path}: not a readable ROS bag ({type(e).__name__}: {_line(e)})") from None
        return reader

    def sources(self, reader: AnyReader | None = None) -> list[DepthSource]:
        """Every depth source of the bag (reads one message of each Image and CameraInfo topic)."""
        own = reader is None
        reader = reader or self._open()
        try:
            return _sources(reader)
        finally:
            if own:
                reader.close()

    def frames(self) -> Iterator[BagFrame]:
        """BagFrames of the chosen sources, each source's in time order, one source after the
        other; for a bag cut short (rosbag_recover), then a last one whose error says where it
        ends (not after --at's frame, which came before the cut)."""
        reader = self._open()
        try:
            chosen = self._choose(_sources(reader), reader)
            tree = _read_tree(reader)
            self._record = _sensor_record(reader)
            cut = rosbag_recover.truncation(reader)
            for src in chosen:
                index, to_end = yield from self._source_frames(reader, src, tree)
            if cut and to_end:  # the frames before it stand
                yield BagFrame(f"{self.path}@{src.topic}#{index + 1}", index + 1, 0, 0, "", error=cut)
        finally:
            reader.close()

    def _choose(self, sources: list[DepthSource], reader: AnyReader) -> list[DepthSource]:
        if self.topics:
            by = {s.topic: s for s in sources}
            bad = [t for t in self.topics if t not in by]
            if bad:
                have = ", ".join(f"{t} ({i.msgtype})" for t, i in sorted(reader.topics.items())) or "none"
                raise InputError(f"{self.path}: --topic {bad[0]} is not a depth topic of this bag (topics: {have})")
            return [by[t] for t in self.topics]
        if not sources:
            have = ", ".join(f"{t} ({i.msgtype})" for t, i in sorted(reader.topics.items())) or "none"
            raise InputError(f"{self.path}: no PointCloud2 or depth Image topic (topics: {have})")
        if len(sources) > 1:
            raise InputError(f"{self.path}: {len(sources)} depth sources: "
                             f"{', '.join(s.describe() for s in sources)}; choose one with --topic")
        return sources

    def _source_frames(self, reader: AnyReader, src: DepthSource, tree: TransformTree
                       ) -> Generator[BagFrame, None, tuple[int, bool]]:
        """The source's frames; returns (the index of its last message, whether its messages
        were read to the end: not for --at, which stops at its frame, nor after damage)."""
        wanted = [src.topic] + [t for t in (src.info_topic, src.colour_topic) if t]
        conns = [c for c in reader.connections if c.topic in wanted]
        start = None if self.at is None else reader.start_time + int(round(self.at * 1e9))
        index, info, colours, pending, done = -1, None, [], [], 0
        if start is not None:  # messages keep their index on the topic, counted (not decoded) up to the time
            index += sum(1 for _ in _messages(reader, [c for c in conns if c.topic == src.topic], stop=start))
        if start is not None and src.info_topic:
            # A CameraInfo sent once, before the chosen time, still holds for the frames after it.
            for con, _t, raw in _messages(reader, [c for c in conns if c.topic == src.info_topic], stop=start):
                info = raw
            info = None if info is None else _decoded(reader, src.info_topic, info)
        name = f"{self.path}@{src.topic}"
        try:
            for con, log_ns, raw in _messages(reader, conns, start=start):
                try:
                    # A memoryview: rosbags then slices the CDR without copying it, and a
                    # cloud's data stays a view of the bytes read (one copy fewer per message).
                    msg = reader.deserialize(memoryview(raw), con.msgtype)
                except AnyReaderError as e:
                    if con.topic != src.topic:
                        continue
                    index += 1
                    yield BagFrame(f"{name}#{index}", index, log_ns, log_ns, "", error=f"{con.topic}: {_line(e)}")
                    continue
                if con.topic == src.info_topic:
                    info = msg
                elif con.topic == src.colour_topic:
                    colours = (colours + [msg])[-4:]
                else:
                    index += 1
                    if index % self.every:
                        continue
                    if src.kind == "cloud":
                        done += 1
                        yield self._cloud_frame(f"{name}#{index}", index, log_ns, msg, tree, wanted)
                    else:
                        pending.append((index, log_ns, msg))
                while pending and (len(pending) > MAX_PENDING or _ready(pending[0][2], info, colours, src)):
                    i, t, m = pending.pop(0)
                    done += 1
                    yield self._image_frame(f"{name}#{i}", i, t, m, info, colours, tree, wanted)
                if self.at is not None and done and not pending:
                    return index, False
        except Exception as e:  # damage met while streaming: what came before it stands
            yield BagFrame(f"{name}#{index + 1}", index + 1, 0, 0, "",
                           error=f"{self.path}: damaged bag after message {index} ({type(e).__name__}: {_line(e)})")
            return index + 1, False
        for i, t, m in pending:
            yield self._image_frame(f"{name}#{i}", i, t, m, info, colours, tree, wanted)
        return index, True

    def _optical(self, frame: str, tree: TransformTree) -> str:
        if self.sensor_frame:
            return self.sensor_frame
        if "optical" in frame.lower():
            return frame
        optical = sorted(f for f in tree.frames if "optical" in f.lower())
        if len(optical) == 1:
            return optical[0]
        if not optical and frame_name(frame) not in BODY_FRAMES:
            return frame  # a driver's own z-forward frame (the Azure Kinect driver's depth_camera_link)
        raise InputError(f"the cloud is in frame {frame!r} and the TF tree has "
                         f"{'no optical frame' if not optical else 'several: ' + ', '.join(optical)}; "
                         f"name its sensor's optical frame with --sensor-frame")

    def _into_optical(self, cloud: PointCloud, frame: str, stamp: int, tree: TransformTree,
                      topics: list[str], K: np.ndarray | None = None) -> PointCloud:
        optical = self._optical(frame, tree)
        if optical != frame:
            try:
                T = tree.lookup(optical, frame, stamp)
            except TransformError as e:
                raise InputError(str(e)) from None
            cloud = PointCloud(apply(T, cloud.points), cloud.colors, cloud.pixels, cloud.image_shape)
        cloud.frame = optical
        if self._record is not None:
            cloud.sensor = dict(self._record)
            return cloud
        names = [optical, frame, *topics] + [p for p in (tree.parent(optical), tree.parent(frame)) if p]
        # What the bag says of its sensor, for the caller to pick a noise model by: the
        # driver's names, and a depth image's size and focal length (m: none; px).
        record: dict = {"name": sensor_hint(names), "from": "ros frame names"} if sensor_hint(names) else {}
        if K is not None and cloud.image_shape is not None:
            record["camera"] = {"height": cloud.image_shape[0], "width": cloud.image_shape[1], "fx": float(K[0, 0])}
        cloud.sensor = record or None
        return cloud

    def _cloud_frame(self, name: str, index: int, log_ns: int, msg, tree: TransformTree,
                     topics: list[str]) -> BagFrame:
        stamp, frame = rm.stamp_ns(msg.header), msg.header.frame_id
        out = BagFrame(name, index, stamp, log_ns, frame, tree=tree)
        try:
            pts, cols, keep, shape = rm.cloud_points(msg)
            cloud = PointCloud(pts, cols, None if shape is None else keep, shape)
            if len(cloud) == 0:
                raise InputError("the PointCloud2 has no finite points")
            out.cloud = self._into_optical(cloud, frame, stamp, tree, topics)
        except InputError as e:
            out.error = str(e)
        return out

    def _image_frame(self, name: str, index: int, log_ns: int, msg, info, colours: list, tree,
                     topics: list[str]) -> BagFrame:
        stamp, frame = rm.stamp_ns(msg.header), msg.header.frame_id
        out = BagFrame(name, index, stamp, log_ns, frame, tree=tree)
        try:
            if info is None:
                raise InputError(f"depth image of frame {frame!r} has no CameraInfo before it")
            z, valid = rm.depth_image_m(msg)
            K = rm.camera_matrix(info, z.shape)
            rgb = None
            near = [c for c in colours if abs(rm.stamp_ns(c.header) - stamp) <= COLOUR_SLACK_NS]
            if near:
                c = min(near, key=lambda c: abs(rm.stamp_ns(c.header) - stamp))
                rgb = rm.colour_image(c)
                if rgb.shape[:2] != z.shape:
                    raise InputError(f"colour image {rgb.shape[1]}×{rgb.shape[0]} does not match the "
                                     f"{z.shape[1]}×{z.shape[0]} depth image")
            if not valid.any():
                raise InputError("the depth image has no pixel with a return")
            out.cloud = self._into_optical(depth_m_to_cloud(z, valid, K, rgb), frame, stamp, tree, topics, K)
        except InputError as e:
            out.error = str(e)
        return out


def _messages(reader: AnyReader, conns: list, start: int | None = None, stop: int | None = None):
    """reader.messages(conns, start, stop), streamed without copies from MCAP storage (rosbag_mcap)."""
    fast = rosbag_mcap.messages(reader, conns, start, stop)
    return fast if fast is not None else reader.messages(connections=conns, start=start, stop=stop)


def _ready(msg, info, colours: list, src: DepthSource) -> bool:
    """Whether a depth image has all it waits for: its CameraInfo and, when the bag records
    a colour image, one at or after its stamp."""
    if info is None:
        return False
    if src.colour_topic is None:
        return True
    return any(rm.stamp_ns(c.header) >= rm.stamp_ns(msg.header) for c in colours)


def _decoded(reader: AnyReader, topic: str, raw: bytes):
    con = next(c for c in reader.connections if c.topic == topic)
    try:
        return reader.deserialize(raw, con.msgtype)
    except AnyReaderError:
        return None


def _first(reader: AnyReader, con):
    for c, _t, raw in reader.messages(connections=[con]):
        try:
            return reader.deserialize(raw, c.msgtype)
        except AnyReaderError:
            return None
    return None


def _sources(reader: AnyReader) -> list[DepthSource]:
    clouds, depths, colours, infos = [], [], [], []
    for con in sorted(reader.connections, key=lambda c: c.topic):
        if con.msgtype == CLOUD:
            clouds.append(DepthSource(con.topic, "cloud"))
        elif con.msgtype in (IMAGE, INFO):
            m = _first(reader, con)
            if m is None:
                continue
            if con.msgtype == INFO:
                infos.append((con.topic, m.header.frame_id, (int(m.height), int(m.width))))
            elif m.encoding in DEPTH_ENCODINGS:
                depths.append((DepthSource(con.topic, "depth", m.header.frame_id, m.encoding),
                               (int(m.height), int(m.width))))
            else:
                colours.append((con.topic, m.header.frame_id, (int(m.height), int(m.width))))
    out = list(clouds)
    for src, shape in depths:
        ns = src.topic.rsplit("/", 1)[0]
        # The CameraInfo of the depth image's frame, the one beside it first; the colour
        # image registered to it (same frame, same size).
        cands = sorted((t for t, f, _s in infos if f == src.frame), key=lambda t: t.rsplit("/", 1)[0] != ns)
        src.info_topic = cands[0] if cands else None
        regs = [t for t, f, s in colours if f == src.frame and s == shape]
        src.colour_topic = regs[0] if len(regs) == 1 else None
        out.append(src)
    return out


def _read_tree(reader: AnyReader) -> TransformTree:
    tree = TransformTree()
    conns = [c for c in reader.connections if c.msgtype == TF]
    if not conns:
        return tree
    for con, _t, raw in reader.messages(connections=conns):
        try:
            msg = reader.deserialize(raw, con.msgtype)
            for parent, child, stamp, T in rm.transform_matrices(msg):
                tree.add(parent, child, T, stamp, static=con.topic.endswith("tf_static"))
        except (AnyReaderError, InputError, TransformError):
            continue  # one bad transform message: the others still make the tree
    return tree


def _sensor_record(reader: AnyReader) -> dict | None:
    """The sensor record a doorkit-exported bag carries on SENSOR_TOPIC, or None."""
    conns = [c for c in reader.connections if c.topic == SENSOR_TOPIC and c.msgtype == "std_msgs/msg/String"]
    msg = _first(reader, conns[0]) if conns else None
    try:
        rec = json.loads(msg.data) if msg is not None else None
    except ValueError:
        return None
    return rec if isinstance(rec, dict) else None


def _line(e: BaseException) -> str:
    return (str(e).splitlines() or [""])[0][:160]
