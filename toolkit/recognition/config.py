"""The pipeline's config: one pydantic section per stage, the one source of their defaults.

The YAML schema (toolkit/data/pipeline_default.yaml; section and key names) is that of
PipelineConfig. Each stage is built from its own section (`stage_sections`): the sections of
the file for the stages that have one (the hinge stage reads the handle section: what stands
proud of the door is the handle stage's rule), and for the features and parameters stages a
section assembled from the keys of the file they read (so that the file keeps its layout).
Metres, radians, RGB units (0-255) and pixels.
"""
from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, field_validator

from ..config import StrictModel, load_model, package_file
from ..perception.config import DoorStageConfig, HandleStageConfig
from ..priors import HANDLE_TYPES
from .parameters import ALPHA_RANGE
from .recognisers import RECOGNISERS

DEFAULT_CONFIG = package_file("pipeline_default.yaml")  # configs/pipeline/default.yaml links here
DEFAULT_LIBRARY = package_file("default_library.npz")

__all__ = ["DEFAULT_CONFIG", "DEFAULT_LIBRARY", "PassThroughConfig", "RangeImageConfig", "DoorStageConfig",
           "HandleStageConfig", "RecognitionConfig", "Offsets", "ParametersConfig", "NoiseConfig",
           "ResolutionConfig", "PipelineConfig", "FeaturesConfig", "ParameterStageConfig",
           "load_pipeline_config", "stage_sections"]


class PassThroughConfig(StrictModel):
    """The depth range kept (pcl::PassThrough on camera z), metres."""

    z_min: float | None = Field(None, ge=0.0)  # None: the sensor record's, else the data's (filters.working_range)
    z_max: float | None = Field(None, gt=0.0)


class RangeImageConfig(StrictModel):
    """Unorganised single-view clouds are projected to a planar range image first
    (perception.range_image), so that they take the organised stages."""

    enabled: bool = True
    pitch: float | None = Field(None, gt=0)  # rad per pixel; None: the rays' own spacing
    max_side: int = Field(2048, ge=16)  # pixels


class RecognitionConfig(StrictModel):
    """The recogniser stage. method: a name of recognisers.RECOGNISERS ('vfh_nn': the paper's
    chi-square k-NN on VFH; 'combined': a classifier on the combined features). min_score: with a
    library that holds a score calibration (recognition.calibration), a calibrated score below it
    makes the handle unknown (0.5: the type is then more likely wrong than right); without one the
    recogniser's score is kept and nothing is rejected. both_ends_share: an end of the handle
    shows its mounting when this share of the leaf's points there is off the leaf's colour; a
    handle that shows it at both ends is not a lever (recognition.mount_ends; None: not used)."""

    method: str = "combined"
    n_neighbors: int = Field(6, ge=1)
    reject_threshold: float | None = Field(None, ge=0)
    classifier: Literal["svc", "random_forest", "hist_gb"] = "svc"
    max_vfh_points: int = Field(3000, ge=10)
    min_score: float = Field(0.5, ge=0.0, le=1.0)
    both_ends_share: float | None = Field(0.2, ge=0.0, le=1.0)

    @field_validator("method")
    @classmethod
    def _registered(cls, v):
        if v not in RECOGNISERS:
            raise ValueError(f"unknown recogniser {v!r} (registered: {', '.join(RECOGNISERS)})")
        return v


class Offsets(StrictModel):
    along: float = 0.0
    depth: float = 0.0
    grip_depth: float = 0.0


class ParametersConfig(StrictModel):
    rule: Literal["paper", "template"] = "template"
    alpha: Annotated[float, Field(gt=ALPHA_RANGE[0], lt=ALPHA_RANGE[1])] = 0.3
    cuboid: Literal["door_aligned", "obb"] = "door_aligned"
    front_percentile: float = Field(90.0, gt=50.0, le=100.0)  # handle box's front face
    template_neighbors: int = Field(6, ge=1)
    # A knob larger or smaller than the library's knobs (their in-plane sizes between this
    # quantile and its complement) has its templates' depths scaled by its size beyond that
    # range: offsets in metres learnt on smaller knobs put a larger one's centre too proud.
    template_size_quantile: float = Field(0.05, ge=0.0, lt=0.5)
    # A lever's hub kept at each entry's distance in metres from the grip's root end (TemplateRule
    # lever_hub), instead of its fraction of the length. Off: it moves a short lever's hub and
    # grasp point by a few millimetres toward the truth on test_unseen, but the opening trials
    # of short levers turn on where the fingers sit, and it lost as many as it won there.
    lever_hub: bool = False
    # The entries' depth offsets moved to the query's depth noise (TemplateRule noise_depth):
    # the front face is a percentile of noisy depths and stands prouder the noisier the scan.
    noise_depth: bool = True
    # ... read from the medians of this many bins of the type's entries along σ (depth_curve).
    noise_depth_bins: int = Field(8, ge=2)
    # A knob's axis of revolution fitted to its points smoothed along their rays over this
    # many neighbours (corrections.knob_revolution; 0: the raw points): depth noise along the
    # rays of a knob seen from one side leans the fitted axis toward the sensor.
    knob_ray_neighbours: int = Field(12, ge=0)
    offsets: dict[str, Offsets] = Field(default_factory=dict)

    @field_validator("offsets")
    @classmethod
    def _types(cls, v):
        bad = [k for k in v if k not in HANDLE_TYPES]
        if bad:
            raise ValueError(f"unknown handle type {bad[0]!r} (allowed: {', '.join(HANDLE_TYPES)})")
        return v


