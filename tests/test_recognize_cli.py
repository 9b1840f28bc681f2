"""`doorkit recognize` and `doorkit library`: the JSON contract, statuses and exit codes."""
from __future__ import annotations

import json

import numpy as np
import pytest

from evaluation.contract import record_problem
from generators.config import load_config
from generators.dataset.generate import generate_dataset
from toolkit.cli.main import main

KEYS = {"scan", "frame", "type", "rotation_center", "spindle_axis", "grasp_point", "finger_points", "length",
        "hinge_side", "door_axis_point", "door_axis_direction", "door_plane_point", "door_plane_normal", "status",
        "error", "score", "noise_model", "missing", "timing_ms"}


@pytest.fixture(scope="module")
def dataset_and_library(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    generate_dataset(load_config("configs/datasets/demo.yaml", scenes=4, views=1), root / "ds")
    assert main(["library", "build", str(root / "ds"), "--out", str(root / "lib.npz"), "--split", "train"]) == 0
    return root / "ds", root / "lib.npz"


def _records(capsys):
    out = capsys.readouterr().out.strip().splitlines()
    return [json.loads(line) for line in out]


def test_json_contract_and_errors(dataset_and_library, capsys, tmp_path):
    ds, lib = dataset_and_library
    scene = sorted((ds / "scenes").glob("*.mcap"))[0]
    damaged = tmp_path / "bad.mcap"
    damaged.write_bytes(scene.read_bytes()[:5000])
    nan_cloud = tmp_path / "nan.npz"
    np.savez(nan_cloud, points=np.full((10, 3), np.nan))
    code = main(["recognize", f"{scene}#0", str(tmp_path / "missing.pcd"), str(damaged), str(nan_cloud),
                 "--library", str(lib), "--json"])
    recs = _records(capsys)
    assert code == 1
    assert len(recs) == 4
    for r in recs:
        # The per-rule points come along where the rules ran; every record keeps the contract.
        assert set(r) - {"rules"} == KEYS and ("rules" not in r or r["status"] == "ok")
        assert record_problem(r) is None, record_problem(r)
        assert r["status"] in ("ok", "no_door", "no_handle", "unknown_handle", "error")
    first, missing, bad, nan = recs
    assert first["status"] != "error" and first["frame"] == "camera_optical"
    assert "total" in first["timing_ms"]
    if first["status"] == "ok":
        assert first["type"] in ("lever", "knob", "pull_handle", "push_bar")
        # The scan's depth noise, from its file's sensor record or estimated from it: a
        # few millimetres at 1.5 m for any sensor the generator models.
        nm = first["noise_model"]
        assert nm["source"] in ("sensor_record", "estimate")
        assert 0.0005 < nm["sigma_1_5m"] < 0.03
        assert len(first["grasp_point"]) == 3 and len(first["finger_points"]) == 3
    for r in (missing, bad, nan):
        assert r["status"] == "error" and r["error"] and "\n" not in r["error"]
    assert "not found" in missing["error"]


def test_all_views_and_exit_code_zero(dataset_and_library, capsys):
    ds, lib = dataset_and_library
    scene = sorted((ds / "scenes").glob("*.mcap"))[0]
    assert main(["recognize", str(scene), "--library", str(lib), "--json"]) == 0
    recs = _records(capsys)
    assert len(recs) == 1 and recs[0]["scan"].endswith("#0")


def test_table_output_and_library_info(dataset_and_library, capsys):
    ds, lib = dataset_and_library
    scene = sorted((ds / "scenes").glob("*.mcap"))[0]
    assert main(["recognize", str(scene), "--library", str(lib)]) == 0
    assert "recognize" in capsys.readouterr().out
    assert main(["library", "info", str(lib)]) == 0
    out = capsys.readouterr().out.splitlines()
    # The library's path (a long temporary one here) and its size stand whole on one line.
    n_entries = len(np.load(lib, allow_pickle=False)["labels"])
    assert f"{lib}: {n_entries} entries" in out


def test_missing_library_is_one_line(capsys, tmp_path):
    assert main(["recognize", "x.pcd", "--library", str(tmp_path / "none.npz")]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("doorkit: error:") and "library file not found" in err and "\n" not in err


def test_a_stage_failing_on_one_scan_does_not_end_the_run(dataset_and_library, capsys, monkeypatch):
    """An unexpected exception inside the pipeline on one scan: that scan is status error
    naming the exception, the next scan still runs, the exit code is 1."""
    from toolkit.recognition.pipeline import DoorPipeline
    ds, lib = dataset_and_library
    scene = sorted((ds / "scenes").glob("*.mcap"))[0]
    real = DoorPipeline.run
    calls = []

    def flaky(self, cloud):
        calls.append(1)
        if len(calls) == 1:
            raise ValueError("min() arg is an empty sequence")
        return real(self, cloud)

    monkeypatch.setattr(DoorPipeline, "run", flaky)
    code = main(["recognize", f"{scene}#0", f"{scene}#0", "--library", str(lib), "--json"])
    first, second = _records(capsys)
    assert code == 1
    assert first["status"] == "error" and first["error"] == "internal error: ValueError: min() arg is an empty sequence"
    assert second["status"] != "error"
