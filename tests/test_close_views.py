"""Close views: the casing beside the leaf is not taken for the door, and a handle piece longer
than any lever or knob (a push bar clipped by the image) is not labelled as one. Analytic
regions and stub recognisers; the figures come from toolkit/priors.py."""
from __future__ import annotations

import numpy as np
import pytest

from toolkit.perception.door import DoorDetector
from toolkit.perception.surface import strip_width
from toolkit.priors import prior
from toolkit.recognition.matcher import UNKNOWN
from toolkit.recognition.size_gate import SPAN_NOISE_K, gate, possible_types
from toolkit.recognition.stages.recognition import RecognitionStage


def test_strip_width_is_the_spread_across_a_flat_strip():
    rng = np.random.default_rng(0)
    for w, length in ((0.07, 1.2), (0.3, 0.5)):
        p = np.column_stack([rng.uniform(0, w, 20000), rng.uniform(0, length, 20000), np.full(20000, 0.4)])
        # the 2-98 % spread of a uniform width w is 0.96 w, whatever the strip's tilt
        tilt = np.array([[1, 0, 0], [0, np.cos(0.4), -np.sin(0.4)], [0, np.sin(0.4), np.cos(0.4)]])
        assert strip_width(p @ tilt.T) == pytest.approx(0.96 * w, rel=0.02)
    assert strip_width(np.zeros((2, 3))) == np.inf


def _close_view_grid(casing_width):
    """A 40x60 grid of a plane 0.3 m away: the leaf (label 0) filling the view and reaching both
    sides, a casing strip (label 1) of the given width (m) inside the view, not at a border."""
    h, w = 40, 60
    x = np.linspace(-0.25, 0.45, w)
    y = np.linspace(-0.17, 0.17, h)
    pts = np.stack(np.broadcast_arrays(x[None, :], y[:, None], np.full((h, w), 0.3)), axis=-1)
    labels = np.zeros((h, w), int)
    strip = (x > 0.1) & (x <= 0.1 + casing_width)
    labels[:, strip] = 1
    labels[:, x > 0.1 + casing_width] = 2  # the wall beyond, reaching the right border
    return labels, pts


def test_a_close_view_takes_the_leaf_not_the_casing():
    casing = prior("door.casing_max_width")
    labels, pts = _close_view_grid(0.08)
    assert (labels == 1).sum() >= 0.15 * (labels == 0).sum()  # large enough to be chosen before
    assert DoorDetector._door_label(labels, np.ones(labels.shape, bool)) == 1  # without points
    assert DoorDetector._door_label(labels, np.ones(labels.shape, bool), points=pts) == 0
    # A region wider than a casing that reaches no border is still taken (a leaf seen whole).
    labels, pts = _close_view_grid(1.5 * casing)
    assert DoorDetector._door_label(labels, np.ones(labels.shape, bool), points=pts) == 1


def test_size_gate_rules_out_levers_and_knobs_longer_than_any_sold():
    longest = prior("rotatable.max_span")
    assert possible_types(longest - 0.01, 0.0, horizontal=True) == ("lever", "knob", "pull_handle", "push_bar")
    assert possible_types(longest + 0.01, 0.0, horizontal=True) == ("pull_handle", "push_bar")
    # The bound widens by k sigma at each end of the piece.
    assert "lever" in possible_types(longest + 0.01, 0.01 / (2 * SPAN_NOISE_K) + 1e-6, horizontal=True)
    # A horizontal piece longer than any horizontal pull is a push bar; upright, it is a pull.
    pull = prior("pull_handle.max_horizontal_length")
    assert possible_types(pull + 0.01, 0.0, horizontal=True) == ("push_bar",)
    assert possible_types(pull + 0.01, 0.0, horizontal=False) == ("pull_handle",)
    assert possible_types(pull - 0.01, 0.0, horizontal=True) == ("pull_handle", "push_bar")
    # Push bars run across the leaf: upright, a piece taller than their band (housings included) is
    # not one, and one within the band may still be (a bar clipped by the image to a short stretch).
    band = 2 * prior("push_bar.band_half_width")
    assert possible_types(band + 0.01, 0.0, horizontal=False) == ("lever", "knob", "pull_handle")
    assert "push_bar" in possible_types(band - 0.01, 0.0, horizontal=False)
    classes = np.array(["knob", "lever", "pull_handle", "push_bar"])
    assert gate(classes, np.array([0.1, 0.7, 0.05, 0.15]), ("pull_handle", "push_bar")) == ("push_bar", 0.15)
    assert gate(classes, np.array([0.2, 0.8, 0.0, 0.0]), ("pull_handle", "push_bar")) == (None, 0.0)


