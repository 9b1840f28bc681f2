"""Which stretch between a door's casing strips is its leaf, when the door region found runs past
them.

A leaf the colour of its wall, recessed in it by less than the depth noise, merges with the wall
into one region: its row runs go on across a casing to the wall's far end or to where the data
ends, or the region is the wall beside the leaf alone. The casings round the leaf stand proud of
both (door_edges.casing_ridges) and mark where the leaf ends. Everything here is 1-D: offsets (m)
along the door plane's image-right direction, measured at one height (the casings and the leaf's
edges are near-vertical lines of the plane).

Nothing changes unless the region is no single leaf: a casing strip lies inside its run, more
than a casing's width (door.casing_max_width) from either end (the run crosses it), or the run is
wider than any leaf (door.leaf_max_width); and then only for a leaf stretch inside the run. A leaf with a flush frame (no casing found), one bounded by the casings
found, or a region beside the leaf (the wall alone) is left as it is.
"""
from __future__ import annotations

import math

from ..priors import prior

CASING_INSIDE = 0.02  # m: a casing strip this far inside a found edge is the leaf's boundary


def leaf_stretch(strips: list[tuple[float, float]], run: tuple[float, float], found: tuple[bool, bool],
                 tol: float = CASING_INSIDE) -> tuple[tuple[float, int], tuple[float, int]] | None:
    """The leaf's stretch between the boundaries of a region's run, or None to keep the run.

    strips: (lo, hi) offsets (m) of each casing strip's two sides; run: (a, b) offsets of the
    run's left and right edges (-inf / inf where there is no edge line); found: (left, right) True
    where that edge shows the leaf's boundary (found, not clipped by the end of the data). The
    boundaries are the strips and the found edges not within tol of a strip; a stretch between
    two neighbouring ones is a leaf when it is door.leaf_min_width to door.leaf_max_width wide.
    Among those sharing more than tol with the run, the ones bounded by casings on both sides
    come first, then the greatest share; None when no leaf stretch shares the run (a region of
    the wall beside the leaf alone: from one casing the run cannot tell which side is the leaf).
    Returns ((offset, index), (offset, index)) of the stretch's left and right bounds, index the
    strip's (into strips) or -1 for the left and -2 for the right found edge."""
    # Edges that cross at this height (a line clipped by the end of the data, off the leaf):
    # the run between them.
    a, b = min(run), max(run)
    # A run crossing a strip goes on beyond it on both sides, the leaf on one and the wall on
    # the other, by more than a casing's width: a run ending within that of a strip ends on
    # the casing's own blur, and a strip that near a found edge is a casing's or a handle's.
    reach = max(tol, prior("door.casing_max_width"))
    crossed = any(lo - a > reach and b - hi > reach for lo, hi in strips)
    if not crossed and not b - a > prior("door.leaf_max_width"):
        return None
    at_casing = [ok and any(lo - tol <= at <= hi + tol for lo, hi in strips) for at, ok in zip(run, found)]
    if all(at_casing) and b - a <= prior("door.leaf_max_width"):
        return None  # both edges found at casings: the leaf they bound
    # Boundaries (lo, hi, index): the strips, and the found edges no strip absorbs.
    bounds = [(lo, hi, i) for i, (lo, hi) in enumerate(strips)]
    for edge, at, ok in ((-1, run[0], found[0]), (-2, run[1], found[1])):
        if ok and math.isfinite(at) and not any(lo - tol <= at <= hi + tol for lo, hi in strips):
            bounds.append((at, at, edge))
    bounds.sort()
    best, best_key = None, None
    for (lo0, hi0, i0), (lo1, hi1, i1) in zip(bounds, bounds[1:]):
        width = lo1 - hi0
        if not prior("door.leaf_min_width") <= width <= prior("door.leaf_max_width"):
            continue
        share = min(b, lo1) - max(a, hi0)
        if share <= tol:
            continue  # beside the region: which side of a casing the leaf lies on, the run cannot tell
        key = ((i0 >= 0) + (i1 >= 0), share)
        if best_key is None or key > best_key:
            best, best_key = ((hi0, i0), (lo1, i1)), key
    return best
