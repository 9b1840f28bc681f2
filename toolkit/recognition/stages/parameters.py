"""The parameters stage: the opening parameters of a recognised handle (rotation centre,
spindle axis, grasp point, length, finger points, hinge axis) by the paper's cuboid rule and by template
transfer from the nearest library entries of its type, with the knob and push-bar
corrections (recognition.corrections)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...geometry.grasp_way import finger_points
from ...geometry.spindle import handle_turn_axis
from ..config import ParameterStageConfig
from ..corrections import knob_on_axis, push_bar_centre
from ..library import VFHLibrary
from ..matcher import Chi2Reference
from ..parameters import HandleParameters, PaperRule, TemplateRule, depth_curve, handle_frame, knob_size
from ..records import Observation
from .hinge import Hinge


@dataclass
class OpeningParameters:
    """Camera optical frame, metres. rules: {"paper" | "template": HandleParameters} (the
    template only with library entries of the type); chosen: the configured rule's (the
    paper's when the template has none); finger_points: (3, 3) of the chosen rule;
    door_axis_point, door_axis_direction: (3,) the hinge axis at the grasp point's height,
    None without a hinge edge; spindle_axis: (3,) unit, the turning axis's direction through
    the chosen rotation centre (records.Recognition.spindle_axis), None without a rotation
    centre (pull handles, push bars)."""

    rules: dict[str, HandleParameters]
    chosen: HandleParameters
    finger_points: np.ndarray
    door_axis_point: np.ndarray | None
    door_axis_direction: np.ndarray | None
    spindle_axis: np.ndarray | None = None


class ParametersStage:
    """run(observation, handle_type, hinge, neighbours) -> OpeningParameters. neighbours:
    indices of the library entries whose templates transfer (template_neighbors)."""

    name = "parameters"

    def __init__(self, config: ParameterStageConfig, library: VFHLibrary | None = None):
        self.config = config
        self.library = library
        rules = config.rules
        self.paper_rule = PaperRule(rules.alpha, {k: v.model_dump() for k, v in rules.offsets.items()})
        self.template_rule = TemplateRule()
        self._by_type: dict = {}
        self._by_type_library = None
        self._extents = self._size_range = None
        self._curves: dict = {}

    def _gathered(self) -> VFHLibrary:
        """The library, with what is read from all its entries gathered once per library:
        the entries of each type, their cuboid extents, the range of its knobs' sizes and each
        type's depth_curve (the grasp templates' depths on the entries' noise)."""
        lib = self.library
        if self._by_type_library is not lib:
            self._by_type, self._by_type_library = {}, lib
            bins = self.config.rules.noise_depth_bins
            self._curves = {t: depth_curve(lib.gp_template[lib.labels == t, 2], lib.handle_sigma[lib.labels == t], bins)
                            for t in np.unique(lib.labels)}
            self._extents = lib.extents()
            q = self.config.rules.template_size_quantile
            knobs = knob_size(self._extents[lib.labels == "knob"])
            self._size_range = tuple(np.quantile(knobs, [q, 1.0 - q])) if len(knobs) else None
        return lib

    def template_neighbors(self, obs: Observation, label: str) -> np.ndarray:
        """Indices of the k library entries of type `label` nearest in VFH (chi-square)."""
        lib = self._gathered()
        if label not in self._by_type:
            same = np.flatnonzero(lib.labels == label)
            self._by_type[label] = (same, Chi2Reference(lib.descriptors[same].astype(np.float64)) if len(same) else None)
        same, descriptors = self._by_type[label]
        if len(same) == 0:
            return same
        d = descriptors.distances(obs.descriptor[None].astype(np.float64))[0]
        k = min(self.config.rules.template_neighbors, len(same))
        return same[np.argsort(d, kind="stable")[:k]]

    def run(self, obs: Observation, label: str, hinge: Hinge, nn: np.ndarray) -> OpeningParameters:
        door, cfg = obs.door, self.config.rules
        side, edge = hinge.side, hinge.edge
        a = door.across(edge) if edge is not None else np.cross(obs.up, door.normal)
        toward = a if side == "right" else -a
        cub = handle_frame(obs.handle.points, door.normal, obs.up, toward, cfg.cuboid, cfg.front_percentile)
        paper = self.paper_rule.apply(label, cub)
        rules = {"paper": paper}
        if len(nn):
            lib = self._gathered()
            up = obs.up if lib.provenance.get("template_up", False) else None
            sigma = obs.handle_noise()[0]
            noise = None
            if cfg.noise_depth and sigma is not None:
                noise = (lib.handle_sigma[nn], sigma, self._curves.get(label))
            rules["template"] = self.template_rule.apply(label, cub, lib.rc_template[nn], lib.gp_template[nn],
                                                         lib.length_ratio[nn], lib.grip_radius[nn], up,
                                                         self._extents[nn] if cfg.lever_hub else None,
                                                         self._size_range, noise)
        if label == "push_bar":
            for p in rules.values():
                p.grasp_point = push_bar_centre(door, cub, p.grasp_point, obs.handle.points)
        chosen = rules.get(cfg.rule, paper)
        if label == "knob":
            for p in rules.values():
                p.grip_axis = obs.up
            if "template" in rules:
                knob_on_axis(door, obs.handle, rules["template"], self.library.widest_offset[nn],
                             self.library.widest_footprint[nn], obs.pixel_pitch(), cfg.knob_ray_neighbours)
        fingers = finger_points(label, chosen.grasp_point, chosen.grip_axis, door.normal, obs.up, chosen.grip_radius)
        axis_point = axis_direction = None
        if edge is not None:
            outward = -toward
            p0 = edge.point + self.config.hinge_offset * outward
            axis_point = p0 + ((chosen.grasp_point - p0) @ edge.direction) * edge.direction
            axis_direction = edge.direction
        spindle = None
        if chosen.rotation_center is not None:
            # The spindle stands square to the leaf; its sign needs the hinge side.
            spindle = door.normal.copy() if side is None else handle_turn_axis(door.normal, side)
        return OpeningParameters(rules, chosen, fingers, axis_point, axis_direction, spindle)
