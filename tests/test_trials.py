"""Full opening trials: oracle trials per handle type, the trial MCAP, the Rerun replay."""
from __future__ import annotations

import os
import subprocess

import numpy as np
import pytest

from generators.config import load_config
from generators.sampling import scene_rng
from generators.scene.spec import SceneSpec, sample_door, sample_scene
from toolkit.trials.batch import report, wilson
from toolkit.trials.execute import CAUSES
from toolkit.trials.record import read_trial_mcap, write_trial_mcap
from toolkit.trials.replay import replay
from toolkit.trials.trial import run_trial

CFG = load_config("configs/datasets/demo.yaml", scenes=200, views=1)


def _find(htype: str, opening: str = "push"):
    if (htype, opening) == ("push_bar", "pull"):
        # The generator puts push bars on push doors alone (EN 1125); the planner keeps its
        # method for one on a pull door (held, pressed and pulled), tried on the first push
        # bar whose door was drawn a pull door: the scene generator 0.4.0 made.
        for i in range(200):
            s = sample_scene(CFG, i)
            if s.handle["type"] == "push_bar" and sample_door(CFG, scene_rng(CFG.seed, i, stream=0))["opening"] == "pull":
                return SceneSpec(**{**s.to_dict(), "door": {**s.door, "opening": "pull"}})
    for i in range(200):
        s = sample_scene(CFG, i)
        if s.handle["type"] == htype and s.door["opening"] == opening:
            return s
    pytest.skip(f"no {htype} {opening} scene in the first 200")


_RESULTS = {}


def _trial(htype: str):
    if htype not in _RESULTS:
        # The constraint hold: these check the trial's plumbing end to end; friction-only
        # figures are bench_trials'.
        _RESULTS[htype] = run_trial(None, "", oracle=True, spec=_find(htype), dataset_config=CFG, time_limit=60.0,
                                    hold="constraint")
    return _RESULTS[htype]


@pytest.mark.parametrize("htype", ["lever", "knob", "push_bar", "pull_handle"])
def test_oracle_trial_opens_the_door(htype):
    r = _trial(htype)
    assert r.cause is None, (r.cause, r.message)
    assert r.success
    assert r.door_max_deg >= 70.0
    assert r.released
    assert r.sim_time > 0 and r.wall_time > 0
    row = r.row()
    assert row["handle_type"] == htype and row["success"]


@pytest.mark.parametrize("htype", ["lever", "push_bar"])
def test_oracle_trial_pulls_a_pull_door_open(htype):
    """A pull door is pulled to the passable angle by its handle, the base carried round the
    hinge; the held push bar stays pressed while the leaf leaves the frame."""
    r = run_trial(None, "", oracle=True, spec=_find(htype, "pull"), dataset_config=CFG, time_limit=60.0,
                  hold="constraint")
    assert r.cause is None, (r.cause, r.message)
    assert r.success and r.door_max_deg >= 70.0 and r.released
    assert "reposition" not in r.plan_steps and r.plan_steps[-1] == "release"
    assert r.constraint_used
    swing = next(e for e in r.events if e["kind"] == "step" and e["message"] == "end swing")
    assert swing["door_deg"] >= 65.0  # opened while held, not flung


def test_push_keeps_the_base_in_front_of_the_wall():
    """While the palm pushes, the base stays in front of the closed door's plane (the wall
    face at y = 0, the leaf `recess` behind it; the robot at y < 0)."""
    from toolkit.trials.execute import WALL_CLEARANCE
    r = _trial("knob")
    assert r.opening == "push" and "push" in r.plan_steps
    iy = r.robot_joint_names.index("base_y")
    ys = [s.q[iy] for s in r.samples if s.step == "push"]
    assert ys and max(ys) <= r.spec["door"]["recess"] - WALL_CLEARANCE + 0.03


