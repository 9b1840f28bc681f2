"""Which handle types the mounting seen at a handle's two ends allows.

A lever turns on a spindle in one rose or back plate at its hub end; its grip's free end
stands over the bare leaf (`lever.free_ends`, toolkit/priors.py). A pull bar is mounted at
both ends (a foot or leg at each, on a plate under both or on the leaf), a knob sits in a
rose all round, a push bar between two end housings. So where both ends of a handle piece
show their mounting, the piece is not a lever; where an end shows nothing, or too few
points to tell (out of view, off the leaf), the mounting decides nothing.

An end shows its mounting when at least `share` of the leaf's points there are off the
leaf's colour (relief.colour_shares, the regions relief describes). The depth relief of the
same regions (a rose stands 6-12 mm proud) is not used: at an active stereo camera's noise
at 1-2 m (sigma 5-20 mm) the raised shares of a lever's free end and of its rose overlap.
"""
from __future__ import annotations

import numpy as np

from ..priors import HANDLE_TYPES, types_with

# The types with a free end over the bare leaf (`<type>.free_ends`, toolkit/priors.py).
ONE_ENDED = types_with("free_ends")


def both_ends_mounted(mount_ends: np.ndarray | None, share: float | None) -> bool:
    """Whether both ends of the cuboid show their mounting: mount_ends (2, 2) of
    stages.features.mount_ends (row 1: the ends' shares of off-colour points, NaN where an
    end has too few points or the cloud no colours) each at least `share`. False without
    them or with share None (the cue off)."""
    if mount_ends is None or share is None:
        return False
    colour = np.asarray(mount_ends, dtype=np.float64)[1]
    return bool(np.all(np.isfinite(colour)) and np.all(colour >= share))


def mounting_types(mount_ends: np.ndarray | None, share: float | None,
                   types: tuple[str, ...] = HANDLE_TYPES) -> tuple[str, ...]:
    """The types among `types` the mounting at the two ends allows: all of them, but the
    one-ended types (levers) when both ends show their mounting (both_ends_mounted)."""
    if not both_ends_mounted(mount_ends, share):
        return tuple(types)
    return tuple(t for t in types if t not in ONE_ENDED)
