"""The catalogue of priors: what perception and planning assume about the world of doors.

Every number the recogniser or the planner takes from door hardware rather than from the scan
(how long a latch housing is, how wide a rosette, how far a lever turns, how wide a door) is one
named `Prior` here, with its unit and its source. Nothing in these values comes from the
generator's parameters: the generator draws from its own catalogue (generators/handles,
generators/parts), which should span at least the ranges given here, and test_unseen holds out
shapes and sizes beyond what the library was built from.

A prior is a world fact, not a tuning knob: when a scan can measure the quantity, the code
measures it and the prior only bounds or seeds the measurement.

Add an entry with `_prior(...)` in the section of its domain; read one with `prior(name)`.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Prior:
    """One named fact about door hardware.

    name: dotted key, `domain.quantity` (e.g. `push_bar.latch_housing_min`).
    value: the figure in SI units (metres, radians, newtons, ...), as `unit` says.
    unit: the unit of `value`.
    meaning: what the figure bounds, in one sentence.
    source: where the figure comes from (standard, datasheet, survey), enough to find it.
    """

    name: str
    value: float
    unit: str
    meaning: str
    source: str


PRIORS: dict[str, Prior] = {}


def _prior(name: str, value: float, unit: str, meaning: str, source: str) -> Prior:
    if name in PRIORS:
        raise ValueError(f"prior {name!r} is defined twice")
    p = Prior(name, float(value), unit, meaning, source)
    PRIORS[name] = p
    return p


def prior(name: str) -> float:
    """The value of the prior `name` (KeyError naming the catalogue if it is not one)."""
    try:
        return PRIORS[name].value
    except KeyError:
        raise KeyError(f"{name!r} is not in the priors catalogue (toolkit/priors.py)") from None


def types_with(feature: str) -> tuple[str, ...]:
    """The handle types whose prior `<type>.<feature>` is in the catalogue and set (value at
    least 1), e.g. types_with("round"): the knobs."""
    return tuple(t for t in HANDLE_TYPES if PRIORS.get(f"{t}.{feature}") is not None
                 and PRIORS[f"{t}.{feature}"].value >= 1)


# --- Handles and their mountings ------------------------------------------------------------
# EN 1906 (lever handles and knobs) and ANSI/BHMA A156.3 / EN 1125 (exit devices) set tests of
# strength, torque and durability, not the sizes of roses, housings or grips; where a figure
# below is a size, it is a survey of catalogue hardware and the source says which.

HANDLE_TYPES: tuple[str, ...] = ("lever", "knob", "pull_handle", "push_bar")
"""The kinds of door handle hardware the toolkit knows, in this order wherever types are listed
(the generator's handle models, generators/handles, are one module per type of this tuple)."""

_CATALOGUE_PANIC = ("no published figure (EN 1125 and ANSI/BHMA A156.3 specify exit devices' forces and "
                    "endurance, not their cases); survey of catalogue rim exit devices (push bars) with a "
                    "latch case at one end and an end cap at the hinge end")
_CATALOGUE_ROSES = ("no published figure (EN 1906 and DIN 18255 specify lever handles' and roses' tests and "
                    "spindles, not the rose's size); survey of catalogue round roses and short back plates "
                    "for lever handles and knobs, 50-64 mm across")

_prior("push_bar.latch_housing_min", 0.105, "m",
       "an end housing of a push bar at least this long along the bar is the latch case (end caps at the "
       "hinge end are 5-9 cm long, latch cases 12-22 cm)", _CATALOGUE_PANIC)
_prior("push_bar.max_housing", 0.25, "m",
       "a run of tall points along a push bar longer than this is not one end housing", _CATALOGUE_PANIC)
_prior("push_bar.band_half_width", 0.08, "m",
       "half the height of the band across a push bar that holds its end housings (housings are at most "
       "9 cm tall)", _CATALOGUE_PANIC)
_prior("push_bar.band_reach", 0.35, "m",
       "how far beyond the handle cluster's ends along the bar an end housing the cluster missed may be "
       "(bar ends to the housing's far end)", _CATALOGUE_PANIC)
_prior("handle.max_standoff", 0.15, "m",
       "no handle stands farther than this proud of its door (lever handles, knobs and pull handles stand "
       "5-10 cm out, push bars 8-10 cm)", "no published bound found (EN 1906 and ANSI/BHMA A156.3 set forces, "
       "not projections); survey of catalogue lever, knob, pull-handle and exit-device ranges, with margin")
_prior("handle.max_width", 0.15, "m",
       "no handle is wider than this across its own length in the door plane (a push bar's latch case, the "
       "widest part of any handle, stays under ~10 cm)", _CATALOGUE_PANIC)
_prior("pull_handle.max_length", 1.3, "m",
       "an upright component longer than this is door casing or frame, not a handle (catalogue pull bars "
       "for vertical fixing run to 1.2 m)",
       "no published figure found; survey of catalogue pull-handle ranges (stainless steel pull bars are "
       "sold in lengths to 1.2 m for vertical fixing; generators/handles/catalogue.md)")
_prior("pull_handle.min_standoff", 0.05, "m",
       "a pull handle's grip stands at least this far proud of its door, room for the fingers behind it "
       "(more than a casing stands proud of the leaf: architraves are 12-25 mm thick)",
       "no published figure (EN 1906 and DIN 18255 set tests, not projections); survey of catalogue "
       "pull-handle ranges: bars and D pulls project 5-10 cm from the door's face")
_prior("pull_handle.max_horizontal_length", 0.60, "m",
       "a horizontal pull bar is at most this long (longer pulls, to 1.2 m, run up the leaf): between the "
       "latch edge's inset and the hinge of the narrowest leaves (0.75 m) a hand needs room at each end",
       "no published figure; DIN 18101's narrowest nominal leaf widths (about 0.7-0.75 m) and catalogue "
       "horizontal pull bars (to ~0.6 m); long pulls of 0.9-1.2 m are sold for vertical fixing")
_prior("push_bar.max_length", 1.0, "m",
       "a horizontal component longer than this is not a handle (a push bar spans at most ~0.9 m)",
       "ANSI/BHMA A156.3 and the building codes it serves: the actuating bar extends at least half the door's "
       "width; on leaves up to DIN 18101's widest nominal size (about 1.1 m) catalogue bars reach ~0.9 m")
_prior("rotatable.max_span", 0.30, "m",
       "a lever or knob with its rose or back plate spans at most this in the door plane (levers reach "
       "0.07-0.18 m from spindle to tip past a rose of 5-6.4 cm; knobs are 4-8 cm across; long back plates "
       "stand 0.23-0.29 m tall), so a longer handle piece is a pull handle or a push bar",
       "no published figure (EN 1906 and DIN 18255 specify tests and spindles, not lengths); survey of "
       "catalogue lever handles, knobs and long back plates (the catalogue ranges of "
       "generators/handles/catalogue.md), with margin")
_prior("handle.min_span", 0.04, "m",
       "no handle spans less than this in the door plane: knobs, the smallest, are 40-80 mm across (levers "
       "reach 0.07-0.18 m, pull handles and push bars are longer still)",
       "no published figure (EN 1906 and DIN 18255 specify tests and spindles, not sizes); survey of catalogue "
       "knobs: 2 1/4 in (57 mm) across is the common size, 40 mm the smallest sold (generators/handles/"
       "catalogue.md)")
_prior("rose.half_width", 0.025, "m",
       "half the width of the region either side of a handle's axis where its rose or back plate shows "
       "(roses are 2.5-3.2 cm in radius)", _CATALOGUE_ROSES)
_prior("lever.free_ends", 1, "count",
       "a lever handle's grip has one end over the bare leaf, its free end; its rose or back plate is centred "
       "on the spindle at the other (pull bars stand on a foot or leg at each end, knobs in a rose all round, "
       "push bars between two end housings)", _CATALOGUE_ROSES)
_prior("knob.round", 1, "count",
       "a knob is a body of revolution about its spindle: its grip (the part standing proudest of the leaf) "
       "is as wide every way across the spindle, where a lever's grip runs away from its spindle across it",
       "what a knob is, as EN 1906 tells knobs from lever handles (a knob turned by a grip all round it, a "
       "lever by an arm at right angles to the spindle); survey of catalogue knobs: ball, tulip, cylinder and "
       "mushroom shapes, all turned (bodies of revolution)")
_prior("rose.end_inside", 0.03, "m",
       "how far inside a lever grip's end its rose reaches (the rose is centred on the spindle, under the "
       "grip)", _CATALOGUE_ROSES)


# --- Doors ----------------------------------------------------------------------------------

_prior("door.casing_max_width", 0.12, "m",
       "door casings (architraves) and the frame faces around a leaf are strips at most this wide; a flat "
       "region narrower than this across is casing, not the leaf (even a close view around a handle shows "
       "more of the leaf than this: backsets are 55-100 mm and the handle stands in the middle of the view)",
       "no published bound (DIN 18101 sizes openings, not casings); survey of catalogue architraves: "
       "45-95 mm in UK and European ranges, 2 1/4-3 1/2 in (57-89 mm) US casing, up to 4 1/2 in (114 mm)")
_prior("door.casing_min_width", 0.03, "m",
       "door casings (architraves) and the frame faces around a leaf are strips at least this wide (a strip "
       "proud of the wall and the leaf that is narrower is no casing)",
       "survey of catalogue architraves: 45-95 mm in UK and European ranges, 2 1/4-3 1/2 in (57-89 mm) US "
       "casing; steel frames' faces from 1 in (25 mm) to 2 in (51 mm); 30 mm, below the architraves, for the "
       "blur a depth noise's median leaves at a strip's sides")
_prior("door.casing_min_step", 0.01, "m",
       "a casing (architrave) stands at least this proud of the wall beside it and of the leaf it surrounds "
       "(a leaf closes flush with or behind the wall's face)",
       "catalogue architraves are 12-25 mm thick (UK 14.5-25 mm, US casing 11/16-3/4 in, 17-19 mm), fixed on "
       "the wall's face; leaves sit in the frame's rebate at or behind that face")
_prior("door.leaf_min_width", 0.5, "m",
       "a door leaf is at least this wide between its casings, so two casing strips closer than this do not "
       "bound one leaf",
       "DIN 18101: the narrowest nominal leaf is 610 mm (Baurichtmass 625 mm); US interior doors start at "
       "24 in (610 mm); 0.5 m leaves margin for a leaf seen turned")
_prior("door.leaf_max_width", 1.3, "m",
       "a single door leaf is at most this wide between its casings, so a flat run of the leaf's plane wider "
       "than this is no leaf alone (a wall of its colour is part of it)",
       "DIN 18101: the widest nominal single leaf is 1250 mm Baurichtmass (leaf about 1235 mm); US "
       "commercial single doors go to 48 in (1219 mm); 1.3 m leaves margin for the casing's blur")
_prior("door.latch_edge_max", 0.3, "m",
       "a handle's centre lies within this of the door's latch edge, so the hinge edge is the farther one",
       "DIN 18251 mortice locks: backsets (Dornmass, lock edge to spindle) of 55-100 mm, 55 mm for "
       "room doors and 65 mm for entrance doors (e.g. the ASSA ABLOY and Vomberg lock glossaries), so levers "
       "and knobs stand 6-10 cm from the latch edge; the 30 cm also admits pull handles, whose mounting no "
       "standard fixes (no published figure found); push bars are centred and read from their housings")
_prior("door.leaf_thickness", 0.04, "m",
       "a door leaf's thickness, which a scan of its front face does not show: it places a push door's hinge "
       "pin (the back corner it turns about) behind the front-face edge the scan sees",
       "no standard fixes one thickness; North American interior doors are 1 3/8 in (35 mm) and exterior and "
       "commercial ones 1 3/4 in (44 mm) (e.g. VK Hardware's 'Standard door thickness' guide), European "
       "interior leaves about 40 mm: 0.04 m lies within 5 mm of all three")


# --- Mechanisms: latches, turn limits, forces -----------------------------------------------

LEVER_TURN_MAX = _prior(
    "mechanism.lever_turn_max", 1.05, "rad",
    "Largest turn of a lever handle (about 60 deg) before a hand that has not felt the door "
    "give stops and gives up: sprung lever furniture turns about 40-45 deg to its stop, so a "
    "handle still turning beyond this is not a latch lever.",
    "EN 1906:2012 (lever handles and knob furniture) tests sprung levers through their "
    "working rotation to the stop; the 40-45 deg travel is that of common tubular and mortice "
    "latch followers (manufacturers' catalogues, e.g. HOPPE, GAI guide to BS EN 1906); the "
    "60 deg bound is this catalogue's margin over it, not a figure of the standard.")

LEVER_TRAVEL = _prior(
    "mechanism.lever_travel", 0.785, "rad",
    "Usual travel of a sprung lever to its stop (45 deg, the upper end of the 40-45 deg of "
    "mechanism.lever_turn_max): the hand's first try turns a lever this far and tests whether "
    "the door gives; only where it does not are the tries after it turned to "
    "mechanism.lever_turn_max. A hand turned on past the lever's stop slides its fingers round "
    "the stopped lever, and on a short lever they are pushed off it before the stop is felt.",
    "The 40-45 deg travel of common tubular and mortice latch followers, as for "
    "mechanism.lever_turn_max (manufacturers' catalogues, e.g. HOPPE, GAI guide to BS EN 1906).")

KNOB_TURN_MAX = _prior(
    "mechanism.knob_turn_max", 1.57, "rad",
    "Largest turn of a knob (90 deg) before giving up: cylindrical and tubular knob sets "
    "retract their latch within a quarter turn.",
    "ANSI/BHMA A156.2 (bored and preassembled locks and latches) knob sets; a quarter turn is "
    "the usual catalogue figure for knob latch retraction (assumption: not read from the "
    "standard's text).")

OPERATING_FORCE_MAX = _prior(
    "mechanism.operating_force_max", 22.2, "N",
    "Force needed to activate a door's operable parts (handles, latches) at most, for "
    "accessible hardware; a turn resisted well beyond it has reached the handle's stop.",
    "2010 ADA Standards for Accessible Design, 309.4 (operable parts: 5 lbf, 22.2 N, "
    "maximum), applied to door hardware by 404.2.7.")


# --- Door closers: EN 1154 power sizes ------------------------------------------------------
# The trials' closer disturbance (toolkit.trials.disturb) puts a closer of a given power size on
# a scene's door; these are the moments the standard requires of that size.

_EN1154 = ("EN 1154:1996 + A1:2002 (building hardware, controlled door closing devices), Table 1 "
           "(power sizes 1-7 by recommended leaf width and test door mass, with the closing moments, "
           "opening moment and efficiency each size must meet). The widths and masses per size "
           "(750/850/950/1100 mm, 20/40/60/80 kg for sizes 1-4) are reproduced by manufacturers' "
           "pages (UNION, HOPPE, EuroArt); the moment and efficiency columns are as the standard's "
           "table is commonly reproduced and were not found on a stored page "
           "(toolkit/robot/datasheets.md).")
# (size, closing moment at 0-4 deg min, closing moment at 88-92 deg min, opening moment 0-60 deg
# max, efficiency at 0-4 deg min); N·m and fractions.
for _size, _m0, _m90, _open, _eff in ((1, 9, 3, 26, 0.50), (2, 13, 4, 36, 0.50), (3, 18, 6, 47, 0.55),
                                      (4, 26, 9, 62, 0.60)):
    _prior(f"closer.size{_size}.closing_closed", _m0, "N·m",
           f"Least closing moment of a size {_size} closer with the door between 0 and 4 deg open.", _EN1154)
    _prior(f"closer.size{_size}.closing_open", _m90, "N·m",
           f"Least closing moment of a size {_size} closer with the door between 88 and 92 deg open.", _EN1154)
    _prior(f"closer.size{_size}.opening_max", _open, "N·m",
           f"Largest moment needed to open a door against a size {_size} closer between 0 and 60 deg.", _EN1154)
    _prior(f"closer.size{_size}.efficiency", _eff, "1",
           f"Least efficiency (closing over opening moment) of a size {_size} closer between 0 and 4 deg.", _EN1154)
del _size, _m0, _m90, _open, _eff
EN1154_SIZES = (1, 2, 3, 4)
