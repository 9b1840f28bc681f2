"""A file of predictions scored like a run of the pipeline: `doorkit evaluate SOURCE --predictions PRED.jsonl`.

PRED.jsonl holds one JSON object per line in the recognition contract (evaluation.contract, the
records `doorkit recognize --json` prints), keyed by `scan`: the scan's scan_id, or FILE.mcap#VIEW
(matched by the scene file's name and the view), or an exported <id>.pcd, or a ROS bag's frame
BAG@TOPIC#INDEX (evaluation.bag_source). Every record is checked
against the contract's JSON Schema. Problems, one line each, and what happens to the record:
  unreadable line, a record off the schema      skipped
  a scan the source does not have                skipped (unknown scan)
  a scan given twice                             the first record counts, the others are skipped
  a frame other than the scan's                  skipped (coordinates cannot be compared)
With strict, the first problem is an InputError instead. A selected scan without a (kept) record
counts as wrong: status "error", "no prediction", and is listed in the summary.

Ground truth comes from the dataset's manifest (its gt.* columns, the same records the scene files
carry) or from an export's <id>.json, so scoring reads no depth image.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import pandas as pd

from toolkit.errors import InputError
from toolkit.io.dataset import read_manifest

from .contract import CAMERA_FRAME, Recognition, parse_record, record_problem

MAX_LINE_BYTES = 1 << 20  # a record of the contract is a few kB; longer lines are refused unread
MISSING = "no prediction for this scan"
LISTED = 1000  # problems and missing scans kept in the summary (all are counted)


@dataclass
class Predictions:
    """The records of a predictions file by scan_id, and what was wrong with it.

    records: {scan_id: Recognition}; problems: one line each ("FILE:LINE: what"); sha256 of the
    file's bytes; n_lines: non-empty lines read.
    """

    path: Path
    sha256: str
    n_lines: int = 0
    records: dict[str, Recognition] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def scan_aliases(scans: Mapping[str, Mapping[str, Any]]) -> dict[str, str]:
    """{key: scan_id} for every way a record may name a scan: the scan_id, "<scene file name>#<view>"
    and "<scan_id>.pcd". scans: {scan_id: {"file": path or None, "view": int or None}}."""
    out: dict[str, str] = {}
    for sid, s in scans.items():
        out[sid] = sid
        out[f"{sid}.pcd"] = sid
        if s.get("file") and s.get("view") is not None:
            out[f"{Path(str(s['file'])).name}#{int(s['view'])}"] = sid
    return out


def resolve_scan(key: str, aliases: Mapping[str, str]) -> str | None:
    """The scan_id a record's `scan` names, or None (an absolute or relative path is matched by its
    file name: FILE.mcap#VIEW, <id>.pcd)."""
    if key in aliases:
        return aliases[key]
    path, sep, view = key.rpartition("#")
    if sep and "@" in path:  # a ROS bag's frame, BAG@TOPIC#INDEX: the bag by its name
        bag, _, topic = path.rpartition("@")
        return aliases.get(f"{_file_name(bag)}@{topic}#{view}")
    short = f"{_file_name(path)}#{view}" if sep else _file_name(key)
    return aliases.get(short)


def _file_name(path: str) -> str:
    """Path(path).name, without building a Path for the common case (a last part that is a name)."""
    name = os.path.basename(path)
    return name if name not in ("", ".") else Path(path).name


