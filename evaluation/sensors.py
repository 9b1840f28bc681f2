"""Per-sensor figures of a results table: the headline metrics, score calibration and the accuracy of
the recogniser's noise estimate, each depth sensor on its own.

Columns read (evaluation.schema.SENSOR_COLUMNS): `sensor` (the manifest's sensor name; a table without
it, or a null, is sensor "unknown"), `sensor_sigma_1_5m` (the sensor's true frontal depth noise σ at
1.5 m, metres, from the manifest), `noise_source` and `noise_sigma_1_5m` (the noise model the
recogniser used: where it came from and its σ at 1.5 m, metres).

Intervals resample scenes (metrics.SceneResampler), not scans: the views of one scene share door,
handle and sensor noise, so treating them as independent would make the intervals too narrow.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
import pandas as pd

from . import metrics
from .calibration import calibration_summary
from .contract import Recognition
from .metrics import SceneResampler, entry
from .schema import (NOISE_SOURCES, PRIMARY_ERRORS, STATUSES, TIMING_TOTAL, UNKNOWN_SENSOR,
                     prediction_labels)

NAN = float("nan")


# --- reading -------------------------------------------------------------------------------------

def sensor_name(value: Any) -> str:
    """A manifest's sensor value as a name: null, NaN or empty is UNKNOWN_SENSOR."""
    if value is None or (isinstance(value, float) and math.isnan(value)) or str(value).strip() == "":
        return UNKNOWN_SENSOR
    return str(value)


def sensor_labels(df: pd.DataFrame) -> pd.Series:
    """(n,) str sensor of each scan; UNKNOWN_SENSOR where the column is missing or null."""
    if "sensor" not in df.columns:
        return pd.Series(UNKNOWN_SENSOR, index=df.index, dtype=object)
    return df["sensor"].map(sensor_name)


def sensors_in(df: pd.DataFrame) -> list[str]:
    """The sensors of a table, sorted, "unknown" last."""
    names = set(sensor_labels(df))
    return sorted(names - {UNKNOWN_SENSOR}) + ([UNKNOWN_SENSOR] if UNKNOWN_SENSOR in names else [])


def _sigma_of(record: Mapping) -> float:
    s = record.get("sigma_1_5m")
    if s is None and record.get("coefficients") is not None:
        try:  # σ(z) = c0 + c1 z + c2 z² (toolkit.sensors.noise) at z = 1.5 m
            c0, c1, c2 = (float(v) for v in record["coefficients"])
            s = c0 + 1.5 * c1 + 2.25 * c2
        except (TypeError, ValueError):
            s = None
    try:
        s = float(s)
    except (TypeError, ValueError):
        return NAN
    return s if math.isfinite(s) else NAN


def _noise_record(obj: Any) -> Mapping | None:
    """The noise model carried by obj as a mapping, or None."""
    for name in ("noise_model", "noise"):
        nm = getattr(obj, name, None)
        if nm is None or callable(nm):  # DoorPipeline.noise_model is a method, not a model
            continue
        if not isinstance(nm, Mapping) and hasattr(nm, "to_dict"):
            nm = nm.to_dict()
        if not isinstance(nm, Mapping):
            nm = {"source": getattr(nm, "source", None), "sigma_1_5m": getattr(nm, "sigma_1_5m", None)}
        return nm
    if getattr(type(obj), "to_json", None) is Recognition.to_json:
        # Its record's noise_model is the attribute just found to be None: no model, and no need
        # to build the whole record to learn it.
        return None
    if hasattr(obj, "to_json"):
        try:
            nm = obj.to_json("").get("noise_model")
        except Exception:  # an older record type: no model to read
            return None
        return nm if isinstance(nm, Mapping) else None
    return None


