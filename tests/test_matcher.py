"""VFHMatcher and chi2_distances: hand-computed distances, voting, rejection, sklearn API."""
from __future__ import annotations

import numpy as np
import pytest
from sklearn.base import clone

from toolkit.recognition.matcher import UNKNOWN, VFHMatcher, chi2_distances


def _library(rng, per_class: int = 10, d: int = 308):
    """Three well separated classes of non-negative histograms with small noise."""
    centres = rng.random((3, d)) * 10
    X = np.concatenate([c + rng.random((per_class, d)) * 0.1 for c in centres]).astype(np.float32)
    y = np.repeat(np.array(["lever", "knob", "bar"]), per_class)
    return X, y, centres


@pytest.fixture
def rng():
    return np.random.default_rng(3)


def test_chi2_hand_computed_three_bins():
    a = np.array([[1.0, 0.0, 2.0]])
    b = np.array([[3.0, 0.0, 2.0], [0.0, 0.0, 0.0]])
    # (1-3)²/4 + (bin with a+b = 0 skipped) + 0/4 = 1;  1²/1 + 2²/2 = 3 (no factor ½).
    np.testing.assert_allclose(chi2_distances(a, b), [[1.0, 3.0]])
    np.testing.assert_allclose(chi2_distances(a.astype(np.float32), b.astype(np.float32)), [[1.0, 3.0]], rtol=1e-6)


def test_chi2_matches_direct_formula_and_is_symmetric(rng):
    A = rng.random((7, 20))
    B = rng.random((9, 20))
    A[:, :4] = 0
    B[:, 2:6] = 0
    s = A[:, None, :] + B[None, :, :]
    terms = np.divide((A[:, None, :] - B[None, :, :]) ** 2, s, out=np.zeros_like(s), where=s > 0)
    expected = terms.sum(axis=2)
    D = chi2_distances(A, B)
    assert D.shape == (7, 9) and D.dtype == np.float64
    np.testing.assert_allclose(D, expected, rtol=1e-12)
    np.testing.assert_allclose(chi2_distances(B, A), D.T, rtol=1e-12)
    np.testing.assert_allclose(np.diag(chi2_distances(A, A)), 0.0, atol=0)


def test_chi2_rejects_bad_input():
    with pytest.raises(ValueError, match="negative"):
        chi2_distances(np.array([[-1.0, 1.0]]), np.array([[1.0, 1.0]]))
    with pytest.raises(ValueError, match="bins per row"):
        chi2_distances(np.ones((2, 3)), np.ones((2, 4)))
    with pytest.raises(ValueError, match="NaN"):
        chi2_distances(np.array([[np.nan, 1.0]]), np.ones((1, 2)))


def test_nearest_neighbour_of_training_entry_is_itself(rng):
    X, y, _ = _library(rng)
    m = VFHMatcher().fit(X, y)
    dist, idx = m.kneighbors(X)
    assert dist.shape == idx.shape == (len(X), 6)
    np.testing.assert_array_equal(idx[:, 0], np.arange(len(X)))
    np.testing.assert_array_equal(dist[:, 0], 0.0)
    assert (np.diff(dist, axis=1) >= 0).all()
    np.testing.assert_array_equal(m.predict(X), y)
    assert m.score(X, y) == 1.0


def test_kneighbors_agrees_with_full_sort(rng):
    X, y, _ = _library(rng)
    m = VFHMatcher(n_neighbors=4).fit(X, y)
    Q = X[::5] + 0.05
    dist, idx = m.kneighbors(Q)
    full = chi2_distances(Q, X)
    np.testing.assert_array_equal(idx, np.argsort(full, axis=1, kind="stable")[:, :4])
    np.testing.assert_allclose(dist, np.sort(full, axis=1)[:, :4])


def test_k_larger_than_library_is_clamped(rng):
    X, y, _ = _library(rng, per_class=1)
    dist, idx = VFHMatcher(n_neighbors=6).fit(X, y).kneighbors(X[:1])
    assert idx.shape == (1, 3)


def test_rejection_beyond_threshold(rng):
    X, y, centres = _library(rng)
    m = VFHMatcher().fit(X, y)
    near = centres[0] + 0.05
    far = centres[0] + 5.0
    d_near = m.kneighbors([near])[0][0, 0]
    d_far = m.kneighbors([far])[0][0, 0]
    m.set_params(reject_threshold=(d_near + d_far) / 2)
    pred = m.predict(np.array([near, far]))
    assert list(pred) == ["lever", UNKNOWN]
    assert pred.dtype.kind == "U"
    assert m.score(np.array([near, far]), ["lever", "lever"]) == 0.5


def test_rejection_with_integer_labels_gives_object_array(rng):
    X, _, centres = _library(rng)
    y = np.repeat([1, 2, 3], 10)
    m = VFHMatcher(reject_threshold=0.0).fit(X, y)
    pred = m.predict(np.array([X[0], centres[1] + 3.0]))
    assert pred.dtype == object and list(pred) == [1, UNKNOWN]


def test_predict_proba_rows_sum_to_one(rng):
    X, y, _ = _library(rng)
    for weights in ("distance", "uniform"):
        m = VFHMatcher(n_neighbors=15, weights=weights).fit(X, y)
        Q = np.abs(X[::3] + rng.normal(0, 0.5, size=X[::3].shape)).astype(np.float32)
        proba = m.predict_proba(Q)
        assert proba.shape == (len(Q), 3)
        np.testing.assert_allclose(proba.sum(axis=1), 1.0)
        np.testing.assert_array_equal(m.classes_[np.argmax(proba, axis=1)], m.predict(Q))