def test_perception_trial_plans_from_a_closer_second_look():
    """With perception in the loop the robot drives up and scans again before planning: the
    plan's scan is taken about LOOK_DISTANCE in front of the door, facing it, nearer than
    the start, and the handle it saw is where the ground truth has it."""
    from generators.groundtruth import world_ground_truth
    from generators.scene.urdf import build_scene_model
    from toolkit.planning.look import LOOK_DISTANCE
    spec = _find("knob")
    r = run_trial(None, "", oracle=False, spec=spec, dataset_config=CFG, time_limit=20.0)
    gt = world_ground_truth(build_scene_model(spec), spec.handle["alpha"])
    n = np.asarray(gt["door_plane_normal"])
    T_wc = np.asarray(r.scan["T_world_camera"])
    d = float((T_wc[:3, 3] - np.asarray(gt["door_plane_point"])) @ n)
    assert abs(d - LOOK_DISTANCE) < 0.05
    assert d < -r.start_pose[1] - 0.05  # nearer the wall (y = 0) than the start
    z = T_wc[:3, 2] - T_wc[2, 2] * np.array([0.0, 0.0, 1.0])
    assert np.dot(z / np.linalg.norm(z), -n) > np.cos(np.radians(3.0))
    assert r.scan["t"] > 0 and any(e["kind"] == "look" and "closer scan" in e["message"] for e in r.events)
    assert r.detected_type == "knob" and r.grasp_error is not None and r.grasp_error < 0.015


def test_turn_gives_way_to_a_rotation_centre_estimated_off():
    """A lever's rotation centre estimated 12 mm too far from the grasp point: the
    force-guided turn lets the hand give way to the handle's own arc, so the latch frees,
    the handle is not driven through its stop, and the door opens."""
    def farther(rec):
        rc, g = np.asarray(rec["rotation_center"]), np.asarray(rec["grasp_point"])
        return {**rec, "rotation_center": (rc - 0.012 * (g - rc) / np.linalg.norm(g - rc)).tolist()}
    r = run_trial(None, "", oracle=True, spec=_find("lever"), dataset_config=CFG, time_limit=60.0, perturb=farther,
                  hold="constraint")
    assert np.isclose(r.rotation_center_error, 0.012, atol=1e-6)
    assert r.cause is None, (r.cause, r.message)
    gave = [e for e in r.events if e["kind"] == "unlatch" and "gave way" in e["message"]]
    assert gave and 0.002 < np.linalg.norm(gave[0]["offset"]) <= 0.025


def test_failure_causes_are_from_the_taxonomy():
    assert set(CAUSES) == {"no_detection", "wrong_type", "plan_failed", "ik_failed", "slipped",
                           "latch_not_freed", "collision", "finger_overload", "timeout"}


def test_trial_from_a_generated_dataset(tmp_path):
    from generators.dataset.generate import generate_dataset
    generate_dataset(load_config("configs/datasets/demo.yaml", scenes=2, views=1), tmp_path / "ds")
    r = run_trial(tmp_path / "ds", "s000000", oracle=True, time_limit=5.0)
    assert r.scene_id == "s000000"
    assert r.plan_steps[:2] == ["approach", "pre_grasp"]
    # Five simulated seconds are not enough to open a door.
    assert not r.success and r.cause == "timeout"


