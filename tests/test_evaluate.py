"""`doorkit evaluate` and the per-scan errors: hand-computed errors, dataset and export sources,
resume, damaged scans, and the Rerun recordings of `recognize --rrd` and `--rrd-worst`."""
from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from evaluation.contract import record_problem
from evaluation.errors import direction_error_deg, hinge_line_distance, point_at_height, scan_errors
from evaluation.evaluate import evaluate
from generators.config import load_config
from generators.dataset.generate import generate_dataset
from toolkit.cli.main import main

ALL_SPLITS = "train,val,test,test_unseen"
RERUN = Path(sys.executable).with_name("rerun")


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("evaluate")
    generate_dataset(load_config("configs/datasets/demo.yaml", scenes=8, views=1), root / "ds")
    return root / "ds"


@pytest.fixture(scope="module")
def evaluated(dataset, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("report") / "run"
    assert main(["evaluate", str(dataset), "--out", str(out), "--split", ALL_SPLITS, "--workers", "2",
                 "--batch-size", "3", "--rrd-worst", "2"]) == 0
    return out


@pytest.fixture(scope="module")
def exported(dataset, tmp_path_factory) -> Path:
    exp = tmp_path_factory.mktemp("export") / "scans"
    assert main(["export", str(dataset), "--out", str(exp)]) == 0
    return exp


def _verify_rrd(path: Path) -> list[str]:
    env = dict(os.environ, RERUN_ANALYTICS="false")
    proc = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True, text=True, env=env,
                          timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    from rerun.chunk import RrdReader
    return [a.rsplit(".", 1)[-1] for a in RrdReader(str(path)).store().schema().archetypes()]


# --- errors on hand-computed cases ------------------------------------------------------------------

def test_direction_error_is_sign_insensitive_degrees():
    assert direction_error_deg([0, 0, 1], [0, 1, 1]) == pytest.approx(45.0)
    assert direction_error_deg([0, 0, 1], [0, 0, -3]) == pytest.approx(0.0, abs=1e-12)
    assert direction_error_deg([0, 1, 0], [0, -1, 1e-3]) == pytest.approx(math.degrees(1e-3), rel=1e-6)
    assert direction_error_deg([1, 0, 0], [0, 2, 0]) == pytest.approx(90.0)
    assert math.isnan(direction_error_deg([1, 0, 0], None))


def test_hinge_line_distance_at_handle_height():
    # True hinge: the y axis; grasp point 0.8 m across at height y = 1, so the reference is (0, 1, 0).
    assert np.allclose(point_at_height([0, 0, 0], [0, 2, 0], [0.8, 1.0, 0.0]), [0, 1, 0])
    # A parallel estimate 3 cm across and 4 cm deep: 5 cm off everywhere.
    assert hinge_line_distance([0, 0, 0], [0, 1, 0], [0.8, 1, 0], [0.03, 5, 0.04], [0, -1, 0]) == pytest.approx(0.05)
    # An estimate through the origin tilted by 1 in 10: at (0, 1, 0) it is 1/sqrt(101) m away.
    d = hinge_line_distance([0, 0, 0], [0, 1, 0], [0.8, 1, 0], [0, 0, 0], [1, 10, 0])
    assert d == pytest.approx(1 / math.sqrt(101))
    assert math.isnan(hinge_line_distance([0, 0, 0], [0, 1, 0], [0.8, 1, 0], None, None))


def test_scan_errors_of_a_json_record():
    gt = {"type": "lever", "rotation_center": [0, 0, 1], "grasp_point": [0.1, 0, 1], "length": 0.12,
          "hinge_side": "left", "door_axis_point": [-0.8, 0, 1], "door_axis_direction": [0, -1, 0]}
    rec = {"status": "ok", "type": "knob", "rotation_center": [0, 0.003, 1.004], "grasp_point": [0.1, 0, 1.01],
           "length": 0.1, "hinge_side": "right", "door_axis_point": [-0.78, 0.5, 1], "door_axis_direction": [0, 1, 0]}
    e = scan_errors(gt, rec)
    assert e["err_rotation_center"] == pytest.approx(0.005)
    assert e["err_grasp_point"] == pytest.approx(0.01)
    assert e["err_length"] == pytest.approx(0.02)
    assert e["err_hinge_direction_deg"] == pytest.approx(0.0, abs=1e-9)
    assert e["err_hinge_line_distance"] == pytest.approx(0.02)
    assert e["hinge_side_correct"] is False
    assert math.isnan(e["err_grasp_point_paper"])  # a JSON record carries no per-rule points
    fixed = scan_errors({**gt, "rotation_center": None}, {**rec, "status": "no_handle"})
    assert math.isnan(fixed["err_grasp_point"]) and fixed["hinge_side_correct"] is None


# --- evaluate -----------------------------------------------------------------------------------------

def test_evaluate_dataset_writes_results_and_report(evaluated, dataset):
    df = pd.read_parquet(evaluated / "results.parquet")
    manifest = pd.read_parquet(dataset / "manifest.parquet")
    assert sorted(df["scan_id"]) == sorted(manifest["scan_id"])
    assert not df["scan_id"].duplicated().any()
    assert {"camera_distance", "camera_yaw", "color.contrast", "timing_ms.total"} <= set(df.columns)
    summary = json.loads((evaluated / "summary.json").read_text())
    assert summary["n_scans"] == len(manifest)
    shares = {k.split(".", 1)[1]: v["value"] for k, v in summary["splits"]["all"]["overall"].items()
              if k.startswith("status_share.")}
    counts = df["status"].value_counts()
    for status, share in shares.items():
        assert share * len(df) == pytest.approx(counts.get(status, 0))
    assert "<html" in (evaluated / "report.html").read_text()[:200].lower()
    ok = df[df["status"] == "ok"]
    assert ok["err_grasp_point"].notna().all()
    assert set(_verify_rrd(evaluated / "worst.rrd")) >= {"Points3D", "TextDocument"}


def test_second_run_does_no_work(evaluated, dataset):
    before = pd.read_parquet(evaluated / "results.parquet")
    res = evaluate(dataset, evaluated, splits=tuple(ALL_SPLITS.split(",")))
    assert res.run_now == 0 and res.scans == len(before)


@pytest.mark.slow
def test_interrupted_run_resumes(dataset, tmp_path):
    out = tmp_path / "run"
    calls = []

    def stop_after_first_batch(done, total):
        calls.append(done)
        if done >= 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        evaluate(dataset, out, splits=tuple(ALL_SPLITS.split(",")), batch_size=2, progress=stop_after_first_batch)
    assert not (out / "results.parquet").exists()
    res = evaluate(dataset, out, splits=tuple(ALL_SPLITS.split(",")), batch_size=2)
    assert 0 < res.run_now < res.scans == 8
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 8 and not df["scan_id"].duplicated().any()


def test_export_folder_source(exported, tmp_path, capsys):
    # Four scans keep it fast: exported clouds are unorganised, the pipeline's slower path.
    exp = tmp_path / "export"
    exp.mkdir()
    for pcd in sorted(exported.glob("*.pcd"))[:4]:
        shutil.copy(pcd, exp)
        shutil.copy(pcd.with_suffix(".json"), exp)
    out = tmp_path / "report"
    assert main(["evaluate", str(exp), "--out", str(out)]) == 0
    assert "report.html" in capsys.readouterr().out
    df = pd.read_parquet(out / "results.parquet")
    assert sorted(df["scan_id"]) == sorted(p.stem for p in exp.glob("*.pcd"))
    assert set(df["split"]) == {"test"} and df["gt_type"].notna().all()
    assert "camera_distance" not in df.columns
    assert (out / "report.html").is_file() and (out / "summary.json").is_file()


@pytest.mark.slow
def test_damaged_scans_are_errors_and_strict_fails(dataset, exported, tmp_path, capsys):
    ds = tmp_path / "ds"
    shutil.copytree(dataset, ds)
    scene = sorted((ds / "scenes").glob("*.mcap"))[0]
    scene.write_bytes(scene.read_bytes()[:4000])
    out = tmp_path / "report"
    args = ["evaluate", str(ds), "--out", str(out), "--split", ALL_SPLITS]
    assert main(args) == 0
    df = pd.read_parquet(out / "results.parquet")
    assert len(df) == 8
    err = df[df["status"] == "error"]
    assert len(err) == 1 and "damaged" in err["error"].iloc[0]
    assert "error 1" in capsys.readouterr().out
    assert main(args + ["--strict"]) == 1  # resumed: nothing run again, the error still counts

    # Two exported scans, one truncated and one without its ground truth: both are error rows.
    exp = tmp_path / "export"
    exp.mkdir()
    first, second = sorted(exported.glob("*.pcd"))[:2]
    for pcd in (first, second):
        shutil.copy(pcd, exp)
        shutil.copy(pcd.with_suffix(".json"), exp)
    (exp / first.name).write_bytes(first.read_bytes()[:300])
    (exp / second.with_suffix(".json").name).write_text("{not json")
    assert main(["evaluate", str(exp), "--out", str(tmp_path / "export_report"), "--strict"]) == 1
    df = pd.read_parquet(tmp_path / "export_report" / "results.parquet")
    assert list(df["status"]) == ["error", "error"]
    assert "unreadable ground truth" in df["error"].iloc[1]


def test_recognize_rrd(evaluated, dataset, tmp_path, capsys):
    df = pd.read_parquet(evaluated / "results.parquet")
    ok = df[df["status"] == "ok"].iloc[0]
    spec = f"{dataset / ok['file']}#{int(ok['view'])}"
    rrd = tmp_path / "scan.rrd"
    assert main(["recognize", spec, "--json", "--rrd", str(rrd)]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 1
    rec = json.loads(lines[0])
    assert rec["status"] == "ok" and set(rec) == {
        "scan", "frame", "type", "rotation_center", "spindle_axis", "grasp_point", "finger_points", "length",
        "hinge_side", "door_axis_point", "door_axis_direction", "door_plane_point", "door_plane_normal", "status",
        "error", "score", "noise_model", "timing_ms", "rules", "missing"}
    assert record_problem(rec) is None and set(rec["rules"]) <= {"paper", "template"}
    assert set(_verify_rrd(rrd)) >= {"Points3D", "Boxes3D", "BarChart", "LineStrips3D", "TextDocument"}