def test_distance_weighting_versus_uniform():
    # One very close "a", two farther "b": weighted votes pick "a", plain majority "b".
    X = np.array([[1.0, 0.0], [0.0, 1.0], [0.1, 1.0]])
    y = np.array(["a", "b", "b"])
    q = np.array([[0.95, 0.05]])
    assert VFHMatcher(n_neighbors=3).fit(X, y).predict(q)[0] == "a"
    assert VFHMatcher(n_neighbors=3, weights="uniform").fit(X, y).predict(q)[0] == "b"


def test_exact_match_takes_whole_vote():
    X = np.array([[1.0, 0.0], [0.9, 0.1], [0.8, 0.2]])
    y = np.array(["a", "b", "b"])
    proba = VFHMatcher(n_neighbors=3).fit(X, y).predict_proba(X[:1])
    np.testing.assert_array_equal(proba, [[1.0, 0.0]])


@pytest.mark.parametrize("distance", ["l1", "euclidean"])
def test_other_distances(rng, distance):
    X, y, _ = _library(rng)
    m = VFHMatcher(distance=distance).fit(X, y)
    assert m.score(X + 0.01, y) == 1.0


def test_sklearn_clone_and_params_round_trip(rng):
    m = VFHMatcher(n_neighbors=3, distance="l1", reject_threshold=2.5, weights="uniform")
    params = m.get_params()
    assert params == {"n_neighbors": 3, "distance": "l1", "reject_threshold": 2.5, "weights": "uniform"}
    c = clone(m)
    assert c is not m and c.get_params() == params
    assert VFHMatcher().set_params(**params).get_params() == params
    X, y, _ = _library(rng)
    fitted = VFHMatcher().fit(X, y)
    assert not hasattr(clone(fitted), "X_fit_")


def test_deterministic(rng):
    X, y, _ = _library(rng)
    Q = np.abs(X + rng.normal(0, 1.0, size=X.shape)).astype(np.float32)
    runs = [VFHMatcher(n_neighbors=6).fit(X, y) for _ in range(2)]
    a = [runs[0].kneighbors(Q), runs[0].predict(Q), runs[0].predict_proba(Q)]
    b = [runs[1].kneighbors(Q), runs[1].predict(Q), runs[1].predict_proba(Q)]
    np.testing.assert_array_equal(a[0][0], b[0][0])
    np.testing.assert_array_equal(a[0][1], b[0][1])
    np.testing.assert_array_equal(a[1], b[1])
    np.testing.assert_array_equal(a[2], b[2])


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: VFHMatcher(n_neighbors=0).fit(np.ones((2, 3)), [1, 2]), "n_neighbors"),
        (lambda: VFHMatcher(distance="cosine").fit(np.ones((2, 3)), [1, 2]), "distance must be"),
        (lambda: VFHMatcher(weights="rank").fit(np.ones((2, 3)), [1, 2]), "weights must be"),
        (lambda: VFHMatcher(reject_threshold=-1).fit(np.ones((2, 3)), [1, 2]), "reject_threshold"),
        (lambda: VFHMatcher().fit(np.ones((2, 3)), [1, 2, 3]), "y must have shape"),
        (lambda: VFHMatcher().fit(np.ones(3), [1]), "2-D"),
        (lambda: VFHMatcher().fit(np.ones((2, 3)), ["a", UNKNOWN]), "reserved"),
        (lambda: VFHMatcher().predict(np.ones((1, 3))), "not fitted"),
        (lambda: VFHMatcher().fit(np.ones((2, 3)), [1, 2]).predict(np.ones((1, 4))), "bins per row"),
    ],
)
def test_errors_are_one_line(make, match):
    with pytest.raises(ValueError, match=match) as info:
        make()
    assert "\n" not in str(info.value)


def test_chi2_tiles_cover_large_libraries(rng):
    A = rng.random((3, 10)).astype(np.float32)
    B = rng.random((1300, 10)).astype(np.float32)
    expected = (((A[:, None, :] - B[None]) ** 2) / (A[:, None, :] + B[None])).sum(axis=2)
    np.testing.assert_allclose(chi2_distances(A, B), expected, rtol=1e-5)


def test_calibrated_classifier_scores_follow_the_evidence():
    from toolkit.recognition.library import calibrated, make_classifier
    rng = np.random.default_rng(0)
    # Two types told apart by their cue columns only (after the 353 histogram columns).
    X = rng.normal(size=(300, 361))
    y = np.where(np.arange(300) < 150, "knob", "lever")
    X[150:, 353:] += 3.0
    clf = calibrated(make_classifier("svc", n_samples=len(X)), y).fit(X, y)
    probe = rng.normal(size=(3, 361))
    probe[1, 353:] += 3.0
    probe[2, 353:] += 1.5  # half way: no evidence either way
    p = clf.predict_proba(probe)
    assert list(clf.classes_) == ["knob", "lever"]
    assert p[0, 0] > 0.9 and p[1, 1] > 0.9
    assert 0.2 < p[2, 0] < 0.8
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    # A type with one entry leaves nothing to calibrate on: the classifier stays as it is.
    plain = make_classifier("svc", n_samples=len(X))
    assert calibrated(plain, np.array(["knob"] * 299 + ["lever"])) is plain
