"""ROS 2 sensor messages ↔ arrays: PointCloud2, depth and colour Image, CameraInfo, TF.

Decoders take any object with the message's fields (a rosbags message, an rclpy message);
encoders build messages of `TYPES`, the standard definitions of ROS 2 Jazzy as rosbags ships
them (Jazzy: the LTS release current in 2026). The sensor, geometry, TF, std and
visualisation messages used here have the same layout in Humble (rosbags' Humble and Jazzy
definitions differ by one Marker constant), so either release reads what doorkit writes.

- PointCloud2: any field order, offsets, padding, row padding (row_step) and byte order;
  x, y, z as FLOAT32 or FLOAT64; colour from a packed `rgb`/`rgba` field (FLOAT32 or UINT32,
  0x00RRGGBB as the PCL convention) or separate r, g, b UINT8 fields. height > 1 is an
  organised cloud (its pixels kept); NaN coordinates (is_dense false) are no-return points.
- Image depth: 16UC1/mono16 in millimetres (0 = no return), 32FC1 in metres (NaN or 0 =
  no return), little or big endian, rows padded by `step`.
- Image colour: rgb8, bgr8, rgba8, bgra8, mono8.
- CameraInfo: the 3×3 K for integer pixel indices (ROS's convention, as doorkit's); `k` in
  ROS 2, `K` in ROS 1.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from rosbags.typesys import Stores, get_typestore

from toolkit.errors import InputError
from toolkit.geometry.tf import matrix_to_quat, pose_matrix

__all__ = ["TYPES", "STORE", "cloud_arrays", "cloud_points", "depth_image_m", "colour_image", "camera_matrix",
           "pack_cloud", "make_image", "make_camera_info", "make_header", "stamp_ns",
           "transform_matrices", "make_transform"]

STORE = get_typestore(Stores.ROS2_JAZZY)
TYPES = STORE.types

# sensor_msgs/PointField datatypes → numpy type letters (sizes 1, 1, 2, 2, 4, 4, 4, 8).
POINT_FIELD_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
POINT_FIELD_CODES = {v: k for k, v in POINT_FIELD_TYPES.items()}
MAX_IMAGE_SIDE = 16384  # pixels: a header claiming more is damage, not a camera
BLOCK = 16384  # points of a PointCloud2 decoded at a time (see _decode): 256 kB gathered at 16 bytes a point


def stamp_ns(header) -> int:
    """The header's stamp in nanoseconds."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def _check_size(height: int, width: int, what: str) -> None:
    if not (0 < height <= MAX_IMAGE_SIDE and 0 < width <= MAX_IMAGE_SIDE):
        raise InputError(f"{what} of {width}×{height}: not a plausible image size")


def cloud_arrays(msg) -> tuple[np.ndarray, np.ndarray | None, tuple[int, int] | None]:
    """(points (N, 3) float64 with NaN for no return, colours (N, 3) uint8 or None,
    (height, width) for an organised cloud else None) of a PointCloud2, in its header's
    frame; N = height·width, row-major. InputError for a cloud without x/y/z fields or data
    shorter than its header says."""
    lay = _layout(msg)
    points, colours, _, _ = _decode(lay, finite_only=False)
    return points, colours, lay.shape


def cloud_points(msg) -> tuple[np.ndarray, np.ndarray | None, np.ndarray, tuple[int, int] | None]:
    """cloud_arrays of the points with finite coordinates alone, and their (M,) int64 index
    into the N = height·width points: what a reader keeps, gathered straight from the
    message's bytes (a cloud is mostly its bytes: each pass over them counts)."""
    lay = _layout(msg)
    points, colours, keep, total = _decode(lay, finite_only=True)
    if not np.isfinite(total):  # a NaN or inf in x or y alone: the points tested one by one
        good = np.isfinite(points).all(axis=1)
        keep, points = keep[good], points[good]
        colours = None if colours is None else colours[good]
    return points, colours, keep, lay.shape


