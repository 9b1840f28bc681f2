"""Handle libraries built from a dataset's ground truth, their score calibration fitted on another
split (recognition.calibration), and the dataset's scans in manifest order.

At the evaluation layer because the sensor selection reads the manifest's `sensor` column the way
evaluation.sensors does (a manifest without it is sensor "unknown"); `doorkit library build`, the
studies and the benchmarks all call these.
"""
from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
from pathlib import Path
from typing import Callable, Iterator, Sequence

import pandas as pd

from toolkit.errors import DoorkitError, InputError
from toolkit.io.dataset import read_manifest
from toolkit.io.store import is_url, join
from toolkit.io.mcap_scan import iter_scans
from toolkit.perception.door import NoDoorError
from toolkit.perception.handle import NoHandleError
from toolkit.recognition.calibration import EVIDENCE, ScoreCalibrator, observation_evidence, recogniser_key
from toolkit.recognition.library import VFHLibrary
from toolkit.recognition.matcher import UNKNOWN
from toolkit.recognition.pipeline import (DoorPipeline, PipelineConfig, library_entry, load_pipeline_config,
                                          too_noisy)
from toolkit.runtime.executor import make_executor

from .sensors import sensor_labels, sensors_in

MAX_ERRORS_KEPT = 20  # reasons of failed scans kept in a library's provenance


def select_sensors(manifest, sensors: Sequence[str] | None):
    """The manifest rows (DataFrame) of the named sensors (None: every row). A manifest without a
    `sensor` column, or a null, is sensor "unknown" (evaluation.sensors)."""
    if sensors is None:
        return manifest
    return manifest[sensor_labels(manifest).isin(list(sensors)).to_numpy()]


def iter_dataset_scans(dataset: str | Path, splits: tuple[str, ...] | None = None,
                       sensors: Sequence[str] | None = None,
                       on_error: Callable[[dict, str], None] | None = None) -> Iterator[tuple[dict, object]]:
    """(manifest row as dict, Scan) for every scan of the splits (and sensors, when given), one scene
    file at a time. on_error: when given, a scene file that cannot be read (InputError) is passed
    over, on_error(row, reason) called for each of its scans not yielded; else the error is raised."""
    root = dataset if is_url(dataset) else Path(dataset)
    m = select_sensors(read_manifest(root, splits), sensors)
    for file, rows in m.groupby("file", sort=True):
        by_view = {int(r["view"]): r for r in rows.to_dict("records")}
        done: set[int] = set()
        try:
            for scan in iter_scans(join(root, file), set(by_view)):
                done.add(scan.view)
                yield by_view[scan.view], scan
        except InputError as e:
            if on_error is None:
                raise
            for view in sorted(set(by_view) - done):
                on_error(by_view[view], str(e))


_WORKER: dict = {}


def _dataset_name(dataset: str | Path) -> str:
    """How a library's provenance names its dataset: the URL, or the folder's resolved path."""
    return str(dataset) if is_url(dataset) else str(Path(dataset).resolve())


def _init_worker(config_json: dict) -> None:
    _WORKER["pipeline"] = DoorPipeline(PipelineConfig.model_validate(config_json))


def _file_entries(args: tuple[str, str, dict[int, str]]) -> tuple[str, list[tuple[str, dict | None, str | None]]]:
    """(file, [(scan id, entry, None) | (scan id, None, None) where no door or handle was found |
    (scan id, None, reason) where the scan could not be read or broke a stage]) of one scene file.
    A file that cannot be read gives its reason for each of its scans not read, and the other
    files still count."""
    root, file, ids = args
    out: list[tuple[str, dict | None, str | None]] = []
    try:
        for scan in iter_scans(join(root, file), set(ids)):
            try:
                out.append((ids[scan.view], library_entry(_WORKER["pipeline"], scan.cloud(), scan.ground_truth),
                            None))
            except (NoDoorError, NoHandleError):
                out.append((ids[scan.view], None, None))
            except DoorkitError as e:
                out.append((ids[scan.view], None, str(e)))
    except InputError as e:
        seen = {sid for sid, _, _ in out}
        out.extend((sid, None, str(e)) for _, sid in sorted(ids.items()) if sid not in seen)
    return file, out


