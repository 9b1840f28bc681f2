"""Sampling one scene's parameters: the door, its frame, wall, colours, handle, distractors.

A SceneSpec is plain data (JSON-serialisable) from which the scene is built exactly.
World frame: z up; the wall's face is the plane y = 0, the robot stands at y < 0 and looks
toward +y; the door opening is centred on x = 0; +x is the robot's right.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from generators import handles
from generators.config import DatasetConfig
from generators.sampling import scene_rng, weighted_choice as _weighted_choice

SPLITS = ("train", "val", "test", "test_unseen")


def _u(rng: np.random.Generator, r: tuple[float, float]) -> float:
    return float(rng.uniform(r[0], r[1])) if r[1] > r[0] else float(r[0])


@dataclass
class SceneSpec:
    """Everything needed to rebuild one scene. Lengths in metres, angles in radians.

    door: leaf width/height/thickness, recess (leaf face behind the wall face), gap,
        frame and wall sizes, hinge_side ('left'/'right' as seen from the robot), opening
        ('push' away from the robot / 'pull' toward it), mechanism (damping, friction,
        closer stiffness).
    colors: RGB in 0-1 for leaf, frame, wall, floor, handle, mount; contrast (door/wall RGB
        distance in 0-255).
    handle: type, substyle, params (the model's), mounting_height, latch_inset.
    distractors: list of {kind, center (world), size, color}.
    """

    scene_id: str
    index: int
    split: str
    door: dict[str, Any]
    colors: dict[str, Any]
    handle: dict[str, Any]
    distractors: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> "SceneSpec":
        return cls(**d)


def assign_split(cfg: DatasetConfig, index: int) -> str:
    """Scene-level split drawn from its own stream so that it is stable under config edits."""
    r = scene_rng(cfg.seed, index, stream=99).uniform()
    shares = np.cumsum([getattr(cfg.splits, s) for s in SPLITS])
    return SPLITS[int(np.searchsorted(shares, r, side="right").clip(0, len(SPLITS) - 1))]


# Palettes (RGB 0-1): leaves are wood, white or painted; walls are light.
_LEAF_BASES = [(0.55, 0.36, 0.20), (0.70, 0.52, 0.33), (0.40, 0.26, 0.15), (0.92, 0.91, 0.88),
               (0.60, 0.62, 0.64), (0.25, 0.35, 0.55), (0.55, 0.18, 0.15), (0.30, 0.45, 0.32)]
_WALL_BASES = [(0.93, 0.92, 0.88), (0.90, 0.85, 0.75), (0.80, 0.82, 0.84), (0.85, 0.90, 0.85),
               (0.95, 0.88, 0.80), (0.70, 0.70, 0.68)]
_METAL_BASES = [(0.75, 0.75, 0.77), (0.72, 0.60, 0.30), (0.12, 0.12, 0.12), (0.55, 0.55, 0.57)]
_FLOOR_BASES = [(0.45, 0.42, 0.40), (0.55, 0.45, 0.35), (0.30, 0.30, 0.32)]


def _jitter(rng: np.random.Generator, base, s: float) -> list[float]:
    return [float(c) for c in np.clip(np.asarray(base) + rng.normal(0, s, 3), 0.02, 0.98)]


def _rgb_distance(a, b) -> float:
    return float(np.linalg.norm((np.asarray(a) - np.asarray(b)) * 255.0))


def sample_colors(cfg: DatasetConfig, rng: np.random.Generator) -> dict[str, Any]:
    leaf = _jitter(rng, _LEAF_BASES[rng.integers(len(_LEAF_BASES))], 0.04)
    low = bool(rng.uniform() < cfg.colors.low_contrast_share)
    if low:
        # Close to the leaf, within the configured RGB distance.
        d = rng.normal(size=3)
        d *= rng.uniform(0.3, 1.0) * cfg.colors.low_contrast_max_distance / 255.0 / np.linalg.norm(d)
        wall = [float(c) for c in np.clip(np.asarray(leaf) + d, 0.0, 1.0)]
    else:
        for _ in range(100):
            wall = _jitter(rng, _WALL_BASES[rng.integers(len(_WALL_BASES))], 0.03)
            if _rgb_distance(wall, leaf) >= cfg.colors.min_contrast_distance:
                break
    frame = leaf if rng.uniform() < 0.5 else _jitter(rng, _WALL_BASES[0], 0.02)
    metal = _jitter(rng, _METAL_BASES[rng.integers(len(_METAL_BASES))], 0.03)
    return {
        "leaf": leaf, "wall": wall, "frame": list(frame), "handle": metal,
        "mount": metal if rng.uniform() < 0.8 else _jitter(rng, _METAL_BASES[rng.integers(len(_METAL_BASES))], 0.03),
        "floor": _jitter(rng, _FLOOR_BASES[rng.integers(len(_FLOOR_BASES))], 0.03),
        "low_contrast": low, "contrast": _rgb_distance(wall, leaf),
    }


def sample_door(cfg: DatasetConfig, rng: np.random.Generator) -> dict[str, Any]:
    d = cfg.door
    flush = bool(rng.uniform() < d.flush_probability)
    closer = bool(rng.uniform() < d.closer_probability)
    return {
        "width": _u(rng, d.width), "height": _u(rng, d.height), "thickness": _u(rng, d.thickness),
        "recess": 0.0 if flush else _u(rng, d.recess), "gap": _u(rng, d.gap),
        "frame_width": _u(rng, d.frame_width), "frame_depth": _u(rng, d.frame_depth),
        "wall_thickness": _u(rng, d.wall_thickness),
        "hinge_side": "left" if rng.uniform() < d.hinge_left_probability else "right",
        "opening": "push" if rng.uniform() < d.push_probability else "pull",
        "hinge_damping": _u(rng, d.hinge_damping), "hinge_friction": _u(rng, d.hinge_friction),
        "closer_stiffness": _u(rng, d.closer_stiffness) if closer else 0.0,
    }


def balanced_type(cfg: DatasetConfig, index: int, types: dict[str, float]) -> str | None:
    """With equal weights, every block of len(types) consecutive scenes holds each type once
    (in a shuffled order), so even a small dataset is balanced. None for unequal weights."""
    keys = sorted(k for k, w in types.items() if w > 0)
    if len({types[k] for k in keys}) != 1:
        return None
    perm = scene_rng(cfg.seed, index // len(keys), stream=98).permutation(len(keys))
    return keys[int(perm[index % len(keys)])]


def sample_handle(cfg: DatasetConfig, rng: np.random.Generator, split: str, door: dict[str, Any],
                  index: int = 0) -> dict[str, Any]:
    hc, sc = cfg.handles, cfg.splits
    types = dict(hc.types)
    if split == "test_unseen":
        # Only types that have something held out can be unseen.
        types = {t: w for t, w in types.items() if sc.unseen_substyles.get(t) or sc.unseen_ranges.get(t)}
        if not types:
            types = dict(hc.types)
    htype = _weighted_choice(rng, types)  # drawn always, so the stream does not depend on the rule
    htype = balanced_type(cfg, index, types) or htype
    model = handles.get(htype)
    held_out = set(sc.unseen_substyles.get(htype, []))
    weights = hc.substyles.get(htype) or {s: 1.0 for s in model.substyles}
    for s in weights:
        if s not in model.substyles:
            raise ValueError(f"handles.substyles.{htype}: unknown sub-style {s!r}; allowed: {list(model.substyles)}")
    ranges = dict(hc.ranges.get(htype, {}))
    if split == "test_unseen":
        if held_out:
            weights = {s: 1.0 for s in held_out}
        ranges.update(sc.unseen_ranges.get(htype, {}))
    else:
        weights = {s: w for s, w in weights.items() if s not in held_out} or weights
    substyle = _weighted_choice(rng, weights)
    if htype == "push_bar":
        ranges.setdefault("length", (0.6 * door["width"], 0.8 * door["width"]))
    params = model.sample(rng, substyle, {k: tuple(v) for k, v in ranges.items()})
    height = _u(rng, hc.mounting_height)
    inset = 0.0 if htype == "push_bar" else _u(rng, hc.latch_inset)
    return {"type": htype, "substyle": substyle, "params": params,
            "mounting_height": height, "latch_inset": inset, "alpha": hc.alpha}


def sample_distractors(cfg: DatasetConfig, rng: np.random.Generator, door: dict[str, Any]) -> list[dict[str, Any]]:
    dc = cfg.distractors
    if dc.max_count == 0 or not dc.kinds or rng.uniform() >= dc.probability:
        return []
    n = int(rng.integers(1, dc.max_count + 1))
    half_open = door["width"] / 2 + door["gap"] + door["frame_width"]
    out: list[dict[str, Any]] = []
    # Slots beside the casing on either side, kept apart so parts never overlap.
    slots = [(-1, 0), (1, 0), (-1, 1), (1, 1), (-1, 2), (1, 2)]
    order = rng.permutation(len(slots))[:n]
    for i in order:
        side, row = slots[i]
        kind = dc.kinds[int(rng.integers(len(dc.kinds)))]
        if kind == "light_switch":
            size = [0.08, 0.012, 0.08]
        elif kind == "sign":
            size = [_u(rng, (0.15, 0.30)), 0.004, _u(rng, (0.10, 0.20))]
        else:
            size = [_u(rng, (0.20, 0.35)), _u(rng, (0.08, 0.15)), _u(rng, (0.20, 0.35))]
        x = side * (half_open + 0.08 + row * 0.02 + size[0] / 2 + _u(rng, (0.0, 0.25)))
        z = [1.05, 1.55, 0.55][row] + _u(rng, (-0.08, 0.08))
        color = _jitter(rng, _LEAF_BASES[rng.integers(len(_LEAF_BASES))] if kind != "light_switch"
                        else (0.95, 0.95, 0.93), 0.05)
        out.append({"kind": kind, "center": [x, -size[1] / 2, z], "size": size, "color": color})
    return out


def sample_scene(cfg: DatasetConfig, index: int) -> SceneSpec:
    """Draw scene `index` of the dataset; a pure function of (config, index)."""
    rng = scene_rng(cfg.seed, index, stream=0)
    split = assign_split(cfg, index)
    door = sample_door(cfg, rng)
    colors = sample_colors(cfg, rng)
    handle = sample_handle(cfg, rng, split, door, index)
    door = egress_side(door, handle["type"])
    return SceneSpec(
        scene_id=f"s{index:06d}", index=index, split=split, door=door, colors=colors, handle=handle,
        distractors=sample_distractors(cfg, rng, door),
    )


# Handle types fitted on the push face of a leaf alone: panic exit hardware (EN 1125) is
# mounted on the egress side, the one the door opens away from (generators/handles/catalogue.md).
PUSH_SIDE_ONLY = ("push_bar",)


def egress_side(door: dict[str, Any], handle_type: str) -> dict[str, Any]:
    """The door with the opening its handle is made for: a push bar's leaf opens away from the
    robot ('push'), whatever was drawn; other doors as drawn. The draw stays in the stream, so
    every other scene of a config is the same as before."""
    if handle_type in PUSH_SIDE_ONLY and door["opening"] != "push":
        return {**door, "opening": "push"}
    return door
