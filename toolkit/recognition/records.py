"""What the pipeline hands between its stages and returns: the Observation of a scan (all
measured before classification), the Recognition (the result of one scan) and the ScanInput
(what a replaceable recogniser is given for one scan)."""
from __future__ import annotations

import functools
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np

from ..cloud import PointCloud
from ..perception.cuboid import Cuboid
from ..perception.door import Door
from ..perception.handle import HandleCluster
from ..perception.range_image import image_pitch
from ..sensors import NoiseModel


@dataclass
class Observation:
    """Everything measured on a scan before classification (camera optical frame, metres).

    door, handle: the door and handle stages' outputs; cuboid: the handle frame (axis 1
    toward image-right or up; re-signed toward the hinge later); descriptor (308,) the VFH;
    features (FEATURE_SCHEMA.width,) the combined features; up (3,) unit world up; cloud:
    the scan in the depth range (the push-bar hinge rule looks at points the handle cluster
    left out), or None; mount_ends: (2, 2) the mounting's raised and off-colour shares at the
    cuboid's two ends (stages.features.mount_ends), or None; noise: the scan's depth noise."""

    door: Door
    handle: HandleCluster
    cuboid: Cuboid
    descriptor: np.ndarray
    features: np.ndarray
    up: np.ndarray
    cloud: PointCloud | None = None
    mount_ends: np.ndarray | None = None
    noise: NoiseModel | None = None

    def pixel_pitch(self) -> float:
        """Angular size (rad) of one of the scan's pixels (range_image.image_pitch); NaN for a
        cloud that is not organised."""
        if self.cloud is None or not self.cloud.is_organized:
            return float("nan")
        images = self.cloud.organized_images()
        return image_pitch(images[0], images[1])

    def handle_noise(self) -> tuple[float | None, float]:
        """(σ (m), the scan's depth noise at the handle's median depth, None when the noise is
        unknown or the handle has no points; the handle's standoff (m), the 95th percentile of its
        heights above the door, 0 without any)."""
        pts, heights = self.handle.points, self.handle.heights
        sigma = None
        if self.noise is not None and self.noise.known and len(pts):
            sigma = float(self.noise.sigma(float(np.median(pts[:, 2]))))
        return sigma, float(np.percentile(heights, 95)) if len(heights) else 0.0


CAMERA_FRAME = "camera_optical"


@dataclass
class Recognition:
    """The result of one scan, the recognition contract's fields (the JSON form is to_record /
    from_record; its JSON Schema is toolkit/data/recognition.schema.json).

    status: ok | no_door | no_handle | unknown_handle | error. type: lever | knob | pull_handle |
    push_bar (status ok), "unknown" or None otherwise. score: confidence 0-1 or None.
    Points (3,) in `frame`, metres: rotation_center, grasp_point, door_axis_point,
    door_plane_point; directions (3,): spindle_axis, door_axis_direction, door_plane_normal;
    finger_points (k, 3). spindle_axis (lever, knob): unit, the turning axis is the line through
    rotation_center along it (along door_plane_normal, the spindle standing square to the leaf),
    signed so that a positive right-hand turn about it unlatches (geometry.spindle: +normal for
    a left hinge, -normal for a right one; the normal's own sign, toward the sensor, when
    hinge_side is None); None for pull handles and push bars, with the reason in `missing`.
    length: handle length (m). hinge_side: left | right. error: the reason for status error.
    noise_model: NoiseModel.to_dict() of the noise the thresholds used ({source, sigma_1_5m (m),
    ...}) or None. timing_ms: {stage: ms, "total": ms}; when it has no total an evaluation
    measures the call. rules: optional per-rule points, {"paper" | "template": {"rotation_center",
    "grasp_point"}}. missing: "key: reason" for each result the scan cannot give (that key is
    None). frame: the frame of every coordinate, the camera optical frame of the scan (x right,
    y down, z forward) unless it says otherwise.
    """

    status: str = "ok"
    type: str | None = None
    score: float | None = None
    rotation_center: Any = None
    spindle_axis: Any = None
    grasp_point: Any = None
    finger_points: Any = None
    length: float | None = None
    hinge_side: str | None = None
    door_axis_point: Any = None
    door_axis_direction: Any = None
    door_plane_point: Any = None
    door_plane_normal: Any = None
    error: str | None = None
    noise_model: dict | None = None
    timing_ms: dict = field(default_factory=dict)
    rules: dict = field(default_factory=dict)
    missing: list = field(default_factory=list)
    frame: str = CAMERA_FRAME

    def to_json(self, scan: str, frame: str | None = None) -> dict:
        """The CLI's JSON record (fixed key set, timings rounded to the microsecond); frame: the
        frame to state (default self.frame)."""
        keys = ("type", "rotation_center", "spindle_axis", "grasp_point", "finger_points", "length", "hinge_side",
                "door_axis_point", "door_axis_direction", "door_plane_point", "door_plane_normal")
        out = {"scan": scan, "frame": self.frame if frame is None else frame}
        out.update({k: _jsonable(getattr(self, k)) for k in keys})
        out.update({"status": self.status, "error": self.error, "score": _jsonable(self.score),
                    "noise_model": _jsonable(self.noise_model), "missing": list(self.missing),
                    "timing_ms": {k: round(v, 3) for k, v in self.timing_ms.items()}})
        return out

    def to_record(self, scan: str) -> dict:
        """The contract's JSON record for scan: every field (rules and missing only when set)."""
        out: dict[str, Any] = {"scan": scan, "frame": self.frame}
        for f in fields(self):
            if f.name not in ("frame", "rules", "missing"):
                out[f.name] = _jsonable(getattr(self, f.name))
        if self.rules:
            out["rules"] = _jsonable(self.rules)
        if self.missing:
            out["missing"] = list(self.missing)
        return out

    @classmethod
    def from_record(cls, record: Mapping[str, Any]) -> "Recognition":
        """The Recognition of a JSON record (keys beyond the contract's are ignored)."""
        names = _field_names(cls)
        kw = {k: v for k, v in record.items() if k in names}
        kw["timing_ms"] = dict(record.get("timing_ms") or {})
        kw["rules"] = dict(record.get("rules") or {})
        kw["missing"] = list(record.get("missing") or [])
        return cls(**kw)


@functools.lru_cache(maxsize=None)
def _field_names(cls: type) -> frozenset[str]:
    return frozenset(f.name for f in fields(cls))


def _jsonable(v: Any) -> Any:
    """v with numpy arrays and scalars as lists and Python numbers, through mappings and
    sequences (JSON-ready)."""
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    if isinstance(v, Mapping):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    return v


@dataclass
class ScanInput:
    """What a recogniser is given for one scan.

    scan_id: the scan's id in the source. cloud: its points (N, 3) metres (organised as the sensor
    gave them, with colours when the source has them), in `cloud.frame` (the camera optical frame).
    sensor: the scan file's sensor record (name, parameters, noise_model) or None. No ground truth.
    """

    scan_id: str
    cloud: PointCloud
    sensor: dict | None = None
