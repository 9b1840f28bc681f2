"""Reading rate and memory of ROS bag input: N organised 640 x 480 PointCloud2 messages.

Run: .venv/bin/python -m evaluation.benchmarks.bench_rosbag [--n 1000] [--storage mcap|sqlite3]
        [--baseline REPO_DIR]

Writes a rosbag2 of N messages (x y z FLOAT32 and packed rgb, 16 bytes a point, 4.9 MB a
message, about one pixel in ten without a return) into a temporary folder under the system's
temporary directory (removed at the end, also on error), then reads it: rosbags' raw message
loop alone (the baseline: storage and I/O), toolkit.io.rosbag_mcap's message loop over the
same bag (MCAP storage: the messages BagReader reads, without copies), and
toolkit.io.rosbag_read.BagReader.frames() (deserialised, decoded into PointClouds in the
optical frame). Prints messages per second of each, their ratio, and the peak resident memory
growth while reading, which stays at a few messages' worth when the bag is streamed (a bag
loaded whole would need N x 4.9 MB). The target is >= 100 messages/s for BagReader.
Last, the decoding alone (ros_messages.cloud_points of one message in memory) as a median of
CPU time and as a multiple of copying the message's data once in the same process (both timed
in turn), a ratio that holds on a busy machine better than the rates do.

--baseline REPO_DIR: a checkout of the repository at another commit (`git archive` of it);
its BagReader (imported as bench_speed's baseline package) then reads the same bag beside the
current one, message by message in turn (which of the two reads a message first alternates,
so that neither finds the other's bytes in the cache more often), and the median CPU time a
message of each, their ratio and the identity of every frame (name, stamps, frame, and the
points, colours and pixel indices bit for bit) are printed.
"""
from __future__ import annotations

import argparse
import importlib
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer

from toolkit.io import ros_messages as rm
from toolkit.io import rosbag_mcap
from evaluation.benchmarks.bench_speed import BASELINE_PACKAGE, load_baseline
from toolkit.io.rosbag_read import BagReader

H, W = 480, 640