@pytest.mark.slow
def test_trial_mcap_round_trip_and_replay(tmp_path):
    r = _trial("knob")
    path = write_trial_mcap(r, tmp_path / "t.mcap")
    assert not list(tmp_path.glob(".*tmp"))
    d = read_trial_mcap(path)
    assert {"robot.urdf", "scene.urdf"} <= set(d["attachments"])
    for topic in ("/perception", "/plan", "/paths", "/door", "/events", "/outcome"):
        assert topic in d["json"], topic
    assert d["json"]["/outcome"][0][1]["success"] == r.success
    assert len(d["joint_states"]) == len(r.samples)
    t = np.array([s[0] for s in d["joint_states"]])
    assert np.median(np.diff(t)) <= 1 / 30 + 1e-6  # ≥ 30 Hz
    assert d["images"]["/camera/depth"].shape == r.scan["depth_mm"].shape
    assert d["statistics"].channel_count >= 10

    rrd = replay(path, tmp_path / "t.rrd")
    env = dict(os.environ, RERUN_ANALYTICS="false")
    rerun = os.path.join(os.path.dirname(__import__("sys").executable), "rerun")
    out = subprocess.run([rerun, "rrd", "verify", str(rrd)], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    from rerun.chunk import RrdReader
    reader = RrdReader(str(rrd))
    paths = set()
    for chunk in reader.stream().to_chunks():
        paths.add(str(chunk.entity_path))
    for expected in ("/plots/door_angle", "/camera/image", "/world/scan", "/log/steps", "/world/paths/executed"):
        assert any(p.startswith(expected) for p in paths), (expected, sorted(paths)[:20])
    assert any(p.startswith("/transforms/robot/") for p in paths)
    assert any(p.startswith("/robot") for p in paths) and any(p.startswith("/scene") for p in paths)


def test_wilson_and_report():
    # The Wilson score interval in closed form (z the 97.5 % normal quantile): the reference.
    z = 1.959963984540054
    for k, n in ((19, 20), (0, 10), (7, 24)):
        p = k / n
        c = (p + z * z / (2 * n)) / (1 + z * z / n)
        h = z * (p * (1 - p) / n + z * z / (4 * n * n)) ** 0.5 / (1 + z * z / n)
        assert wilson(k, n) == pytest.approx((c - h, c + h), abs=1e-9)
    assert all(x != x for x in wilson(0, 0))  # NaN: no trials, no interval
    import pandas as pd
    df = pd.DataFrame([{"oracle": True, "success": True, "cause": None, "handle_type": "knob", "opening": "push",
                        "hinge_side": "left", "constraint_used": True, "sim_time": 30.0, "wall_time": 3.0,
                        "realtime_factor": 10.0},
                       {"oracle": True, "success": False, "cause": "slipped", "handle_type": "lever",
                        "opening": "pull", "hinge_side": "right", "constraint_used": True, "sim_time": 20.0,
                        "wall_time": 2.0, "realtime_factor": 10.0}])
    rep = report(df)
    assert rep["oracle"]["overall"]["n"] == 2 and rep["oracle"]["causes"] == {"slipped": 1}
    assert rep["oracle"]["handle_type"]["knob"]["rate"] == 1.0


@pytest.mark.slow
def test_a_knob_that_cannot_turn_is_not_reported_at_its_stop(monkeypatch):
    """A knob held at rest by its stop (travel 0): the friction grip slides round it or
    gives, and the executor, which reads only the robot's sensors, must not report having
    turned it to its stop; the trial fails without the latch freed."""
    import math

    from toolkit.trials import trial as trial_module
    from toolkit.trials.mechanism import TrialMechanism

    class Seized(TrialMechanism):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            lo, _ = self.handle_limits
            self.handle_limits = (lo, lo)

    monkeypatch.setattr(trial_module, "TrialMechanism", Seized)
    r = run_trial(None, "", oracle=True, spec=_find("knob"), dataset_config=CFG, time_limit=40.0)
    assert r.handle_max < math.radians(2.0)  # the referee: the knob did not turn
    turns = [e for e in r.events if e["kind"] == "unlatch" and "turned" in e]
    assert turns, [e["message"] for e in r.events]
    assert not any(e.get("stop_felt") for e in turns), [e["message"] for e in turns]
    assert not any("stop felt" in e["message"] and "no stop felt" not in e["message"] for e in turns)
    assert not r.success and r.cause in ("latch_not_freed", "slipped")
    assert "to its stop" not in r.message, r.message


def test_scene_ids_by_handle_type(tmp_path):
    """--types keeps the first scenes of those handle types, by id, --scenes those scene ids;
    an unknown type or scene is named."""
    import pandas as pd

    from toolkit.trials.batch import scene_ids
    rows = [("s000003", "knob"), ("s000000", "knob"), ("s000001", "lever"), ("s000002", "push_bar"),
            ("s000004", "lever")]
    pd.DataFrame([{"scene_id": s, "handle_type": t, "view": v} for s, t in rows for v in range(2)]).to_parquet(
        tmp_path / "manifest.parquet")
    assert scene_ids(tmp_path, 3) == ["s000000", "s000001", "s000002"]
    assert scene_ids(tmp_path, 3, ["lever", "knob"]) == ["s000000", "s000001", "s000003"]
    assert scene_ids(tmp_path, 1, ["lever"]) == ["s000001"]
    with pytest.raises(ValueError, match="door_knocker"):
        scene_ids(tmp_path, 3, ["door_knocker"])
    assert scene_ids(tmp_path, 5, scenes=["s000004", "s000002"]) == ["s000002", "s000004"]
    assert scene_ids(tmp_path, 5, ["lever"], scenes=["s000004", "s000002"]) == ["s000004"]
    with pytest.raises(ValueError, match="s000009"):
        scene_ids(tmp_path, 5, scenes=["s000009"])
    with pytest.raises(ValueError, match="no manifest.parquet"):
        scene_ids(tmp_path / "elsewhere", 5)


def test_a_batch_of_scenes_the_dataset_lacks_leaves_no_output(tmp_path):
    """A scene id the dataset does not hold is named before anything is written."""
    import pandas as pd

    from toolkit.trials.batch import run_batch
    pd.DataFrame([{"scene_id": "s000000", "handle_type": "knob", "view": 0}]).to_parquet(tmp_path / "manifest.parquet")
    out = tmp_path / "runs"
    with pytest.raises(ValueError, match="s000007"):
        run_batch(tmp_path, 1, out, scenes=["s000007"], progress=None)
    assert not out.exists()


@pytest.mark.slow
def test_the_wrong_grasp_way_slips_where_the_right_one_holds(monkeypatch):
    """One lever, friction holding, two grasp ways. Isosceles (the two fingers on top press
    the lever down, the thumb below) turns it past its unlatch angle and the door opens;
    equilateral (three fingers at 120 deg about the approach) holds the lever by friction
    alone: the pads slip over it, the lever stays at rest and the door shut."""
    import math

    import toolkit.planning.grasp_pattern as gp
    spec = _find("lever")
    right = run_trial(None, "", oracle=True, spec=spec, dataset_config=CFG, time_limit=40.0)
    own = gp.grasp_way
    monkeypatch.setattr(gp, "grasp_way", lambda t: "equilateral" if t == "lever" else own(t))
    wrong = run_trial(None, "", oracle=True, spec=spec, dataset_config=CFG, time_limit=40.0)
    print(f"isosceles: {right.cause}, lever {math.degrees(right.handle_max):.1f} deg, slips {right.slips}; "
          f"equilateral: {wrong.cause}, lever {math.degrees(wrong.handle_max):.1f} deg, slips {wrong.slips}")
    ways = [next(s["params"]["grasp_way"] for s in r.plan["steps"] if s["name"] == "grasp") for r in (right, wrong)]
    assert ways == ["isosceles", "equilateral"]
    from generators.scene.urdf import build_scene_model
    unlatch = build_scene_model(spec).handle.unlatch
    assert right.success and right.handle_max >= unlatch, (right.cause, right.message)
    assert not wrong.success and wrong.handle_max < unlatch
    assert wrong.handle_max < math.radians(5.0)
    assert wrong.slips > right.slips


def test_a_push_door_without_latch_is_pushed_from_shut_by_the_palm():
    """A fixed pull handle on a push door: no latch holds the leaf, so the palm pushes it
    open from closed and no finger is ever caught between bar and leaf or lining, as the
    fingers round a held bar are while the leaf swings in and while the hand lets go.
    Judged under friction holding by the referee's finger forces against the data sheet."""
    from toolkit.robot import gripper
    r = run_trial(None, "", oracle=True, spec=_find("pull_handle"), dataset_config=CFG, time_limit=40.0)
    assert r.plan_steps == ["reposition", "push"]
    assert r.cause is None, (r.cause, r.message)
    assert r.success and r.door_max_deg >= 70.0 and r.released
    assert r.max_finger_force_sustained <= 0.5 * gripper.pad_force_limit()


def test_bench_trials_pairs_trials_by_scene_mode_and_seed():
    """Two runs of three scenes in both modes: scene b opens only in the later run with
    perception, scene c only in the earlier one for the oracle; a trial of the earlier run with
    another seed, and rows in another order, change nothing."""
    import pandas as pd

    from evaluation.benchmarks.bench_trials import paired_lines
    before = pd.DataFrame({"scene_id": list("abcabc") + ["b"], "oracle": [False] * 3 + [True] * 3 + [False],
                           "seed": [0] * 6 + [1], "success": [True, False, True, True, True, True, True]})
    after = pd.DataFrame({"scene_id": list("cbacba"), "oracle": [False] * 3 + [True] * 3, "seed": [0] * 6,
                          "success": [True, True, True, False, True, True]})
    perception, oracle = paired_lines(before, after)
    assert perception.startswith("    perception: 3 trials, opened only now 1 ['b'], only before 0 []")
    assert oracle.startswith("    oracle: 3 trials, opened only now 0 [], only before 1 ['c']")
    assert perception.endswith("p 1.000") and oracle.endswith("p 1.000")
