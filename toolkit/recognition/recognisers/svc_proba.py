"""The calibrated SVC's probabilities (library.make_classifier + library.calibrated) of a few
rows, computed by the same numpy and libsvm operations as scikit-learn's predict_proba but
without its per-call input checks, output wrappers and label encoding: on one scan those cost
ten times the prediction itself. The results are the same bits (tests/test_svc_proba.py
compares them with scikit-learn's on the shipped library's entries).

Only the fitted layout the library builds is taken: CalibratedClassifierCV (sigmoid, one
calibrated classifier) over Pipeline(StandardScaler, ColumnTransformer of a PCA and a
FunctionTransformer without validation, SVC with a built-in kernel); `fast_proba` answers None
for anything else, for the caller to use scikit-learn's own.
"""
from __future__ import annotations

import numpy as np
from scipy.special import expit
from sklearn.calibration import CalibratedClassifierCV
from sklearn.compose import ColumnTransformer
from sklearn.decomposition import PCA
from sklearn.pipeline import Pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler
from sklearn.svm import SVC

# Private names of scikit-learn: a release without them leaves every call to scikit-learn's own.
try:
    from sklearn.calibration import _SigmoidCalibration
    from sklearn.utils.multiclass import _ovr_decision_function
except ImportError:  # pragma: no cover - depends on the installed release
    _SigmoidCalibration = _ovr_decision_function = None

# The rows up to which the shortcut is taken: beyond a few, scikit-learn's checks cost little
# per row, and its matrix products may take other (blocked) paths.
MAX_ROWS = 1


def _layout(clf):
    """(scaler, [(transformer, columns)], svc, calibrators, classes, estimator classes) of a
    fitted classifier of the layout the module takes, else None."""
    if _SigmoidCalibration is None or _ovr_decision_function is None:
        return None
    if not isinstance(clf, CalibratedClassifierCV) or len(getattr(clf, "calibrated_classifiers_", ())) != 1:
        return None
    cc = clf.calibrated_classifiers_[0]
    pipe = cc.estimator
    if cc.method != "sigmoid" or not all(type(c) is _SigmoidCalibration for c in cc.calibrators):
        return None
    if not isinstance(pipe, Pipeline) or len(pipe.steps) != 3:
        return None
    (_, scaler), (_, ct), (_, svc) = pipe.steps
    if type(scaler) is not StandardScaler or type(ct) is not ColumnTransformer or type(svc) is not SVC:
        return None
    if not hasattr(svc, "_dense_decision_function"):
        return None
    if ct.sparse_output_ or ct.transformer_weights or callable(svc.kernel) or svc._sparse:
        return None
    parts = []
    for name, trans, cols in ct.transformers_:
        if name == "remainder" and trans == "drop":
            continue
        if not isinstance(cols, slice):
            return None
        if type(trans) is PCA and not trans.whiten:
            parts.append((trans, cols))
        elif type(trans) is FunctionTransformer and not trans.validate:
            parts.append((trans, cols))
        else:
            return None
    return scaler, parts, svc, cc.calibrators, np.asarray(cc.classes), np.asarray(pipe.classes_)


def fast_proba(clf, x: np.ndarray) -> np.ndarray | None:
    """clf.predict_proba(x) (m, C) for x (m <= MAX_ROWS, columns) of finite numbers, or None
    when clf is not of the layout above or x is not such an input."""
    x = np.asarray(x)
    if x.ndim != 2 or not 1 <= len(x) <= MAX_ROWS or x.dtype not in (np.float32, np.float64):
        return None
    layout = _layout(clf)
    if layout is None:
        return None
    scaler, parts, svc, calibrators, classes, est_classes = layout
    if x.shape[1] != scaler.n_features_in_:
        return None
    # StandardScaler.transform: a copy in the input's float type, centred then scaled in place.
    X = x.copy()
    if scaler.with_mean:
        X -= scaler.mean_.astype(X.dtype)
    if scaler.with_std:
        X /= scaler.scale_.astype(X.dtype)
    # ColumnTransformer.transform: each transformer on its columns, side by side.
    out = []
    for trans, cols in parts:
        Xc = X[:, cols]
        if isinstance(trans, PCA):
            t = Xc @ trans.components_.T
            t -= trans.mean_.reshape(1, -1) @ trans.components_.T
            out.append(t)
        else:
            out.append(trans.func(Xc, **(trans.kw_args or {})) if trans.func is not None else Xc)
    X = np.hstack(out)
    # SVC.decision_function: libsvm's one-vs-one values, turned one-vs-rest.
    X = np.ascontiguousarray(X, dtype=np.float64)
    if X.shape[1] != svc.n_features_in_:
        return None
    dec = svc._dense_decision_function(X)
    if len(svc.classes_) == 2:
        dec = -dec.ravel()
    elif svc.decision_function_shape == "ovr":
        dec = _ovr_decision_function(dec < 0, -dec, len(svc.classes_))
    if dec.ndim == 1:
        dec = dec.reshape(-1, 1)
    # _CalibratedClassifier.predict_proba: each class's sigmoid, normalised.
    n_classes = len(classes)
    proba = np.zeros((len(X), n_classes))
    positions = np.searchsorted(np.unique(classes), est_classes)  # LabelEncoder's codes
    for class_idx, this_pred, cal in zip(positions, dec.T, calibrators):
        if n_classes == 2:
            class_idx += 1
        proba[:, class_idx] = expit(-(cal.a_ * this_pred + cal.b_))
    if n_classes == 2:
        proba[:, 0] = 1.0 - proba[:, 1]
    else:
        denominator = np.sum(proba, axis=1)[:, np.newaxis]
        uniform = np.full_like(proba, 1 / n_classes)
        proba = np.divide(proba, denominator, out=uniform, where=denominator != 0)
    proba[(1.0 < proba) & (proba <= 1.0 + 1e-5)] = 1.0
    # CalibratedClassifierCV.predict_proba: the mean over its one calibrated classifier.
    mean = np.zeros((len(X), n_classes))
    mean += proba
    mean /= 1
    return mean
