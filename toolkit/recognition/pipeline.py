"""The paper's recognition pipeline, end to end: the wiring of the stages (recognition.stages).

Stages (camera optical frame, metres; each stage's wall time is recorded in ms under the
keys of STAGES):
  pass_through  depth range filter (pcl::PassThrough on z), range image of an unorganised cloud
  noise         the scan's depth noise sigma(z)
  door          colour region growing -> largest region -> RANSAC plane -> outline, edges
  handle        points 1-15 cm proud inside the outline -> SOR -> clusters -> normals
  features      handle cuboid, VFH (and the combined features)
  recognition   the configured recogniser: 'vfh_nn' (chi-square k-NN, the paper) or 'combined'
  parameters    hinge side, paper's cuboid rule and template rule, spindle axis, finger points,
                hinge axis

The wiring holds what is between stages: the colour-to-geometry fallbacks of the door and
handle stages, the door and handle stages scaled to the image's resolution, and the gate that
calls a handle unknown when the depth noise drowns its shape. The config classes, records and
feature layout live in their own modules and are re-exported here for the code that imports
them from this one.
"""
from __future__ import annotations

import time

import numpy as np

from ..cloud import PointCloud
from ..perception.config import DoorStageConfig, HandleStageConfig
from ..perception.door import PLANE_NOISE_K, NoDoorError, bounded_door
from ..perception.handle import NoHandleError
from .config import (DEFAULT_CONFIG, DEFAULT_LIBRARY, NoiseConfig, Offsets, ParametersConfig, PassThroughConfig,
                     PipelineConfig, RangeImageConfig, RecognitionConfig, ResolutionConfig, load_pipeline_config)
from . import hinge_side as hs
from .corrections import knob_widest_offset
from .feature_schema import FEATURE_SCHEMA, N_COLOUR_FEATURES, combined_features
from .library import VFHLibrary
from .matcher import UNKNOWN
from .noise_gate import noise_ratio, too_noisy
from .parameters import FIXED_TYPES, handle_frame, to_template
from .records import Observation, Recognition
from .stages import Classification, Hinge, build_stages
from .stages.resolution import RESOLUTION_TOLERANCE

STAGES = ("pass_through", "noise", "door", "handle", "features", "recognition", "parameters")

__all__ = ["DoorPipeline", "Observation", "Recognition", "library_entry", "observation_entry", "noise_ratio", "too_noisy",
           "load_pipeline_config", "PipelineConfig", "PassThroughConfig", "RangeImageConfig", "DoorStageConfig",
           "HandleStageConfig", "RecognitionConfig", "Offsets", "ParametersConfig", "NoiseConfig",
           "ResolutionConfig", "DEFAULT_CONFIG", "DEFAULT_LIBRARY", "STAGES", "FEATURE_SCHEMA",
           "N_COLOUR_FEATURES", "RESOLUTION_TOLERANCE", "combined_features"]


