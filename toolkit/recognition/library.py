"""The handle library the recogniser matches against, stored as one .npz file.

Per entry (one training scan): its VFH (308,), the combined feature vector (VFH, the VFH
size block, cuboid extents, standoff from the door, uprightness, the mounting's relief at
the two ends; named blocks of toolkit.recognition.feature_schema.FEATURE_SCHEMA), its handle type, the
ground truth carried by the template rule (rotation centre and grasp point in template
coordinates of the entry's own cuboid, length / extent 1, grip radius; for knobs, how far
the widest slice of the revolution fit stands above the true centre, and the footprint of
one pixel at the centre's depth in that scan) and its scan id.
Provenance (dataset, split, config, date) is kept as a JSON string, and so is the optional score
calibration (recognition.calibration.ScoreCalibrator.to_dict; absent: the recogniser's own score).
"""
from __future__ import annotations

import json
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from sklearn.calibration import CalibratedClassifierCV
from sklearn.compose import ColumnTransformer
from sklearn.decomposition import PCA
from sklearn.ensemble import HistGradientBoostingClassifier, RandomForestClassifier
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import FunctionTransformer, StandardScaler
from sklearn.svm import SVC

from ..errors import InputError
from ..priors import HANDLE_TYPES
from ..io.inputs import check_npz_headers, regular_file
from ..io.output import replacing
from .calibration import ScoreCalibrator
from .feature_schema import FEATURE_SCHEMA
from .matcher import VFHMatcher

FORMAT_VERSION = 1
# Provenance keys doorkit writes and the types their values must have (others are kept as they are).
_PROVENANCE = {"dataset": (str,), "split": (str, type(None)), "sensors": (list, type(None)), "scans": (int,),
               "skipped": (int,), "errors": (list,), "built": (str,), "config": (dict,), "template_up": (bool,)}
_ARRAYS = ("descriptors", "features", "labels", "scan_ids", "rc_template", "gp_template",
           "length_ratio", "grip_radius")
_OPTIONAL = ("widest_offset", "widest_footprint", "handle_sigma")  # absent from libraries built before it: NaN
# Entry keys of library_entry and the library's array names.
_ENTRY_KEYS = {"descriptor": "descriptors", "features": "features", "label": "labels", "rc_template": "rc_template",
               "gp_template": "gp_template", "length_ratio": "length_ratio", "grip_radius": "grip_radius",
               "widest_offset": "widest_offset", "widest_footprint": "widest_footprint",
               "handle_sigma": "handle_sigma"}


HISTOGRAM_FEATURES = FEATURE_SCHEMA.leading_width(("vfh", "vfh_size"))  # the VFH and its size block
HISTOGRAM_COMPONENTS = 30  # principal components the histograms are reduced to for the SVC
CUE_WEIGHT = 2.0  # weight of the standardised scale cues against the histogram components


def _weighted(z, weight):
    return z * weight


def make_classifier(kind: str = "svc", random_state: int = 0, n_samples: int | None = None):
    """The scikit-learn classifier of the 'combined' recogniser: standardised features into
    an RBF SVC (default), a random forest or histogram gradient boosting.

    For the SVC the 353 histogram bins are reduced to HISTOGRAM_COMPONENTS principal
    components and the few other cues (extents, standoff, uprightness, end relief) weighted
    by CUE_WEIGHT: left as they are, the bins swamp the cues in the RBF distance (measured
    on the standard dataset, scale cues only: 95.3 % test / 94.8 % test_unseen accuracy
    without, 96.0 % / 96.5 % with).
    n_samples: size of the training set, so that a small library asks for no more
    components than it has entries."""
    if kind == "svc":
        components = HISTOGRAM_COMPONENTS if n_samples is None else max(1, min(HISTOGRAM_COMPONENTS, n_samples - 1))
        hist = slice(0, HISTOGRAM_FEATURES)
        cues = slice(HISTOGRAM_FEATURES, None)
        reduce = ColumnTransformer([
            ("histograms", PCA(components, random_state=random_state), hist),
            ("cues", FunctionTransformer(_weighted, kw_args={"weight": CUE_WEIGHT}), cues)])
        return make_pipeline(StandardScaler(), reduce, SVC(C=10.0, gamma="scale"))
    if kind == "random_forest":
        return RandomForestClassifier(n_estimators=200, random_state=random_state)
    if kind == "hist_gb":
        return HistGradientBoostingClassifier(random_state=random_state)
    raise InputError(f"unknown classifier {kind!r} (svc, random_forest, hist_gb)")


CALIBRATION_FOLDS = 5