def read_predictions(path: str | Path, aliases: Mapping[str, str], frames: Mapping[str, str]) -> Predictions:
    """The predictions in path (JSON lines), resolved against the source's scans (aliases, see
    scan_aliases) and checked against the contract and each scan's frame ({scan_id: frame};
    camera_optical when absent). InputError when the file cannot be opened."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"--predictions {p}: no such file")
    out = Predictions(p, file_sha256(p))
    seen: dict[str, int] = {}
    with open(p, "rb") as f:
        for lineno, raw in enumerate(_lines(f), start=1):
            where = f"{p.name}:{lineno}"
            if raw is None:
                out.problems.append(f"{where}: line longer than {MAX_LINE_BYTES} bytes")
                continue
            if not raw.strip():
                continue
            out.n_lines += 1
            try:
                rec = parse_record(raw.decode("utf-8"))
            except (UnicodeDecodeError, ValueError) as e:
                out.problems.append(f"{where}: not a JSON record ({_short(e)})")
                continue
            problem = record_problem(rec)
            name = rec.get("scan") if isinstance(rec, dict) and isinstance(rec.get("scan"), str) else None
            label = f"{where}: scan {name!r}" if name else where
            if problem is not None:
                out.problems.append(f"{label}: {problem}")
                continue
            sid = resolve_scan(name, aliases)
            if sid is None:
                out.problems.append(f"{label}: unknown scan (not in the source)")
                continue
            if sid in seen:
                out.problems.append(f"{label}: duplicate of line {seen[sid]} (scan {sid}); the first is kept")
                continue
            seen[sid] = lineno
            want = frames.get(sid) or CAMERA_FRAME
            if rec["frame"] != want:
                out.problems.append(f"{label}: frame {rec['frame']!r}, the scan's ground truth is in {want!r}")
                continue
            out.records[sid] = Recognition.from_record(rec)
    return out


def _lines(f):
    """Lines of a binary file, None for one longer than MAX_LINE_BYTES (then skipped to its end)."""
    while True:
        line = f.readline(MAX_LINE_BYTES + 1)
        if not line:
            return
        if len(line) > MAX_LINE_BYTES and not line.endswith(b"\n"):
            while line and not line.endswith(b"\n"):
                line = f.readline(MAX_LINE_BYTES + 1)
            yield None
            continue
        yield line


def _short(e: Exception) -> str:
    s = str(e)
    return s if len(s) <= 120 else s[:117] + "..."


# --- ground truth from the manifest ----------------------------------------------------------------

def _gt_value(v: Any) -> Any:
    t = type(v)
    # The common types first: a manifest holds hundreds of thousands of these values.
    if t is str:
        return _json_or_text(v) if v[:1] in "[{" else v
    if t is float:
        return None if math.isnan(v) else v
    if isinstance(v, float) and math.isnan(v):
        return None
    if isinstance(v, str) and v[:1] in "[{":
        return _json_or_text(v)
    if hasattr(v, "item"):
        return v.item()
    return v


_SCAN = json.JSONDecoder().scan_once  # what json.loads runs, without its per-call set-up


def _json_or_text(v: str) -> Any:
    """json.loads(v), or v itself when it is not JSON."""
    try:
        value, end = _SCAN(v, 0)
        if end == len(v):
            return value
    except (StopIteration, ValueError):
        pass
    try:  # trailing whitespace, or not JSON: json.loads decides
        return json.loads(v)
    except ValueError:
        return v


def manifest_ground_truth(manifest: pd.DataFrame) -> dict[str, dict]:
    """{scan_id: ground-truth record} from the manifest's gt.* columns (vectors stored as JSON
    text are parsed; NaN becomes None), the keys as in the scene file's /ground_truth record."""
    cols = [c for c in manifest.columns if c.startswith("gt.")]
    if not cols:
        return {}
    keys = [c[3:] for c in cols]
    # Column by column (iterating a Series gives the values a row tuple would), then the records.
    values = [[_gt_value(v) for v in manifest[c].tolist()] for c in cols]
    return {str(sid): dict(zip(keys, row)) for sid, row in zip(manifest["scan_id"].tolist(), zip(*values))}


def dataset_scans(root: Path) -> tuple[dict[str, dict], dict[str, dict]]:
    """({scan_id: {"file", "view"}} of every scan of the dataset, whatever its split,
    {scan_id: ground truth}) from its manifest."""
    m = read_manifest(root)
    scans = {str(s): {"file": f, "view": int(v)}
             for s, f, v in zip(m["scan_id"].tolist(), m["file"].tolist(), m["view"].tolist())}
    return scans, manifest_ground_truth(m)


def export_scans(root: Path) -> dict[str, dict]:
    """{scan_id: {"file", "view"}} of an export folder (every <id> with a .pcd or .json)."""
    ids = sorted({p.stem for p in root.glob("*.pcd")} | {p.stem for p in root.glob("*.json")})
    return {i: {"file": None, "view": None} for i in ids}


def summary_block(pred: Predictions, missing: list[str]) -> dict[str, Any]:
    """The "predictions" entry of summary.json's run block."""
    return {"file": str(pred.path), "sha256": pred.sha256, "records": pred.n_lines, "scored": len(pred.records),
            "n_problems": len(pred.problems), "problems": pred.problems[:LISTED],
            "n_missing": len(missing), "missing": missing[:LISTED]}
