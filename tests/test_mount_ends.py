"""The mounting at a handle's two ends (recognition.mount_ends) on synthetic scans whose
answer is known by construction: a short bar on a metal foot at each end is no lever, a lever
on one rose keeps its label, and a bar whose feet cannot be told from the leaf is left to the
classifier."""
from __future__ import annotations

import numpy as np
import pytest

from toolkit.cloud import PointCloud
from toolkit.priors import prior
from toolkit.recognition.matcher import UNKNOWN
from toolkit.recognition.mount_ends import both_ends_mounted, mounting_types
from toolkit.recognition.pipeline import DoorPipeline
from toolkit.recognition.stages.recognition import RecognitionStage

from leaf_scans import FixedRecogniser, leaf_grid, leaf_scan

def _scan(kind: str) -> PointCloud:
    """A leaf 1.2 m away with a horizontal grip 5.5 cm proud along x in [-0.12, 0.0] m at
    y = 0.1 m; kind: 'bar' (a metal foot plate 8 mm proud under each end), 'lever' (a round
    metal rose under the end at x = 0 only), 'knob' (a round knob in a rose), 'plain_bar'
    (feet of the leaf's own colour)."""
    x, y = leaf_grid()
    if kind == "knob":
        grip, mount = np.hypot(x, y - 0.1) < 0.03, np.hypot(x, y - 0.1) < 0.04
    else:
        grip = (x >= -0.12) & (x <= 0.0) & (np.abs(y - 0.1) <= 0.01)
        feet = (np.abs(y - 0.1) <= 0.02) & ((np.abs(x + 0.11) <= 0.02) | (np.abs(x + 0.01) <= 0.02))
        mount = {"bar": feet, "plain_bar": feet, "lever": np.hypot(x, y - 0.1) < 0.028}[kind]
    return leaf_scan(grip, mount, mount_colour=kind != "plain_bar")


@pytest.fixture(scope="module")
def observations():
    pipe = DoorPipeline()
    return {k: pipe.observe(_scan(k)) for k in ("bar", "lever", "knob", "plain_bar")}


def _stage(share=0.2, proba=(0.0, 0.9, 0.08, 0.02)):
    """The stage with a classifier that calls every handle a lever (0.9) unless `proba` says
    otherwise: the short bar's confident wrong answer."""
    from toolkit.recognition.config import RecognitionConfig
    stage = RecognitionStage(RecognitionConfig(both_ends_share=share), library=[object()])
    stage._recogniser = FixedRecogniser(stage.library, proba)
    return stage


def test_the_mounting_is_seen_at_both_ends_of_a_bar_and_one_end_of_a_lever(observations):
    ends = {k: o.mount_ends[1] for k, o in observations.items()}
    assert (ends["bar"] > 0.5).all()  # a foot under each end
    assert np.sort(ends["lever"])[0] == 0.0 and np.sort(ends["lever"])[1] > 0.5  # the rose's end only
    assert (ends["knob"] > 0.5).all()  # the rose all round
    assert (ends["plain_bar"] == 0.0).all()  # the feet's colour is the leaf's: nothing shows
    assert both_ends_mounted(observations["bar"].mount_ends, 0.2)
    assert not both_ends_mounted(observations["lever"].mount_ends, 0.2)
    assert not both_ends_mounted(observations["plain_bar"].mount_ends, 0.2)
    assert not both_ends_mounted(observations["bar"].mount_ends, None)  # the cue off
    assert "lever" not in mounting_types(observations["bar"].mount_ends, 0.2)
    assert mounting_types(observations["lever"].mount_ends, 0.2) == ("lever", "knob", "pull_handle", "push_bar")


def test_an_end_without_points_decides_nothing():
    # An end out of view or off the leaf (NaN share) may be a lever's free end.
    assert not both_ends_mounted(np.array([[0.5, 0.5], [np.nan, 0.9]]), 0.1)
    assert not both_ends_mounted(None, 0.1)


def test_a_short_bar_on_two_feet_taken_for_a_lever_is_a_pull_handle(observations):
    # 12 cm: within a lever's span, so the size alone rules nothing out.
    assert observations["bar"].cuboid.extents[0] < prior("rotatable.max_span")
    c = _stage().run(observations["bar"])
    assert (c.label, c.score) == ("pull_handle", pytest.approx(0.08))
    # Off, the classifier's confident lever stands (the answer without the check).
    assert _stage(share=None).run(observations["bar"]).label == "lever"


def test_a_lever_on_one_rose_and_a_plain_bar_keep_the_classifier_label(observations):
    assert _stage().run(observations["lever"]).label == "lever"
    # Feet the colour of the leaf: the visible points cannot decide, the label is left alone.
    assert _stage().run(observations["plain_bar"]).label == "lever"


def test_a_knob_in_its_rose_keeps_its_label_and_no_lever_is_made_of_it(observations):
    knob = _stage(proba=(0.9, 0.06, 0.03, 0.01))
    assert knob.run(observations["knob"]).label == "knob"
    # Called a lever with nothing else probable, it is unknown, with the mounting's reason.
    c = _stage(proba=(0.0, 1.0, 0.0, 0.0)).run(observations["knob"])
    assert c.label == UNKNOWN and "both its ends show a mounting" in c.reason