class _Stub:
    """A recogniser that calls every handle a lever, with or without class probabilities."""

    def __init__(self, library, proba):
        self.library, self._proba = library, proba
        if proba is None:
            self.predict_proba = None

    def predict(self, d, f, colour=True):
        return np.array(["lever"]), np.array([0.9])

    def predict_proba(self, d, f, colour=True):
        return np.array(["knob", "lever", "pull_handle", "push_bar"]), self._proba[None]


class _Obs:
    def __init__(self, span, upright=True, clipped=False):
        class C:
            extents = np.array([span, 0.05, 0.04])
            center = np.array([0.0, 0.0, 0.4])
            rotation = np.eye(3)  # long axis along the optical x: across the image
        self.cuboid, self.noise, self.cloud = C(), None, None
        # The door's up (camera frame): along the piece's long axis (optical x) when it is upright.
        self.up = np.array([1.0, 0.0, 0.0]) if upright else np.array([0.0, -1.0, 0.0])
        self.descriptor, self.features = np.zeros(308), np.zeros(4)

        class Handle:
            pass
        self.handle = Handle()
        self.handle.clipped = clipped  # runs out of view at the image's border


@pytest.mark.parametrize("span, proba, want", [
    (0.15, np.array([0.0, 0.9, 0.0, 0.1]), "lever"),  # a lever's size: the label stands
    (0.45, np.array([0.0, 0.9, 0.08, 0.02]), "pull_handle"),  # too long: the likeliest long type
    (0.45, np.array([0.1, 0.9, 0.0, 0.0]), UNKNOWN),  # no long type has any probability
    (0.45, None, UNKNOWN),  # a recogniser without probabilities cannot say which
])
def test_recognition_stage_falls_back_to_a_type_the_size_allows(span, proba, want):
    stage = RecognitionStage(config=None, library=[object()])
    stage._recogniser = _Stub(stage.library, proba)
    c = stage.run(_Obs(span))  # the piece runs up the leaf
    assert c.label == want
    if want == UNKNOWN:
        assert "longer than any lever" in c.reason


def test_a_long_horizontal_piece_falls_back_to_a_push_bar():
    stage = RecognitionStage(config=None, library=[object()])
    stage._recogniser = _Stub(stage.library, np.array([0.015, 0.946, 0.036, 0.002]))
    assert stage.run(_Obs(0.61, upright=False)).label == "push_bar"  # across the door
    assert stage.run(_Obs(0.61, upright=True)).label == "pull_handle"  # up the door
    # A long pull bar up the leaf that the recogniser calls a push bar is a pull handle.
    stage._recogniser = _Stub(stage.library, np.array([0.0, 0.0, 0.2, 0.8]))
    stage._recogniser.predict = lambda d, f, colour=True: (np.array(["push_bar"]), np.array([0.8]))
    assert stage.run(_Obs(1.0, upright=True)).label == "pull_handle"


