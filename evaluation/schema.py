"""The results table: one row per scan, written by `doorkit evaluate` and read by the accuracy reports.

Every column name, unit and allowed value the reports rely on is defined here and nowhere else.
Errors are in metres (distances, lengths) or degrees (directions); NaN where a parameter does not
apply (the rotation centre of a fixed handle) or was not predicted (no handle recognised).
Timings are float milliseconds per pipeline stage, in columns `timing_ms.<stage>` plus `timing_ms.total`.
Scene parameters are copied from the dataset manifest (`camera_distance` m, `camera_yaw` rad,
`camera_height` m, `color.contrast` door/wall RGB distance 0-255, `door.hinge_side`, `door.opening`,
`handle_type`, `substyle`, ...).
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from toolkit.errors import InputError
from toolkit.priors import HANDLE_TYPES

SPLITS: tuple[str, ...] = ("train", "val", "test", "test_unseen")
STATUSES: tuple[str, ...] = ("ok", "no_door", "no_handle", "unknown_handle", "error")

# The prediction label of a scan: a handle type, "unknown" when the recogniser rejected the handle,
# "none" when the pipeline stopped before a prediction (no door, no handle, error).
UNKNOWN = "unknown"
NONE = "none"
PRED_LABELS: tuple[str, ...] = HANDLE_TYPES + (UNKNOWN, NONE)

# Per-parameter errors: column -> unit. All lower-is-better.
ERROR_COLUMNS: dict[str, str] = {
    "err_rotation_center": "m",
    "err_grasp_point": "m",
    "err_length": "m",
    "err_hinge_direction_deg": "deg",
    "err_hinge_line_distance": "m",
    "err_rotation_center_paper": "m",
    "err_grasp_point_paper": "m",
    "err_rotation_center_template": "m",
    "err_grasp_point_template": "m",
}
# The rotation centre's error split along the true spindle axis, and the angle of the predicted
# spindle axis from the true one: optional (results written before generator 0.4.0's rotation
# centre, or before recognitions gave a spindle axis, have no such columns).
AXIS_ERROR_COLUMNS: dict[str, str] = {
    "err_rotation_center_axis_perp": "m",
    "err_rotation_center_axis_along": "m",
    "err_spindle_axis_deg": "deg",
}
# The headline parameters (the default rule); the *_paper / *_template variants are alternatives.
PRIMARY_ERRORS: tuple[str, ...] = ("err_rotation_center", "err_grasp_point", "err_length",
                                   "err_hinge_direction_deg", "err_hinge_line_distance")
ERROR_LABELS: dict[str, str] = {
    "err_rotation_center": "rotation centre",
    "err_grasp_point": "grasp point",
    "err_length": "length",
    "err_hinge_direction_deg": "hinge direction",
    "err_hinge_line_distance": "hinge line distance",
    "err_rotation_center_paper": "rotation centre (paper rule)",
    "err_grasp_point_paper": "grasp point (paper rule)",
    "err_rotation_center_template": "rotation centre (template rule)",
    "err_grasp_point_template": "grasp point (template rule)",
}

TIMING_PREFIX = "timing_ms."
TIMING_TOTAL = "timing_ms.total"

# Columns that must be present, with the pandas kind they must have ("str" allows nulls).
ID_COLUMNS: dict[str, str] = {
    "scan_id": "str", "scene_id": "str", "split": "str", "source": "str", "status": "str",
    "error": "str", "gt_type": "str", "pred_type": "str", "score": "float", "substyle": "str",
}
BOOL_COLUMNS: tuple[str, ...] = ("hinge_side_correct",)
REQUIRED_COLUMNS: tuple[str, ...] = tuple(ID_COLUMNS) + tuple(ERROR_COLUMNS) + BOOL_COLUMNS + (TIMING_TOTAL,)

# Scene parameters the reports plot against; optional (a folder of PCD files has no manifest).
SCENE_COLUMNS: dict[str, str] = {
    "camera_distance": "m", "camera_yaw": "rad", "camera_height": "m", "color.contrast": "RGB distance 0-255",
    "door.hinge_side": "", "door.opening": "", "handle_type": "", "file": "", "view": "", "sensor": "",
}

# The depth sensor of a scan and the noise model the recogniser used; optional, since older datasets
# and pipelines have none of them. sensor: the manifest's sensor name ("unknown" when absent);
# sensor_sigma_1_5m: the sensor's true frontal depth noise σ at 1.5 m (m, manifest); noise_source:
# where the recogniser's noise model came from (NOISE_SOURCES, null when it reported none);
# noise_sigma_1_5m: that model's σ at 1.5 m (m).
UNKNOWN_SENSOR = "unknown"
NOISE_SOURCES: tuple[str, ...] = ("sensor_record", "config", "estimate", "none")
SENSOR_COLUMNS: dict[str, str] = {"sensor": "str", "sensor_sigma_1_5m": "float", "noise_source": "str",
                                  "noise_sigma_1_5m": "float"}


def timing_columns(df: pd.DataFrame) -> list[str]:
    """The per-stage timing columns (ms) in table order, `timing_ms.total` last."""
    stages = [c for c in df.columns if c.startswith(TIMING_PREFIX) and c != TIMING_TOTAL]
    return stages + ([TIMING_TOTAL] if TIMING_TOTAL in df.columns else [])


def prediction_labels(df: pd.DataFrame) -> pd.Series:
    """The label each scan is scored with: a handle type, "unknown" (rejected) or "none" (no prediction)."""
    pred = df["pred_type"].astype(object)
    label = pred.where(pred.notna(), NONE)
    label = label.where(df["status"] != "unknown_handle", UNKNOWN)
    # A scan that stopped early has no prediction, whatever was left in pred_type.
    label = label.where(df["status"].isin(("ok", "unknown_handle")), NONE)
    return label.astype(str)


def schema_problems(df: pd.DataFrame) -> list[str]:
    """Every way df departs from the results schema, one readable line each; [] when it conforms."""
    problems: list[str] = []
    missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
    if missing:
        problems.append(f"missing columns: {', '.join(missing)}")
    if "scan_id" in df.columns and df["scan_id"].duplicated().any():
        dup = df.loc[df["scan_id"].duplicated(), "scan_id"].head(3).tolist()
        problems.append(f"duplicate scan_id: {', '.join(map(str, dup))}")

    def bad_values(col: str, allowed: tuple[str, ...], nullable: bool = False) -> None:
        if col not in df.columns:
            return
        vals = df[col]
        bad = ~vals.isin(allowed) & ~(vals.isna() if nullable else False)
        if bad.any():
            problems.append(f"{col}: unexpected values {sorted(map(str, vals[bad].unique()))[:5]} "
                            f"(allowed: {', '.join(allowed)})")

    bad_values("status", STATUSES)
    bad_values("split", SPLITS)
    bad_values("gt_type", HANDLE_TYPES)
    bad_values("pred_type", HANDLE_TYPES + (UNKNOWN,), nullable=True)
    numeric = [c for c, kind in SENSOR_COLUMNS.items() if kind == "float" and c in df.columns]
    for col in list(ERROR_COLUMNS) + [c for c in df.columns if c.startswith(TIMING_PREFIX)] + ["score"] + numeric:
        if col in df.columns and not pd.api.types.is_numeric_dtype(df[col]):
            problems.append(f"{col}: not numeric (dtype {df[col].dtype})")
        elif col in df.columns and (df[col] < 0).any() and col != "score":
            problems.append(f"{col}: negative values")
    if "hinge_side_correct" in df.columns:
        v = df["hinge_side_correct"]
        if not v.dropna().map(lambda x: isinstance(x, (bool, np.bool_))).all():
            problems.append("hinge_side_correct: not bool or null")
    return problems


def validate_results(df: pd.DataFrame) -> pd.DataFrame:
    """df unchanged when it conforms to the results schema; InputError listing every problem otherwise."""
    problems = schema_problems(df)
    if problems:
        raise InputError("results table does not match the schema: " + "; ".join(problems))
    return df


def make_synthetic_results(n: int = 400, seed: int = 0, splits: tuple[str, ...] = ("test", "test_unseen"),
                           accuracy: float = 0.85, error_scale: float = 1.0,
                           sensors: dict[str, float] | None = None) -> pd.DataFrame:
    """A plausible results table of n scans for tests and demos (deterministic for a seed).

    accuracy: probability that a recognised scan gets its type right; error_scale multiplies every
    parameter error, so two tables with different scales make a measurable comparison.
    sensors: {name: true σ at 1.5 m (m)}; when given, each scene gets one of them in turn (the
    SENSOR_COLUMNS, the noise model an estimate within about 10 % of the true σ), else the table has
    no sensor columns, as one from an older dataset.
    """
    rng = np.random.default_rng(seed)
    substyles = {"lever": ("straight", "return"), "knob": ("ball", "cylinder", "tulip"),
                 "pull_handle": ("d_bar", "straight_bar"), "push_bar": ("tube", "flat")}
    scene = np.arange(n) // 4
    gt = np.array(HANDLE_TYPES)[scene % len(HANDLE_TYPES)]
    sub = np.array([substyles[t][rng.integers(len(substyles[t]))] for t in gt])
    split = np.array(splits)[rng.integers(len(splits), size=scene[-1] + 1)][scene]  # a scene's views share a split
    status = rng.choice(STATUSES, size=n, p=[0.86, 0.02, 0.05, 0.05, 0.02])
    distance = rng.uniform(0.6, 2.5, n)
    yaw = rng.uniform(-0.7, 0.7, n)
    contrast = rng.uniform(5.0, 200.0, n)

    right = rng.uniform(size=n) < accuracy
    wrong = np.array([rng.choice([t for t in HANDLE_TYPES if t != g]) for g in gt])
    pred = np.where(right, gt, wrong).astype(object)
    pred[status == "unknown_handle"] = UNKNOWN
    pred[~np.isin(status, ("ok", "unknown_handle"))] = None
    recognised = status == "ok"

    # Errors grow with distance and yaw, and more so at low contrast, as real scans do.
    difficulty = (0.6 + 0.4 * distance) * (1.0 + 0.5 * np.abs(yaw)) * (1.0 + 20.0 / contrast)
    def err(scale: float) -> np.ndarray:
        e = error_scale * scale * difficulty * rng.lognormal(0.0, 0.6, n)
        return np.where(recognised, e, np.nan)

    fixed = np.isin(gt, ("pull_handle",))
    out = {
        "scan_id": [f"scene_{s:05d}_v{k % 4:02d}" for k, s in enumerate(scene)],
        "scene_id": [f"scene_{s:05d}" for s in scene],
        "split": split, "source": "datasets/synthetic", "status": status,
        "error": np.where(status == "error", "RuntimeError: plane fit did not converge", None),
        "gt_type": gt, "pred_type": pred,
        "score": np.where(recognised | (status == "unknown_handle"), rng.uniform(0.3, 1.0, n), np.nan),
        "substyle": sub,
        "err_rotation_center": np.where(fixed, np.nan, err(0.008)),
        "err_grasp_point": err(0.006), "err_length": err(0.004),
        "err_hinge_direction_deg": err(1.5), "err_hinge_line_distance": err(0.01),
        "hinge_side_correct": [bool(rng.uniform() < 0.95) if r else None for r in recognised],
        "err_rotation_center_paper": np.where(fixed, np.nan, err(0.010)),
        "err_grasp_point_paper": err(0.007),
        "err_rotation_center_template": np.where(fixed, np.nan, err(0.009)),
        "err_grasp_point_template": err(0.0065),
    }
    stages = {"door": 25.0, "handle": 12.0, "vfh": 8.0, "parameters": 4.0}
    total = np.zeros(n)
    for stage, ms in stages.items():
        t = ms * rng.lognormal(0.0, 0.3, n)
        out[f"{TIMING_PREFIX}{stage}"] = t
        total += t
    out[TIMING_TOTAL] = total
    out.update({"camera_distance": distance, "camera_yaw": yaw, "camera_height": rng.uniform(0.9, 1.5, n),
                "color.contrast": contrast,
                "door.hinge_side": rng.choice(("left", "right"), n), "door.opening": rng.choice(("push", "pull"), n),
                "handle_type": gt, "file": [f"scenes/scene_{s:05d}.mcap" for s in scene],
                "view": np.arange(n) % 4})
    if sensors:
        # Consecutive scenes cycle through the handle types, so a sensor holds every type.
        names = np.array(list(sensors))[(scene // len(HANDLE_TYPES)) % len(sensors)]
        true = np.array([sensors[s] for s in names])
        est = true * rng.lognormal(0.0, 0.1, n)
        out.update({"sensor": names, "sensor_sigma_1_5m": true,
                    "noise_source": np.where(status == "error", None, "estimate"),
                    "noise_sigma_1_5m": np.where(status == "error", np.nan, est)})
    df = pd.DataFrame(out)
    df["hinge_side_correct"] = df["hinge_side_correct"].astype(object)
    return df
