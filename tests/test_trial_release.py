"""The fingertips' advance along the approach as the hand opens (toolkit/trials/skills/
release.py tip_advance), read from stand-in encoders. Each finger: a proximal phalanx at its
joint's angle from the approach, a distal one at the sum of both angles (radians, metres).
And one staged scene (slow) whose pulled leaf coasted onto the hand after it let go."""
from __future__ import annotations

import math
from types import SimpleNamespace

import pytest

from toolkit.robot import gripper, model
from toolkit.trials.skills import release


def _advance(monkeypatch, proximal: float, distal: float) -> float:
    hand = gripper.close_targets("equilateral", proximal, distal)
    monkeypatch.setattr(gripper, "hand_joint_positions", lambda robot: hand)
    ctx = SimpleNamespace(robot=None, grip=SimpleNamespace(way="equilateral"))
    return release.tip_advance(ctx)


def test_a_hand_curled_round_a_bar_advances_its_tips_as_it_opens(monkeypatch):
    # Curled: the proximal phalanx 60 deg in, the distal one across the approach (90 deg);
    # open (gripper.OPEN_*): the proximal 30 deg out, the distal along the approach.
    expected = (model.PROXIMAL_LENGTH * (math.cos(math.radians(30)) - math.cos(math.radians(60)))
                + model.DISTAL_LENGTH * (1.0 - 0.0))
    assert _advance(monkeypatch, math.radians(60), math.radians(30)) == pytest.approx(expected, abs=1e-9)
    assert 0.09 < expected < 0.11


def test_an_open_hand_advances_nothing(monkeypatch):
    assert _advance(monkeypatch, gripper.OPEN_PROXIMAL, gripper.OPEN_DISTAL) == pytest.approx(0.0, abs=1e-12)
    # Fingers straight along the approach reach farther than open ones: opening draws the
    # tips back, no advance.
    assert _advance(monkeypatch, 0.0, 0.0) == 0.0


@pytest.mark.slow
def test_a_pulled_leaf_that_coasts_onto_the_backed_off_hand_is_left_again():
    """A straight lever on a pull door (standard s000061), the oracle's plan: the opening
    fingers draw the leaf on from 81.5 deg, and 0.4 s after the hand backed off it coasts
    onto a finger; the trial ended with the hand on the handle (not let go). Watched for,
    the touch is met by a further back-off, and the hand ends clear of the handle."""
    import json
    from pathlib import Path

    from generators.config import DatasetConfig
    from generators.scene.spec import SceneSpec
    from toolkit.trials.trial import run_trial

    path = Path(__file__).parent / "fixtures" / "trial_scenes" / "s000061.json"
    spec = SceneSpec.from_dict(json.loads(path.read_text()))
    assert spec.handle["type"] == "lever" and spec.door["opening"] == "pull"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    assert r.released, [e["message"] for e in r.events]
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_lever_springing_back_onto_an_opening_finger_is_given_way_to():
    """A return lever on a pull door (standard s000026), perception in the loop, the door
    pulled open to 89 deg: as the fingers on top opened off the lever turned to 0.77 rad, it
    sprang back to 0.55 rad onto finger_1 and pressed it with 207 N, held over the pad's
    206 N limit (the trial failed finger_overload). The hand gives way along the wrist
    force, and no pad is pressed beyond its limit for longer than a moment."""
    import json
    from pathlib import Path

    from generators.config import DatasetConfig
    from generators.scene.spec import SceneSpec
    from toolkit.trials.trial import run_trial

    path = Path(__file__).parent / "fixtures" / "trial_scenes" / "s000026.json"
    spec = SceneSpec.from_dict(json.loads(path.read_text()))
    assert spec.handle["type"] == "lever" and spec.door["opening"] == "pull"
    r = run_trial(None, "", oracle=False, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    assert r.released, [e["message"] for e in r.events]
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)
