"""Per-scan errors of a recognition against its ground truth: the error fields of a results row.

All inputs are in one frame (the camera optical frame of the scan: x right, y down, z forward,
metres). Points and directions are (3,) sequences; a missing value is None.

Definitions (columns of evaluation.schema.ERROR_COLUMNS and AXIS_ERROR_COLUMNS):
  err_rotation_center, err_grasp_point   3-D distance (m) of the chosen rule's point from the truth;
  err_*_paper, err_*_template            the same for each parameter rule on its own;
  err_rotation_center_axis_perp,         the predicted rotation centre's distance (m) from the true
  err_rotation_center_axis_along         spindle axis (what sets the turning arc) and its offset (m,
                                         absolute) along it from the true rotation centre;
  err_spindle_axis_deg                   angle between the predicted and the true spindle axis (deg,
                                         in [0, 90]: the line's; its sign follows the hinge side,
                                         scored by hinge_side_correct); with the perpendicular
                                         distance it places the predicted turning axis;
  err_length                             |predicted - true| handle length (m);
  err_hinge_direction_deg                angle between the estimated and the true hinge axis (deg,
                                         in [0, 90]: a line has no sign);
  err_hinge_line_distance                the true hinge line's point at the height of the true grasp
                                         point (its foot on the true axis), and that point's distance
                                         (m) to the estimated hinge line: how far off the axis a
                                         robot turning the door at the handle would be;
  hinge_side_correct                     predicted hinge side equals the true one.
Every error is NaN (hinge_side_correct None) when the value is not predicted or has no truth (the
rotation centre of a fixed pull handle), and for scans that stopped before a prediction.
"""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from .schema import AXIS_ERROR_COLUMNS, ERROR_COLUMNS

NAN = float("nan")
RULES = ("paper", "template")


def _vec(v) -> np.ndarray | None:
    if v is None:
        return None
    a = np.asarray(v, dtype=np.float64).reshape(-1)
    return a if a.shape == (3,) and np.all(np.isfinite(a)) else None


def point_error(true_point, estimated_point) -> float:
    """Euclidean distance (m) between two points (3,); NaN when either is missing."""
    t, e = _vec(true_point), _vec(estimated_point)
    if t is None or e is None:
        return NAN
    return float(np.linalg.norm(e - t))


def direction_error_deg(true_direction, estimated_direction) -> float:
    """Angle (deg, [0, 90]) between two line directions, insensitive to their signs; NaN when
    either is missing or zero."""
    t, e = _vec(true_direction), _vec(estimated_direction)
    if t is None or e is None or np.linalg.norm(t) == 0 or np.linalg.norm(e) == 0:
        return NAN
    # atan2 of |cross| and |dot| stays accurate near 0 and 90 deg, unlike arccos.
    return float(np.degrees(np.arctan2(np.linalg.norm(np.cross(t, e)), abs(t @ e))))


def point_at_height(line_point, line_direction, reference_point) -> np.ndarray:
    """The point (3,) of the line (point, direction) at the height of reference_point, i.e. the
    foot of reference_point on the line (height measured along the line's own direction)."""
    p, d, q = (np.asarray(v, dtype=np.float64) for v in (line_point, line_direction, reference_point))
    d = d / np.linalg.norm(d)
    return p + ((q - p) @ d) * d


def distance_to_line(point, line_point, line_direction) -> float:
    """Distance (m) from point (3,) to the infinite line (line_point, line_direction)."""
    q, p, d = (np.asarray(v, dtype=np.float64) for v in (point, line_point, line_direction))
    d = d / np.linalg.norm(d)
    r = q - p
    return float(np.linalg.norm(r - (r @ d) * d))


def hinge_line_distance(true_point, true_direction, reference_point, estimated_point,
                        estimated_direction) -> float:
    """Distance (m) from the true hinge line's point at the height of reference_point (the true
    grasp point) to the estimated hinge line; NaN when anything is missing."""
    vals = [_vec(v) for v in (true_point, true_direction, reference_point, estimated_point, estimated_direction)]
    if any(v is None for v in vals) or np.linalg.norm(vals[1]) == 0 or np.linalg.norm(vals[4]) == 0:
        return NAN
    tp, td, ref, ep, ed = vals
    return distance_to_line(point_at_height(tp, td, ref), ep, ed)