@dataclass
class _Layout:
    """A PointCloud2's points in place: buf, n points of `step` bytes from byte 0 (rows packed),
    fields {name: (dtype with byte order, offset)}, order "<" or ">", shape (height, width) or None."""

    buf: np.ndarray
    n: int
    step: int
    fields: dict
    order: str
    shape: tuple[int, int] | None

    def column(self, name: str, dtype: np.dtype | str | None = None, offset: int | None = None) -> np.ndarray:
        """(n,) view of one field in the message's bytes (no copy); dtype / offset: read it as another type."""
        dt, off = self.fields[name] if dtype is None else (np.dtype(dtype), offset)
        if self.n == 0:
            return np.zeros(0, dt)
        return np.ndarray((self.n,), dt, self.buf, off, (self.step,))

    def points(self) -> np.ndarray:
        """(n,) view of the points, each one opaque item of `step` bytes."""
        return np.ndarray((self.n,), f"V{self.step}", self.buf, 0, (self.step,))

    def of(self, points: np.ndarray) -> "_Layout":
        """The layout of some of the points, gathered ((m,) items of points())."""
        return _Layout(points.view(np.uint8), len(points), self.step, self.fields, self.order, None)


def _layout(msg) -> _Layout:
    h, w, step, row = int(msg.height), int(msg.width), int(msg.point_step), int(msg.row_step)
    order = ">" if msg.is_bigendian else "<"
    fields = {}
    for f in msg.fields:
        code = POINT_FIELD_TYPES.get(int(f.datatype))
        if code is None:
            raise InputError(f"PointCloud2 field {f.name!r} has unknown datatype {f.datatype}")
        if int(f.offset) + np.dtype(code).itemsize > step:
            raise InputError(f"PointCloud2 field {f.name!r} ends past point_step {step}")
        fields[f.name] = (np.dtype(order + code), int(f.offset))
    missing = [c for c in "xyz" if c not in fields]
    if missing:
        raise InputError(f"PointCloud2 has no {'/'.join(missing)} field (fields: {', '.join(fields) or 'none'})")
    if h * w == 0:
        return _Layout(np.zeros(0, np.uint8), 0, step, fields, order, None)
    _check_size(h, w, "PointCloud2")
    if row < w * step or len(msg.data) < (h - 1) * row + w * step:
        raise InputError(f"PointCloud2 data of {len(msg.data)} bytes is short of {h}×{w} points "
                         f"of {step} bytes (row_step {row})")
    buf = np.frombuffer(memoryview(msg.data), np.uint8)
    if row != w * step:  # padded rows: packed once (drivers rarely pad)
        buf = np.concatenate([buf, np.zeros(max(0, h * row - len(buf)), np.uint8)])
        buf = np.ascontiguousarray(buf[:h * row].reshape(h, row)[:, :w * step]).reshape(-1)
    return _Layout(buf, h * w, step, fields, order, (h, w) if h > 1 else None)


def _decode(lay: _Layout, finite_only: bool) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None, float]:
    """(points (M, 3) float64, colours (M, 3) uint8 or None, their (M,) int64 index, the
    sum of their x and y) of every point (finite_only False: M = n, no index, no sum) or of
    the points of finite z, never views of the message's bytes.

    A no-return point has z NaN (drivers set x, y, z NaN together), so the points of finite
    z are kept, and a non-finite sum of their x and y (NaN and inf propagate) tells the rare
    cloud with a NaN or inf in x or y alone. The sum is of x and y as the message stores them
    (float32 mostly), read from the gathered buffer: a third of the cost of summing the
    converted points, and a float32 sum that overflows (coordinates beyond 1e34 m) only sends
    the cloud to cloud_points' per-point test. The outputs are allocated at their exact size, which message
    after message is the size of the last message's outputs: the allocator hands their memory
    back rather than fresh pages (each page's first touch costs a fault, and for a 5 MB
    cloud the faults cost more than the decoding). The points are then decoded BLOCK at a
    time: a block's points gathered into one buffer used again block after block (np.take
    copies 16- and 32-byte items fast, whatever the alignment of the message in its chunk;
    mode "clip" writes into the buffer straight, where "raise" copies it once more, and the
    indices are in range by construction), then each output column written from the buffer
    while it is in the cache. The columns' views are made once a message, not once a block
    (a block's Python work is a good part of its time)."""
    keep = np.flatnonzero(np.isfinite(lay.column("z"))) if finite_only else None
    m = lay.n if keep is None else len(keep)
    points = np.empty((m, 3))
    field = _colour_field(lay)
    colours = None if field is None else np.empty((m, 3), np.uint8)
    items = lay.points() if lay.n else None
    gathered = None if keep is None else np.empty(min(BLOCK, m), f"V{lay.step}")
    src = lay if keep is None else lay.of(gathered)
    copies = _xyz_copies(src, points) + ([] if colours is None else _colour_copies(src, field, colours))
    summed = [src.column("x"), src.column("y")] if finite_only else []
    total = 0.0
    # The sum is there to meet NaN and inf (and overflows into inf): no warning for them.
    with np.errstate(over="ignore", invalid="ignore"):
        for start in range(0, m, BLOCK):
            end = min(start + BLOCK, m)
            if keep is None:
                lo, hi = start, end
            else:
                np.take(items, keep[start:end], out=gathered[:end - start], mode="clip")
                lo, hi = 0, end - start
            for column, out in copies:
                out[start:end] = column[lo:hi]
            for column in summed:
                total += float(np.add.reduce(column[lo:hi]))
    return points, colours, keep, total


