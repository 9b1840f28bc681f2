"""The zero-copy MCAP message source (toolkit.io.rosbag_mcap) against rosbags' own reader over
the same bags: the same messages (bytes, connection, log time) in the same order, with time
windows, chunks out of time order and equal times, compressed chunks, storage files of a
folder and alone; the same BagReader frames; damage met at the same message; and the bags
it leaves to rosbags (sqlite3, per-message compression)."""
from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

from toolkit.errors import InputError
from toolkit.io import ros_messages as rm
from toolkit.io import rosbag_mcap
from toolkit.io.rosbag_read import BagReader

S = 1_000_000_000
CLOUD, TF, STRING = "sensor_msgs/msg/PointCloud2", "tf2_msgs/msg/TFMessage", "std_msgs/msg/String"
OPTICAL = "camera_depth_optical_frame"


def _cloud(k: int, n: int, rng) -> object:
    pts = rng.uniform(0.5, 4.0, (n, 3))
    pts[rng.random(n) < 0.2] = np.nan
    pts[3, 0] = np.nan  # a NaN in x alone: not a point either
    cols = rng.integers(0, 256, (n, 3), dtype=np.uint8)
    return rm.pack_cloud(pts, cols, organised=(n // 40, 40), frame=OPTICAL, stamp=k * S)


def write(path: Path, times: list[int], n: int = 4000, storage: str = "mcap", compression: str | None = None) -> Path:
    """A bag of clouds at `times` (ns, in that order), a /tf_static and a /chatter String
    between them; clouds of n points (64 kB for 4000: several to a chunk of rosbags' 1 MiB)."""
    rng = np.random.default_rng(len(times) + n)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    w = Writer(path, version=9, storage_plugin=plugin)
    if compression:
        w.set_compression(CompressionMode[compression.upper()], CompressionFormat.ZSTD)
    with w:
        cloud = w.add_connection("/camera/depth/points", CLOUD, typestore=rm.STORE)
        tf = w.add_connection("/tf_static", TF, typestore=rm.STORE)
        chat = w.add_connection("/chatter", STRING, typestore=rm.STORE)
        w.write(tf, 0, rm.STORE.serialize_cdr(rm.TYPES[TF](transforms=[
            rm.make_transform("camera_link", OPTICAL, np.eye(4))]), TF))
        for i, t in enumerate(times):
            w.write(cloud, t, rm.STORE.serialize_cdr(_cloud(i, n, rng), CLOUD))
            w.write(chat, t, rm.STORE.serialize_cdr(rm.TYPES[STRING](data=f"m{i}"), STRING))
    return path


def both(bag: Path, topics: set[str] | None = None, start=None, stop=None) -> tuple[list, list]:
    """(rosbags' messages, this source's) of the bag, as (topic, log time, bytes)."""
    with AnyReader([bag], default_typestore=rm.STORE) as r:
        conns = [c for c in r.connections if topics is None or c.topic in topics]
        fast = rosbag_mcap.messages(r, conns, start, stop)
        assert fast is not None
        got = [(c.topic, t, bytes(raw)) for c, t, raw in fast]
        want = [(c.topic, t, bytes(raw)) for c, t, raw in r.messages(conns, start=start, stop=stop)]
    return want, got


def frames(bag: Path, **kw) -> list[tuple]:
    """The BagReader frames of a bag as plain values: name, index, stamps, frame, error, points,
    pixels, colours."""
    out = []
    for f in BagReader(bag, **kw).frames():
        c = f.cloud
        out.append((f.name, f.index, f.stamp_ns, f.log_ns, f.source_frame, f.error,
                    None if c is None else (c.frame, c.points, c.pixels, c.colors, c.image_shape)))
    return out


def assert_same_frames(a: list, b: list) -> None:
    assert len(a) == len(b)
    for fa, fb in zip(a, b):
        assert fa[:6] == fb[:6]
        if fa[6] is None or fb[6] is None:
            assert fa[6] is fb[6]
            continue
        assert fa[6][0] == fb[6][0] and fa[6][4] == fb[6][4]
        for x, y in zip(fa[6][1:4], fb[6][1:4]):
            np.testing.assert_array_equal(x, y)  # exact: the same bytes decoded either way


@pytest.fixture
def rosbags_only(monkeypatch):
    """BagReader with rosbags' reader alone (the source declines every bag)."""
    def run(bag: Path, **kw):
        with monkeypatch.context() as m:
            m.setattr(rosbag_mcap, "messages", lambda *a, **k: None)
            return frames(bag, **kw)
    return run


@pytest.mark.parametrize("compression", [None, "storage", "file"])
def test_same_messages_as_rosbags(tmp_path, compression):
    bag = write(tmp_path / "b", [k * S for k in range(1, 40)], compression=compression)
    want, got = both(bag)
    assert len(want) == 1 + 2 * 39 and got == want
    with AnyReader([bag]) as r, open(r.readers[0].storage.storages[0].path, "rb") as f:
        assert len(make_reader(f).get_summary().chunk_indexes) >= 2  # several chunks
    # Time windows, one topic, and the storage file alone.
    for start, stop in ((5 * S, None), (None, 7 * S), (5 * S + 1, 20 * S), (100 * S, None)):
        want, got = both(bag, {"/camera/depth/points"}, start, stop)
        assert got == want
    if compression != "file":
        (mcap,) = bag.glob("*.mcap")
        want, got = both(mcap)
        assert got == want and len(got) == 79


def test_chunks_out_of_time_order_and_equal_times(tmp_path, monkeypatch):
    # Messages logged late (a chunk whose times reach back into the one before) and several
    # messages of one time: merged by time, then by chunk, then in the chunk's order.
    times = [5 * S, 3 * S, 3 * S, 9 * S, 1 * S, 9 * S, 2 * S, 7 * S] * 4
    bag = write(tmp_path / "o", times, n=8000)
    want, got = both(bag)
    assert got == want and [t for _, t, _ in got] == sorted(t for _, t, _ in got)
    # Chunks read into a buffer as well as mapped: the same.
    monkeypatch.setattr(rosbag_mcap, "MAP_FROM", 1)
    assert both(bag)[1] == want
    monkeypatch.setattr(rosbag_mcap, "MAP_FROM", 1 << 40)
    assert both(bag)[1] == want


def test_same_frames_as_rosbags(tmp_path, rosbags_only):
    bag = write(tmp_path / "f", [k * S for k in range(1, 25)])
    want = rosbags_only(bag)
    got = frames(bag)
    assert len(got) == 24 and all(f[5] is None for f in got)
    assert_same_frames(got, want)
    assert_same_frames(frames(bag, every=3), rosbags_only(bag, every=3))
    assert_same_frames(frames(bag, at=4.5), rosbags_only(bag, at=4.5))


def _chunk_records_at(mcap: Path, k: int) -> int:
    """File offset of the records of the k-th chunk (uncompressed)."""
    with open(mcap, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    c = chunks[k]
    return c.chunk_start_offset + rosbag_mcap.RECORDS_AT + len(c.compression)


@pytest.mark.parametrize("damage", ["record length", "chunk past the end"])
def test_damaged_bag_ends_at_the_same_message(tmp_path, rosbags_only, damage):
    bag = write(tmp_path / "d", [k * S for k in range(1, 40)])
    (mcap,) = bag.glob("*.mcap")
    data = bytearray(mcap.read_bytes())
    if damage == "record length":  # the third chunk's first record claims more bytes than the chunk has
        at = _chunk_records_at(mcap, 2)
        struct.pack_into("<Q", data, at + 1, 1 << 40)
    else:  # the summary's last chunk index points past the end of the file
        with open(mcap, "rb") as f:
            summary = make_reader(f).get_summary()
        last = max(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
        raw = struct.pack("<QQQ", last.message_start_time, last.message_end_time, last.chunk_start_offset)
        at = bytes(data).rindex(raw)  # the chunk index record in the summary
        struct.pack_into("<Q", data, at + 16, len(data) + 4096)
    mcap.write_bytes(bytes(data))
    want, got = rosbags_only(bag), frames(bag)
    assert 0 < len(got) < 39 and got[-1][5] is not None and got[-1][5].startswith(f"{bag}: damaged bag after message")
    assert all(f[5] is None for f in got[:-1])
    assert got[-1][1] == want[-1][1] and got[-1][5].split(" (")[0] == want[-1][5].split(" (")[0]
    assert_same_frames(got[:-1], want[:-1])


@pytest.mark.parametrize("keep", [0.3, 0.9, 0.999])
def test_truncated_mcap_is_one_line_either_way(tmp_path, rosbags_only, keep):
    bag = write(tmp_path / "t", [k * S for k in range(1, 20)])
    (mcap,) = bag.glob("*.mcap")
    data = mcap.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:int(len(data) * keep)])
    results = []
    for read in (frames, rosbags_only):
        try:
            results.append(read(cut))
        except InputError as e:
            assert "\n" not in str(e) and str(cut) in str(e)
            results.append(str(e))
    if isinstance(results[0], str):
        assert results[0] == results[1]
    else:
        assert_same_frames(*results)


def test_bags_left_to_rosbags(tmp_path):
    for bag in (write(tmp_path / "sq", [S, 2 * S], storage="sqlite3"),
                write(tmp_path / "msg", [S, 2 * S], compression="message")):
        with AnyReader([bag], default_typestore=rm.STORE) as r:
            assert rosbag_mcap.messages(r, list(r.connections)) is None
        (fr, _) = BagReader(bag).frames()
        assert fr.error is None and len(fr.cloud) > 0
