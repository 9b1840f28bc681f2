"""The recognition stage: the handle's type from its features, by the recogniser the config
names (recognisers.RECOGNISERS: the paper's VFH k-NN or the combined-feature classifier), its
score calibrated when the library holds a score calibration (recognition.calibration)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ...errors import DoorkitError
from ..config import RecognitionConfig
from ..calibration import ScoreCalibrator, margin_of, observation_evidence, recogniser_key, rejection_reason
from ..library import VFHLibrary
from ..matcher import UNKNOWN
from ..recognisers import make_recogniser
from ..mount_ends import mounting_types
from ..records import Observation
from ..roundness import grip_elongation, round_allows
from ..size_gate import HORIZONTAL_COS, ROTATABLE, gate, given, possible_types, too_small


@dataclass
class Classification:
    """label: a handle type or matcher.UNKNOWN; score: in [0, 1], the recogniser's confidence
    in the label (the share of the neighbours' votes, or the calibrated probability)."""

    label: str
    score: float
    reason: str | None = None  # why the label is UNKNOWN, when not for the library's distance


class RecognitionStage:
    """run(observation) -> Classification; predict(descriptors, features, colour) for a batch
    (the studies' replay). DoorkitError without a library."""

    name = "recognition"

    def __init__(self, config: RecognitionConfig, library: VFHLibrary | None = None):
        self.config = config
        self.library = library
        self._recogniser = None
        self._calibrator = None

    @property
    def recogniser(self):
        if self.library is None or len(self.library) == 0:
            raise DoorkitError("no library: build one with `doorkit library build`")
        if self._recogniser is None or self._recogniser.library is not self.library:
            self._recogniser = make_recogniser(self.config, self.library)
        return self._recogniser

    def predict(self, descriptors: np.ndarray, features: np.ndarray, colour: bool = True):
        """(labels (m,), scores (m,)) of m handles: descriptors (m, 308), features (m, F)."""
        return self.recogniser.predict(descriptors, features, colour)

    @property
    def _both_ends_share(self) -> float | None:
        return None if self.config is None else self.config.both_ends_share

    @property
    def calibrator(self) -> ScoreCalibrator | None:
        """The library's score calibration when it was fitted with this recogniser, else None."""
        cal = getattr(self.library, "calibration", None)  # a library-like object may hold none
        if cal is None or cal.get("recogniser") != recogniser_key(self.config):
            return None
        if self._calibrator is None or self._calibrator[0] is not self.library:
            self._calibrator = (self.library, ScoreCalibrator.from_dict(cal))
        return self._calibrator[1]

    def run(self, obs: Observation) -> Classification:
        """uncalibrated(obs), its score calibrated when the library holds a score calibration
        fitted with this recogniser: the probability that the label is right, and a label scored
        below config.min_score is UNKNOWN with the reason (recognition.calibration)."""
        calibrator = self.calibrator
        c, margin = self.uncalibrated(obs, margin=calibrator is not None)
        if calibrator is None or c.label == UNKNOWN:
            return c
        p = float(calibrator.predict_proba(observation_evidence(obs, c.score, margin)[None])[0])
        if p < self.config.min_score:
            return Classification(UNKNOWN, p, rejection_reason(c.label, p, self.config.min_score))
        return Classification(c.label, p)

    def uncalibrated(self, obs: Observation, margin: bool = True) -> tuple[Classification, float]:
        """(the recogniser's label and score, unless the handle piece is too long for it
        (size_gate), shows a mounting at both ends, which rules out a lever (mount_ends), a
        grip longer than wide, which rules out a knob (roundness), or runs out of view (a lever or
        knob label, or any label on a piece smaller than any handle):
        then the most probable type it can be (the size alone deciding when it leaves
        one type: size_gate.given), or UNKNOWN with the reason; the
        label's probability margin over the next type it can be (calibration.margin_of), the
        score when the recogniser has no probabilities, NaN when not asked for)."""
        # A cloud without colours has no colour cue (None: a stored observation, as measured).
        colour = obs.cloud is None or obs.cloud.colors is not None
        labels, scores = self.predict(obs.descriptor[None], obs.features[None], colour)
        label, score = str(labels[0]), float(scores[0])
        if label == UNKNOWN:
            return Classification(label, score), math.nan
        span = float(obs.cuboid.extents[0])
        sigma = 0.0 if obs.noise is None else float(obs.noise.sigma(max(float(obs.cuboid.center[2]), 0.0)))
        horizontal = abs(float(obs.cuboid.rotation[:, 0] @ np.asarray(obs.up, dtype=np.float64))) < HORIZONTAL_COS
        mounted = mounting_types(getattr(obs, "mount_ends", None), self._both_ends_share)
        sized = possible_types(span, sigma, horizontal, mounted)
        elongation, footprint = _grip_shape(obs)
        allowed = round_allows(elongation, sigma, footprint, sized)
        clipped = getattr(obs.handle, "clipped", False)
        if clipped and too_small(span, sigma):
            return Classification(UNKNOWN, 0.0, f"the handle runs out of view at the image's border: its visible "
                                                f"{span:.3f} m is smaller than any handle (toolkit/priors.py), "
                                                f"too little to tell its type"), math.nan
        if label in allowed and label in ROTATABLE and clipped:
            # A piece running out of view is longer than it shows, by how much the view cannot
            # tell: the classifier's leftovers on the bars are no evidence for one either (the
            # score calibration, fitted on whole handles, reads them as it reads a whole bar's).
            return Classification(UNKNOWN, 0.0, f"the handle runs out of view at the image's border: its "
                                                f"visible {span:.2f} m cannot tell a {label} from a bar"), math.nan
        got = None
        if label not in allowed or margin:
            proba = getattr(self.recogniser, "predict_proba", None)
            got = proba(obs.descriptor[None], obs.features[None], colour) if proba is not None else None
        if label not in allowed:
            if got is not None:
                got = (got[0], given(got[0], got[1][0], allowed)[None])
            other, p = gate(got[0], got[1][0], allowed) if got is not None else (None, 0.0)
            if other is None:
                why = (f"both its ends show a mounting, which no {label} has" if label not in mounted
                       else f"its grip is longer than wide, which no {label} is" if label in sized
                       else f"the handle is {span:.2f} m long, longer than any {label}")
                return Classification(UNKNOWN, 0.0, f"{why} (toolkit/priors.py), and no other type fits"), math.nan
            label, score = other, p
        if not margin:
            return Classification(label, score), math.nan
        return Classification(label, score), score if got is None else margin_of(got[0], got[1][0], label, allowed)


def _grip_shape(obs: Observation) -> tuple[float, float]:
    """(roundness.grip_elongation of the observation's handle, one pixel's size at it (m, 0 for
    a cloud that is not organised)); (NaN, 0) for a handle without points."""
    handle = obs.handle
    if getattr(handle, "points", None) is None or getattr(handle, "heights", None) is None:
        return math.nan, 0.0
    foot = max(float(obs.cuboid.center[2]), 0.0) * obs.pixel_pitch()
    foot = foot if math.isfinite(foot) else 0.0
    return grip_elongation(handle.points, handle.heights, obs.door.normal, foot), foot