def _map_files(fn: Callable, jobs: list[tuple], init: Callable, total: int,
               progress: Callable[[int, int], None] | None, workers: int, executor: str,
               address: str | None) -> dict[str, list]:
    """{scene file: fn's rows} of fn over jobs ((root, file, per-view data), one per scene file)
    on the executor each worker of which `init` sets up; progress(done, total) after each file."""
    by_file: dict[str, list] = {}
    done = 0
    ex = make_executor(workers, init, kind=executor, address=address)
    try:
        for file, found in ex.imap_unordered(fn, jobs):
            by_file[file] = found
            done += len(found)
            if progress:
                progress(done, total)
    finally:
        ex.shutdown()
    return by_file


def build_library(dataset: str | Path, split: str | None = "train", config=None,
                  progress: Callable[[int, int], None] | None = None,
                  sensors: Sequence[str] | None = None, *, workers: int = 1, executor: str = "local",
                  address: str | None = None) -> VFHLibrary:
    """A VFHLibrary from the ground truth of one split of a dataset (None: every split), of the
    scans of the named depth sensors only when sensors is given (the manifest's `sensor` column;
    "unknown" for a manifest without one). Scans where no door or handle is found are skipped
    (their number is kept in the provenance). progress(done, total) is called after each scene file.

    workers, executor, address: where the scene files are read (toolkit.runtime.executor); the
    entries are kept in manifest order, so the library is the same whatever runs them.
    """
    cfg = config or load_pipeline_config()
    splits = None if split is None else (split,)
    sensors = None if sensors is None else sorted(set(sensors))
    manifest = read_manifest(dataset, splits)
    rows = select_sensors(manifest, sensors)
    total = len(rows)
    if total == 0 and sensors is not None and len(manifest):
        raise InputError(f"{dataset}: no scans of sensor {', '.join(sensors)} in split {split!r} "
                         f"(sensors there: {', '.join(sensors_in(manifest))})")
    if total == 0:
        raise InputError(f"{dataset}: no scans in split {split!r}")
    jobs = [(str(dataset), file, {int(r["view"]): r["scan_id"] for r in g.to_dict("records")})
            for file, g in rows.groupby("file", sort=True)]
    by_file = _map_files(_file_entries, jobs, functools.partial(_init_worker, cfg.model_dump(mode="json")),
                         total, progress, workers, executor, address)
    entries, ids, skipped, errors = [], [], 0, []
    for _, file, _ in jobs:
        for scan_id, entry, reason in by_file[file]:
            if entry is not None:
                entries.append(entry)
                ids.append(scan_id)
                continue
            skipped += 1
            if reason is not None and len(errors) < MAX_ERRORS_KEPT:
                errors.append(f"{scan_id}: {reason}"[:300])
    if not entries:
        raise DoorkitError(f"{dataset}: no usable scan in split {split!r}")
    prov = {"dataset": _dataset_name(dataset),
            "split": split, "sensors": sensors, "scans": total,
            "skipped": skipped, "errors": errors,
            "built": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "config": cfg.model_dump(mode="json")}
    return VFHLibrary.from_entries(entries, ids, prov)


# --- score calibration ---------------------------------------------------------------------------

EVIDENCE_META = ("scan_id", "scene_id", "split", "sensor", "camera_distance", "handle_pixels")


def _init_evidence_worker(config_json: dict, library: VFHLibrary) -> None:
    _WORKER["pipeline"] = DoorPipeline(PipelineConfig.model_validate(config_json),
                                       dataclasses.replace(library, calibration=None))


def _scan_evidence(pipeline: DoorPipeline, cloud, gt_type: str) -> dict:
    """The evidence row of one scan: status "ok" (answered, with label, score, margin, EVIDENCE
    columns and hit), "unknown_handle" (the noise gate or the recogniser rejected it), "no_door",
    "no_handle" or "error"."""
    try:
        obs = pipeline.observe(cloud)
    except NoDoorError:
        return {"status": "no_door"}
    except NoHandleError:
        return {"status": "no_handle"}
    if too_noisy(obs, pipeline.config.noise):
        return {"status": "unknown_handle"}
    c, margin = pipeline.stages["recognition"].uncalibrated(obs)
    if c.label == UNKNOWN:
        return {"status": "unknown_handle", "score": c.score}
    ev = observation_evidence(obs, c.score, margin)
    return {"status": "ok", "label": c.label, "score": c.score, "margin": margin, "hit": c.label == gt_type,
            **dict(zip(EVIDENCE, ev.tolist()))}