class NoiseConfig(StrictModel):
    """Where the depth noise σ(z) that widens the door and handle tests comes from.

    source: "auto" takes the scan's own sensor record when it has one, else the
    coefficients below when given, else an estimate from the scan; "record", "config" and
    "estimate" take that source alone ("record" and "config" fall back to the estimate
    when the scan or the config has none). coefficients: (c0, c1, c2) of
    σ(z) = c0 + c1·z + c2·z² (m), e.g. a named sensor's (`doorkit recognize --sensor`).
    """

    source: Literal["auto", "record", "config", "estimate"] = "auto"
    coefficients: tuple[float, float, float] | None = None
    name: str | None = None
    lag_px: int = Field(12, ge=1, le=256)  # estimate: pixels between the three of a second difference
    step_px: int = Field(4, ge=1, le=64)  # estimate: every step_px-th pixel is sampled
    # The correlation width (handle stage's noise test) from every correlation_step_px-th pixel
    # of the whole image: ~10 000 samples per lag for a 640 x 480 scan, a median to ~1 %,
    # where only the width rounded to whole pixels is used.
    correlation_step_px: int = Field(8, ge=1, le=64)
    # σ at the handle over its standoff beyond which its type is undecidable: under 4σ of
    # standoff a cluster stands within 1.5σ of the handle stage's 2.5σ floor, where blobs of
    # noise that crossed the floor stand too.
    max_noise_ratio: float = Field(0.25, gt=0)
    # ... unless its median height reaches this many σ and its excess over them what noise alone
    # reaches on the scan with probability gate_alpha (recognition.noise_gate): a large patch of
    # noise stands at the floor it crossed, a small one on few points. gate_alpha is stricter
    # than the handle stage's noise_alpha, whose bound falls short of noise's heavy tail
    # (sensors.noise_blobs) and which, passed, costs a candidate, not a confident wrong type.
    min_median_sigmas: float = Field(2.6, gt=0)
    gate_alpha: float = Field(0.001, gt=0, lt=1)


class ResolutionConfig(StrictModel):
    """The pixel-counted parameters (grid stride, filter widths, smallest clusters) are for
    images of reference_focal_px; an image whose own pixel size says a focal length off it
    by more than stages.resolution.RESOLUTION_TOLERANCE runs the stages with those counts
    scaled. The figure is a reference scale, not a sensor: the pixel counts were tuned on
    images of this focal length (a 640 x 480 Kinect v1's), and any focal length would do
    with the counts restated for it."""

    reference_focal_px: float = Field(580.0, gt=0)


class PipelineConfig(StrictModel):
    noise: NoiseConfig = NoiseConfig()
    resolution: ResolutionConfig = ResolutionConfig()
    pass_through: PassThroughConfig = PassThroughConfig()
    range_image: RangeImageConfig = RangeImageConfig()
    door: DoorStageConfig = DoorStageConfig()
    handle: HandleStageConfig = HandleStageConfig()
    recognition: RecognitionConfig = RecognitionConfig()
    parameters: ParametersConfig = ParametersConfig()


# -- the sections of the stages the file has no section for: no defaults of their own ----------

class FeaturesConfig(StrictModel):
    """The features stage. max_vfh_points (recognition section): the VFH is computed on at
    most this many handle points (evenly spaced in cluster order); cuboid, front_percentile
    (parameters section): the handle box; edge_margin (handle section, m): the mounting's
    points are taken this far inside the door's edges."""

    max_vfh_points: int = Field(ge=10)
    cuboid: Literal["door_aligned", "obb"]
    front_percentile: float = Field(gt=50.0, le=100.0)
    edge_margin: float = Field(ge=0)


class ParameterStageConfig(StrictModel):
    """The parameters stage: the parameters section with the door section's hinge_offset (m)."""

    rules: ParametersConfig
    hinge_offset: float


def stage_sections(config: PipelineConfig) -> dict[str, StrictModel]:
    """{stage name: the config section it is built from} (see the module docstring)."""
    c = config
    return {
        "pass_through": c.pass_through, "range_image": c.range_image, "noise": c.noise,
        "resolution": c.resolution, "door": c.door, "handle": c.handle,
        "features": FeaturesConfig(max_vfh_points=c.recognition.max_vfh_points, cuboid=c.parameters.cuboid,
                                   front_percentile=c.parameters.front_percentile,
                                   edge_margin=c.handle.edge_margin),
        "recognition": c.recognition,
        "hinge": c.handle,
        "parameters": ParameterStageConfig(rules=c.parameters, hinge_offset=c.door.hinge_offset),
    }


def load_pipeline_config(path: str | Path | None = None) -> PipelineConfig:
    """Read and validate a pipeline config (None: the default shipped in the package,
    DEFAULT_CONFIG). Raises ConfigError with one line."""
    return load_model(path, PipelineConfig, default_source=DEFAULT_CONFIG)