class DoorPipeline:
    """The recogniser: construct with a PipelineConfig (and a VFHLibrary for recognition),
    then `run(cloud)`; `observe(cloud)` stops before classification (library building);
    `recognise(observation)` runs the rest on a stored observation (replay)."""

    def __init__(self, config: PipelineConfig | None = None, library: VFHLibrary | None = None):
        self.config = config or PipelineConfig()
        self.stages = build_stages(self.config, library)
        self._library = library
        self._scaled: dict = {}

    @property
    def library(self) -> VFHLibrary | None:
        return self._library

    @library.setter
    def library(self, library: VFHLibrary | None) -> None:
        self._library = library
        self.stages["recognition"].library = library
        self.stages["parameters"].library = library

    @property
    def door_detector(self):
        return self.stages["door"].detector

    @property
    def handle_extractor(self):
        return self.stages["handle"].extractor

    def stages_for(self, images):
        """The door and handle stages for an organised image (PointCloud.organized_images, or
        None): the configured ones, or ones with their pixel counts scaled when the image's
        own pixel size says its focal length is off the reference by more than
        RESOLUTION_TOLERANCE (another camera's resolution; stages.resolution)."""
        scale = self.stages["resolution"].run(images)
        if scale == 1.0:
            return self.stages["door"], self.stages["handle"]
        if scale not in self._scaled:
            self._scaled[scale] = (self.stages["door"].scaled(scale), self.stages["handle"].scaled(scale))
        return self._scaled[scale]

    def _stages_for(self, images):
        """(DoorDetector, HandleExtractor) of stages_for."""
        door, handle = self.stages_for(images)
        return door.detector, handle.extractor

    # -- perception ------------------------------------------------------------------------
    def observe(self, cloud: PointCloud, timing: dict | None = None) -> Observation:
        """Door, handle, cuboid and features of a cloud. Raises NoDoorError/NoHandleError."""
        timing = {} if timing is None else timing
        s = self.stages
        t = time.perf_counter()
        scan = s["range_image"].run(s["pass_through"].run(cloud))
        s["door"].require_points(scan.cloud)
        cloud, images = scan.cloud, scan.images
        door_stage, handle_stage = self.stages_for(images)
        t = _lap(timing, "pass_through", t)
        noise = s["noise"].run(cloud, images)
        t = _lap(timing, "noise", t)
        by_colour = images is not None and images[2] is not None
        try:
            door = door_stage.run(cloud, images, noise)
        except NoDoorError:
            if not by_colour:
                raise
            # No colour region holds a leaf (colours too noisy, dark or uneven to grow
            # regions on): the leaf by its geometry alone.
            door, by_colour = door_stage.run(cloud, images, noise, colour=False), False
        t = _lap(timing, "door", t)
        try:
            handle = handle_stage.run(cloud, door, images, noise)
        except NoHandleError as missed:
            if not by_colour:
                raise
            # The colour region can be the wall or the floor (a leaf the colour of its
            # wall, a floor much larger than the leaf): the leaf by its geometry instead.
            try:
                shape = door_stage.run(cloud, images, noise, colour=False)
            except NoDoorError:
                raise missed from None
            if door.is_bounded_leaf() and not door.on_plane_of(shape, noise, door_stage.config.plane_threshold,
                                                                PLANE_NOISE_K):
                # A colour region a leaf wide and bounded by both its edges is the leaf, not a
                # wall or floor: a surface off its plane (the wall beside a recessed leaf) is
                # not that leaf, and a patch proud of it is no handle of the door.
                raise NoHandleError(f"{missed}; the leaf's plane by its geometry alone is another "
                                    f"surface than the leaf its colour bounds by both edges") from None
            door = shape
            handle = handle_stage.run(cloud, door, images, noise)
        door, handle = self._onto_leaf(cloud, door, handle, images, noise, door_stage, handle_stage)
        t = _lap(timing, "handle", t)
        f = s["features"].run(cloud, door, handle, images)
        _lap(timing, "features", t)
        return Observation(door, handle, f.cuboid, f.descriptor, f.vector, f.up, cloud, f.mount_ends, noise)

    @staticmethod
    def _onto_leaf(cloud: PointCloud, door, handle, images, noise, door_stage, handle_stage):
        """(door, handle): a handle cluster beyond both casings of a leaf (hinge_side.leaf_beyond:
        the door's region was the wall beside a leaf of its colour) is looked for again on that
        leaf, the door bounded by its casings (perception.door.bounded_door); the cluster found
        first stays when the leaf holds none."""
        if images is None or not door.casings or door.region_mask is None:
            return door, handle
        centre = handle.points.mean(axis=0)
        leaf = hs.leaf_beyond(hs.casing_offsets(door, centre, handle.points))
        if leaf is None:
            return door, handle
        s = door.stride
        bounded = bounded_door(door, *leaf, images[0][::s, ::s], door_stage.config.outline,
                               door_stage.config.concave_alpha)
        try:
            return bounded, handle_stage.run(cloud, bounded, images, noise)
        except NoHandleError:
            return door, handle

    def noise_model(self, cloud: PointCloud, images=None):
        """The depth noise sigma(z) of this scan (stages.noise.NoiseStage)."""
        return self.stages["noise"].run(cloud, images)

    # -- recognition and parameters --------------------------------------------------------
    def classify(self, obs: Observation) -> tuple[str, float, np.ndarray]:
        """(type or "unknown", score, indices of the k nearest library entries of that type).
        score: share of the k neighbours' votes (vfh_nn) or the classifier's calibrated
        probability of the type (combined)."""
        c = self.stages["recognition"].run(obs)
        return c.label, c.score, self.template_neighbors(obs, c.label)

    def template_neighbors(self, obs: Observation, label: str) -> np.ndarray:
        """Indices of the k library entries of type `label` nearest in VFH (chi-square)."""
        return self.stages["parameters"].template_neighbors(obs, label)

    def hinge_side(self, obs: Observation, handle_type: str) -> tuple[str, object]:
        """('left' | 'right', hinge Edge or None) (stages.hinge.HingeStage)."""
        h = self.stages["hinge"].run(obs, handle_type)
        return h.side, h.edge

    def run(self, cloud: PointCloud) -> Recognition:
        """Recognise one cloud; never raises for a scan without door or handle (status)."""
        timing: dict[str, float] = {}
        t0 = time.perf_counter()
        res = Recognition()
        try:
            obs = self.observe(cloud, timing)
        except NoDoorError as e:
            return _finish(res, "no_door", str(e), timing, t0)
        except NoHandleError as e:
            res.door_plane_normal = None
            return _finish(res, "no_handle", str(e), timing, t0)
        return self.recognise(obs, timing=timing, t0=t0, res=res)

    def recognise(self, obs: Observation, classification: Classification | None = None, *,
                  timing: dict | None = None, t0: float | None = None, res: Recognition | None = None) -> Recognition:
        """The stages after perception on an Observation: the noise gate, the recogniser (or
        the given classification, as when a study replays another recogniser's labels) and
        the parameters. timing, t0, res: those of run (None: a fresh record and clock)."""
        timing = {} if timing is None else timing
        t0 = time.perf_counter() if t0 is None else t0
        res = Recognition() if res is None else res
        door = obs.door
        res.noise_model = None if obs.noise is None else obs.noise.to_dict()
        res.door_plane_normal = door.normal.tolist()
        res.door_plane_point = door.outline.mean(axis=0).tolist()
        t = time.perf_counter()
        undecidable = too_noisy(obs, self.config.noise)
        if undecidable:
            _lap(timing, "recognition", t)
            return _finish(res, "unknown_handle", undecidable, timing, t0)
        if classification is None:
            classification = self.stages["recognition"].run(obs)
        label, score = classification.label, classification.score
        nn = self.template_neighbors(obs, label)
        t = _lap(timing, "recognition", t)
        res.type, res.score = label, score
        if label == UNKNOWN:
            res.type = None
            _lap(timing, "parameters", t)
            return _finish(res, "unknown_handle", classification.reason or "the handle matches no library entry",
                           timing, t0)
        self._parameters(obs, label, nn, res)
        _lap(timing, "parameters", t)
        return _finish(res, "ok", None, timing, t0)

    def _parameters(self, obs: Observation, label: str, nn: np.ndarray, res: Recognition) -> None:
        """The hinge and parameters stages into res."""
        hinge: Hinge = self.stages["hinge"].run(obs, label)
        res.hinge_side = hinge.side
        res.missing += hs.missing_hinge(obs.door, hinge.side, hinge.edge, hinge.reason)
        p = self.stages["parameters"].run(obs, label, hinge, nn)
        chosen = p.chosen
        res.rules = {k: {"rotation_center": None if r.rotation_center is None else r.rotation_center.tolist(),
                         "grasp_point": r.grasp_point.tolist()} for k, r in p.rules.items()}
        res.rotation_center = None if chosen.rotation_center is None else chosen.rotation_center.tolist()
        if p.spindle_axis is not None:
            res.spindle_axis = p.spindle_axis.tolist()
        else:
            res.missing.append(f"spindle_axis: a {label.replace('_', ' ')} has no spindle" if label in FIXED_TYPES
                               else "spindle_axis: no rotation centre")
        res.grasp_point = chosen.grasp_point.tolist()
        res.length = float(chosen.length)
        res.finger_points = p.finger_points.tolist()
        if p.door_axis_point is not None:
            res.door_axis_point = p.door_axis_point.tolist()
            res.door_axis_direction = p.door_axis_direction.tolist()


