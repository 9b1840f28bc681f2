"""Bags cut short (toolkit.io.rosbag_recover through BagReader): a rosbag2 MCAP written in the
test with rosbags' writer, cut inside a message of a chunk, at a message's end, inside the
second chunk, inside a message index, inside the summary and inside the footer. The complete
messages (those whose bytes, found in the whole file, end before the cut) are read back
identical to the whole bag's frames, and one last line says the bag is truncated after N
complete messages; a zstd-compressed bag loses the chunk it is cut inside (the complete
messages are those the mcap package's stream reader reads before the cut); a file cut inside
its header, and a cut sqlite3 bag, are one line and a non-zero exit from the CLI."""
from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer

from toolkit.cli.main import main
from toolkit.errors import InputError
from toolkit.io import ros_messages as rm
from toolkit.io.rosbag_read import BagReader

S = 1_000_000_000
CLOUD, TF, STRING = "sensor_msgs/msg/PointCloud2", "tf2_msgs/msg/TFMessage", "std_msgs/msg/String"
OPTICAL = "camera_depth_optical_frame"
CLOUDS = 30  # of 4000 points, 64 kB each: two chunks of rosbags' 1 MiB


def write(path: Path, storage: str = "mcap", compression: bool = False) -> tuple[Path, list[bytes]]:
    """(bag, the CDR bytes of its messages in the order written): a /tf_static, then CLOUDS
    clouds at 1 s, 2 s, ... each followed by a /chatter String."""
    rng = np.random.default_rng(7)
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    w = Writer(path, version=9, storage_plugin=plugin)
    if compression:
        w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    payloads = []
    with w:
        cloud = w.add_connection("/camera/depth/points", CLOUD, typestore=rm.STORE)
        tf = w.add_connection("/tf_static", TF, typestore=rm.STORE)
        chat = w.add_connection("/chatter", STRING, typestore=rm.STORE)
        items = [(tf, 0, rm.TYPES[TF](transforms=[rm.make_transform("camera_link", OPTICAL, np.eye(4))]), TF)]
        for k in range(1, CLOUDS + 1):
            pts = rng.uniform(0.5, 4.0, (4000, 3))
            pts[rng.random(4000) < 0.2] = np.nan
            msg = rm.pack_cloud(pts, rng.integers(0, 256, (4000, 3), dtype=np.uint8), organised=(100, 40),
                                frame=OPTICAL, stamp=k * S)
            items += [(cloud, k * S, msg, CLOUD), (chat, k * S, rm.TYPES[STRING](data=f"message {k:04d}"), STRING)]
        for con, t, msg, kind in items:
            raw = bytes(rm.STORE.serialize_cdr(msg, kind))
            w.write(con, t, raw)
            payloads.append(raw)
    return path, payloads


def plain(frames, bag: Path) -> list[tuple]:
    """The frames as plain values, their names without the bag's path."""
    return [(f.name.replace(str(bag), "BAG"), f.index, f.stamp_ns, f.log_ns, f.source_frame, f.error,
             None if f.cloud is None else (f.cloud.frame, f.cloud.image_shape, f.cloud.points.tobytes(),
                                           f.cloud.colors.tobytes(), f.cloud.pixels.tobytes()))
            for f in frames]


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    path, payloads = write(tmp_path_factory.mktemp("whole") / "b")
    (mcap,) = path.glob("*.mcap")
    whole = plain(BagReader(mcap).frames(), mcap)
    assert len(whole) == CLOUDS and all(f[5] is None for f in whole)
    return mcap, payloads, whole


def _cut(src: Path, at: int, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes()[:at])
    return dst