def scene_cloud(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(H·W, 3) points of a slanted wall 2 m away with NaN holes, (H·W, 3) colours."""
    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:H, 0:W]
    z = 2.0 + 0.001 * u + rng.normal(0, 0.002, (H, W))
    pts = np.stack([(u - W / 2) / 525.0 * z, (v - H / 2) / 525.0 * z, z], axis=2).reshape(-1, 3)
    pts[rng.random(H * W) < 0.1] = np.nan
    return pts, rng.integers(0, 256, (H * W, 3), dtype=np.uint8)


def write(path: Path, n: int, storage: str) -> None:
    pts, cols = scene_cloud(0)
    msg = rm.pack_cloud(pts, cols, organised=(H, W), frame="camera_depth_optical_frame")
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    with Writer(path, version=9, storage_plugin=plugin) as w:
        con = w.add_connection("/camera/depth/points", "sensor_msgs/msg/PointCloud2", typestore=rm.STORE)
        raw = rm.STORE.serialize_cdr(msg, "sensor_msgs/msg/PointCloud2")
        for k in range(n):
            w.write(con, k * 33_000_000, raw)


def maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=1000, help="messages in the bag (default 1000)")
    parser.add_argument("--storage", choices=["mcap", "sqlite3"], default="mcap")
    parser.add_argument("--baseline", default=None, help="a checkout of the repository to compare with")
    args = parser.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory(prefix="bench-rosbag-") as tmp:
        bag = Path(tmp) / "bag"
        t = time.perf_counter()
        write(bag, args.n, args.storage)
        size = sum(f.stat().st_size for f in bag.iterdir()) / 1e9
        print(f"wrote {args.n} messages ({size:.2f} GB, {args.storage}) into {tmp} in {time.perf_counter() - t:.1f} s")
        raw_rate, raw_cpu = loop_rate(bag, rosbags=True)
        fast = loop_rate(bag, rosbags=False) if args.storage == "mcap" else None
        before = maxrss_mb()
        t, c = time.perf_counter(), time.process_time()
        n = points = 0
        for fr in BagReader(bag).frames():
            n += 1
            points += len(fr.cloud)
        rate, cpu = n / (time.perf_counter() - t), (time.process_time() - c) / max(n, 1)
        growth = maxrss_mb() - before
        paired = paired_frames(bag, args.baseline, tmp) if args.baseline else None
    print(f"temporary folder {tmp} removed: {not Path(tmp).exists()}")
    # CPU seconds per message are printed beside the rates: on a shared machine the wall-clock
    # rate measures the other jobs, the CPU time the reader (its inverse is the rate one free
    # core would reach, I/O aside).
    print(f"raw message loop (rosbags):        {raw_rate:8.1f} messages/s, {1e3 * raw_cpu:.1f} ms CPU a message")
    if fast is not None:
        print(f"raw message loop (rosbag_mcap):    {fast[0]:8.1f} messages/s, {1e3 * fast[1]:.2f} ms CPU a message")
    print(f"BagReader.frames (decoded clouds): {rate:8.1f} messages/s ({points / max(n, 1):.0f} points each), "
          f"{rate / raw_rate:.2f} of rosbags' raw loop; "
          f"{1e3 * cpu:.1f} ms CPU a message = {1 / cpu:.0f} messages/s on one free core; target >= 100")
    print(f"peak resident memory growth while reading: {growth:.0f} MB (one message is {H * W * 16 / 1e6:.1f} MB)")
    if paired is not None:
        base, cur, same = paired
        print(f"BagReader.frames, message by message in turn with the baseline {args.baseline}: median "
              f"{base:.2f} ms CPU a message (baseline), {cur:.2f} ms (current), ratio current / baseline "
              f"{cur / base:.3f}; {same[0]}/{same[1]} frames identical")
    pts, cols = scene_cloud(0)
    msg = rm.pack_cloud(pts, cols, organised=(H, W), frame="camera_depth_optical_frame")

    t_decode, t_copy = cpu_ms_in_turn([lambda: rm.cloud_points(msg), lambda: np.array(msg.data, copy=True)], 15)
    print(f"decoding one message in memory: {t_decode:.1f} ms CPU median, {t_decode / t_copy:.1f} x a copy of its "
          f"data ({t_copy:.2f} ms)")


def paired_frames(bag: Path, repo: str, tmp: str) -> tuple[float, float, tuple[int, int]]:
    """(median CPU ms a message of the baseline's BagReader.frames, of the current one's,
    (frames identical, frames)) over the bag, the two readers' next frames taken in turn."""
    load_baseline(repo, tmp)
    baseline = importlib.import_module(f"{BASELINE_PACKAGE}.io.rosbag_read").BagReader
    readers = {"baseline": baseline(bag).frames(), "current": BagReader(bag).frames()}
    times: dict[str, list[float]] = {k: [] for k in readers}
    same = total = 0
    while True:
        got = {}
        for name in (list(readers) if total % 2 == 0 else list(readers)[::-1]):
            c = time.process_time()
            got[name] = next(readers[name], None)
            times[name].append(time.process_time() - c)
        if got["baseline"] is None or got["current"] is None:
            if got["baseline"] is not got["current"]:
                total += 1  # one reader ended before the other
            break
        total += 1
        same += identical_frames(got["baseline"], got["current"])
    return float(np.median(times["baseline"]) * 1e3), float(np.median(times["current"]) * 1e3), (same, total)


def identical_frames(a, b) -> bool:
    """Whether two BagFrames agree: name, stamps, frames, error, and the clouds bit for bit."""
    if (a.name, a.stamp_ns, a.log_ns, a.source_frame, a.error) != (b.name, b.stamp_ns, b.log_ns, b.source_frame,
                                                                   b.error):
        return False
    if a.cloud is None or b.cloud is None:
        return a.cloud is None and b.cloud is None
    if (a.cloud.frame, a.cloud.image_shape) != (b.cloud.frame, b.cloud.image_shape):
        return False
    arrays = [(getattr(a.cloud, k), getattr(b.cloud, k)) for k in ("points", "colors", "pixels")]
    return all((x is None and y is None) or (x is not None and y is not None and x.dtype == y.dtype
                                                and x.shape == y.shape and x.tobytes() == y.tobytes())
               for x, y in arrays)


def loop_rate(bag: Path, rosbags: bool) -> tuple[float, float]:
    """(messages/s, CPU s a message) of a loop over every message of the bag, by rosbags'
    reader or by rosbag_mcap's."""
    t, c = time.perf_counter(), time.process_time()
    with AnyReader([bag], default_typestore=rm.STORE) as r:
        conns = list(r.connections)
        stream = r.messages(conns) if rosbags else rosbag_mcap.messages(r, conns)
        n = sum(1 for _ in stream)
    return n / (time.perf_counter() - t), (time.process_time() - c) / max(n, 1)


def cpu_ms_in_turn(fns: list, repeats: int) -> list[float]:
    """Median CPU milliseconds of each of fns, called in turn repeats times (after one warm-up
    call each), so that the load of a shared machine weighs on all of them alike."""
    times: list[list[float]] = [[] for _ in fns]
    for f in fns:
        f()
    for _ in range(repeats):
        for f, ts in zip(fns, times):
            start = time.process_time()
            f()
            ts.append(time.process_time() - start)
    return [float(np.median(ts) * 1e3) for ts in times]


if __name__ == "__main__":
    main()
