"""Recognising a cloud given in any frame: its points are taken into the sensor's optical
frame before the stages (which assume x right, y down, z forward from the sensor) and the
results are taken back into the cloud's frame after.

The sensor's pose comes from the cloud's viewpoint (a PCD VIEWPOINT, an .npz `viewpoint`)
or from one given by the caller (`doorkit recognize --viewpoint`) for a cloud without one;
toolkit.geometry.viewpoint holds the convention.
"""
from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np

from ..cloud import PointCloud
from ..errors import InputError
from ..geometry.viewpoint import check_viewpoint, directions_from_sensor, from_sensor, is_identity, to_sensor
from .fields import DIRECTION_FIELDS, POINT_FIELDS

SENSOR_FRAME = "camera_optical"
POINT_KEYS = POINT_FIELDS + ("finger_points",)
DIRECTION_KEYS = DIRECTION_FIELDS
ReportIn = Literal["cloud", "sensor"]


def cloud_viewpoint(cloud: PointCloud, viewpoint=None) -> np.ndarray | None:
    """The (7,) viewpoint that places `cloud`'s sensor: the cloud's own, else `viewpoint`;
    None when neither moves anything. Raises InputError when both are given and differ, or
    for a malformed viewpoint."""
    try:
        given = None if viewpoint is None else check_viewpoint(viewpoint)
        own = None if cloud.viewpoint is None else check_viewpoint(cloud.viewpoint)
    except ValueError as e:
        raise InputError(f"viewpoint: {e}") from None
    if own is not None and given is not None and not np.allclose(own, given, rtol=0, atol=1e-9):
        raise InputError("the cloud carries its own viewpoint; a second one is for clouds without one")
    vp = own if own is not None else given
    return None if vp is None or is_identity(vp) else vp


def to_sensor_frame(cloud: PointCloud, viewpoint: np.ndarray) -> PointCloud:
    """`cloud` with its points (N, 3) moved into the sensor's optical frame (colours,
    pixels and sensor record kept; no viewpoint left)."""
    return PointCloud(to_sensor(cloud.points, viewpoint), cloud.colors, cloud.pixels, cloud.image_shape,
                      frame=SENSOR_FRAME, sensor=cloud.sensor)


def result_in_frame(res, viewpoint: np.ndarray):
    """A copy of a Recognition (its points and directions in the optical frame) with them in
    the frame the viewpoint is given in (points by the whole pose, directions such as the
    spindle axis by its rotation only); None values stay None."""
    out = dataclasses.replace(res)
    for key in POINT_KEYS + DIRECTION_KEYS:
        v = getattr(res, key)
        if v is None:
            continue
        a = np.asarray(v, dtype=np.float64)
        moved = (from_sensor if key in POINT_KEYS else directions_from_sensor)(a.reshape(-1, 3), viewpoint)
        setattr(out, key, moved.reshape(a.shape).tolist())
    out.rules = {name: {k: None if p is None else from_sensor(np.asarray(p, np.float64)[None], viewpoint)[0].tolist()
                        for k, p in rule.items()} for name, rule in res.rules.items()}
    return out


def recognize(pipeline, cloud: PointCloud, viewpoint=None, report_in: ReportIn = "cloud",
              frame: str | None = None):
    """(Recognition, frame name, sensor-frame cloud, sensor-frame Recognition) of one cloud.

    pipeline: a DoorPipeline. viewpoint: (7,) the sensor's pose for a cloud without one
    (see cloud_viewpoint). report_in: "cloud" gives the results in the cloud's own frame,
    "sensor" in the sensor's optical frame. frame: the name reported for the cloud's frame
    (default cloud.frame)."""
    if report_in not in ("cloud", "sensor"):
        raise InputError(f"report_in must be 'cloud' or 'sensor', got {report_in!r}")
    vp = cloud_viewpoint(cloud, viewpoint)
    name = frame or cloud.frame
    if vp is None:
        res = pipeline.run(cloud)
        return res, name, cloud, res
    sensor_cloud = to_sensor_frame(cloud, vp)
    res = pipeline.run(sensor_cloud)
    if report_in == "sensor":
        return res, SENSOR_FRAME, sensor_cloud, res
    return result_in_frame(res, vp), name, sensor_cloud, res
