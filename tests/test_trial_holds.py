"""Friction holding on staged scenes (tests/fixtures/trial_scenes: scene specs of the standard
dataset on which the friction grip failed): oracle trials, judged by the referee's figures.

Each is a full trial (20-40 s of wall time): marked slow.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from generators.config import DatasetConfig
from generators.scene.spec import SceneSpec
from toolkit.robot import gripper
from toolkit.trials.trial import run_trial

SCENES = Path(__file__).parent / "fixtures" / "trial_scenes"


def _spec(name: str) -> SceneSpec:
    return SceneSpec.from_dict(json.loads((SCENES / f"{name}.json").read_text()))


def _samples_in(r, step: str):
    return [s for s in r.samples if s.step == step]


@pytest.mark.slow
def test_a_pulled_bar_is_let_go_without_dragging_the_door():
    """A horizontal bar on a pull door, pulled open with the arm compliant (lagging its
    command): opening the hand there let the arm spring to its command and drive a finger,
    still behind the bar, into it (over 200 N held) and drag the door 10 deg further on the
    way out. Let go where the arm stands, the fingers come off the bar."""
    spec = _spec("s000022")
    assert spec.handle["type"] == "pull_handle" and spec.door["opening"] == "pull"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    release = _samples_in(r, "release")
    assert release, [e["message"] for e in r.events]
    # Where the robot last touched the door, against where the release began (the leaf
    # swings on by itself once let go: that is not the hand's doing).
    dragged = r.door_let_go_deg - math.degrees(release[0].hinge)
    assert dragged < 3.0, f"the hand dragged the door {dragged:.1f} deg on the way out"
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_bar_on_a_push_door_is_not_held_but_pushed_by_the_palm():
    """A vertical bar on a push door: held while the door was swung ajar, the hand ran off the
    bar's arc across the grip and held a finger on it with over 300 N, and once the arc was
    mended the fingers round the bar still met the leaf and the lining as it swung in. With no
    latch to free, the palm pushes the leaf open from closed: the bar is never grasped, and no
    finger comes near its limit."""
    spec = _spec("s000012")
    assert spec.handle["type"] == "pull_handle" and spec.door["opening"] == "push"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    kinds = [e["message"].split()[-1] for e in r.events if e["message"].startswith("begin ")]
    assert kinds == ["reposition", "push"], [e["message"] for e in r.events]
    assert r.door_max_deg >= 70.0 and r.door_final_deg >= 70.0, (r.door_max_deg, r.door_final_deg)
    assert r.max_finger_force_sustained <= 0.5 * gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_turned_knob_stays_turned_through_the_test_push():
    """A knob on a push door, turned past its latch against its spring by the pads' friction
    alone: a quick test push asked the same friction for the leaf's start and the knob spun
    back into its latch before the leaf left the frame, twice (the door held at 0 deg). A
    gentler push leaves it turned and the door gives to the first test."""
    spec = _spec("s000006")
    assert spec.handle["type"] == "knob" and spec.door["opening"] == "push"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    tests = [e for e in r.events if e["kind"] == "unlatch" and "gave" in e]
    assert tests and tests[0]["gave"], [e["message"] for e in r.events]
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_pulled_bar_stays_in_the_hand_to_the_passable_angle():
    """A horizontal bar on a pull door, the robot carried round the hinge: re-estimated once,
    after the first 20 deg, the hinge axis left the hand drifting off the bar's arc and the
    bar came out of the grip at 69 deg, short of the passable 70. Re-estimated from the
    hand's whole path every 20 deg (and the hand centred on the bar once closed), the hand
    carries the door past it."""
    spec = _spec("s000018")
    assert spec.handle["type"] == "pull_handle" and spec.door["opening"] == "pull"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    refits = [e for e in r.events if e["kind"] == "swing" and "hinge_shift" in e]
    assert len(refits) >= 2, [e["message"] for e in r.events]
    assert r.door_max_deg >= 70.0 and r.door_final_deg >= 70.0, (r.door_max_deg, r.door_final_deg)
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert not r.constraint_used
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_pulled_vertical_bar_is_held_centred_between_the_fingers():
    """A long vertical bar on a pull door with a closer: closed where the plan put the grip,
    a few millimetres beside the bar, the stiff arm pressed one finger on it with 150 N
    against the others' 20-30 N, and the bar worked its way out of the hand at 38 deg of
    the pull. Moved the way the bar pushes it once the fingers are closed, the hand holds it
    to the passable angle, and lets go there."""
    spec = _spec("s000001")
    assert spec.handle["type"] == "pull_handle" and spec.door["opening"] == "pull"
    assert spec.door["closer_stiffness"] > 0
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    centred = [e for e in r.events if e["kind"] == "grasp" and "force" in e]
    assert centred, [e["message"] for e in r.events]
    # The closer swings it back once let go, from then to the trial's end (about 1.3 s of
    # it when the fingers come off the bar at once): it stays open where the hand let go
    # (the verdict's stays_open for a door with a closer).
    assert r.door_max_deg >= 70.0 and r.door_let_go_deg >= 70.0, (r.door_max_deg, r.door_let_go_deg)
    assert r.criteria["stays_open"]
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.max_penetration <= 0.005, r.max_penetration
    assert not r.constraint_used
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_short_lever_is_held_by_both_fingers():
    """A 73 mm lever on a pull door: side by side, the two fingers on top stood 66 mm apart
    and the tip-side one closed past the lever's tip, so one finger alone pressed it and the
    lever slipped from under it at every turn (the door never gave). Closed side by side
    (gripper.isosceles_base_angle) both press it, the lever turns to its stop and the door
    is pulled open."""
    spec = _spec("s000023")
    assert spec.handle["type"] == "lever" and spec.door["opening"] == "pull"
    assert spec.handle["params"]["length"] < 0.075
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    closed = [e for e in r.events if e["kind"] == "grasp" and "forces" in e]
    assert closed, [e["message"] for e in r.events]
    assert closed[0]["forces"]["finger_1"] > 0.5 and closed[0]["forces"]["finger_2"] > 0.5, closed[0]["forces"]
    assert r.door_max_deg >= 70.0 and r.door_final_deg >= 70.0, (r.door_max_deg, r.door_final_deg)
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.criteria["unlatched_by_hand"]
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_short_lever_is_tested_at_its_usual_travel_before_the_hand_turns_on():
    """A 69 mm return lever on a push door (standard set s000126): turned in one go to the
    60 deg limit, it reached its stop at about 45 deg of the hand's turn, and as the hand
    turned on round the stopped lever its fingers were pushed off it before any stop was
    felt; the lever sprang back, the latch caught again and the test push found the door
    shut, twice (latch_not_freed). Turned first to a lever's usual travel and tested there,
    the door gives to the first test with the lever past its unlatch angle."""
    spec = _spec("s000126")
    hp = spec.handle["params"]
    assert spec.handle["type"] == "lever" and hp["length"] < 0.08
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    tests = [e for e in r.events if e["kind"] == "unlatch" and "gave" in e]
    assert tests and tests[0]["gave"], [e["message"] for e in r.events]
    assert hp["unlatch"] <= r.handle_max, (r.handle_max, hp["unlatch"])
    assert r.criteria["unlatched_by_hand"] and r.door_max_deg >= 70.0 and r.door_final_deg >= 70.0
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
@pytest.mark.parametrize("index", [5, 19])
def test_a_push_bar_scene_of_the_standard_set_is_a_push_door_now(index):
    """Scenes 5 and 19 of the standard config were push bars on pull doors under generator
    0.4.0: pulled, the bar's spring lets the bar out and the latch catches again before the
    leaf leaves the frame, a scene no robot opens by the bar. Made by this generator (EN 1125:
    the bar on the face the door opens away from) they are push doors, and the bar is
    pressed and the door pushed open."""
    from generators.config import load_config
    from generators.scene.spec import sample_scene
    cfg = load_config("configs/datasets/standard.yaml")
    spec = sample_scene(cfg, index)
    assert spec.handle["type"] == "push_bar" and spec.door["opening"] == "push"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=cfg, time_limit=40.0)
    assert r.criteria["unlatched_by_hand"] and r.door_max_deg >= 70.0 and r.door_final_deg >= 70.0
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_knob_near_the_latch_edge_is_turned_back_when_its_hand_meets_the_jamb():
    """A knob 55 mm from the latch edge of a push door, turned past its latch: as the leaf
    swings in, the digit the turn brought round to the latch side runs into the jamb's
    lining (the hand held 80 mm back and over 900 N on the thumb), and wedged there it drags
    the door shut as the hand lets go. Held back by a millimetre the swing ends, the hand
    rolls the knob back until its digits straddle the latch side, lets go, and the palm
    pushes the door open."""
    spec = _spec("s000014")
    assert spec.handle["type"] == "knob" and spec.door["opening"] == "push"
    assert spec.handle["latch_inset"] < 0.06
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    held = [e for e in r.events if e["kind"] == "swing" and "held_back" in e]
    assert held, [e["message"] for e in r.events]
    assert r.door_max_deg >= 70.0 and r.door_final_deg >= 70.0, (r.door_max_deg, r.door_final_deg)
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_looks_that_disagree_on_the_handle_are_settled_by_a_look_centred_on_it(monkeypatch):
    """A 0.59 m horizontal bar near the latch edge of a pull door, perception in the loop:
    the closer look, shifted toward the hinge to see the leaf's middle, cuts the bar at the
    image border and reads it as a lever; the first look saw a pull handle. A third look
    centred on the handle sees it whole, agrees with the first, and the door opens. The
    closer look is staged at the leaf's middle as planned before it stood back for a handle
    wider than its view (trial._closer_pose), which would keep the looks from disagreeing."""
    from generators.config import load_config
    from toolkit.planning import look
    from toolkit.trials import trial as trial_module
    monkeypatch.setattr(trial_module, "_closer_pose",
                        lambda ex, first, T_w1, T_base_camera, intr, cfg: look.look_base_pose(first, T_w1, T_base_camera))
    spec = _spec("s000022")
    assert spec.handle["type"] == "pull_handle" and spec.handle["params"]["orientation"] == "horizontal"
    r = run_trial(None, "", oracle=False, spec=spec, dataset_config=load_config("configs/datasets/standard.yaml"),
                  time_limit=40.0)
    looks = [e["message"] for e in r.events if e["kind"] == "look"]
    assert any("the looks disagree" in m for m in looks), looks
    assert r.detected_type == "pull_handle", looks
    assert r.grasp_error is not None and r.grasp_error < 0.02, r.grasp_error
    assert r.success, (r.cause, r.message, looks)


@pytest.mark.slow
def test_a_first_look_that_makes_out_nothing_is_taken_again_farther_back():
    """A 1.07 m pull handle on a pull door, the robot's start too near to see it whole: the
    first look recognises neither door nor handle; from 0.6 m farther back the robot sees a
    pull handle where the ground truth has it (the execution is cut short: the look is what
    is tested)."""
    from generators.config import load_config
    spec = _spec("s000001")
    assert spec.handle["type"] == "pull_handle" and spec.handle["params"]["length"] > 1.0
    r = run_trial(None, "", oracle=False, spec=spec, dataset_config=load_config("configs/datasets/standard.yaml"),
                  time_limit=6.0)
    looks = [e["message"] for e in r.events if e["kind"] == "look"]
    assert looks[0].startswith("scan from the start: no_handle"), looks
    assert any("backs off" in m and m.endswith("ok pull_handle") for m in looks), looks
    assert r.detected_type == "pull_handle" and r.grasp_error is not None and r.grasp_error < 0.02, \
        (r.detected_type, r.grasp_error)


@pytest.mark.parametrize("name", ["s000161", "s000024"])
@pytest.mark.slow
def test_a_pulled_vertical_bar_is_carried_on_its_own_circle(name):
    """A vertical bar on a pull door (a D bar, a straight bar), the robot carried round the
    planned hinge: a few millimetres off the bar's own circle, the stiff arm pressed the bar
    sideways into the two fingers on one side with 80-140 N against the thumb's 15-20 N from
    the first 2 deg on, and the bar worked out of the hand at 35 deg (36 deg). The carried
    base yielding along the leaf to the wrist force, the pads press alike and the bar stays
    in the hand to the passable angle."""
    spec = _spec(name)
    assert spec.handle["type"] == "pull_handle" and spec.door["opening"] == "pull"
    assert spec.handle["params"]["orientation"] == "vertical"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    swing = _samples_in(r, "swing")
    assert swing, [e["message"] for e in r.events]
    # The pads' largest force (its median) while the door turned from 5 to 25 deg, before
    # the bar came out of the hand: under half of what it was.
    mid = [s for s in swing if math.radians(5.0) < s.hinge < math.radians(25.0)]
    top = sorted(max(s.forces.values()) for s in mid)
    assert top and top[len(top) // 2] < 60.0, top[len(top) // 2] if top else None
    assert r.slips == 0 and r.door_max_deg >= 70.0 and r.door_final_deg >= 70.0, \
        (r.slips, r.door_max_deg, r.door_final_deg)
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert not r.constraint_used
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_pulled_bar_is_let_go_without_striking_the_leaf_back():
    """A vertical bar 51 mm proud of a pull door without a closer, carried to the passable
    angle: the fingers curled behind it uncurled onto the leaf as the hand opened and struck
    the door 9 deg back, below passable. Backed off by the tips' advance as they open, the
    hand leaves the door where it let go."""
    spec = _spec("s000099")
    assert spec.handle["type"] == "pull_handle" and spec.door["opening"] == "pull"
    assert spec.door["closer_stiffness"] == 0
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    assert r.door_let_go_deg >= 70.0, (r.door_let_go_deg, [e["message"] for e in r.events])
    assert r.door_final_deg >= r.door_let_go_deg - 1.0, (r.door_let_go_deg, r.door_final_deg)
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_lever_whose_door_gives_to_the_test_pull_is_not_taken_back(monkeypatch):
    """The short lever of s000023 with perception in the loop: turned past its unlatch angle,
    the test pull took the leaf out of the frame with the handle going along with the hand,
    while the touch moved over the fingers by more than a slip's distance. Read as a slip,
    the door was taken back twice and the trial failed as latch_not_freed; judged by the
    handle's going with the hand, the first test gives and the door is pulled open. Every
    try turns to the limit here, as then: a first try to a lever's usual travel leaves this
    lever short of its stop, where it springs back below its unlatch angle before the test
    moves the leaf, and the test after it rightly holds. The perception places the grasp as
    it did then, with the library's depth offsets taken as measured (parameters.noise_depth
    off): with them moved to the scan's noise, the hand turns this lever only to 0.32 rad, short
    of its 0.58 rad unlatch angle, and no test pull is reached."""
    from toolkit.recognition.config import load_pipeline_config
    from toolkit.recognition.library import VFHLibrary
    from toolkit.recognition.pipeline import DEFAULT_LIBRARY, DoorPipeline
    from toolkit.trials.plugins import PipelinePerception
    from toolkit.trials.skills.unlatch import LATCH_TRIES, Unlatch
    monkeypatch.setattr(Unlatch, "_limits", staticmethod(lambda ctx, p: [p["max_angle"]] * LATCH_TRIES))
    cfg = load_pipeline_config()
    cfg = cfg.model_copy(update={"parameters": cfg.parameters.model_copy(update={"noise_depth": False})})
    perception = PipelinePerception(DoorPipeline(cfg, VFHLibrary.load(DEFAULT_LIBRARY)))
    spec = _spec("s000023")
    r = run_trial(None, "", oracle=False, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0,
                  perception=perception)
    tests = [e for e in r.events if e["kind"] == "unlatch" and "gave" in e]
    assert tests, [e["message"] for e in r.events]
    from generators.scene.urdf import build_scene_model
    assert r.handle_max >= build_scene_model(spec).handle.unlatch
    first = r.events.index(tests[0])
    assert any(e["kind"] == "slip" and "in the test" in e["message"] for e in r.events[:first]), \
        [e["message"] for e in r.events[:first + 1]]
    assert tests[0]["gave"] and tests[0]["handle_moved"] >= 0.5 * tests[0]["moved"], tests[0]["message"]
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_knob_is_turned_on_past_fingers_pushed_open_early():
    """A cylinder knob on a pull door (standard set s000145), two pads on it after closing:
    within the first 18 deg of turn, at a third of the spring's moment at its unlatch angle,
    the fingers are pushed open 11 deg while the knob turns with the hand. Read as the grip
    giving, the turn stopped there with the knob at 0.31 rad, short of its 0.61 rad unlatch
    angle, and the test pull's pads sliding along the knob read as the door giving: the
    swing slipped off a latched door at 0 deg. Turned on to the knob's stop, the latch is
    freed and the door pulled open."""
    spec = _spec("s000145")
    assert spec.handle["type"] == "knob" and spec.door["opening"] == "pull"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    assert r.handle_max >= spec.handle["params"]["unlatch"], r.handle_max
    assert r.criteria["unlatched_by_hand"] and r.door_max_deg >= 70.0, r.door_max_deg
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_knob_at_its_grips_margin_is_kept_turned_by_a_seated_hand():
    """A ball knob on a push door (standard s000032) whose spring at the unlatch angle asks
    0.85 of what the data-sheet pinch transmits: turned past its latch (0.99 rad against
    0.84), it crept back through the pads as the hand held still and spun into its latch
    while the test push drew the leaf through the same pads, twice (the door at 0 deg).
    Seated with the fingertips a millimetre off the leaf and turning on through the test,
    the hand pushes the leaf out of its frame with the knob still turned past its latch (a
    test push with the turn held still let it spin back with the leaf 0.3-0.4 deg out)."""
    spec = _spec("s000032")
    assert spec.handle["type"] == "knob" and spec.door["opening"] == "push"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    tests = [e for e in r.events if e["kind"] == "unlatch" and "gave" in e]
    gave = [e for e in tests if e["gave"]]
    assert gave and gave[0]["turned_on"], [e["message"] for e in r.events]
    assert r.criteria["unlatched_by_hand"] and r.door_max_deg >= 70.0, r.door_max_deg
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)
    seats = [e for e in r.events if e["kind"] == "unlatch" and "seat" in e]
    assert seats and seats[0]["seat_touched"], [e["message"] for e in r.events]


@pytest.mark.slow
def test_a_knob_on_a_pull_door_is_gripped_by_the_distal_drives_as_well():
    """A 22 mm ball knob on a pull door (standard s000063) whose spring at the unlatch angle
    asks 0.98 of what the pinch at the proximal drives' data-sheet moment transmits: closed to
    the way's distal target, the distal joints stood at it short of the knob, the pads pressed
    19-20 N (1.13 of the proximal drives' bound at the pads' middles), slipped round the knob
    at its unlatch angle (0.87 rad against 0.86) and both test pulls found the door latched.
    Closed past the knob, the distal drives press too; the knob is turned past its latch and
    the door pulled open within the pads' force limit."""
    spec = _spec("s000063")
    assert spec.handle["type"] == "knob" and spec.door["opening"] == "pull"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    closed = next(e["forces"] for e in r.events if e["kind"] == "grasp" and e.get("forces"))
    # Measured against the proximal drives alone: their data-sheet moment at the pad's middle.
    from toolkit.trials.grip import PROXIMAL_ARM
    alone = gripper.effort_limits()["sdh_thumb_proximal"] / PROXIMAL_ARM
    assert sum(closed.values()) > 1.2 * len(closed) * alone, closed
    assert r.handle_max >= spec.handle["params"]["unlatch"], r.handle_max
    assert r.criteria["unlatched_by_hand"] and r.door_max_deg >= 70.0, r.door_max_deg
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_ball_knob_on_a_pull_door_is_gripped_at_its_widest_section():
    """A 25 mm ball knob on a pull door (standard s000150): closed on at the planned grasp
    point, the pads sat on the ball's front slope and squeezed it toward the door, the knob
    pushing the hand back out with over half their force; the turn left the knob in its
    latch and the test pull drew the hand off the knob, twice. The closed hand slid in
    along it toward its widest section, the knob is turned past its unlatch angle and the
    door pulled open within the pads' force limit."""
    from toolkit.trials.skills.reach import KNOB_DEEPEN_MAX
    spec = _spec("s000150")
    assert spec.handle["type"] == "knob" and spec.handle["substyle"] == "ball"
    assert spec.door["opening"] == "pull"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    deeper = [e["deeper"] for e in r.events if e["kind"] == "grasp" and "deeper" in e]
    assert len(deeper) == 1 and 0.0 < deeper[0] <= KNOB_DEEPEN_MAX, [e["message"] for e in r.events]
    assert r.handle_max >= spec.handle["params"]["unlatch"], r.handle_max
    assert r.criteria["unlatched_by_hand"] and r.door_max_deg >= 70.0, r.door_max_deg
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_push_door_pushed_open_from_closed_keeps_the_base_off_the_wall():
    """A bar on a push door, its leaf pushed open by the palm from closed: with no approach
    to the handle in the plan the push had no wall to hold the base in front of, and the base
    followed the hand into the doorway, met the frame (over 1.5 kN) and, springing free, drove
    the fingers into the leaf (240 N held). Held in front of the closed door's plane, it does
    neither."""
    from toolkit.trials.execute import WALL_CLEARANCE
    spec = _spec("s000175")
    assert spec.handle["type"] == "pull_handle" and spec.door["opening"] == "push"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    assert r.plan_steps == ["reposition", "push"], r.plan_steps
    iy = r.robot_joint_names.index("base_y")
    ys = [s.q[iy] for s in _samples_in(r, "push")]
    # The wall face at y = 0, the leaf `recess` behind it, the robot at y < 0.
    assert ys and max(ys) <= spec.door["recess"] - WALL_CLEARANCE + 0.03, max(ys)
    assert r.max_finger_force_sustained <= 0.5 * gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_short_levers_return_spring_is_not_read_as_its_stop():
    """An 84 mm lever on a pull door (standard set s000081) gripped about 36 mm from its
    spindle: its 1.5 N m return spring pushes back on the hand with some 50 N there, past the
    wrist-force rise that stood for the handle's stop (twice the operating force of accessible
    hardware), and every try stopped at 8 deg with the lever at 0.17 rad, short of its
    0.59 rad unlatch angle. Read against the operating force at the lever's free end, the
    spring is no stop: the lever is turned past its latch and the door pulled open."""
    from generators.scene.urdf import build_scene_model
    spec = _spec("s000081")
    assert spec.handle["type"] == "lever" and spec.door["opening"] == "pull"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    unlatch = build_scene_model(spec).handle.unlatch
    assert r.handle_max >= unlatch, (r.handle_max, unlatch, [e["message"] for e in r.events])
    stops = [e for e in r.events if e["kind"] == "unlatch" and e.get("stop_felt")]
    assert all(e["turned"] >= unlatch - math.radians(10.0) for e in stops), [e["message"] for e in stops]
    assert r.criteria["unlatched_by_hand"] and r.door_max_deg >= 70.0, r.door_max_deg
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_lever_that_slid_off_the_fingers_is_grasped_again_elsewhere_along_it():
    """A 78 mm tapered lever on a pull door (standard set s000152) with perception in the
    loop: the grasp point perceived 4 mm nearer the spindle than the ground truth's put the
    tip-side finger on the thin end of the lever; it slid off as the hand turned, the fingers
    were pushed open with the lever at 0.01 rad, and each try grasped it again at the same
    point, meeting it the same way (the pads' forces equal to the tenth of a newton). Grasped
    a few millimetres along from there on a later try, both fingers carry the lever past its
    unlatch angle and the door is pulled open."""
    from generators.scene.urdf import build_scene_model
    spec = _spec("s000152")
    assert spec.handle["type"] == "lever" and spec.door["opening"] == "pull"
    r = run_trial(None, "", oracle=False, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    shifted = [e for e in r.events if e["kind"] == "unlatch" and "shift" in e]
    assert shifted, [e["message"] for e in r.events]
    assert r.handle_max >= build_scene_model(spec).handle.unlatch, r.handle_max
    assert r.criteria["unlatched_by_hand"] and r.door_max_deg >= 70.0, r.door_max_deg
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_knob_whose_spring_asks_the_operating_force_is_turned_on_to_its_stop():
    """A tulip knob on a push door (standard s000130) whose spring at its 0.90 rad unlatch
    angle asks 1.13 N m, what the rise of twice the operating force of accessible hardware
    comes to at its 24 mm grip: read as the knob's stop, the turn ended 0.01 rad past the
    latch, the knob crept back into it as the hand held still and both test pushes found the
    door latched (at 0.015 deg). Turned on to the hand's lag, the pads slide round the knob
    at its stop and hold it there, and the door gives to the first test push, the hand's
    turn held still through it (turning on, the knob spun back with the leaf 0.26 deg out)."""
    from generators.scene.urdf import build_scene_model
    spec = _spec("s000130")
    assert spec.handle["type"] == "knob" and spec.door["opening"] == "push"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    unlatch = build_scene_model(spec).handle.unlatch
    # Well past the latch: at least half of the rest of the knob's travel beyond it.
    assert r.handle_max >= unlatch + 0.5 * (spec.handle["params"]["upper_limit"] - unlatch), (r.handle_max, unlatch)
    tests = [e for e in r.events if e["kind"] == "unlatch" and "gave" in e]
    assert tests and tests[0]["gave"] and not tests[0]["turned_on"], [e["message"] for e in r.events]
    assert r.criteria["unlatched_by_hand"] and r.door_max_deg >= 70.0, r.door_max_deg
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)