def axis_errors(true_point, true_axis, estimated_point) -> tuple[float, float]:
    """(distance (m) of estimated_point from the line (true_point, true_axis), |offset| (m)
    along the line from true_point); NaNs when anything is missing or the axis is zero."""
    t, a, e = _vec(true_point), _vec(true_axis), _vec(estimated_point)
    if t is None or a is None or e is None or np.linalg.norm(a) == 0:
        return NAN, NAN
    return distance_to_line(e, t, a), float(abs((e - t) @ (a / np.linalg.norm(a))))


def _get(record: Any, key: str, default=None):
    """A field of a Recognition (attribute) or of its JSON record (key)."""
    if isinstance(record, dict) or isinstance(record, Mapping):
        return record.get(key, default)
    return getattr(record, key, default)


def _length_error(true_length, estimated_length) -> float:
    if true_length is None or estimated_length is None:
        return NAN
    t, e = float(true_length), float(estimated_length)
    return abs(e - t) if math.isfinite(t) and math.isfinite(e) else NAN


def empty_errors() -> dict[str, Any]:
    """The error fields of a scan without a prediction: every error NaN, hinge side None."""
    out: dict[str, Any] = {c: NAN for c in (*ERROR_COLUMNS, *AXIS_ERROR_COLUMNS)}
    out["hinge_side_correct"] = None
    return out


# --- many scans at once ------------------------------------------------------------------------------
# The same definitions on (n, 3) arrays, a missing or malformed value a row of NaN (which every
# formula below carries through to a NaN error). Only elementwise IEEE operations and sums over
# the last axis of three: a scan's errors are the same bits whether it is scored alone or among
# many (scan_errors is this with n = 1).

def _stack(values: list) -> np.ndarray:
    """(n, 3) float64 of n points or directions; a row of NaN where one is None, not three numbers
    or not finite (as _vec)."""
    n = len(values)
    try:
        a = np.array(values, dtype=np.float64)
        if a.shape == (n, 3):
            a[~np.isfinite(a).all(axis=1)] = np.nan
            return a
    except (TypeError, ValueError):
        pass
    a = np.full((n, 3), np.nan)
    for i, v in enumerate(values):
        x = _vec(v)
        if x is not None:
            a[i] = x
    return a


def _norms(a: np.ndarray) -> np.ndarray:
    return np.sqrt(np.add.reduce(a * a, axis=-1))