def noise_fields(*objects: Any) -> dict[str, Any]:
    """{"noise_source": str or None, "noise_sigma_1_5m": float m or NaN} of the first noise model found
    on objects (a Recognition, an Observation, ...): their `noise_model` or `noise` attribute (a dict
    such as toolkit.sensors.NoiseModel.to_dict() gives, or an object with to_dict()), else the
    `noise_model` key of their to_json record. Nothing found: (None, NaN); a recogniser that reports
    no model must not break a run."""
    for obj in objects:
        nm = None if obj is None else _noise_record(obj)
        if nm is not None:
            source = nm.get("source")
            return {"noise_source": None if source is None else str(source), "noise_sigma_1_5m": _sigma_of(nm)}
    return {"noise_source": None, "noise_sigma_1_5m": NAN}


def noise_relative_errors(df: pd.DataFrame) -> pd.Series:
    """(n,) |σ_est / σ_true − 1| (share) of each scan whose noise model is an estimate and whose true
    σ at 1.5 m is recorded (both finite, true > 0); NaN elsewhere."""
    if not {"noise_source", "noise_sigma_1_5m", "sensor_sigma_1_5m"} <= set(df.columns):
        return pd.Series(NAN, index=df.index, dtype=float)
    est = pd.to_numeric(df["noise_sigma_1_5m"], errors="coerce").to_numpy(dtype=float)
    true = pd.to_numeric(df["sensor_sigma_1_5m"], errors="coerce").to_numpy(dtype=float)
    ok = (df["noise_source"] == "estimate").to_numpy() & np.isfinite(est) & np.isfinite(true) & (true > 0)
    out = np.full(len(df), NAN)
    out[ok] = np.abs(est[ok] / true[ok] - 1.0)
    return pd.Series(out, index=df.index)


# --- figures -------------------------------------------------------------------------------------

def group_figures(df: pd.DataFrame, n_resamples: int = metrics.DEFAULT_RESAMPLES, seed: int = 0,
                  calibration: dict | None = None) -> dict[str, Any]:
    """The headline figures of one group of scans with scene-bootstrap intervals (calibration: the
    group's calibration_summary when already computed).

    {"n_scans", "n_scenes", "accuracy" (every scan; one not answered with a type is wrong),
     "answered_accuracy" (the scans with status ok), "macro_f1" (over the handle types true or predicted
     in the group), "hinge_side_accuracy" (shares),
     "<error>.median" for each primary error (m or deg), "status_share.<status>" (shares, no
     interval), "timing_ms.total.median" (ms, no interval), "ece" (share), "noise_estimate_rel_error.median"
     (share), "noise_sources": {source: scans}, "sensor_sigma_1_5m" (m, median of the recorded true σ or
     None)}; metric values are summary entries {value, ci_low, ci_high, n}."""
    n = len(df)
    scenes = df["scene_id"].astype(str).to_numpy()
    r = SceneResampler(scenes, n_resamples, seed)
    y_true, y_pred = df["gt_type"].astype(str).to_numpy(), prediction_labels(df).to_numpy()
    hits = (y_true == y_pred).astype(float)
    out: dict[str, Any] = {"n_scans": n, "n_scenes": r.n_scenes}
    out["accuracy"] = entry(hits.mean() if n else None, n, r.mean_ci(hits) if n else None)
    # Over the scans answered with a type only: what a user who trusts an `ok` gets.
    answered = (df["status"] == "ok").to_numpy()
    out["answered_accuracy"] = entry(hits[answered].mean() if answered.any() else None, int(answered.sum()),
                                     r.mean_ci(np.where(answered, hits, NAN)) if answered.any() else None)
    # Over the handle types this group has (true or predicted): a sensor whose scans hold three of the
    # four types would otherwise score at most 75 % with every scan right.
    f1_ci = (r.scene_interval(lambda sums: metrics.macro_f1_of_sums(sums, present_only=True),
                              metrics.macro_f1_columns(y_true, y_pred)) if n else None)
    types = metrics.present_types(y_true, y_pred)
    out["macro_f1"] = entry(metrics.macro_f1(y_true, y_pred, labels=types) if types else None, n, f1_ci)
    for col in PRIMARY_ERRORS:
        x = df[col].to_numpy(dtype=float) if col in df.columns else np.full(n, NAN)
        fin = x[np.isfinite(x)]
        out[f"{col}.median"] = entry(np.median(fin) if fin.size else None, fin.size,
                                     r.median_ci(x) if fin.size else None)
    side = df["hinge_side_correct"].map(lambda v: NAN if v is None or pd.isna(v) else float(bool(v)))
    side = side.to_numpy(dtype=float)
    known = int(np.isfinite(side).sum())
    out["hinge_side_accuracy"] = entry(np.nanmean(side) if known else None, known, r.mean_ci(side) if known else None)
    for status, share in metrics.status_shares(df["status"], STATUSES).items():
        out[f"status_share.{status}"] = entry(share, n)
    t = df[TIMING_TOTAL].to_numpy(dtype=float) if TIMING_TOTAL in df.columns else np.full(n, NAN)
    t = t[np.isfinite(t)]
    out[f"{TIMING_TOTAL}.median"] = entry(np.median(t) if t.size else None, t.size)
    calibration = calibration or calibration_summary(df, n_resamples=n_resamples, seed=seed)
    out["ece"] = calibration["ece_entry"]
    rel = noise_relative_errors(df).to_numpy(dtype=float)
    fin = rel[np.isfinite(rel)]
    out["noise_estimate_rel_error.median"] = entry(np.median(fin) if fin.size else None, fin.size,
                                                   r.median_ci(rel) if fin.size else None)
    src = df["noise_source"] if "noise_source" in df.columns else pd.Series(None, index=df.index, dtype=object)
    # "absent": the recogniser reported no noise model (an older pipeline, or the scan errored).
    counts = src.fillna("absent").astype(str).value_counts()
    known = NOISE_SOURCES + ("absent",)
    order = [k for k in known if k in counts.index] + sorted(k for k in counts.index if k not in known)
    out["noise_sources"] = {k: int(counts[k]) for k in order}
    true = (pd.to_numeric(df["sensor_sigma_1_5m"], errors="coerce").to_numpy(dtype=float)
            if "sensor_sigma_1_5m" in df.columns else np.array([]))
    true = true[np.isfinite(true)]
    out["sensor_sigma_1_5m"] = float(np.median(true)) if true.size else None
    return out


