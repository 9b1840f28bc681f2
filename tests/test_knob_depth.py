"""The knob's centre height on a close view: the library's widest-slice offsets, measured at
1-2 m, are scaled to one pixel's footprint at the knob (recognition.corrections.knob_on_axis)."""
import numpy as np

from toolkit.perception.door import Door
from toolkit.perception.handle import HandleCluster
from toolkit.recognition.corrections import knob_on_axis, scaled_offsets
from toolkit.recognition.parameters import HandleParameters

DOOR_Z = 0.33  # m, door plane's depth in front of the sensor
RADIUS, CENTRE_HEIGHT = 0.03, 0.035  # m, a ball knob's radius and its centre above the door


def _scene():
    """A door facing the sensor and the visible half of a ball knob on it (camera frame)."""
    plane = np.array([0.0, 0.0, -1.0, DOOR_Z])  # normal toward the sensor
    door = Door(plane=plane, points=np.zeros((0, 3)), outline=np.array([[-1, -1, DOOR_Z], [1, -1, DOOR_Z],
                                                                        [1, 1, DOOR_Z], [-1, 1, DOOR_Z]], float),
                region_mask=None, stride=1, left=None, right=None)
    rng = np.random.default_rng(3)
    d = rng.normal(size=(6000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d = d[d[:, 2] < 0.0]  # the half turned to the sensor
    centre = np.array([0.0, 0.0, DOOR_Z - CENTRE_HEIGHT])
    p = centre + RADIUS * d
    handle = HandleCluster(points=p, normals=d, heights=p @ plane[:3] + plane[3], pixels=None)
    return door, handle, centre


def _params(centre):
    # The template's estimate: 3 mm too near the door and 1 mm aside, as on close views.
    gp = centre + np.array([0.001, 0.0, 0.003])
    return HandleParameters(gp.copy(), gp, 2 * RADIUS, np.array([0.0, -1.0, 0.0]), RADIUS)


def test_offsets_measured_far_are_scaled_to_a_close_knob():
    door, handle, centre = _scene()
    p = _params(centre)
    # An offset of 8 mm measured at 1.8 m with the same camera (600 px focal length): at
    # 0.3 m it is 1.3 mm, and the ball's widest
    # slice is its centre to within the 6 mm slices' half width.
    knob_on_axis(door, handle, p, np.array([0.008]), np.array([1.8 / 600.0]), 1.0 / 600.0)
    assert np.linalg.norm(p.grasp_point - centre) < 0.0025
    np.testing.assert_allclose(p.rotation_center, p.grasp_point)


def test_offsets_without_depth_stay_as_measured():
    np.testing.assert_allclose(scaled_offsets(np.array([0.008, np.nan]), None, 0.0005), [0.008])
    np.testing.assert_allclose(scaled_offsets(np.array([0.008, 0.006]), np.array([0.002, np.nan]), 0.0005),
                               [0.002, 0.006])
    # A scan without an organised image has no footprint: the offsets stay as measured.
    np.testing.assert_allclose(scaled_offsets(np.array([0.008]), np.array([0.002]), float("nan")), [0.008])


def test_knob_within_the_entries_footprints_keeps_the_measured_offsets():
    # Seen coarser than one matched entry: the result of a library without footprints.
    door, handle, centre = _scene()
    with_fp, without = _params(centre), _params(centre)
    knob_on_axis(door, handle, with_fp, np.array([0.008, 0.008]), np.array([1.8 / 600.0, 0.1 / 600.0]), 1.0 / 600.0)
    knob_on_axis(door, handle, without, np.array([0.008, 0.008]))
    np.testing.assert_allclose(with_fp.grasp_point, without.grasp_point)