def test_a_piece_its_size_leaves_one_type_is_that_type_whatever_the_classifier_says():
    # An upright pull bar longer than any the library holds: the classifier puts its probability
    # on a lever, the catalogue's bounds leave only a pull handle. The score (and the margin the
    # score calibration reads) says the size decides, not the classifier's leftover 0.0135.
    stage = RecognitionStage(config=None, library=[object()])
    stage._recogniser = _Stub(stage.library, np.array([0.0, 0.9865, 0.0135, 0.0]))
    c, margin = stage.uncalibrated(_Obs(1.0, upright=True))
    assert (c.label, c.score, margin) == ("pull_handle", 1.0, 1.0)
    # Two types left (a long piece across the door: pull or push bar): their leftovers' ratio is
    # no evidence for either, and the score stays the classifier's.
    span = 0.5 * (prior("rotatable.max_span") + prior("pull_handle.max_horizontal_length"))
    stage._recogniser = _Stub(stage.library, np.array([0.96, 0.0396, 0.0001, 0.0003]))
    c, margin = stage.uncalibrated(_Obs(span, upright=False))
    assert c.label == "push_bar" and c.score == pytest.approx(0.0003) and margin == pytest.approx(0.0002)


@pytest.mark.parametrize("label, upright, want", [
    ("lever", False, UNKNOWN),  # a short stretch of a bar running out of view, taken for a lever
    ("knob", True, UNKNOWN),
    ("push_bar", False, "push_bar"),  # bars run out of a close view: the label stands
    ("pull_handle", True, "pull_handle"),
])
def test_a_handle_running_out_of_view_is_no_lever_or_knob(label, upright, want):
    """A piece clipped by the image is longer than it shows: a lever's or knob's label on it
    cannot be told from a bar's, and the classifier's leftovers on the bars are no evidence for
    one (a confident lever is not turned into a confident pull handle); a bar's label stands.
    The span (0.23 m) is within a lever's, so the size alone rules nothing out."""
    stage = RecognitionStage(config=None, library=[object()])
    proba = {"lever": [0.0, 0.96, 0.04, 0.0], "knob": [0.96, 0.0, 0.04, 0.0],
             "push_bar": [0.0, 0.04, 0.0, 0.96], "pull_handle": [0.0, 0.04, 0.96, 0.0]}[label]
    stage._recogniser = _Stub(stage.library, np.array(proba))
    stage._recogniser.predict = lambda d, f, colour=True: (np.array([label]), np.array([0.96]))
    c = stage.run(_Obs(0.23, upright=upright, clipped=True))
    assert c.label == want
    if want == UNKNOWN:
        assert c.score == 0.0 and "runs out of view" in c.reason
    # Seen whole, the same piece keeps the classifier's label.
    assert stage.run(_Obs(0.23, upright=upright)).label == label


def test_a_clipped_piece_longer_than_any_lever_is_still_gated_by_its_size():
    """Clipped or not, a visible stretch longer than any lever is longer still in full: the
    size gate's fallback to the type its size allows stands (a bar crossing the view)."""
    stage = RecognitionStage(config=None, library=[object()])
    stage._recogniser = _Stub(stage.library, np.array([0.015, 0.946, 0.036, 0.002]))
    assert stage.run(_Obs(0.61, upright=False, clipped=True)).label == "push_bar"


@pytest.mark.parametrize("label", ["lever", "knob", "pull_handle", "push_bar"])
def test_a_clipped_piece_smaller_than_any_handle_is_no_type(label):
    """A piece running out of view that is smaller than the smallest handle of any type
    (`handle.min_span`, less the noise's widening) cannot tell its type, whatever the
    classifier's label; the same piece seen whole keeps it, and a clipped piece of the smallest
    handle's size keeps a bar's label."""
    stage = RecognitionStage(config=None, library=[object()])
    i = ["knob", "lever", "pull_handle", "push_bar"].index(label)
    proba = np.full(4, 0.01)
    proba[i] = 0.97
    stage._recogniser = _Stub(stage.library, proba)
    stage._recogniser.predict = lambda d, f, colour=True: (np.array([label]), np.array([0.97]))
    small = 0.5 * prior("handle.min_span")
    c = stage.run(_Obs(small, upright=True, clipped=True))
    assert c.label == UNKNOWN and c.score == 0.0 and "smaller than any handle" in c.reason
    assert stage.run(_Obs(small, upright=True)).label == label
    if label in ("pull_handle", "push_bar"):
        assert stage.run(_Obs(prior("handle.min_span"), upright=label == "pull_handle", clipped=True)).label == label