def sensor_summary(df: pd.DataFrame, n_resamples: int = metrics.DEFAULT_RESAMPLES, seed: int = 0) -> dict[str, Any]:
    """The per-sensor part of summary.json (scans of every split together).

    {"by_sensor": {sensor: group_figures}, "all_sensors": group_figures of every scan (scene intervals,
     so it compares with the rows), "calibration": {"n_bins", "overall": reliability, "by_sensor":
     {sensor: reliability}} (evaluation.calibration.reliability plus "ece_entry"),
     "noise_estimate": {"overall": entry, "by_sensor": {sensor: entry}} (median |σ_est/σ_true − 1|)}."""
    labels = sensor_labels(df)
    by_sensor, calib = {}, {}
    for s in sensors_in(df):
        sub = df[(labels == s).to_numpy()]
        calib[s] = calibration_summary(sub, n_resamples=n_resamples, seed=seed)
        by_sensor[s] = group_figures(sub, n_resamples, seed, calib[s])
    if len(by_sensor) == 1:  # one sensor: its group is every scan
        overall, everything = next(iter(calib.values())), next(iter(by_sensor.values()))
    else:
        overall = calibration_summary(df, n_resamples=n_resamples, seed=seed)
        everything = group_figures(df, n_resamples, seed, overall)
    return {"by_sensor": by_sensor, "all_sensors": everything,
            "calibration": {"n_bins": overall["n_bins"], "overall": overall, "by_sensor": calib},
            "noise_estimate": {"overall": everything["noise_estimate_rel_error.median"],
                               "by_sensor": {s: m["noise_estimate_rel_error.median"] for s, m in by_sensor.items()}}}

