"""The closer look with perception in the loop, staged on a scene of the standard set
(tests/fixtures/trial_scenes): a long pull bar that a view from the usual look distance cuts."""
from __future__ import annotations

import json
from pathlib import Path

import pytest

from generators.config import DatasetConfig
from generators.scene.spec import SceneSpec
from toolkit.trials.trial import run_trial

SCENES = Path(__file__).parent / "fixtures" / "trial_scenes"


@pytest.mark.slow
def test_a_long_pull_bar_is_looked_at_from_where_it_fits_the_view():
    """A 1.12 m straight pull bar up a push door (standard set s000157): from the look distance
    the bar ran out of the view at its top and bottom, the handle search took the bar for a
    strip along the border and kept its 2 cm foot, which it read as a lever at 0.98; planned as
    a lever, the trial failed with wrong_type. Looked at from where all of the bar the first look
    saw fits the camera's view, the closer look reads a pull handle and the door is opened."""
    spec = SceneSpec.from_dict(json.loads((SCENES / "s000157.json").read_text()))
    assert spec.handle["type"] == "pull_handle" and spec.handle["params"]["length"] > 1.0
    r = run_trial(None, "", oracle=False, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    looks = [e["message"] for e in r.events if e["kind"] == "look"]
    assert r.record["type"] == "pull_handle", looks
    assert r.success, (r.cause, r.message, looks)
    assert any("fits the view from" in m for m in looks), looks
