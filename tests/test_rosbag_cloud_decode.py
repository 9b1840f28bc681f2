"""The vectorised PointCloud2 decode (toolkit.io.ros_messages.cloud_points / cloud_arrays)
against a plain per-point, per-field reading of the same bytes with struct, on layouts the
fast path does not see in the usual driver output: big endian, padding inside points and
after rows, FLOAT64 and mixed coordinate types, x y z apart, separate r g b bytes, and
unorganised clouds with NaN (and inf) in one coordinate only; and decoded a few points at a
time (many blocks)."""
from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from toolkit.io import ros_messages as rm

# PointField datatype codes of sensor_msgs/PointField and their struct letters.
CODES = {"u1": (2, "B"), "f4": (7, "f"), "f8": (8, "d"), "u4": (6, "I")}


def _message(fields, step, h, w, values, big_endian=False, row_pad=0):
    """A PointCloud2 written byte by byte with struct. fields: (name, type, offset);
    values: {name: (h·w,) numbers}."""
    e = ">" if big_endian else "<"
    row = w * step + row_pad
    data = bytearray(h * row)
    for i in range(h * w):
        base = (i // w) * row + (i % w) * step
        for name, typ, off in fields:
            struct.pack_into(e + CODES[typ][1], data, base + off, values[name][i])
    pf = rm.TYPES["sensor_msgs/msg/PointField"]
    return rm.TYPES["sensor_msgs/msg/PointCloud2"](
        header=rm.make_header("f", 0), height=h, width=w,
        fields=[pf(name=n, offset=o, datatype=CODES[t][0], count=1) for n, t, o in fields],
        is_bigendian=big_endian, point_step=step, row_step=row, data=np.frombuffer(bytes(data), np.uint8),
        is_dense=False)


def _reference(msg):
    """(points (M, 3), colours (M, 3) or None, index (M,)) read one point and field at a time."""
    e = ">" if msg.is_bigendian else "<"
    types = {f.name: (f.datatype, f.offset) for f in msg.fields}
    letter = {code: s for code, s in CODES.values()}
    pts, cols, index = [], [], []
    for i in range(msg.height * msg.width):
        base = (i // msg.width) * msg.row_step + (i % msg.width) * msg.point_step

        def read(name):
            code, off = types[name]
            return struct.unpack_from(e + letter[code], bytes(msg.data), base + off)[0]
        p = [read(c) for c in "xyz"]
        if not all(math.isfinite(v) for v in p):
            continue
        index.append(i)
        pts.append(p)
        if "rgb" in types:
            v = struct.unpack_from(e + "I", bytes(msg.data), base + types["rgb"][1])[0]
            cols.append([(v >> 16) & 255, (v >> 8) & 255, v & 255])
        elif "r" in types:
            cols.append([read(c) for c in "rgb"])
    return np.array(pts, np.float64).reshape(-1, 3), (np.array(cols, np.uint8) if cols else None), np.array(index)


def _values(n, seed, nan_every=5, partial=True):
    rng = np.random.default_rng(seed)
    v = {c: rng.uniform(-3, 3, n).astype(np.float32).astype(np.float64) for c in "xyz"}
    for c in "xyz":
        if nan_every:
            v[c][::nan_every] = np.nan  # no return: all three NaN
    if partial:  # a NaN or inf in one coordinate alone (not what drivers write; still not a point)
        v["x"][1], v["y"][2], v["z"][3], v["y"][6] = np.nan, np.inf, -np.inf, np.nan
    packed = rng.integers(0, 1 << 24, n)
    v["rgb"] = packed.astype(np.uint32)
    for k, c in zip((16, 8, 0), "rgb"):
        v[c] = (packed >> k) & 255
    return v


LAYOUTS = {
    # name: (fields (name, type, offset), point_step, organised)
    "x y z rgb, 16 bytes": ([("x", "f4", 0), ("y", "f4", 4), ("z", "f4", 8), ("rgb", "u4", 12)], 16, True),
    "PCL PointXYZRGB, 32 bytes": ([("x", "f4", 0), ("y", "f4", 4), ("z", "f4", 8), ("rgb", "u4", 16)], 32, True),
    "float64 x y z, padded": ([("x", "f8", 0), ("y", "f8", 8), ("z", "f8", 16), ("rgb", "u4", 28)], 40, True),
    "mixed types apart": ([("rgb", "u4", 0), ("z", "f8", 4), ("x", "f4", 13), ("y", "f8", 17)], 27, False),
    "unaligned, r g b bytes": ([("y", "f4", 1), ("z", "f4", 5), ("b", "u1", 9), ("x", "f4", 10), ("r", "u1", 14),
                                ("g", "u1", 15)], 19, False),
    "x y z only": ([("x", "f4", 4), ("y", "f4", 8), ("z", "f4", 12)], 20, False),
}


@pytest.mark.parametrize("big_endian", [False, True])
@pytest.mark.parametrize("row_pad", [0, 5])
@pytest.mark.parametrize("layout", list(LAYOUTS))
@pytest.mark.parametrize("block", [None, 3])
def test_fast_decode_agrees_with_a_per_field_reading(layout, row_pad, big_endian, block, monkeypatch):
    if block:  # many blocks: the 35 points 3 at a time
        monkeypatch.setattr(rm, "BLOCK", block)
    fields, step, organised = LAYOUTS[layout]
    h, w = (5, 7) if organised else (1, 35)
    values = _values(h * w, seed=len(layout) + row_pad)
    for c in "xyz":
        values[c][20:27] = np.nan
    msg = _message(fields, step, h, w, values, big_endian, row_pad if organised else 0)
    ref_pts, ref_cols, ref_index = _reference(msg)
    pts, cols, keep, shape = rm.cloud_points(msg)
    assert shape == ((h, w) if organised else None)
    np.testing.assert_array_equal(keep, ref_index)
    np.testing.assert_array_equal(pts, ref_pts)  # exact: the same bytes read either way
    assert pts.flags.c_contiguous and pts.flags.writeable and pts.dtype == np.float64
    if ref_cols is None:
        assert cols is None
    else:
        np.testing.assert_array_equal(cols, ref_cols)
        assert cols.flags.c_contiguous
    # cloud_arrays: every point, NaN where the reading has none.
    all_pts, all_cols, _ = rm.cloud_arrays(msg)
    np.testing.assert_array_equal(all_pts[ref_index], ref_pts)
    assert not np.isfinite(np.delete(all_pts, ref_index, axis=0)).all(axis=1).any()
    if ref_cols is not None:
        np.testing.assert_array_equal(all_cols[ref_index], ref_cols)


def test_dense_cloud_and_empty_cloud():
    fields, step, _ = LAYOUTS["x y z rgb, 16 bytes"]
    values = _values(12, seed=3, nan_every=0, partial=False)
    msg = _message(fields, step, 3, 4, values)
    pts, cols, keep, _ = rm.cloud_points(msg)
    np.testing.assert_array_equal(keep, np.arange(12))
    np.testing.assert_array_equal(pts, _reference(msg)[0])
    empty = _message(fields, step, 0, 0, values)
    pts, cols, keep, shape = rm.cloud_points(empty)
    assert pts.shape == (0, 3) and len(keep) == 0 and shape is None


def test_integer_coordinates_side_by_side_are_read_as_integers():
    # INT16 x y z (datatype 3) packed together: their values, not their bytes taken for floats.
    rng = np.random.default_rng(5)
    values = rng.integers(-30000, 30000, (12, 3))
    data = b"".join(struct.pack("<hhh", *v) for v in values)
    pf = rm.TYPES["sensor_msgs/msg/PointField"]
    msg = rm.TYPES["sensor_msgs/msg/PointCloud2"](
        header=rm.make_header("f", 0), height=3, width=4,
        fields=[pf(name=c, offset=2 * i, datatype=3, count=1) for i, c in enumerate("xyz")], is_bigendian=False,
        point_step=6, row_step=24, data=np.frombuffer(data, np.uint8), is_dense=True)
    pts, cols, keep, shape = rm.cloud_points(msg)
    np.testing.assert_array_equal(pts, values.astype(np.float64))
    assert cols is None and shape == (3, 4)
    np.testing.assert_array_equal(keep, np.arange(12))


def test_huge_finite_coordinates_are_points():
    # float32 x near its largest value: their float32 sum overflows, the points are still finite.
    fields, step, _ = LAYOUTS["x y z rgb, 16 bytes"]
    values = _values(8, seed=9, nan_every=0, partial=False)
    values["x"][:4] = 3.0e38
    values["y"][4] = -3.0e38
    values["z"][6] = np.nan
    msg = _message(fields, step, 2, 4, values)
    pts, cols, keep, _ = rm.cloud_points(msg)
    ref_pts, ref_cols, ref_index = _reference(msg)
    np.testing.assert_array_equal(keep, [0, 1, 2, 3, 4, 5, 7])
    np.testing.assert_array_equal(keep, ref_index)
    np.testing.assert_array_equal(pts, ref_pts)
    np.testing.assert_array_equal(cols, ref_cols)