def _xyz_copies(lay: _Layout, out: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(column of lay's points, column of out)]: the copies that write out (n, 3) float64
    from the x, y, z fields."""
    (dx, ox), (dy, oy) = lay.fields["x"], lay.fields["y"]
    if dx == dy and dx.kind == "f" and oy == ox + dx.itemsize:
        # x and y floats side by side are the real and imaginary parts of one complex number: both
        # converted in one strided pass (complex64 → complex128 is float32 → float64 of each
        # part), where copying x y z out first and converting them costs two passes more.
        pair = lay.column("x", dx.byteorder + ("c8" if dx.itemsize == 4 else "c16"), ox)
        return [(pair, np.ndarray((len(out),), np.complex128, out, 0, (out.strides[0],))),
                (lay.column("z"), out[:, 2])]
    return [(lay.column(c), out[:, i]) for i, c in enumerate("xyz")]


def _colour_field(lay: _Layout) -> str | None:
    """Which colour the points have: "rgb" or "rgba" (packed in 4 bytes), "r" (r, g, b
    fields), or None (none, or a packed field of another size)."""
    for name in ("rgb", "rgba"):
        if name in lay.fields:
            return name if lay.fields[name][0].itemsize == 4 else None
    return "r" if all(c in lay.fields for c in "rgb") else None


def _colour_copies(lay: _Layout, field: str, out: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(column of lay's points, column of out)]: the copies that write out (n, 3) uint8 RGB
    from the colour `field` (_colour_field)."""
    if field == "r":
        return [(lay.column(c), out[:, i]) for i, c in enumerate("rgb")]
    # 0x00RRGGBB (the PCL convention), little endian B G R at +0 +1 +2, big endian R G B at
    # +1 +2 +3: R and G are one 2-byte number (byte-swapped from a little-endian message),
    # copied in one pass, and B a byte.
    at = lay.fields[field][1]
    rg = np.ndarray((len(out),), "<u2", out, 0, (out.strides[0],))
    if lay.order == "<":
        return [(lay.column(field, ">u2", at + 1), rg), (lay.column(field, "u1", at), out[:, 2])]
    return [(lay.column(field, "<u2", at + 1), rg), (lay.column(field, "u1", at + 3), out[:, 2])]


def pack_cloud(points: np.ndarray, colours: np.ndarray | None = None, *, organised: tuple[int, int] | None = None,
               coord_type: str = "f4", big_endian: bool = False, order: tuple[str, ...] = ("x", "y", "z", "rgb"),
               pad: int = 0, row_pad: int = 0, frame: str = "camera_optical", stamp: int = 0):
    """A PointCloud2 of points (N, 3) (m, in `frame`; NaN = no return) and colours (N, 3)
    uint8 (packed into a FLOAT32 `rgb` field) or None. organised: (height, width) with
    height·width = N, else one row. coord_type: "f4" or "f8"; order: the fields' order in a
    point; pad / row_pad: unused bytes after each point / each row (layouts drivers use)."""
    points = np.asarray(points, np.float64)
    h, w = organised if organised is not None else (1, len(points))
    names = [n for n in order if n != "rgb" or colours is not None]
    e = ">" if big_endian else "<"
    types = {c: coord_type for c in "xyz"} | {"rgb": "f4"}
    offsets, pos = {}, 0
    for n in names:
        offsets[n] = pos
        pos += np.dtype(types[n]).itemsize
    step = pos + pad
    dt = np.dtype({"names": names, "formats": [e + types[n] for n in names],
                   "offsets": [offsets[n] for n in names], "itemsize": step})
    rec = np.zeros(h * w, dt)
    for i, c in enumerate("xyz"):
        rec[c] = points[:, i]
    if colours is not None:
        c = np.asarray(colours, np.uint32)
        rec["rgb"] = ((c[:, 0] << 16) | (c[:, 1] << 8) | c[:, 2]).astype(e + "u4").view(e + "f4")
    rows = np.zeros((h, w * step + row_pad), np.uint8)
    rows[:, :w * step] = rec.view(np.uint8).reshape(h, w * step)
    pf = TYPES["sensor_msgs/msg/PointField"]
    fields = [pf(name=n, offset=offsets[n], datatype=POINT_FIELD_CODES[types[n]], count=1) for n in names]
    return TYPES["sensor_msgs/msg/PointCloud2"](
        header=make_header(frame, stamp), height=h, width=w, fields=fields, is_bigendian=big_endian,
        point_step=step, row_step=w * step + row_pad, data=rows.reshape(-1),
        is_dense=bool(np.isfinite(points).all()))


def _image_array(msg, dtype: str, channels: int) -> np.ndarray:
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    _check_size(h, w, f"Image {msg.encoding}")
    item = np.dtype(dtype).itemsize * channels
    if step < w * item or len(msg.data) < (h - 1) * step + w * item:
        raise InputError(f"Image {msg.encoding} {w}×{h}: data of {len(msg.data)} bytes is short (step {step})")
    raw = np.frombuffer(memoryview(msg.data), np.uint8)
    if len(raw) < h * step:
        raw = np.concatenate([raw, np.zeros(h * step - len(raw), np.uint8)])
    rows = np.ascontiguousarray(raw[:h * step].reshape(h, step)[:, :w * item])
    order = ">" if msg.is_bigendian else "<"
    a = rows.view(order + dtype if np.dtype(dtype).itemsize > 1 else dtype).reshape(h, w, channels)
    return a[..., 0] if channels == 1 else a


def depth_image_m(msg) -> tuple[np.ndarray, np.ndarray]:
    """(z (H, W) float64 m, valid (H, W) bool) of a depth Image (16UC1/mono16 mm, 32FC1 m)."""
    if msg.encoding in ("16UC1", "mono16"):
        mm = _image_array(msg, "u2", 1)
        return mm.astype(np.float64) / 1000.0, mm > 0
    if msg.encoding == "32FC1":
        z = _image_array(msg, "f4", 1).astype(np.float64)
        valid = np.isfinite(z) & (z > 0)
        return np.where(valid, z, 0.0), valid
    raise InputError(f"depth Image encoding {msg.encoding!r} is not 16UC1 (mm) or 32FC1 (m)")


def colour_image(msg) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a colour Image (rgb8, bgr8, rgba8, bgra8, mono8)."""
    enc = msg.encoding
    layout = {"rgb8": (3, [0, 1, 2]), "bgr8": (3, [2, 1, 0]), "rgba8": (4, [0, 1, 2]), "bgra8": (4, [2, 1, 0])}
    if enc in layout:
        ch, idx = layout[enc]
        return np.ascontiguousarray(_image_array(msg, "u1", ch)[..., idx])
    if enc in ("mono8", "8UC1"):
        return np.repeat(_image_array(msg, "u1", 1)[..., None], 3, axis=2)
    raise InputError(f"colour Image encoding {enc!r} is not rgb8, bgr8, rgba8, bgra8 or mono8")


def camera_matrix(info, shape: tuple[int, int]) -> np.ndarray:
    """(3, 3) K of a CameraInfo for an image of shape (height, width); InputError when the
    CameraInfo is for another size or has no focal length."""
    if (int(info.height), int(info.width)) != tuple(shape):
        raise InputError(f"CameraInfo of {info.width}×{info.height} does not match the {shape[1]}×{shape[0]} "
                         f"depth image (frame {info.header.frame_id!r})")
    K = np.asarray(info.k if hasattr(info, "k") else info.K, np.float64).reshape(3, 3)  # ROS 1: K
    if not (np.isfinite(K).all() and K[0, 0] > 0 and K[1, 1] > 0):
        raise InputError(f"CameraInfo of frame {info.header.frame_id!r} has no focal length (K = {K.ravel().tolist()})")
    return K


def make_header(frame: str, stamp: int):
    t = TYPES["builtin_interfaces/msg/Time"](sec=int(stamp // 1_000_000_000), nanosec=int(stamp % 1_000_000_000))
    return TYPES["std_msgs/msg/Header"](stamp=t, frame_id=frame)


def make_image(array: np.ndarray, encoding: str, frame: str, stamp: int = 0, big_endian: bool = False):
    """An Image of array (H, W) or (H, W, C) in `encoding` (16UC1, 32FC1, rgb8, ...)."""
    a = np.asarray(array)
    h, w = a.shape[:2]
    if a.dtype.itemsize > 1:
        a = a.astype(a.dtype.newbyteorder(">" if big_endian else "<"))
    data = np.ascontiguousarray(a).view(np.uint8).reshape(-1)
    return TYPES["sensor_msgs/msg/Image"](header=make_header(frame, stamp), height=h, width=w, encoding=encoding,
                                          is_bigendian=big_endian, step=len(data) // h, data=data)


def make_camera_info(K: np.ndarray, shape: tuple[int, int], frame: str, stamp: int = 0):
    """A CameraInfo (no distortion: doorkit's images are rectified) for K (3, 3) and (H, W)."""
    K = np.asarray(K, np.float64)
    P = np.zeros((3, 4))
    P[:, :3] = K
    roi = TYPES["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)
    return TYPES["sensor_msgs/msg/CameraInfo"](
        header=make_header(frame, stamp), height=int(shape[0]), width=int(shape[1]), distortion_model="plumb_bob",
        d=np.zeros(5), k=K.reshape(-1), r=np.eye(3).reshape(-1), p=P.reshape(-1), binning_x=0, binning_y=0, roi=roi)


def transform_matrices(msg) -> list[tuple[str, str, int, np.ndarray]]:
    """(parent, child, stamp ns, T_parent_child (4, 4)) of each transform of a TFMessage."""
    out = []
    for t in msg.transforms:
        tr, q = t.transform.translation, t.transform.rotation
        try:
            T = pose_matrix((tr.x, tr.y, tr.z), (q.x, q.y, q.z, q.w))
        except ValueError as e:
            raise InputError(f"transform {t.header.frame_id} → {t.child_frame_id}: {e}") from None
        out.append((t.header.frame_id, t.child_frame_id, stamp_ns(t.header), T))
    return out


def make_transform(parent: str, child: str, T: np.ndarray, stamp: int = 0):
    """A geometry_msgs/TransformStamped of T_parent_child (4, 4)."""
    q = matrix_to_quat(np.asarray(T)[:3, :3])
    t = np.asarray(T)[:3, 3]
    return TYPES["geometry_msgs/msg/TransformStamped"](
        header=make_header(parent, stamp), child_frame_id=child,
        transform=TYPES["geometry_msgs/msg/Transform"](
            translation=TYPES["geometry_msgs/msg/Vector3"](x=float(t[0]), y=float(t[1]), z=float(t[2])),
            rotation=TYPES["geometry_msgs/msg/Quaternion"](x=float(q[0]), y=float(q[1]), z=float(q[2]),
                                                           w=float(q[3]))))