def calibration_folds(labels: np.ndarray) -> int:
    """Folds for calibrating on these labels: CALIBRATION_FOLDS, fewer when a type has
    fewer entries, 0 when a type has fewer than 2 (nothing to calibrate on)."""
    smallest = int(np.unique(np.asarray(labels), return_counts=True)[1].min())
    return 0 if smallest < 2 else min(CALIBRATION_FOLDS, smallest)


def calibrated(classifier, labels: np.ndarray):
    """The classifier wrapped to give calibrated probabilities (Platt's sigmoid fitted on
    out-of-fold decision values over calibration_folds(labels) folds, then the classifier
    refitted on all entries): predict_proba scores a type, where an SVC alone has no
    probabilities. Unwrapped when there are no folds to calibrate on."""
    folds = calibration_folds(labels)
    if folds == 0:
        return classifier
    return CalibratedClassifierCV(classifier, method="sigmoid", cv=folds, ensemble=False)


@dataclass
class VFHLibrary:
    """descriptors (n, 308) float32 VFH; features (n, F) float32 combined features;
    labels (n,) str handle types; scan_ids (n,) str; rc_template, gp_template (n, 3)
    template coordinates (NaN rows: no rotation centre); length_ratio (n,); grip_radius (n,)
    metres; widest_offset (n,) metres, NaN but for knobs; widest_footprint (n,) metres, one pixel's
    footprint at the knob centre's depth in the entry's scan, NaN but for knobs; handle_sigma (n,)
    metres, the depth noise σ at the handle's median depth in the entry's scan (Observation.handle_noise),
    NaN when unknown; provenance: dict; calibration: the score calibration map
    (ScoreCalibrator.to_dict) or None."""

    descriptors: np.ndarray
    features: np.ndarray
    labels: np.ndarray
    scan_ids: np.ndarray
    rc_template: np.ndarray
    gp_template: np.ndarray
    length_ratio: np.ndarray
    grip_radius: np.ndarray
    provenance: dict = field(default_factory=dict)
    widest_offset: np.ndarray | None = None
    widest_footprint: np.ndarray | None = None
    handle_sigma: np.ndarray | None = None
    calibration: dict | None = None

    def __post_init__(self) -> None:
        self.descriptors = np.asarray(self.descriptors, dtype=np.float32).reshape(-1, 308)
        n = len(self.descriptors)
        self.features = np.asarray(self.features, dtype=np.float32).reshape(n, -1)
        self.labels = np.asarray(self.labels, dtype=str)
        self.scan_ids = np.asarray(self.scan_ids, dtype=str)
        self.rc_template = np.asarray(self.rc_template, dtype=np.float64).reshape(n, 3)
        self.gp_template = np.asarray(self.gp_template, dtype=np.float64).reshape(n, 3)
        self.length_ratio = np.asarray(self.length_ratio, dtype=np.float64).reshape(n)
        self.grip_radius = np.asarray(self.grip_radius, dtype=np.float64).reshape(n)
        for name in _OPTIONAL:
            a = getattr(self, name)
            setattr(self, name, np.full(n, np.nan) if a is None else np.asarray(a, dtype=np.float64).reshape(n))
        if self.labels.shape != (n,) or self.scan_ids.shape != (n,):
            raise InputError("library: labels and scan_ids must have one entry per descriptor")
        self._check(n)
        self._cache: dict = {}

    def _check(self, n: int) -> None:
        """InputError for contents the matchers would fail on or pass on as answers."""
        if n == 0:
            raise InputError("library: no entries")
        for name in ("descriptors", "features"):
            bad = ~np.isfinite(getattr(self, name)).all(axis=1)
            if bad.any():
                raise InputError(f"library: {name} of {int(bad.sum())} entries are not finite "
                                 f"(first: {self.scan_ids[bad][0][:60]!r})")
        for name in ("rc_template", "gp_template", "length_ratio", "grip_radius") + _OPTIONAL:
            if np.isinf(getattr(self, name)).any():  # NaN is "none" for these, infinity nothing
                raise InputError(f"library: {name} holds infinite values")
        unknown = sorted(set(self.labels.tolist()) - set(HANDLE_TYPES))
        if unknown:
            raise InputError(f"library: unknown handle types {', '.join(repr(u[:40]) for u in unknown[:5])} "
                             f"(known: {', '.join(HANDLE_TYPES)})")
        if self.calibration is not None:
            try:
                ScoreCalibrator.from_dict(self.calibration)
            except (ValueError, KeyError, TypeError, AttributeError) as e:
                raise InputError(f"library: unusable score calibration ({e})") from None
        if not isinstance(self.provenance, dict):
            raise InputError(f"library: provenance is a {type(self.provenance).__name__}, not a mapping")
        for key, types in _PROVENANCE.items():
            value = self.provenance.get(key)
            if key in self.provenance and (not isinstance(value, types) or
                                           (isinstance(value, bool) and bool not in types)):
                raise InputError(f"library: provenance {key} is a {type(value).__name__}, "
                                 f"not {' or '.join(t.__name__ for t in types)}")

    @classmethod
    def from_entries(cls, entries: list[dict], scan_ids, provenance: dict) -> "VFHLibrary":
        """The library of entries made by toolkit.recognition.pipeline.library_entry, whose
        templates sign axis 2 along world up (provenance "template_up"; libraries without
        it are read the older way)."""
        return cls(scan_ids=scan_ids, provenance={**provenance, "template_up": True},
                   **{name: np.stack([np.asarray(e[key]) for e in entries]) for key, name in _ENTRY_KEYS.items()})

    def __len__(self) -> int:
        return len(self.descriptors)

    def save(self, path: str | Path) -> Path:
        """Write one compressed .npz (no pickles). Returns the path."""
        path = Path(path)
        with replacing(path) as tmp, open(tmp, "wb") as f:
            # A file object, so that the file is `path` itself (a name gets .npz appended).
            np.savez_compressed(f, format_version=np.array(FORMAT_VERSION),
                                provenance=np.array(json.dumps(self.provenance, default=str)),
                                **({} if self.calibration is None else
                                   {"calibration": np.array(json.dumps(self.calibration))}),
                                **{k: getattr(self, k) for k in _ARRAYS + _OPTIONAL})
        return path

    @classmethod
    def load(cls, path: str | Path) -> "VFHLibrary":
        """Read a library written by save; InputError with the reason otherwise."""
        path = regular_file(path, "library file")
        check_npz_headers(path, points_limited=False)  # entries are not points: bytes alone
        try:
            with np.load(path, allow_pickle=False) as z:
                missing = [k for k in _ARRAYS if k not in z.files]
                if missing:
                    raise InputError(f"{path}: not a doorkit library (missing {', '.join(missing)})")
                arrays = {k: z[k] for k in _ARRAYS + _OPTIONAL if k in z.files}
                for k, a in arrays.items():
                    if a.dtype.kind not in ("U" if k in ("labels", "scan_ids") else "fiub"):
                        raise InputError(f"{path}: library array {k} has dtype {a.dtype}")
                prov = json.loads(str(z["provenance"])) if "provenance" in z.files else {}
                cal = json.loads(str(z["calibration"])) if "calibration" in z.files else None
        except InputError:
            raise
        except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as e:
            raise InputError(f"{path}: cannot read library ({(str(e).splitlines() or [type(e).__name__])[0]})") from None
        try:
            return cls(provenance=prov, calibration=cal, **arrays)
        except InputError as e:
            raise InputError(f"{path}: {e}") from None
        except ValueError as e:  # arrays of mismatched lengths
            raise InputError(f"{path}: inconsistent library arrays ({(str(e).splitlines() or ['?'])[0]})") from None

    def matcher(self, n_neighbors: int = 6, reject_threshold: float | None = None) -> VFHMatcher:
        """A VFHMatcher fitted on the descriptors (cached per parameters)."""
        key = ("vfh_nn", n_neighbors, reject_threshold)
        if key not in self._cache:
            self._cache[key] = VFHMatcher(n_neighbors=n_neighbors, reject_threshold=reject_threshold).fit(
                self.descriptors, self.labels)
        return self._cache[key]

    def classifier(self, kind: str = "svc", columns: int | None = None):
        """The combined-feature classifier fitted on the features, or on their leading
        `columns` only (cached; fitted at first use because the .npz stores data, not
        pickled models); the SVC calibrated (see `calibrated`)."""
        columns = self.features.shape[1] if columns is None else int(columns)
        key = ("combined", kind, columns)
        if key not in self._cache:
            if len(np.unique(self.labels)) < 2:
                raise InputError("library: the combined classifier needs at least two handle types")
            n = len(self.features)
            folds = calibration_folds(self.labels) if kind == "svc" else 0  # forests have probabilities
            # A calibration fold trains on fewer entries (stratified: a few fewer again).
            n_fit = n - (-(-n // folds) + len(np.unique(self.labels))) if folds else n
            clf = make_classifier(kind, n_samples=max(n_fit, 2))
            if folds:
                clf = calibrated(clf, self.labels)
            self._cache[key] = clf.fit(self.features[:, :columns], self.labels)
        return self._cache[key]

    def extents(self) -> np.ndarray:
        """(n, 3) each entry's handle cuboid extents along axes 1-3 (m), read from its
        features' extents block (decimetres)."""
        return self.features[:, FEATURE_SCHEMA.columns("extents")].astype(np.float64) / 10.0

    def summary(self) -> dict[str, int]:
        """Entries per handle type."""
        types, counts = np.unique(self.labels, return_counts=True)
        return dict(zip(types.tolist(), counts.tolist()))