def _lap(timing: dict, name: str, t: float) -> float:
    now = time.perf_counter()
    timing[name] = (now - t) * 1000.0
    return now


def _finish(res: Recognition, status: str, error: str | None, timing: dict, t0: float) -> Recognition:
    res.status, res.error = status, error
    timing["total"] = (time.perf_counter() - t0) * 1000.0
    res.timing_ms = timing
    return res


def library_entry(pipeline: DoorPipeline, cloud: PointCloud, gt: dict) -> dict:
    """One library entry from a training scan and its ground truth (camera frame)."""
    return observation_entry(pipeline.observe(cloud), gt, pipeline.config)


def observation_entry(obs: Observation, gt: dict, config: PipelineConfig) -> dict:
    """The library entry of an Observation and its ground truth (camera frame). The template
    coordinates use the ground-truth hinge side to sign the handle frame."""
    door = obs.door
    a = np.cross(obs.up, door.normal)
    toward = a if gt["hinge_side"] == "right" else -a
    cub = handle_frame(obs.handle.points, door.normal, obs.up, toward, config.parameters.cuboid,
                       config.parameters.front_percentile)
    rc = gt.get("rotation_center")
    gp = np.asarray(gt["grasp_point"], dtype=np.float64)
    fingers = np.asarray(gt["finger_points"], dtype=np.float64)
    radius = float(np.linalg.norm(fingers - gp, axis=1).max())
    sigma = obs.handle_noise()[0]
    if gt["type"] == "lever":
        radius = float(np.linalg.norm(fingers[0] - gp))
    return {"descriptor": obs.descriptor, "features": obs.features, "label": gt["type"],
            "rc_template": to_template(cub, None if rc is None else np.asarray(rc), obs.up),
            "gp_template": to_template(cub, gp, obs.up), "length_ratio": float(gt["length"]) / max(cub.extents[0], 1e-6),
            "grip_radius": radius,
            "widest_offset": knob_widest_offset(door, obs.handle, gp) if gt["type"] == "knob" else float("nan"),
            "widest_footprint": float(gp[2]) * obs.pixel_pitch() if gt["type"] == "knob" else float("nan"),
            "handle_sigma": float("nan") if sigma is None else sigma}
