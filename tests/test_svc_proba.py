"""svc_proba.fast_proba: the calibrated SVC's probabilities, the same bits as scikit-learn's
predict_proba, on the shipped library's entries; None for other classifiers or inputs."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.ensemble import RandomForestClassifier

from toolkit.recognition.config import DEFAULT_LIBRARY
from toolkit.recognition.library import VFHLibrary, calibrated, make_classifier
from toolkit.recognition.recognisers.svc_proba import fast_proba


@pytest.fixture(scope="module")
def library():
    return VFHLibrary.load(DEFAULT_LIBRARY)


def _fitted(features, labels, rows):
    clf = calibrated(make_classifier("svc", n_samples=len(rows)), labels[rows])
    return clf.fit(features[rows], labels[rows])


@pytest.mark.parametrize("columns", ["all", "without_colour"])
def test_same_bits_as_scikit_learn(library, columns):
    rng = np.random.default_rng(0)
    n = len(library.features)
    cols = library.features.shape[1] if columns == "all" else library.features.shape[1] - 4
    fit_rows = rng.choice(n, 300, replace=False)
    feats = library.features[:, :cols]
    clf = _fitted(feats, library.labels, fit_rows)
    queries = rng.choice(n, 50, replace=False)
    for i in queries:
        for x in (feats[i:i + 1], feats[i:i + 1].astype(np.float64)):
            got = fast_proba(clf, x)
            want = clf.predict_proba(x)
            assert got is not None and got.dtype == want.dtype and got.shape == want.shape
            assert np.array_equal(got, want), (i, got, want)


def test_two_types_same_bits(library):
    keep = np.flatnonzero(np.isin(library.labels, ["lever", "knob"]))
    rows = keep[np.random.default_rng(1).choice(len(keep), 200, replace=False)]
    clf = _fitted(library.features, library.labels, rows)
    for i in keep[:30]:
        x = library.features[i:i + 1]
        assert np.array_equal(fast_proba(clf, x), clf.predict_proba(x))


def test_other_classifiers_and_inputs_are_left_to_scikit_learn(library):
    rows = np.arange(0, len(library.features), 10)
    forest = RandomForestClassifier(n_estimators=5, random_state=0).fit(library.features[rows], library.labels[rows])
    assert fast_proba(forest, library.features[:1]) is None
    svc = _fitted(library.features, library.labels, rows)
    assert fast_proba(svc, library.features[:3]) is None  # more rows than the shortcut takes
    assert fast_proba(svc, library.features[0]) is None  # not (rows, columns)
    assert fast_proba(svc, library.features[:1, :-2]) is None  # not the fitted columns
