"""Nearest-neighbour recognition of VFH descriptors against a labelled library.

As in PCL's VFH recognition tutorial: brute-force k nearest neighbours under the
chi-square distance in FLANN's form, sum over bins of (a - b)² / (a + b) for the bins
with a + b > 0 (no factor ½), k = 6, and an optional distance threshold beyond which a
query is rejected as "unknown".
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist
from sklearn.base import BaseEstimator, ClassifierMixin

UNKNOWN = "unknown"
DISTANCES = ("chi2", "l1", "euclidean")
WEIGHTS = ("distance", "uniform")

# Elements of one (rows, cols, d) temporary: 256 K (1 MB in float32) stays in cache.
_TILE_ELEMENTS = 262_144
_TILE_COLS = 512


def _as_histograms(X, name: str, n_features: int | None = None, nonnegative: bool = False) -> np.ndarray:
    X = np.asarray(X)
    if X.dtype != np.float32:
        X = X.astype(np.float64, copy=False)
    if X.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array (n_samples, n_bins), got shape {X.shape}")
    if len(X) == 0:
        raise ValueError(f"{name} is empty")
    if n_features is not None and X.shape[1] != n_features:
        raise ValueError(f"{name} has {X.shape[1]} bins per row, the library has {n_features}")
    if not np.isfinite(X).all():
        raise ValueError(f"{name} contains NaN or inf")
    if nonnegative and (X < 0).any():
        raise ValueError(f"{name} has negative bins; the chi-square distance needs histograms (>= 0)")
    return X


def chi2_distances(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Chi-square distances between every row of A and every row of B.

    A: (m, d), B: (n, d) non-negative histograms (e.g. VFH, d = 308).
    Returns (m, n) float64, D[i, j] = sum over bins with a + b > 0 of (a - b)² / (a + b),
    with a = A[i], b = B[j] (FLANN's ChiSquareDistance, without the factor ½).
    Computed in float32 when both inputs are float32 (as VFH are), else in float64, in
    small tiles: memory stays O(m·n) for the result whatever m and n.
    """
    A = _as_histograms(A, "A", nonnegative=True)
    return Chi2Reference(B).distances(A)


