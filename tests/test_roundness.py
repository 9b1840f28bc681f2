"""A knob's grip is round about its spindle (recognition.roundness, `knob.round`), on synthetic
handles whose answer is known by construction: a lever's bar stays longer than wide when a low
piece beside it makes its cluster square, a knob's cap stays round when a low piece makes its
cluster long, and a lever called a knob by the classifier is a lever."""
from __future__ import annotations

import numpy as np
import pytest

from toolkit.cloud import PointCloud
from toolkit.recognition.config import RecognitionConfig
from toolkit.recognition.pipeline import DoorPipeline
from toolkit.recognition.roundness import TAIL, grip_elongation, round_allows
from toolkit.recognition.size_gate import SPAN_NOISE_K
from toolkit.recognition.stages.recognition import RecognitionStage

from leaf_scans import FixedRecogniser, leaf_grid, leaf_scan

NORMAL = np.array([0.0, 0.0, 1.0])  # the door in z = 0, the handle standing toward +z
PITCH = 0.002  # m between the synthetic points


def _grid(x0, x1, y0, y1, z):
    x, y = np.meshgrid(np.arange(x0, x1 + 1e-9, PITCH), np.arange(y0, y1 + 1e-9, PITCH))
    return np.column_stack([x.ravel(), y.ravel(), np.full(x.size, z)])


def _disc(r, z):
    p = _grid(-r, r, -r, r, z)
    return p[np.hypot(p[:, 0], p[:, 1]) <= r]


def _cluster(*parts):
    p = np.vstack(parts)
    return p, p[:, 2].copy()


def test_a_lever_bar_beside_a_low_piece_is_longer_than_wide():
    # A 10 x 2 cm grip 5.5 cm proud and a 6 x 6 cm plate 1.5 cm proud below it: the cluster is
    # about as tall as it is wide, the grip 0.9 (10 - 2) cm longer than wide between its quantiles.
    bar = _grid(-0.05, 0.05, -0.01, 0.01, 0.055)
    plate = _grid(-0.03, 0.03, -0.09, -0.03, 0.015)
    points, heights = _cluster(bar, plate)
    extent = np.ptp(points[:, :2], axis=0)
    assert extent[0] / extent[1] < 1.2
    assert grip_elongation(points, heights, NORMAL, PITCH) == pytest.approx((1 - 2 * TAIL) * 0.08, abs=0.004)


def test_a_knob_cap_beside_a_low_piece_stays_round():
    # A 6 cm cap 5.5 cm proud and a 3 x 3 cm piece 1 cm proud 6 cm beside it: the cluster is
    # twice as long as wide, the cap round.
    cap = _disc(0.03, 0.055)
    piece = _grid(0.06, 0.09, -0.015, 0.015, 0.01)
    points, heights = _cluster(cap, piece)
    extent = np.ptp(points[:, :2], axis=0)
    assert extent[0] / extent[1] > 1.9
    assert abs(grip_elongation(points, heights, NORMAL, PITCH)) < 2 * PITCH


def test_the_round_types_are_ruled_out_past_the_noise_and_the_pixels():
    sigma, foot = 0.005, 0.003
    margin = 2 * (SPAN_NOISE_K * sigma + foot)
    everything = ("lever", "knob", "pull_handle", "push_bar")
    assert round_allows(margin - 0.001, sigma, foot) == everything
    assert round_allows(margin + 0.001, sigma, foot) == ("lever", "pull_handle", "push_bar")
    assert round_allows(float("nan"), sigma, foot) == everything  # too few grip points: nothing decided
    assert round_allows(margin + 0.001, sigma, foot, ("knob",)) == ()


def _scan(kind: str) -> PointCloud:
    """A leaf 1.2 m away with, at (-0.06, 0.1) m, a lever's horizontal grip 12 x 2 cm 5.5 cm
    proud ('lever') or a knob's 6 cm round cap ('knob'), each in front of a round rose 8 mm proud."""
    x, y = leaf_grid()
    if kind == "knob":
        grip, rose = np.hypot(x + 0.06, y - 0.1) < 0.03, np.hypot(x + 0.06, y - 0.1) < 0.04
    else:
        grip = (np.abs(x + 0.06) <= 0.06) & (np.abs(y - 0.1) <= 0.01)
        rose = np.hypot(x, y - 0.1) < 0.028
    return leaf_scan(grip, rose)


@pytest.fixture(scope="module")
def observations():
    pipe = DoorPipeline()
    return {k: pipe.observe(_scan(k)) for k in ("lever", "knob")}


def _stage():
    stage = RecognitionStage(RecognitionConfig(), library=[object()])
    # Every handle a knob (0.94), a lever next: a D435 lever whose cluster looks round.
    stage._recogniser = FixedRecogniser(stage.library, (0.94, 0.06, 0.0, 0.0))
    return stage


def test_a_lever_called_a_knob_is_a_lever_and_a_knob_stays_a_knob(observations):
    c = _stage().run(observations["lever"])
    assert (c.label, c.score) == ("lever", pytest.approx(0.06))
    assert _stage().run(observations["knob"]).label == "knob"
