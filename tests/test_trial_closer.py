"""Push doors with an EN 1154 closer (toolkit.trials.disturb), staged on scenes of the standard
dataset (tests/fixtures/trial_scenes): oracle trials, judged by the referee's figures.

Each is a full trial (20-40 s of wall time): marked slow.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from generators.config import DatasetConfig
from generators.scene.mechanism import REENGAGE_ANGLE
from generators.scene.spec import SceneSpec
from toolkit.robot import gripper
from toolkit.trials.disturb import Disturbances
from toolkit.trials.trial import run_trial
from toolkit.trials.verdict import PASSABLE_DEG

SCENES = Path(__file__).parent / "fixtures" / "trial_scenes"


def _spec(name: str) -> SceneSpec:
    return SceneSpec.from_dict(json.loads((SCENES / f"{name}.json").read_text()))


def _assert_held_open_once_freed(r) -> None:
    """The trial r's latch, once freed, never catches again through the release, reposition
    and push, the door never comes back within the re-latch angle, and it is passable when
    the hand last touches it."""
    freed = next((i for i, s in enumerate(r.samples) if not s.latched), None)
    assert freed is not None, [e["message"] for e in r.events]
    after = [s for s in r.samples[freed:] if s.step in ("release", "reposition", "push")]
    assert after and not any(s.latched for s in after), "the latch caught again after it was freed"
    # The latch catches again only on a door this near shut.
    assert min(s.hinge for s in after) > REENGAGE_ANGLE, min(math.degrees(s.hinge) for s in after)
    assert r.door_let_go_deg >= PASSABLE_DEG, r.door_let_go_deg


@pytest.mark.slow
@pytest.mark.parametrize("scene, handle", [("s000004", "lever"), ("s000005", "push_bar")])
def test_a_push_door_with_a_size_3_closer_is_held_from_the_handle_on(scene, handle):
    """A push door swung ajar by its handle, against an EN 1154 size 3 closer: let go there,
    the closer swung the leaf shut and re-latched it within a second, before the hand had
    backed off and reached the leaf's front face, and the palm then pushed on a latched door
    (a finger over its limit, or the door never passable). Felt following the opened hand,
    the door is held where it was let go and pushed on from there past the passable angle:
    it never comes back near shut once the latch is freed, and the hand leaves it open."""
    spec = _spec(scene)
    assert spec.handle["type"] == handle and spec.door["opening"] == "push"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0,
                  disturbances=Disturbances(closer=3))
    _assert_held_open_once_freed(r)
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_a_push_door_that_lags_the_backing_hand_is_held_from_the_hand():
    """A lever's push door swung 10 deg ajar against an EN 1154 size 3 closer, the hand opened
    and backed off 30 mm: the leaf follows it and presses on it, but its handle's touch moves
    less than three quarters of the back-off with the hand (the leaf, set going from rest,
    lags it). Read as not following, the hand went on backing off and round to the front face,
    and the closer had re-latched the door within a second (the push then met a latched door).
    Held from the hand, the latch never catches again once freed, and the door is passable
    when the hand last touches it.

    Pushed on from the handle itself, 0.8 m from the hinge, the arm reached up to 10 cm across
    the latch jamb and a digit was wedged between the leaf and the frame: 191 N held, near the
    pad's 206 N limit (with perception in the loop the frame stopped the leaf at 18 deg). The
    palm, slid in along the leaf to the plan's push radius and on until the arm stays inside the
    jamb, carries the push: no pad holds more than two thirds of its limit. (Slid in to the plan's
    radius alone, the pads held 53 N here; the slide on toward the hinge, which keeps the arm off
    the frame on standard s000126, pushes nearer the hinge against the closer's moment: 133 N.)"""
    spec = _spec("s000016")
    assert spec.handle["type"] == "lever" and spec.door["opening"] == "push"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0,
                  disturbances=Disturbances(closer=3))
    _assert_held_open_once_freed(r)
    assert r.success, (r.cause, r.message)
    assert r.max_finger_force_sustained <= 2.0 / 3.0 * gripper.pad_force_limit(), r.max_finger_force_sustained
