"""Scoring a file of predictions (evaluation.predictions) against ground truth, and its contract.

The source is a dataset folder with a manifest only (scoring predictions reads no scene file):
scenes of 3 views each, ground truth stored as the generator stores it (vectors as JSON text).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from evaluation import contract, predictions
from evaluation.evaluate import dataset_units, evaluate
from evaluation.recognizer import pipeline_record
from evaluation.rows import prediction_rows, read_source_predictions
from evaluation.summary import summarize
from toolkit.cli.main import main
from toolkit.errors import InputError
from toolkit.recognition.pipeline import Recognition as PipelineRecognition

TYPES = ("lever", "knob", "pull_handle", "push_bar")


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v)


def write_manifest(root: Path, scenes: int = 8, views: int = 3) -> pd.DataFrame:
    """A manifest of scenes x views scans with ground truth (camera optical frame, metres)."""
    rng = np.random.default_rng(3)
    rows = []
    for s in range(scenes):
        t = TYPES[s % 4]
        for v in range(views):
            grasp = [rng.uniform(-0.5, 0.5), rng.uniform(-0.3, 0.3), rng.uniform(1.0, 2.5)]
            axis = _unit([rng.normal(0, 0.02), -1.0, rng.normal(0, 0.2)]).tolist()
            rows.append({"scan_id": f"s{s:06d}_v{v:02d}", "scene_id": f"s{s:06d}", "view": v,
                         "file": f"scenes/s{s:06d}.mcap", "split": "test" if s % 2 == 0 else "val",
                         "handle_type": t, "substyle": "a", "camera_distance": 1.5, "sensor": "d435",
                         "gt.frame": "camera_optical", "gt.type": t, "gt.substyle": "a", "gt.length": 0.12,
                         "gt.hinge_side": "left" if s % 3 else "right",
                         "gt.grasp_point": json.dumps(grasp),
                         "gt.rotation_center": None if t == "pull_handle" else json.dumps(
                             (np.asarray(grasp) + [0.05, 0, 0]).tolist()),
                         "gt.door_axis_point": json.dumps([-0.4, 0.0, 2.0]),
                         "gt.door_axis_direction": json.dumps(axis)})
    m = pd.DataFrame(rows)
    root.mkdir(parents=True, exist_ok=True)
    m.to_parquet(root / "manifest.parquet")
    return m


def records_from_gt(m: pd.DataFrame) -> list[dict]:
    """Records equal to the ground truth of every scan, named as `doorkit recognize` names them
    (FILE.mcap#VIEW, from another folder)."""
    out = []
    for sid, r in m.set_index("scan_id").iterrows():
        rc = json.loads(r["gt.rotation_center"]) if isinstance(r["gt.rotation_center"], str) else None
        rec = contract.Recognition(status="ok", type=r["gt.type"], score=0.9, grasp_point=json.loads(r["gt.grasp_point"]),
                                   rotation_center=rc, length=float(r["gt.length"]), hinge_side=r["gt.hinge_side"],
                                   door_axis_point=json.loads(r["gt.door_axis_point"]),
                                   door_axis_direction=json.loads(r["gt.door_axis_direction"]),
                                   timing_ms={"total": 5.0})
        out.append(rec.to_record(f"/elsewhere/{r['file']}#{r['view']}"))
    return out


def write_jsonl(path: Path, records, extra_lines=()) -> Path:
    with open(path, "w") as f:
        for r in records:
            f.write(json.dumps(r) + "\n")
        for line in extra_lines:
            f.write(line + "\n")
    return path


@pytest.fixture()
def source(tmp_path):
    m = write_manifest(tmp_path / "ds")
    return tmp_path / "ds", m


def score(root: Path, pred: Path, splits=("test", "val")) -> tuple[dict, pd.DataFrame]:
    """(overall summary entries, results rows) of a predictions file, as evaluate computes them,
    without writing the report."""
    p, gts = read_source_predictions(pred, root, "dataset", strict=False)
    units, _ = dataset_units(root, splits, set())
    rows = pd.DataFrame(prediction_rows(units, str(root), p, gts))
    return summarize(rows, n_resamples=50)["splits"]["all"]["overall"], rows


def test_predictions_equal_to_the_ground_truth_score_100_percent_and_0_mm(source, tmp_path):
    root, m = source
    o, rows = score(root, write_jsonl(tmp_path / "p.jsonl", records_from_gt(m)))
    assert o["accuracy"]["value"] == 1.0 and o["accuracy"]["n"] == len(m)
    assert o["hinge_side_accuracy"]["value"] == 1.0
    for k in ("err_grasp_point", "err_rotation_center", "err_length", "err_hinge_direction_deg",
              "err_hinge_line_distance"):
        assert o[f"{k}.max"]["value"] == pytest.approx(0.0, abs=1e-12), k
    assert o["err_rotation_center.median"]["n"] == int(m["gt.rotation_center"].notna().sum())
    # Scene parameters come along from the manifest, as in a run of the pipeline.
    assert (rows["camera_distance"] == 1.5).all() and set(rows["sensor"]) == {"d435"}


def test_a_known_perturbation_gives_the_known_error(source, tmp_path):
    root, m = source
    recs = records_from_gt(m)
    tilt = math.radians(2.0)
    for r in recs:
        r["grasp_point"] = (np.asarray(r["grasp_point"]) + [0.003, 0.004, 0.0]).tolist()  # 5 mm off
        d = np.asarray(r["door_axis_direction"])
        # Rotate the axis by 2 degrees about a direction perpendicular to it.
        p = _unit(np.cross(d, [1.0, 0.0, 0.0]))
        r["door_axis_direction"] = (d * math.cos(tilt) + np.cross(p, d) * math.sin(tilt)).tolist()
        r["length"] = 0.12 + 0.01
    o, _ = score(root, write_jsonl(tmp_path / "p.jsonl", recs))
    assert o["err_grasp_point.median"]["value"] == pytest.approx(0.005, abs=1e-12)
    assert o["err_grasp_point.max"]["value"] == pytest.approx(0.005, abs=1e-12)
    assert o["err_hinge_direction_deg.median"]["value"] == pytest.approx(2.0, abs=1e-9)
    assert o["err_length.median"]["value"] == pytest.approx(0.01, abs=1e-12)
    assert o["accuracy"]["value"] == 1.0


def test_missing_and_broken_records_end_to_end(source, tmp_path, capsys):
    root, m = source
    recs = records_from_gt(m)
    dropped = [recs.pop(4), recs.pop(0)]
    pred = write_jsonl(tmp_path / "p.jsonl", recs, [BAD["frame"][0]])  # a record of a dropped scan
    out = tmp_path / "out"
    # Without --strict the problems are warnings: the run is scored, exit 0.
    assert main(["evaluate", str(root), "--split", "test,val", "--predictions", str(pred), "--out", str(out),
                 "--worst-n", "2"]) == 0
    err = [e for e in capsys.readouterr().err.splitlines() if e.startswith("doorkit: warning:")]
    assert err == [f"doorkit: warning: p.jsonl:{len(recs) + 1}: scan 's000000_v00': frame 'world', the scan's "
                   "ground truth is in 'camera_optical'"]
    summary = json.loads((out / "summary.json").read_text())
    want = sorted(predictions.resolve_scan(r["scan"], predictions.scan_aliases(
        {s: {"file": f, "view": v} for s, f, v in zip(m["scan_id"], m["file"], m["view"])})) for r in dropped)
    assert want == ["s000000_v00", "s000001_v01"]
    # The skipped record leaves its scan without a prediction: two scans count as wrong.
    assert summary["run"]["predictions"]["missing"] == want
    assert summary["splits"]["all"]["overall"]["accuracy"]["value"] == pytest.approx((len(m) - 2) / len(m))
    assert summary["run"]["method"] == "p" and summary["run"]["predictions"]["n_problems"] == 1
    report = (out / "report.md").read_text()
    assert "s000001_v01" in report and "frame 'world'" in report
    for name in ("results.parquet", "report.html"):
        assert (out / name).is_file()


BAD = {
    "not json": ("{'scan': 1}", "not a JSON record"),
    "nan": ('{"scan": "s000000_v00", "frame": "camera_optical", "status": "ok", "type": "lever", "length": NaN}',
            "not a JSON record"),
    "short point": ('{"scan": "s000000_v00", "frame": "camera_optical", "status": "ok", "type": "lever", '
                    '"grasp_point": [0.1, 0.2]}', "grasp_point"),
    "status": ('{"scan": "s000000_v00", "frame": "camera_optical", "status": "fine"}', "status"),
    "ok without type": ('{"scan": "s000000_v00", "frame": "camera_optical", "status": "ok", "type": null}', "type"),
    "no scan": ('{"frame": "camera_optical", "status": "no_door"}', "'scan' is a required property"),
    "typo key": ('{"scan": "s000000_v00", "frame": "camera_optical", "status": "no_door", "grasp_pt": null}',
                 "grasp_pt"),
    "score": ('{"scan": "s000000_v00", "frame": "camera_optical", "status": "ok", "type": "knob", "score": 3}',
              "score"),
    "unknown scan": ('{"scan": "s999999_v00", "frame": "camera_optical", "status": "no_door"}', "unknown scan"),
    "frame": ('{"scan": "s000000_v00", "frame": "world", "status": "no_door"}', "frame 'world'"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_each_malformed_record_is_one_clear_line_and_an_error_with_strict(case, source, tmp_path, capsys):
    root, m = source
    line, needle = BAD[case]
    good = [r for r in records_from_gt(m) if not r["scan"].endswith("s000000.mcap#0")]
    pred = write_jsonl(tmp_path / "p.jsonl", good, [line])
    got, _ = read_source_predictions(pred, root, "dataset", strict=False)
    assert len(got.problems) == 1 and needle in got.problems[0], got.problems
    assert got.problems[0].startswith(f"p.jsonl:{len(good) + 1}:") and "\n" not in got.problems[0]
    assert len(got.records) == len(good) and "s000000_v00" not in got.records
    out = tmp_path / "strict"
    assert main(["evaluate", str(root), "--split", "test,val", "--predictions", str(pred),
                 "--out", str(out), "--strict"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("doorkit: error: p.jsonl:") and needle in err[0], err
    assert not (out / "results.parquet").exists()


def test_duplicates_and_overlong_lines_are_named(source, tmp_path, monkeypatch):
    root, m = source
    recs = records_from_gt(m)
    monkeypatch.setattr(predictions, "MAX_LINE_BYTES", 4096)
    pred = write_jsonl(tmp_path / "p.jsonl", recs, [json.dumps(recs[3]), "[" + "1," * 5000 + "1]"])
    aliases = predictions.scan_aliases({s: {"file": f, "view": v} for s, f, v in zip(m["scan_id"], m["file"], m["view"])})
    got = predictions.read_predictions(pred, aliases, {})
    assert len(got.problems) == 2 and len(got.records) == len(m)
    assert f"duplicate of line 4 (scan {m['scan_id'][3]})" in got.problems[0]
    assert got.problems[1] == f"p.jsonl:{len(m) + 2}: line longer than 4096 bytes"
    with pytest.raises(InputError, match="duplicate of line 4"):
        evaluate(root, tmp_path / "out", splits=("test",), predictions=pred, strict=True)


def test_the_schema_holds_the_records_the_pipeline_writes():
    # The pipeline's own result type, filled as a recognised scan and as an early stop.
    ok = PipelineRecognition(status="ok", type="lever", score=0.8, rotation_center=[0.1, 0.2, 1.5],
                             grasp_point=[0.15, 0.2, 1.5], finger_points=[[0.1, 0.2, 1.5]] * 3, length=0.12,
                             hinge_side="left", door_axis_point=[-0.4, 0.0, 2.0], door_axis_direction=[0, -1.0, 0],
                             door_plane_point=[0, 0, 2.0], door_plane_normal=[0, 0, -1.0],
                             rules={"paper": {"rotation_center": None, "grasp_point": [0.1, 0.2, 1.5]}},
                             timing_ms={"door": 3.0, "total": 9.0},
                             noise_model={"source": "estimate", "sigma_1_5m": 0.002})
    stop = PipelineRecognition(status="unknown_handle", error="noise too high", timing_ms={"total": 1.0})
    for res in (ok, stop):
        rec = pipeline_record(res, "x.mcap#0", "camera_optical")
        assert contract.record_problem(json.loads(json.dumps(rec))) is None, rec
    rec = contract.Recognition.from_record(pipeline_record(ok, "x", "camera_optical"))
    assert rec.rules["paper"]["grasp_point"] == [0.1, 0.2, 1.5] and rec.grasp_point == [0.15, 0.2, 1.5]


def test_manifest_ground_truth_reads_each_kind_of_value():
    m = pd.DataFrame({"scan_id": ["a_v00", "b_v00"], "gt.grasp_point": ["[0.5, -0.25, 1.0]", "[1e-3, 0, 2]"],
                      "gt.rotation_center": ["[1, 2, 3] ", None], "gt.length": [0.125, float("nan")],
                      "gt.note": ["[not json", "{}"], "gt.view": np.array([3, 4], dtype=np.int64)})
    gts = predictions.manifest_ground_truth(m)
    assert gts == {"a_v00": {"grasp_point": [0.5, -0.25, 1.0], "rotation_center": [1, 2, 3], "length": 0.125,
                             "note": "[not json", "view": 3},
                   "b_v00": {"grasp_point": [0.001, 0, 2], "rotation_center": None, "length": None, "note": {},
                             "view": 4}}
    assert type(gts["a_v00"]["view"]) is int


@pytest.mark.parametrize("key", ["/d/s1.mcap#2", "d/./s1.mcap#2", "s1.mcap/.#2", "d//s1.mcap#2", "s1.mcap/#2",
                                 "/#2", "#2", ".#2", "../s1.mcap#2"])
def test_a_scan_path_is_matched_by_its_file_name_as_pathlib_reads_it(key):
    path, _, view = key.rpartition("#")
    aliases = {f"{Path(path).name}#{view}": "hit"}
    assert predictions.resolve_scan(key, aliases) == "hit"


def test_a_byte_order_mark_is_named_as_json_names_it():
    with pytest.raises(ValueError, match="BOM"):
        contract.parse_record("\ufeff" + json.dumps({"scan": "a", "frame": "camera_optical", "status": "no_door"}))