def _dots(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.add.reduce(a * b, axis=-1)


def _unit(a: np.ndarray) -> np.ndarray:
    """Rows scaled to unit length; NaN rows for zero (or missing) ones."""
    n = _norms(a)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where((n > 0)[:, None], a / n[:, None], np.nan)


def point_errors(true_points: np.ndarray, estimated_points: np.ndarray) -> np.ndarray:
    """(n,) distances (m) between (n, 3) points; NaN where either is missing."""
    return _norms(estimated_points - true_points)


def direction_errors_deg(true_dirs: np.ndarray, estimated_dirs: np.ndarray) -> np.ndarray:
    """(n,) angles (deg, [0, 90]) between (n, 3) line directions, sign-insensitive; NaN where
    either is missing or zero."""
    zero = (_norms(true_dirs) == 0) | (_norms(estimated_dirs) == 0)
    c = np.cross(true_dirs, estimated_dirs)
    # atan2 of |cross| and |dot| stays accurate near 0 and 90 deg, unlike arccos; math.atan2 per
    # scan, so that a scan's angle does not depend on how many are scored with it.
    y, x = _norms(c), np.abs(_dots(true_dirs, estimated_dirs))
    out = np.array([math.degrees(math.atan2(a, b)) for a, b in zip(y.tolist(), x.tolist())], dtype=np.float64)
    out[zero] = np.nan
    return out.reshape(len(y))


def hinge_line_distances(true_points, true_dirs, reference_points, estimated_points, estimated_dirs) -> np.ndarray:
    """(n,) distances (m) from the true hinge line's point at the height of the reference point
    (the true grasp point) to the estimated hinge line, all (n, 3); NaN where anything is missing."""
    d = _unit(true_dirs)
    foot = true_points + _dots(reference_points - true_points, d)[:, None] * d
    e = _unit(estimated_dirs)
    r = foot - estimated_points
    return _norms(r - _dots(r, e)[:, None] * e)


def errors_table(ground_truths: list, recognitions: list) -> dict[str, Any]:
    """The error fields (ERROR_COLUMNS and AXIS_ERROR_COLUMNS: (n,) float arrays; hinge_side_correct: a list of None or
    bool) of n scans; ground_truths[i] None or {} for a scan without ground truth (no errors), see
    scan_errors for the rest."""
    n = len(recognitions)
    gts = [g or {} for g in ground_truths]
    scored = np.array([bool(g) and _get(r, "status") == "ok" for g, r in zip(gts, recognitions)], dtype=bool)
    rules = [_get(r, "rules") or {} for r in recognitions]

    def truth(key: str) -> np.ndarray:
        return _stack([g.get(key) for g in gts])

    def est(key: str) -> np.ndarray:
        return _stack([_get(r, key) for r in recognitions])

    def rule(name: str, key: str) -> np.ndarray:
        return _stack([(x.get(name) or {}).get(key) for x in rules])

    t_rc, t_gp, t_ap, t_ad = (truth(k) for k in ("rotation_center", "grasp_point", "door_axis_point",
                                                 "door_axis_direction"))
    e_ad = est("door_axis_direction")
    out: dict[str, Any] = {
        "err_rotation_center": point_errors(t_rc, est("rotation_center")),
        "err_grasp_point": point_errors(t_gp, est("grasp_point")),
        "err_length": np.array([_length_error(g.get("length"), _get(r, "length")) for g, r in zip(gts, recognitions)],
                               dtype=np.float64).reshape(n)}
    for name in RULES:
        out[f"err_rotation_center_{name}"] = point_errors(t_rc, rule(name, "rotation_center"))
        out[f"err_grasp_point_{name}"] = point_errors(t_gp, rule(name, "grasp_point"))
    out["err_hinge_direction_deg"] = direction_errors_deg(t_ad, e_ad)
    out["err_hinge_line_distance"] = hinge_line_distances(t_ap, t_ad, t_gp, est("door_axis_point"), e_ad)
    for k in ERROR_COLUMNS:
        out[k] = np.where(scored, out[k], np.nan)
    axis = [axis_errors(g.get("rotation_center"), g.get("spindle_axis"), _get(r, "rotation_center")) if ok
            else (NAN, NAN) for ok, g, r in zip(scored, gts, recognitions)]
    out["err_rotation_center_axis_perp"] = np.array([a[0] for a in axis], dtype=np.float64).reshape(n)
    out["err_rotation_center_axis_along"] = np.array([a[1] for a in axis], dtype=np.float64).reshape(n)
    out["err_spindle_axis_deg"] = np.where(scored, direction_errors_deg(truth("spindle_axis"), est("spindle_axis")),
                                           np.nan)
    sides = []
    for ok, g, r in zip(scored, gts, recognitions):
        side = _get(r, "hinge_side") if ok else None
        sides.append(None if side is None or g.get("hinge_side") is None else bool(side == g["hinge_side"]))
    out["hinge_side_correct"] = sides
    return out


def scan_errors(ground_truth: Mapping[str, Any], recognition: Any) -> dict[str, Any]:
    """The error fields (ERROR_COLUMNS + hinge_side_correct) of one scan.

    ground_truth: the scan's ground-truth record (keys rotation_center, grasp_point, length,
        hinge_side, door_axis_point, door_axis_direction; camera optical frame, metres).
    recognition: a toolkit.recognition.pipeline.Recognition or its JSON record (to_json); a JSON
        record has no per-rule points, so the *_paper / *_template errors are NaN for it.
    Only a scan with status "ok" has errors; they are measured even when the type is wrong (the
    parameters were still computed and would be acted on). The definitions are errors_table's,
    the module's docstring states them.
    """
    t = errors_table([ground_truth], [recognition])
    out = {k: float(t[k][0]) for k in (*ERROR_COLUMNS, *AXIS_ERROR_COLUMNS)}
    out["hinge_side_correct"] = t["hinge_side_correct"][0]
    return out