class Chi2Reference:
    """chi2_distances(A, B) for one fixed set B (n, d) of histograms and many queries A: B
    checked once, and its columns of each set of used bins (the bins not empty in both A and B,
    which depend on A) gathered once. B must not change while the reference is used."""

    def __init__(self, B: np.ndarray):
        self.B = _as_histograms(B, "B", nonnegative=True)
        self._nonzero = self.B.any(axis=0)
        self._columns: dict = {}

    def distances(self, A: np.ndarray) -> np.ndarray:
        """(m, n) float64 chi-square distances of the rows of A (m, d) to those of B."""
        A = _as_histograms(A, "A", nonnegative=True)
        if A.shape[1] != self.B.shape[1]:
            raise ValueError(f"B has {self.B.shape[1]} bins per row, the library has {A.shape[1]}")
        dtype = np.result_type(A.dtype, self.B.dtype)
        # Bins empty in both sets add nothing (VFH's F4 block is usually all zero).
        used = A.any(axis=0) | self._nonzero
        key = (used.tobytes(), dtype.str)
        B = self._columns.get(key)
        if B is None:
            B = np.ascontiguousarray(self.B[:, used], dtype=dtype)
            if len(self._columns) >= 8:  # a few masks recur; others are not kept
                self._columns.clear()
            self._columns[key] = B
        A = np.ascontiguousarray(A[:, used], dtype=dtype)
        m, n = len(A), len(B)
        out = np.zeros((m, n), dtype=np.float64)
        if not used.any():
            return out
        cols = min(n, _TILE_COLS)
        rows = max(1, _TILE_ELEMENTS // (cols * A.shape[1]))
        # a + b == 0 only where a == b == 0 (non-negative bins), where (a - b)² is 0 too:
        # raising the denominator to `tiny` there makes the term 0 without a mask.
        tiny = np.finfo(dtype).tiny
        for j in range(0, n, cols):
            b = B[None, j:j + cols, :]
            for i in range(0, m, rows):
                a = A[i:i + rows, None, :]
                diff = a - b
                total = a + b
                np.square(diff, out=diff)
                np.maximum(total, tiny, out=total)
                np.divide(diff, total, out=diff)
                out[i:i + rows, j:j + cols] = diff.sum(axis=2)
        return out


class VFHMatcher(ClassifierMixin, BaseEstimator):
    """k-nearest-neighbour classifier of VFH descriptors (brute force).

    n_neighbors: k, the number of library entries that vote (clamped to the library size).
    distance: "chi2" (default, FLANN's chi-square), "l1" or "euclidean".
    reject_threshold: a query whose nearest library entry is farther than this (in the
        units of `distance`) is predicted as the string "unknown"; None never rejects.
    weights: "distance" (default): each of the k neighbours votes with weight 1/distance,
        and neighbours at distance 0, if any, take the whole vote; "uniform": one vote
        each. Equal votes go to the class that sorts first in `classes_`.

    Fitted attributes: X_fit_ (n, d) library descriptors, y_fit_ (n,) labels, classes_
    sorted distinct labels, n_features_in_ = d.
    """

    def __init__(self, n_neighbors: int = 6, distance: str = "chi2", reject_threshold: float | None = None,
                 weights: str = "distance"):
        self.n_neighbors = n_neighbors
        self.distance = distance
        self.reject_threshold = reject_threshold
        self.weights = weights

    def _check_params(self) -> None:
        if isinstance(self.n_neighbors, bool) or not isinstance(self.n_neighbors, (int, np.integer)) \
                or self.n_neighbors < 1:
            raise ValueError(f"n_neighbors must be an integer >= 1, got {self.n_neighbors!r}")
        if self.distance not in DISTANCES:
            raise ValueError(f"distance must be one of {', '.join(DISTANCES)}, got {self.distance!r}")
        if self.weights not in WEIGHTS:
            raise ValueError(f"weights must be one of {', '.join(WEIGHTS)}, got {self.weights!r}")
        if self.reject_threshold is not None and not (np.isfinite(self.reject_threshold) and self.reject_threshold >= 0):
            raise ValueError(f"reject_threshold must be None or a finite number >= 0, got {self.reject_threshold!r}")

    def fit(self, X, y) -> "VFHMatcher":
        """Store the library. X: (n, d) descriptors; y: (n,) labels (any sortable type)."""
        self._check_params()
        X = _as_histograms(X, "X", nonnegative=self.distance == "chi2")
        y = np.asarray(y)
        if y.shape != (len(X),):
            raise ValueError(f"y must have shape ({len(X)},) to match X, got {y.shape}")
        if np.any(y.astype(object) == UNKNOWN):
            raise ValueError(f"the label {UNKNOWN!r} is reserved for rejected queries")
        self.classes_, self._y_index = np.unique(y, return_inverse=True)
        self.X_fit_ = X
        self._reference = Chi2Reference(X) if self.distance == "chi2" else None
        self.y_fit_ = y
        self.n_features_in_ = X.shape[1]
        return self

    def _check_query(self, X) -> np.ndarray:
        if not hasattr(self, "X_fit_"):
            raise ValueError("VFHMatcher is not fitted: call fit(X, y) first")
        return _as_histograms(X, "X", n_features=self.n_features_in_, nonnegative=self.distance == "chi2")

    def _distances(self, X: np.ndarray) -> np.ndarray:
        if self.distance == "chi2":
            if getattr(self, "_reference", None) is None or self._reference.B is not self.X_fit_:
                self._reference = Chi2Reference(self.X_fit_)
            return self._reference.distances(X)
        return cdist(X, self.X_fit_, metric="cityblock" if self.distance == "l1" else "euclidean")

    def kneighbors(self, X, n_neighbors: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The k nearest library entries of each query.

        X: (m, d). Returns distances (m, k) float64, ascending, and indices (m, k) int64
        into the library; ties are broken deterministically (lower index first among
        the entries kept).
        """
        X = self._check_query(X)
        k = self.n_neighbors if n_neighbors is None else n_neighbors
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"n_neighbors must be an integer >= 1, got {k!r}")
        k = min(int(k), len(self.X_fit_))
        dist = self._distances(X)
        if k < dist.shape[1]:
            # Keep the k smallest (linear time), then sort only those.
            part = np.argpartition(dist, k - 1, axis=1)[:, :k]
            part.sort(axis=1)
            order = np.argsort(np.take_along_axis(dist, part, axis=1), axis=1, kind="stable")
            idx = np.take_along_axis(part, order, axis=1)
        else:
            idx = np.argsort(dist, axis=1, kind="stable")
        return np.take_along_axis(dist, idx, axis=1), idx.astype(np.int64)

    def _votes(self, dist: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """(m, n_classes) vote weights of the neighbours."""
        if self.weights == "uniform":
            w = np.ones_like(dist)
        else:
            exact = dist == 0
            with np.errstate(divide="ignore"):
                w = np.where(exact.any(axis=1, keepdims=True), exact.astype(np.float64), 1.0 / dist)
        votes = np.zeros((len(dist), len(self.classes_)))
        rows = np.repeat(np.arange(len(dist)), dist.shape[1])
        np.add.at(votes, (rows, self._y_index[idx].ravel()), w.ravel())
        return votes

    def predict_proba(self, X) -> np.ndarray:
        """(m, n_classes) share of the neighbours' votes per class of `classes_`; rows sum
        to 1. Rejection does not apply here: it only changes `predict`."""
        dist, idx = self.kneighbors(X)
        votes = self._votes(dist, idx)
        return votes / votes.sum(axis=1, keepdims=True)

    def predict(self, X) -> np.ndarray:
        """(m,) labels. With reject_threshold set, queries whose nearest library entry is
        farther than it get "unknown" (then the array is of str when the labels are str,
        else of object)."""
        dist, idx = self.kneighbors(X)
        labels = self.classes_[np.argmax(self._votes(dist, idx), axis=1)]
        if self.reject_threshold is None:
            return labels
        rejected = dist[:, 0] > self.reject_threshold
        out = labels.astype(object)
        out[rejected] = UNKNOWN
        return out.astype(str) if self.classes_.dtype.kind == "U" else out

    def score(self, X, y, sample_weight=None) -> float:
        """Accuracy of predict(X) against y (a rejected query counts as wrong)."""
        pred = self.predict(X).astype(object)
        y = np.asarray(y).astype(object)
        if y.shape != pred.shape:
            raise ValueError(f"y must have shape {pred.shape} to match X, got {y.shape}")
        hit = (pred == y).astype(np.float64)
        return float(np.average(hit, weights=sample_weight))
