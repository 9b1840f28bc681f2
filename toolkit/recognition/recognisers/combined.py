"""The combined recogniser: a classifier (VFHLibrary.classifier) on the combined features.

The feature blocks read from colour (FEATURE_SCHEMA) are left out for scans without colours:
shares imputed as 0 would read "no mounting in view" and turn pull bars on plates into
levers. A library of an older layout has the leading blocks only, and is used with those.
"""
from __future__ import annotations

import numpy as np
import sklearn

from ..feature_schema import FEATURE_SCHEMA
from ..matcher import UNKNOWN
from .svc_proba import fast_proba


class CombinedRecogniser:
    """config: RecognitionConfig (classifier: 'svc' | 'random_forest' | 'hist_gb';
    reject_threshold: the VFH chi-square distance to the nearest entry beyond which the
    handle is unknown, as in vfh_nn); library: VFHLibrary. score: the classifier's
    (calibrated) probability of the label, 1.0 for a classifier without probabilities."""

    name = "combined"

    def __init__(self, config, library):
        self.config = config
        self.library = library
        self.blocks = FEATURE_SCHEMA.present(library.features.shape[1])
        self.matcher = library.matcher(config.n_neighbors, config.reject_threshold)
        self._last = None  # (classifier, input bytes, probabilities) of the last call

    def _proba(self, clf, x: np.ndarray) -> np.ndarray:
        """clf's probabilities (m, C) of x (m, columns). The recognition stage asks for the label
        (predict) and, for the size gate and the score calibration, the probabilities of the same
        row: the last answer is kept so that the classifier runs once per scan."""
        key = (x.shape, x.dtype.str, x.tobytes())
        if self._last is None or self._last[0] is not clf or self._last[1] != key:
            # sklearn's input checks cost more than the prediction of one scan: skipped for
            # finite input only (anything else goes through them, to fail as it always did),
            # and the calibrated SVC's few rows computed without its wrappers (svc_proba).
            finite = bool(np.isfinite(x).all())
            proba = fast_proba(clf, x) if finite else None
            if proba is None:
                with sklearn.config_context(assume_finite=finite, skip_parameter_validation=True):
                    proba = clf.predict_proba(x)
            self._last = (clf, key, proba)
        return self._last[2].copy()

    def columns(self, colour: bool) -> int:
        """The leading feature columns the classifier reads (by block name)."""
        blocks = self.blocks if colour else FEATURE_SCHEMA.without_source(self.blocks, "colour")
        return FEATURE_SCHEMA.leading_width(blocks)

    def predict(self, descriptors: np.ndarray, features: np.ndarray,
                colour: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """(labels (m,), scores (m,)) of features (m, F >= the library's columns); descriptors
        (m, 308) for the reject rule."""
        columns = self.columns(colour)
        clf = self.library.classifier(self.config.classifier, columns)
        x = features[:, :columns]
        if hasattr(clf, "predict_proba"):
            proba = self._proba(clf, x)
            labels = clf.classes_[np.argmax(proba, axis=1)].astype(object)
            scores = proba.max(axis=1)
        else:
            labels, scores = clf.predict(x).astype(object), np.ones(len(x))
        if self.config.reject_threshold is not None:
            d, _ = self.matcher.kneighbors(descriptors, 1)
            labels[d[:, 0] > self.config.reject_threshold] = UNKNOWN
        return labels.astype(str), scores

    def predict_proba(self, descriptors: np.ndarray, features: np.ndarray,
                      colour: bool = True) -> tuple[np.ndarray, np.ndarray] | None:
        """(classes (C,), the classifier's probabilities (m, C)), or None for a classifier
        without probabilities."""
        columns = self.columns(colour)
        clf = self.library.classifier(self.config.classifier, columns)
        if not hasattr(clf, "predict_proba"):
            return None
        return clf.classes_.astype(str), self._proba(clf, features[:, :columns])
