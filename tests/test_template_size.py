"""Template transfer onto a handle of another size than the library's entries
(recognition.parameters.TemplateRule: lever_hub, knob_depth), on synthetic handles whose
rotation centre and grasp point are known. Camera optical frame, metres."""
import numpy as np

from toolkit.recognition.parameters import TemplateRule, handle_frame, to_template

DOOR_Z = 1.2  # m, the door plane's depth in front of the sensor
NORMAL = np.array([0.0, 0.0, -1.0])  # the door's normal, toward the sensor
UP = np.array([0.0, -1.0, 0.0])
TOWARD_HINGE = np.array([1.0, 0.0, 0.0])
FRONT_PERCENTILE = 90.0  # the pipeline's default front face


def _lever(length, root=0.012, standoff=0.055, radius=0.009):
    """The sensor-facing half of a straight round grip from `root` behind the spindle to
    `length` beyond it, toward the hinge: (points (N, 3), rotation centre, grasp point)."""
    x = np.linspace(-root, length, int((length + root) / 0.002))
    a = np.linspace(-np.pi / 2, np.pi / 2, 15)
    xx, aa = np.meshgrid(x, a)
    z = DOOR_Z - standoff - radius * np.cos(aa)
    pts = np.column_stack([xx.ravel(), (radius * np.sin(aa)).ravel(), z.ravel()])
    axis = DOOR_Z - standoff
    return pts, np.array([0.0, 0.0, axis]), np.array([0.7 * length, 0.0, axis])


def _ball(radius, height=0.05):
    """The sensor-facing half of a ball knob of `radius` whose centre stands `height` in
    front of the door: (points (N, 3), centre)."""
    d = np.random.default_rng(5).normal(size=(8000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = d[d[:, 2] < 0.0]
    centre = np.array([0.0, 0.0, DOOR_Z - height])
    return centre + radius * d, centre


def _frame(points):
    return handle_frame(points, NORMAL, UP, TOWARD_HINGE, "door_aligned", FRONT_PERCENTILE)


def _entry(points, rc, gp):
    cub = _frame(points)
    return to_template(cub, rc, UP), to_template(cub, gp, UP), cub.extents


def _transfer(kind, query, entries, **kw):
    rc_t, gp_t, ext = (np.array(v) for v in zip(*entries))
    k = len(entries)
    return TemplateRule().apply(kind, _frame(query), rc_t, gp_t, np.ones(k), np.full(k, 0.01), UP, **kw), ext


def test_short_lever_keeps_the_hub_where_the_neck_enters_the_grip():
    entries = [_entry(*_lever(length)) for length in (0.12, 0.14, 0.16)]
    pts, rc, gp = _lever(0.065)
    old, ext = _transfer("lever", pts, entries)
    # As fractions of the box, hubs learnt on long levers land past a short one's spindle.
    assert np.linalg.norm(old.rotation_center - rc) > 0.004
    new, _ = _transfer("lever", pts, entries, entry_extents=ext)
    assert np.linalg.norm(new.rotation_center - rc) < 0.001
    assert np.linalg.norm(new.grasp_point - gp) < 0.001


def test_lever_of_the_entries_length_transfers_as_before():
    entries = [_entry(*_lever(0.14)) for _ in range(3)]
    pts, rc, gp = _lever(0.14)
    old, ext = _transfer("lever", pts, entries)
    new, _ = _transfer("lever", pts, entries, entry_extents=ext)
    np.testing.assert_allclose(new.rotation_center, old.rotation_center, atol=1e-9)
    np.testing.assert_allclose(new.grasp_point, old.grasp_point, atol=1e-9)
    assert np.linalg.norm(new.rotation_center - rc) < 0.001


def test_knob_larger_than_the_library_has_its_centre_as_deep_as_its_size():
    # The library's knobs span 40-60 mm across; its nearest entries are the largest.
    entries = [_entry(p, c, c) for p, c in [_ball(0.030)] * 3]
    pts, centre = _ball(0.038)
    old, ext = _transfer("knob", pts, entries)
    assert np.linalg.norm(old.rotation_center - centre) > 0.005  # too proud by the radii's difference
    new, _ = _transfer("knob", pts, entries, size_range=(0.04, 0.06))
    assert np.linalg.norm(new.rotation_center - centre) < 0.0015
    np.testing.assert_allclose(new.grasp_point, new.rotation_center)


def test_knob_within_the_library_sizes_keeps_the_entries_depths():
    entries = [_entry(p, c, c) for p, c in [_ball(0.025)] * 3]
    pts, centre = _ball(0.025)
    old, _ = _transfer("knob", pts, entries)
    new, _ = _transfer("knob", pts, entries, size_range=(0.04, 0.06))
    np.testing.assert_allclose(new.rotation_center, old.rotation_center, atol=1e-12)
    assert np.linalg.norm(new.rotation_center - centre) < 0.001
