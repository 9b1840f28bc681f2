"""Dataset configuration: YAML validated into typed data classes.

Every length is in metres and every angle in radians. A config file may leave out any key
(the default applies); an unknown key, a wrong type or an out-of-range value is rejected
with one line naming the key, the value and what is allowed.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from generators.sensor import SENSORS, make_sensor
from toolkit.config import StrictModel, load_model
from toolkit.config import format_validation_error  # noqa: F401  re-exported: callers import it from here
from toolkit.priors import HANDLE_TYPES


_Strict = StrictModel  # the short name the config models below are declared with


Range = tuple[float, float]
Probability = Annotated[float, Field(ge=0.0, le=1.0)]


def _check_range(v: Range, lo: float | None = None, hi: float | None = None) -> Range:
    a, b = float(v[0]), float(v[1])
    if a > b:
        raise ValueError(f"low {a} is above high {b}")
    if lo is not None and a < lo:
        raise ValueError(f"low {a} is below the allowed minimum {lo}")
    if hi is not None and b > hi:
        raise ValueError(f"high {b} is above the allowed maximum {hi}")
    return (a, b)


def _bounded(bounds: dict[str, tuple[float | None, float | None]]):
    """A field validator checking each named Range against its (low, high) limits."""
    def check(cls, v: Range, info) -> Range:
        return _check_range(v, *bounds[info.field_name])
    return field_validator(*bounds)(classmethod(check))


class DoorConfig(_Strict):
    """The leaf, its frame and the wall around it."""

    width: Range = (0.75, 1.10)
    height: Range = (1.95, 2.20)
    thickness: Range = (0.035, 0.055)
    recess: Range = (0.0, 0.05)  # leaf face behind the wall face
    flush_probability: Probability = 0.3  # share of doors set flush (recess 0)
    hinge_left_probability: Probability = 0.5
    push_probability: Probability = 0.5  # opens away from the robot (push bars always: spec.egress_side)
    frame_width: Range = (0.05, 0.09)  # casing width around the opening
    frame_depth: Range = (0.010, 0.022)  # how far the casing stands proud of the wall
    gap: Range = (0.002, 0.004)  # clearance between leaf and lining
    wall_thickness: Range = (0.10, 0.20)
    hinge_damping: Range = (0.5, 2.0)  # N·m·s/rad
    hinge_friction: Range = (0.2, 1.0)  # N·m
    closer_probability: Probability = 0.3
    closer_stiffness: Range = (2.0, 8.0)  # N·m/rad

    @field_validator("width", "height", "thickness", "frame_width", "gap", "wall_thickness")
    @classmethod
    def _positive(cls, v: Range) -> Range:
        return _check_range(v, lo=1e-4)

    @field_validator("recess", "frame_depth", "hinge_damping", "hinge_friction", "closer_stiffness")
    @classmethod
    def _non_negative(cls, v: Range) -> Range:
        return _check_range(v, lo=0.0)


class ColorConfig(_Strict):
    """Colour distributions (RGB in 0-1)."""

    low_contrast_share: Probability = 0.2  # door and wall close in colour
    low_contrast_max_distance: Annotated[float, Field(gt=0, le=255)] = 18.0  # in 0-255 RGB
    min_contrast_distance: Annotated[float, Field(ge=0, le=255)] = 45.0  # other scenes


class DistractorConfig(_Strict):
    probability: Probability = 0.5  # a scene has distractors at all
    max_count: Annotated[int, Field(ge=0, le=6)] = 3
    kinds: tuple[str, ...] = ("sign", "light_switch", "wall_box")

    @field_validator("kinds")
    @classmethod
    def _kinds(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        allowed = {"sign", "light_switch", "wall_box"}
        bad = [k for k in v if k not in allowed]
        if bad:
            raise ValueError(f"unknown distractor kind {bad[0]!r}; allowed: {sorted(allowed)}")
        return v


class HandleConfig(_Strict):
    """Which handles, how often, and their parameter ranges."""

    types: dict[str, Annotated[float, Field(ge=0)]] = {t: 1.0 for t in HANDLE_TYPES}
    substyles: dict[str, dict[str, Annotated[float, Field(ge=0)]]] = {}  # weights; default uniform
    ranges: dict[str, dict[str, Range]] = {}  # per-type overrides of the model's ranges
    mounting_height: Range = (0.85, 1.10)  # floor to spindle / bar centre
    latch_inset: Range = (0.05, 0.09)  # latch edge of the leaf to the spindle
    alpha: Annotated[float, Field(gt=0.2, lt=0.5)] = 0.3  # grasp point: alpha·length from the free end

    @field_validator("types")
    @classmethod
    def _types(cls, v: dict[str, float]) -> dict[str, float]:
        for k in v:
            if k not in HANDLE_TYPES:
                raise ValueError(f"unknown handle type {k!r}; allowed: {list(HANDLE_TYPES)}")
        if sum(v.values()) <= 0:
            raise ValueError("at least one handle type needs a positive weight")
        return v

    @field_validator("substyles", "ranges")
    @classmethod
    def _keys(cls, v: dict[str, Any]) -> dict[str, Any]:
        for k in v:
            if k not in HANDLE_TYPES:
                raise ValueError(f"unknown handle type {k!r}; allowed: {list(HANDLE_TYPES)}")
        return v


class CameraConfig(_Strict):
    """Camera poses of a robot standing in front of the door.

    view: "standoff" is a robot's head camera 1-2.2 m away with both door edges in view
    (distance, yaw, height, roll, target_jitter, require_in_view); "close_range" is a wrist
    camera or the final approach (generators.sensor.camera.sample_close_view): aimed at the
    grasp point from close_distance along the line of sight, turned by yaw and close_pitch,
    with the whole handle in view when it fits in the sensor's range and field of view, else
    the grasp region alone (a partial view); the door's edges are not asked for.
    """

    view: Literal["standoff", "close_range"] = "standoff"

    distance: Range = (1.0, 2.2)  # horizontal distance from the door plane
    yaw: Range = (-0.5236, 0.5236)  # heading off the door normal
    height: Range = (1.0, 1.6)
    roll: Range = (0.0, 0.0)
    target_jitter: Annotated[float, Field(ge=0)] = 0.10  # aim point spread about the door centre
    require_in_view: bool = True  # both vertical edges and the handle inside the image
    margin_px: Annotated[int, Field(ge=0, le=100)] = 8
    max_tries: Annotated[int, Field(ge=1, le=10000)] = 200
    close_distance: Range = (0.15, 0.6)  # close_range: camera to grasp point (m)
    close_pitch: Range = (-0.35, 0.35)  # close_range: rad, + looks down at the handle
    close_jitter: Annotated[float, Field(ge=0, le=0.2)] = 0.03  # close_range: aim spread about the grasp point (m)

    _close_limits = _bounded({"close_distance": (0.05, 3.0), "close_pitch": (-1.2, 1.2)})

    @field_validator("distance")
    @classmethod
    def _dist(cls, v: Range) -> Range:
        return _check_range(v, lo=0.3, hi=10.0)

    @field_validator("height")
    @classmethod
    def _height(cls, v: Range) -> Range:
        return _check_range(v, lo=0.1, hi=3.0)

    @field_validator("yaw", "roll")
    @classmethod
    def _angle(cls, v: Range) -> Range:
        return _check_range(v, lo=-1.5, hi=1.5)


class SensorConfig(_Strict):
    """The depth sensor: a model of the registry (generators.sensor.SENSORS), or a weighted
    mix of models drawn per scene. Resolution, focal length, range and baseline default to
    the model's own (None); each effect can be switched off where the model has it.
    Parameters and sources: generators/sensor/datasheets.md."""

    model: str = "kinect_v1"
    mix: dict[str, Annotated[float, Field(ge=0)]] = {}  # model → weight; empty: every scene uses `model`
    width: Annotated[int, Field(ge=16, le=4096)] | None = None  # px
    height: Annotated[int, Field(ge=16, le=4096)] | None = None  # px
    focal_px: Annotated[float, Field(gt=10)] | None = None  # fx = fy; with width alone it scales
    min_range: Annotated[float, Field(gt=0)] | None = None  # m
    max_range: Annotated[float, Field(gt=0)] | None = None  # m
    baseline: Annotated[float, Field(gt=0)] | None = None  # m; projector-camera or stereo imagers
    disparity_subpixel: Annotated[int, Field(ge=1, le=64)] | None = None  # disparity steps per px
    noise_scale: Annotated[float, Field(ge=0, le=10)] = 1.0  # multiplies every random σ
    axial_noise: bool = True  # depth noise (Kinect axial, stereo disparity, ToF range)
    lateral_noise: bool = True  # Kinect
    quantization: bool = True  # disparity steps (Kinect, stereo)
    grazing_dropout: bool = True
    max_incidence: Annotated[float, Field(gt=0, le=1.5708)] = 1.35  # rad; no return beyond
    projector_shadow: bool = True  # Kinect
    correlated_noise: bool = True  # stereo: noise correlated over the matching window
    occlusion_holes: bool = True  # stereo: no depth where the right imager is occluded
    invalid_band: bool = True  # stereo: no depth in the left band the right imager misses
    edge_fattening: bool = True  # stereo: foreground spreads over the background at edges
    projector: bool = True  # stereo IR projector; off: no depth on dark, textureless surfaces
    surface_texture: Annotated[float, Field(ge=0, le=1)] | None = None  # stereo: luma σ real surfaces add
    flying_pixels: bool = True  # ToF
    multipath: bool = True  # ToF: bias in concave creases
    low_reflectance_dropout: bool = True  # ToF: no return from dark surfaces (colour image)
    fov_mask: bool = True  # ToF illumination mask

    @field_validator("model")
    @classmethod
    def _model(cls, v: str) -> str:
        if v not in SENSORS:
            raise ValueError(f"unknown sensor model {v!r}; allowed: {', '.join(SENSORS)}")
        return v

    @field_validator("mix")
    @classmethod
    def _mix(cls, v: dict[str, float]) -> dict[str, float]:
        for k in v:
            if k not in SENSORS:
                raise ValueError(f"unknown sensor model {k!r}; allowed: {', '.join(SENSORS)}")
        if v and sum(v.values()) <= 0:
            raise ValueError("at least one sensor needs a positive weight")
        return v

    @model_validator(mode="after")
    def _range(self) -> "SensorConfig":
        if self.min_range is not None and self.max_range is not None and self.min_range >= self.max_range:
            raise ValueError(f"min_range {self.min_range} must be below max_range {self.max_range}")
        if self.model_fields_set - {"model", "mix"} or self.mix:
            # Overrides must make sense for every model a scene can get.
            for name in [k for k, w in self.mix.items() if w > 0] or [self.model]:
                make_sensor(self, name)
        return self


CLOSE_RANGE_KEYS = ("view", "close_distance", "close_pitch", "close_jitter")


class LightingConfig(_Strict):
    """The renderer's one directional light, drawn per view: TinyRenderer's Phong shading
    (intensity = ambient + diffuse·cos(incidence) + specular term, capped at 1) and its
    shadow map (a fixed factor of the renderer: shadow takes 20 % of the direct light, so
    shadows are faint). The direction points from the scene toward the light in the world
    frame, its y fixed at -1 (the robot's side)."""

    enabled: bool = True  # off: TinyRenderer's default flat look, no shadows
    direction_x: Range = (-0.6, 0.6)  # sideways
    direction_z: Range = (0.4, 1.2)  # up: 22-50° above the horizon, ceiling lights
    shadows: bool = True
    # m. TinyRenderer renders the shadow map from this far along the direction, aimed at
    # the world origin (the foot of the door) with the view's own projection: nearer than
    # ~6 m its frustum misses the top of the door and the walls beside it (false shadows
    # with straight edges); from ~10 m its far plane (10 m) clips the scene and shadows vanish.
    distance: Range = (7.5, 9.0)
    # Light reaching every surface via the room's inter-reflections. TinyRenderer's default
    # 0.6 leaves faces turned from the light nearly as bright as lit ones. Diffuse is
    # 1 - ambient - specular: a face toward the light shows its full colour.
    ambient: Range = (0.35, 0.6)
    # Painted and wooden leaves are near matte; TinyRenderer's specular term also reflects
    # about world z rather than the view direction, so it is kept small.
    specular: Range = (0.0, 0.05)
    # Illuminant cast left after the camera's auto white balance: >0 warm (blue down by
    # `warmth`, green by half of it), <0 cool (red down). Indoor light runs from 3000 K
    # warm-white LED to 6500 K daylight; auto white balance removes most of the cast.
    warmth: Range = (-0.05, 0.15)

    _limits = _bounded({"distance": (1.0, 9.5), "ambient": (0.0, 1.0), "specular": (0.0, 1.0),
                        "warmth": (-0.5, 0.5)})

    @model_validator(mode="after")
    def _budget(self) -> "LightingConfig":
        if self.ambient[1] + self.specular[1] > 1.0:
            raise ValueError("ambient + specular must stay at most 1 (diffuse takes the rest)")
        return self


class ColourCameraConfig(_Strict):
    """The colour camera between the renderer and the file (generators/sensor/colour.py).
    Per scene: exposure, white balance, vignetting, noise level and the colour-to-depth
    registration error; per view: the light and the noise. Off: the renderer's flat colours
    exactly as before this model existed. The depth image is the same either way."""

    enabled: bool = True
    lighting: LightingConfig = LightingConfig()
    # Stops off the correct exposure; linear gain 2^ev, clipped at the white level (white
    # walls burn out at the top of the range). Auto exposure settles within a tolerance band
    # around its target, and an averaging meter facing a light wall that fills most of the
    # frame underexposes: robot cameras indoors err dark more often than bright.
    exposure_ev: Range = (-0.7, 0.4)
    # Red and blue gains relative to green, drawn independently. Grey-world style auto white
    # balance has median angular errors of 3-6° on indoor colour-constancy benchmarks;
    # gains of 0.92 and 1.08 together are an error of 3.7°.
    white_balance: Range = (0.92, 1.08)
    # Share of brightness lost in the image corners, falling off as (r / r_corner)². Low-cost
    # wide lenses keep 60-80 % relative illumination at the corner; the ISP's lens shading
    # correction removes most but not all of the loss.
    vignetting: Range = (0.05, 0.3)
    noise: bool = True
    # Photo-electrons at the white level: shot noise σ² = signal / electrons (signal 0-1).
    # Small-pixel CMOS sensors hold a few thousand; indoors the analog gain is up, so the
    # white level is reached with fewer. 3-5 DN σ at mid-grey in the sRGB output.
    electrons: Range = (800.0, 4000.0)
    read_noise: Range = (0.001, 0.004)  # σ as a share of the white level (1-4 DN of a 10-bit ADC)
    # px, colour image relative to depth (+x: colour content moves right, +y: down); the
    # depth image is the reference. Factory depth-to-colour extrinsics of RGB-D cameras
    # leave edges visibly apart after registration (librealsense issues #2445, #4050,
    # #4644): a pixel or two at 640×480. Fractional shifts resample bilinearly.
    shift_x_px: Range = (-1.5, 1.5)
    shift_y_px: Range = (-1.0, 1.0)
    integer_shift: bool = False  # round the drawn shift to whole pixels (no resampling blur)

    _limits = _bounded({"exposure_ev": (-4.0, 4.0), "white_balance": (0.25, 4.0), "vignetting": (0.0, 0.9),
                        "electrons": (1.0, None), "read_noise": (0.0, 0.5),
                        "shift_x_px": (-20.0, 20.0), "shift_y_px": (-20.0, 20.0)})


class SplitConfig(_Strict):
    """Scene-level splits. test_unseen scenes use only held-out sub-styles or size ranges."""

    train: Probability = 0.6
    val: Probability = 0.1
    test: Probability = 0.2
    test_unseen: Probability = 0.1
    unseen_substyles: dict[str, list[str]] = {}
    unseen_ranges: dict[str, dict[str, Range]] = {}

    @model_validator(mode="after")
    def _sum(self) -> "SplitConfig":
        s = self.train + self.val + self.test + self.test_unseen
        if abs(s - 1.0) > 1e-6:
            raise ValueError(f"split shares sum to {s:g}; they must sum to 1")
        return self


class OutputConfig(_Strict):
    pointcloud: bool = False  # also write a foxglove.PointCloud per view (large)
    chunk_size: Annotated[int, Field(ge=1024)] = 4 * 1024 * 1024


class DatasetConfig(_Strict):
    """A whole dataset: the unit `doorkit generate` takes."""

    name: str = "dataset"
    seed: Annotated[int, Field(ge=0)] = 0  # numpy seeds are non-negative
    scenes: Annotated[int, Field(ge=1, le=10_000_000)] = 12
    views: Annotated[int, Field(ge=1, le=1000)] = 3
    door: DoorConfig = DoorConfig()
    colors: ColorConfig = ColorConfig()
    distractors: DistractorConfig = DistractorConfig()
    handles: HandleConfig = HandleConfig()
    camera: CameraConfig = CameraConfig()
    sensor: SensorConfig = SensorConfig()
    rgb_camera: ColourCameraConfig = ColourCameraConfig()
    splits: SplitConfig = SplitConfig()
    output: OutputConfig = OutputConfig()

    def data_dump(self) -> dict[str, Any]:
        """The config as JSON-ready data, the keys that shape no data left out (see below)."""
        d = self.model_dump(mode="json")
        if d["camera"]["view"] == "standoff":
            # The close-range keys came after datasets were made: left at their defaults they
            # stay out of the hash, so those datasets keep theirs (and their files their bytes).
            for k in CLOSE_RANGE_KEYS:
                d["camera"].pop(k)
        return d

    def config_hash(self) -> str:
        """Stable hash of everything that shapes the data."""
        blob = json.dumps(self.data_dump(), sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


def load_config(path: str | Path | None = None, **overrides: Any) -> DatasetConfig:
    """Read and validate a dataset config; None gives the embedded default.

    overrides: top-level keys (e.g. scenes=4, seed=1) applied after reading.
    Raises ConfigError with a one-line message.
    """
    return load_model(path, DatasetConfig, overrides=overrides)