def _file_evidence(args: tuple[str, str, dict[int, dict]]) -> tuple[str, list[dict]]:
    root, file, metas = args
    out: list[dict] = []
    try:
        for scan in iter_scans(join(root, file), set(metas)):
            meta = metas[scan.view]
            try:
                row = _scan_evidence(_WORKER["pipeline"], scan.cloud(), str(scan.ground_truth["type"]))
            except DoorkitError as e:
                row = {"status": "error", "error": str(e)[:300]}
            out.append({**meta, "gt_type": str(scan.ground_truth["type"]), **row})
    except InputError as e:
        seen = {r["scan_id"] for r in out}
        out.extend({**m, "status": "error", "error": str(e)[:300]} for _, m in sorted(metas.items())
                   if m["scan_id"] not in seen)
    return file, out


def score_evidence(library: VFHLibrary, dataset: str | Path, splits: tuple[str, ...], config=None,
                   sensors: Sequence[str] | None = None, every_nth_scene: int = 1,
                   progress: Callable[[int, int], None] | None = None, *, workers: int = 1,
                   executor: str = "local", address: str | None = None):
    """DataFrame, one row per scan of the splits (every every_nth_scene-th scene in scene-id order):
    EVIDENCE_META, gt_type, status and, for answered scans, the recogniser's uncalibrated label,
    score, margin, the EVIDENCE columns and hit (label == ground truth); rows in manifest order.
    The library's own calibration, if any, is not applied."""
    cfg = config or load_pipeline_config()
    rows = select_sensors(read_manifest(dataset, splits), sensors)
    if every_nth_scene > 1:
        keep = sorted(rows["scene_id"].astype(str).unique())[::every_nth_scene]
        rows = rows[rows["scene_id"].astype(str).isin(keep)]
    if len(rows) == 0:
        raise InputError(f"{dataset}: no scans in split {', '.join(splits)} to calibrate on")
    cols = [c for c in EVIDENCE_META if c in rows.columns]
    jobs = [(str(dataset), file, {int(r["view"]): {k: r[k] for k in cols} for r in g.to_dict("records")})
            for file, g in rows.groupby("file", sort=True)]
    by_file = _map_files(_file_evidence, jobs,
                         functools.partial(_init_evidence_worker, cfg.model_dump(mode="json"), library),
                         len(rows), progress, workers, executor, address)
    return pd.DataFrame([r for _, file, _ in jobs for r in by_file[file]])


def calibrate_library(library: VFHLibrary, dataset: str | Path, split: str = "val", config=None,
                      sensors: Sequence[str] | None = None, progress: Callable[[int, int], None] | None = None,
                      **executor_kw) -> tuple[VFHLibrary, pd.DataFrame]:
    """(a copy of library holding a ScoreCalibrator fitted on the answered scans of one split of a
    dataset (it must be a split the library was not built from), the evidence DataFrame). The map
    is tied to config's recogniser (calibration.recogniser_key). InputError when the split is the
    library's own or holds too little to fit on."""
    cfg = config or load_pipeline_config()
    if split == library.provenance.get("split") and _dataset_name(dataset) == str(library.provenance.get("dataset")):
        raise InputError(f"the library was built from split {split!r} of {dataset}: calibrate on another "
                         "split (its scores there are not those of new scans)")
    df = score_evidence(library, dataset, (split,), cfg, sensors, progress=progress, **executor_kw)
    ok = df[df["status"] == "ok"] if "status" in df else df.iloc[:0]
    try:
        cal = ScoreCalibrator().fit(ok[list(EVIDENCE)].to_numpy(dtype=float) if len(ok) else [],
                                    ok["hit"].to_numpy(dtype=bool) if len(ok) else [])
    except ValueError as e:
        raise InputError(f"{dataset} split {split!r}: {e}") from None
    d = cal.to_dict(recogniser_key(cfg.recognition))
    d["fitted_on"] = {"dataset": _dataset_name(dataset), "split": split, "sensors": None if sensors is None else sorted(sensors),
                      "scans": int(len(df)), "answered": int(len(ok)),
                      "built": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")}
    return dataclasses.replace(library, calibration=d), df