def _offsets(mcap: Path, payloads: list[bytes]) -> dict[str, int]:
    """Byte offsets to cut the file at, from its own bytes and its summary (mcap's reader)."""
    data = mcap.read_bytes()
    at = [data.index(p) for p in payloads]
    assert all(data.count(p) == 1 for p in payloads)  # each message found at one place
    with open(mcap, "rb") as f:
        summary = make_reader(f).get_summary()
    first = min(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    second = max(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert second.chunk_start_offset > first.chunk_start_offset  # two chunks
    summary_start = int.from_bytes(data[-8 - 20:-8 - 12], "little")  # the footer's summary start
    return {
        "inside the 5th cloud": at[9] + 1000,  # payloads: tf, then cloud 1, string 1, cloud 2, ...
        "at the end of the 5th cloud": at[9] + len(payloads[9]),
        "inside the second chunk": at[2 * CLOUDS - 5] + 10,
        "inside a message index": first.chunk_start_offset + first.chunk_length + 5,
        "inside the summary": summary_start + 40,
        "inside the footer": len(data) - 10,
    }


@pytest.mark.parametrize("where", ["inside the 5th cloud", "at the end of the 5th cloud", "inside the second chunk",
                                   "inside a message index", "inside the summary", "inside the footer"])
def test_the_complete_messages_of_a_cut_mcap_are_read_and_one_line_says_so(tmp_path, bag, where):
    mcap, payloads, whole = bag
    at = _offsets(mcap, payloads)[where]
    data = mcap.read_bytes()
    complete = [k for k, p in enumerate(payloads) if data.index(p) + len(p) <= at]
    assert complete == list(range(len(complete)))  # written in order: the complete ones come first
    clouds = sum(1 for k in complete if k % 2 == 1)  # payloads 1, 3, 5, ... are the clouds
    cut = _cut(mcap, at, tmp_path / "cut.mcap")
    got = plain(BagReader(cut).frames(), cut)
    assert got[:-1] == whole[:clouds]  # bit for bit: names, stamps, frames, points, colours, pixels
    line = got[-1][5]
    assert got[-1][6] is None and "\n" not in line
    assert line.startswith(f"{cut}: truncated after {len(complete)} complete messages (cut.mcap ends inside ")
    every = where in ("inside the summary", "inside the footer")
    assert (len(complete) == len(payloads)) == every
    assert line.endswith("every message was read" if every else "the messages before the cut were read")


def test_a_compressed_bag_loses_the_chunk_it_is_cut_inside(tmp_path):
    path, payloads = write(tmp_path / "z", compression=True)
    (mcap,) = path.glob("*.mcap")
    whole = plain(BagReader(mcap).frames(), mcap)
    with open(mcap, "rb") as f:
        second = max(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert second.compression == "zstd"
    cut = _cut(mcap, second.chunk_start_offset + second.chunk_length // 2, tmp_path / "cut.mcap")
    # The complete messages: those the mcap package's stream reader gives before the cut.
    read = []
    with open(cut, "rb") as f, pytest.raises(EndOfFile):
        for rec in StreamReader(f).records:
            if isinstance(rec, Message):
                read.append(bytes(rec.data))
    assert 0 < len(read) < len(payloads) and read == payloads[:len(read)]
    clouds = sum(1 for k in range(len(read)) if k % 2 == 1)
    got = plain(BagReader(cut).frames(), cut)
    assert got[:-1] == whole[:clouds]
    assert got[-1][5].startswith(f"{cut}: truncated after {len(read)} complete messages (cut.mcap ends inside a "
                                 f"chunk record at byte {second.chunk_start_offset} ")


def test_a_file_cut_inside_its_header_is_one_line(tmp_path, bag):
    mcap, _, _ = bag
    for at in (0, 5, 12, 30):
        cut = _cut(mcap, at, tmp_path / f"cut{at}.mcap")
        with pytest.raises(InputError) as e:
            list(BagReader(cut).frames())
        assert "\n" not in str(e.value) and str(e.value).startswith(f"{cut}: not a readable ROS bag (")
        assert ("seems to be empty" if at == 0 else f"ends inside its MCAP header, at byte {at}") in str(e.value)


def test_the_cli_reads_a_cut_bag_and_exits_1(tmp_path, bag, capsys):
    mcap, payloads, _ = bag
    cut = _cut(mcap, _offsets(mcap, payloads)["inside the 5th cloud"], tmp_path / "cut.mcap")
    head = _cut(mcap, 12, tmp_path / "head.mcap")  # cut before its profile: still taken for a bag
    code = main(["recognize", str(head), str(cut), "--every", "3", "--json"])
    recs = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert code == 1 and len(recs) == 1 + 2 + 1
    assert recs[0]["status"] == "error" and recs[0]["error"] == (
        f"{head}: not a readable ROS bag (AnyReaderError: The file ends inside its MCAP header, at byte 12: "
        f"it holds no record.)")
    # Clouds 0 and 3 of the four complete ones, then the line.
    assert [r["scan"] for r in recs[1:3]] == [f"{cut}@/camera/depth/points#{k}" for k in (0, 3)]
    assert all(r["error"] is None or "truncated" not in r["error"] for r in recs[1:3])
    assert recs[-1]["status"] == "error" and recs[-1]["error"].startswith(f"{cut}: truncated after 9 complete messages")


def test_a_cut_sqlite3_bag_is_one_line(tmp_path):
    path, _ = write(tmp_path / "s", storage="sqlite3")
    (db,) = path.glob("*.db3")
    size = db.stat().st_size
    cut = tmp_path / "cut"
    shutil.copytree(path, cut)
    _cut(db, size // 2, cut / db.name)
    for target in (cut, cut / db.name):
        with pytest.raises(InputError) as e:
            list(BagReader(target).frames())
        assert str(e.value) == (f"{target}: truncated sqlite3 storage ({db.name} has {size // 2} of the {size} bytes "
                                f"its header gives); SQLite reads no message of a database cut short")


def test_a_rosbag2_folder_whose_mcap_is_cut(tmp_path, bag):
    mcap, payloads, whole = bag
    folder = tmp_path / "folder"
    shutil.copytree(mcap.parent, folder)
    data = mcap.read_bytes()
    _cut(mcap, data.index(payloads[21]) + 100, folder / mcap.name)  # inside cloud 11: 21 complete messages
    got = plain(BagReader(folder).frames(), folder)
    assert got[:-1] == whole[:10]  # clouds 1 to 10, bit for bit (names without the bag's path)
    assert got[-1][5].startswith(f"{folder}: truncated after 21 complete messages ({mcap.name} ends inside a chunk "
                                 f"record at byte ")
