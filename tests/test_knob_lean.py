"""A knob seen from above or below: the depth noise lies along the sensor's rays, and the axis
of revolution fitted to the noisy slices leans toward the sensor by a share of it. Fitted to
the points smoothed along their rays (perception.ray_smoothing), the knob's centre is moved
onto its true axis (recognition.corrections.knob_on_axis)."""
import numpy as np
import pytest

from toolkit.perception.door import Door
from toolkit.perception.handle import HandleCluster
from toolkit.perception.ray_smoothing import smooth_along_rays
from toolkit.recognition.config import ParametersConfig
from toolkit.recognition.corrections import knob_on_axis
from toolkit.recognition.parameters import HandleParameters

RADIUS, CENTRE_HEIGHT = 0.027, 0.06  # m: a ball knob's radius and its centre above the door
FOCAL = 580.0  # px: a VGA depth camera's focal length
DISTANCE = 1.5  # m, sensor to the knob's centre


def _ray_cast_ball(elevation_deg: float, sigma: float, seed: int):
    """The door and a ball knob seen by a pinhole sensor at the origin (camera optical frame),
    the door square to the optical axis and the knob `elevation_deg` below (+) or above (-)
    the sensor's height, each pixel's depth off by Gaussian noise of sigma (m) along its ray.
    Returns (door, handle cluster, true centre (3,))."""
    rng = np.random.default_rng(seed)
    e = np.radians(elevation_deg)
    centre = np.array([0.0, DISTANCE * np.sin(e), DISTANCE * np.cos(e)])  # y down in the optical frame
    door_z = centre[2] + CENTRE_HEIGHT
    plane = np.array([0.0, 0.0, -1.0, door_z])  # normal toward the sensor
    outline = np.array([[-1, -1, door_z], [1, -1, door_z], [1, 1, door_z], [-1, 1, door_z]], float)
    door = Door(plane=plane, points=np.zeros((0, 3)), outline=outline, region_mask=None, stride=1,
                left=None, right=None)
    c0 = centre[:2] / centre[2] * FOCAL
    n = int(np.ceil(1.5 * RADIUS / centre[2] * FOCAL))
    i, j = np.meshgrid(np.arange(-n, n + 1) + np.round(c0[0]), np.arange(-n, n + 1) + np.round(c0[1]))
    rays = np.column_stack([i.ravel() / FOCAL, j.ravel() / FOCAL, np.ones(i.size)])
    rays /= np.linalg.norm(rays, axis=1, keepdims=True)
    b = rays @ centre
    disc = b * b - (centre @ centre - RADIUS * RADIUS)
    hit = disc > 0
    t = b[hit] - np.sqrt(disc[hit])  # the near side of the ball
    p = rays[hit] * (t + rng.normal(0.0, sigma, len(t)))[:, None]
    p = p[p @ plane[:3] + plane[3] > 0.01]  # the neck's end: no ball points in the rosette's band
    normals = (p - centre) / np.linalg.norm(p - centre, axis=1, keepdims=True)
    return door, HandleCluster(points=p, normals=normals, heights=p @ plane[:3] + plane[3], pixels=None), centre


def _axis_error(door, centre, params) -> float:
    """Distance (m) of the knob's moved centre from its true spindle axis (the door normal)."""
    d = params.grasp_point - centre
    return float(np.linalg.norm(d - (d @ door.normal) * door.normal))


@pytest.mark.parametrize("elevation", [25.0, -25.0])
def test_a_knob_seen_from_above_or_below_gets_its_true_axis(elevation):
    neighbours = ParametersConfig().knob_ray_neighbours
    raw, smoothed = [], []
    for seed in range(4):
        door, handle, centre = _ray_cast_ball(elevation, 0.006, seed)
        for k, out in ((0, raw), (neighbours, smoothed)):
            # The template's guess: 4 mm off across the door, as the lean of the points' box.
            gp = centre + np.array([0.0, -0.004 * np.sign(elevation), 0.0])
            p = HandleParameters(gp.copy(), gp.copy(), 2 * RADIUS, np.array([0.0, -1.0, 0.0]), RADIUS)
            knob_on_axis(door, handle, p, ray_neighbours=k)
            out.append(_axis_error(door, centre, p))
    # With 6 mm of noise along rays 25 degrees off the axis the raw slices lean ~3 mm.
    assert np.mean(raw) > 0.0025
    assert np.mean(smoothed) < 0.0015


def test_smoothing_along_rays_keeps_each_point_on_its_ray_and_a_plane_in_place():
    rng = np.random.default_rng(0)
    a, b = np.meshgrid(np.linspace(-0.1, 0.1, 40), np.linspace(-0.1, 0.1, 40))
    rays = np.column_stack([a.ravel(), b.ravel(), np.ones(a.size)])
    # A plane 2 m away, tilted 30 degrees about the y axis: z = 2 + tan(30°) x.
    n = np.array([-np.sin(np.radians(30)), 0.0, np.cos(np.radians(30))])
    t = 2.0 * np.cos(np.radians(30)) / (rays @ n)
    true = rays * t[:, None]
    noisy = true * (1.0 + rng.normal(0.0, 0.004, len(t)))[:, None]  # along each ray
    s = smooth_along_rays(noisy, 12)
    # Each point stays on its own ray ...
    np.testing.assert_allclose(s[:, :2] / s[:, 2:], noisy[:, :2] / noisy[:, 2:], atol=1e-12)
    # ... and the plane's depth noise (8 mm at 2 m) shrinks to about a third of it.
    err = np.linalg.norm(s - true, axis=1)
    assert np.std(noisy[:, 2] - true[:, 2]) > 0.007
    assert np.sqrt(np.mean(err ** 2)) < 0.004
    np.testing.assert_allclose(smooth_along_rays(noisy[:5], 12), noisy[:5])
