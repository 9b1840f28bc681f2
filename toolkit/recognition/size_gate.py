"""Which handle types a handle piece of a given size and orientation can be, and whether a
piece cut by the view is too small to be any.

A recogniser learns sizes from its library; a piece longer than any lever or knob sold (a
push bar seen close, clipped by the image, whose visible stretch looks like a lever's grip)
can still get a lever's label, and a long pull bar running up the leaf a push bar's. The gate
takes the catalogue's bounds (toolkit/priors.py, `rotatable.max_span`,
`pull_handle.max_horizontal_length`, `push_bar.band_half_width`) over the piece's measured
span, widened by the depth noise's effect on it. A piece that runs out of view is longer than
it shows, so its span bounds the handle's from below only: the upper bounds still rule types
out, and a piece under the smallest handle's size (`handle.min_span`) is no type at all.
"""
from __future__ import annotations

import numpy as np

from ..priors import HANDLE_TYPES, prior

ROTATABLE = ("lever", "knob")
# A piece runs horizontally when its long axis is within 45 deg of the door's horizontal.
HORIZONTAL_COS = 0.7071
# The measured span of a piece grows with the noise on its two ends: k σ each.
SPAN_NOISE_K = 3.0


def possible_types(span: float, sigma: float, horizontal: bool = False,
                   types: tuple[str, ...] = HANDLE_TYPES) -> tuple[str, ...]:
    """The types among `types` a handle piece of in-plane span `span` (m, its longest side)
    can be, its depth noise σ (m) at the piece widening each bound by SPAN_NOISE_K σ at each
    end: levers and knobs not past `rotatable.max_span`; pull handles not past
    `pull_handle.max_horizontal_length` when the piece runs horizontally; push bars, which run
    across the leaf, not when the piece runs vertically over more than their band's height
    (2 `push_bar.band_half_width`)."""
    margin = 2.0 * SPAN_NOISE_K * max(float(sigma), 0.0)
    out = []
    for t in types:
        if t in ROTATABLE and span > prior("rotatable.max_span") + margin:
            continue
        if t == "pull_handle" and horizontal and span > prior("pull_handle.max_horizontal_length") + margin:
            continue
        if t == "push_bar" and not horizontal and span > 2.0 * prior("push_bar.band_half_width") + margin:
            continue
        out.append(t)
    return tuple(out)


def too_small(span: float, sigma: float) -> bool:
    """A handle piece of in-plane span `span` (m) is smaller than any whole handle
    (`handle.min_span`), less SPAN_NOISE_K σ at each end for the depth noise σ (m) at the piece:
    a piece cut by the view this small cannot tell its type (a bar's foot, a lever's tip)."""
    return span < prior("handle.min_span") - 2.0 * SPAN_NOISE_K * max(float(sigma), 0.0)


def given(classes: np.ndarray, proba: np.ndarray, allowed: tuple[str, ...]) -> np.ndarray:
    """(C,) the probabilities gate reads of one handle whose recognised type its size rules out:
    proba (C,) of `classes` as they are, but when `allowed` leaves one of the classes, that one's
    given the allowed types: 1 (0 for the others) if it has any. The recogniser learnt its
    probabilities from the library's sizes, and a piece past them (a pull bar longer than any the
    library holds) gets most of them on a type its size rules out: what is left on the one type it
    can be says nothing against it, the size decides. Among several, the leftovers' ratio is the
    classifier's tails, not evidence for one: they stay low, for the score's calibration to reject."""
    keep = np.isin(np.asarray(classes).astype(str), list(allowed))
    p = np.asarray(proba, dtype=np.float64)
    if keep.sum() != 1 or p[keep][0] <= 0.0:
        return p
    return keep.astype(np.float64)


def gate(classes: np.ndarray, proba: np.ndarray, allowed: tuple[str, ...]) -> tuple[str | None, float]:
    """(the most probable class of `classes` (C,) among `allowed`, its probability) from one
    handle's probabilities proba (C,); (None, 0.0) when no allowed class has any."""
    keep = np.isin(np.asarray(classes).astype(str), list(allowed))
    p = np.where(keep, np.asarray(proba, dtype=np.float64), 0.0)
    if not keep.any() or p.max() <= 0.0:
        return None, 0.0
    i = int(np.argmax(p))
    return str(classes[i]), float(p[i])
