"""The carried pull of a door (toolkit/trials/skills/swing.py Swing._pull) on a stand-in
robot: a hand that turns about a hinge by a set share of each commanded carry, read back as
its encoders would. A door that stops coming along ends the swing as a failure within the
carries its angle needs, instead of carrying on to the trial's time limit.

The held push swing (Swing._push_held) on a stand-in hand the same way; and one staged
scene (slow) on which a digit caught on the jamb's lining overloaded a pad; and one (slow) whose
fingertips, uncurling behind a pulled knob, pressed the leaf back toward shut.

World frame z up; hinge at the origin, the hand 0.8 m from it; radians.
"""
from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from toolkit.trials.failures import ExecutionFailure
from toolkit.trials.skills import swing

RADIUS = 0.8  # m, hand from the hinge


def _pose(turned: float) -> np.ndarray:
    """The hand's pose after the leaf turned `turned` rad about the vertical through 0."""
    c, s = math.cos(turned), math.sin(turned)
    T = np.eye(4)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = [RADIUS * c, RADIUS * s, 1.0]
    return T


class _Door:
    """Turns the hand by share(i) of the i-th carry's commanded angle; counts the carries."""

    def __init__(self, share, touching=True):
        self.share, self.turned, self.carries, self.touching_ = share, 0.0, 0, touching

    def carry(self, ctx, c, k, angle, rate=None):
        self.turned += self.share(self.carries) * angle
        self.carries += 1

    def tcp_pose(self):
        return _pose(self.turned)

    def touching(self, *_):
        return self.touching_


def _pull(monkeypatch, door: _Door, angle=math.radians(80.0)):
    monkeypatch.setattr(swing, "carry", door.carry)
    ctx = SimpleNamespace(sensors=door, hold="contact", handle_type="lever", planned_paths={},
                          world=lambda p: np.asarray(p, float),
                          world_R=lambda R: np.asarray(R, float), log=lambda *a, **k: None)
    p = {"waypoints": [[RADIUS, 0.0, 1.0]], "axis_point": [0.0, 0.0, 1.0], "axis": [0.0, 0.0, 1.0], "angle": angle}
    swing.Swing()._pull(ctx, p)


def test_a_door_that_comes_along_is_carried_to_the_angle(monkeypatch):
    door = _Door(lambda i: 0.9)  # the compliant hand lags the command by a tenth
    _pull(monkeypatch, door)
    assert door.turned >= math.radians(80.0) - swing.HINGE_REFIT_ANGLE, math.degrees(door.turned)
    assert door.carries <= swing.max_carries(math.radians(80.0))


def test_a_held_door_stalls_at_the_first_carry(monkeypatch):
    door = _Door(lambda i: 0.05)  # latched: the hand is held back
    with pytest.raises(ExecutionFailure) as e:
        _pull(monkeypatch, door)
    assert e.value.cause == "latch_not_freed" and "stalled" in str(e.value)
    assert door.carries == 1


def test_a_door_lost_from_the_hand_is_a_slip(monkeypatch):
    door = _Door(lambda i: 1.0 if i < 2 else 0.0, touching=False)
    with pytest.raises(ExecutionFailure) as e:
        _pull(monkeypatch, door)
    assert e.value.cause == "slipped" and door.carries == 3


def test_a_slow_door_is_bounded_by_the_carries_its_angle_needs(monkeypatch):
    # Each carry turns the hand a third of its command: not stalled, but never there.
    door = _Door(lambda i: 0.3)
    with pytest.raises(ExecutionFailure) as e:
        _pull(monkeypatch, door)
    assert e.value.cause == "latch_not_freed"
    assert door.carries == swing.max_carries(math.radians(80.0)) == 4 + swing.CARRY_MARGIN


def _push_held(monkeypatch, lags, pads=None, handle_type="knob", beside=0.0):
    """Swing._push_held on a stand-in hand whose lag (m) at each of the 40 waypoints is
    lags[i] (and finger 1's pad force, N, pads[i], over its physics steps; a digit pressing
    `beside` N on the scene beside the handle at the end); returns whether the knob was
    turned back, and the waypoints moved through."""
    turned_back, moved = [], []
    monkeypatch.setattr(swing, "arc_path", lambda ctx, p, what, angle, base_weight=None, n=10: list(range(n)))
    it = iter(lags)
    monkeypatch.setattr(swing, "lag", lambda ctx: next(it))
    monkeypatch.setattr(swing.Swing, "_turn_back", staticmethod(lambda ctx: turned_back.append(True)))
    monkeypatch.setattr(swing.Swing, "_ease_back", staticmethod(lambda ctx, p: None))
    pads = pads if pads is not None else [15.0] * len(lags)

    def move_to(q, **k):
        # Three physics steps a waypoint, each read by the skill's watch.
        moved.append(q)
        for _ in range(3):
            if ctrl.watch is not None:
                ctrl.watch()

    ctrl = SimpleNamespace(move_to=move_to, wait=lambda *a: None, q_cmd=None, watch=None)
    sensors = SimpleNamespace(joint_positions=lambda: None,
                              finger_forces_any=lambda: {"finger_1": pads[len(moved) - 1], "finger_2": 15.0,
                                                         "thumb": 15.0},
                              finger_force_off_handle=lambda: beside)
    ctx = SimpleNamespace(ctrl=ctrl, sensors=sensors, log=lambda *a, **k: None, handle_type=handle_type)
    swing.Swing()._push_held(ctx, {"angle": math.radians(10.0)})
    return bool(turned_back), len(moved)


def test_a_knobs_swing_held_by_the_jamb_stops_and_turns_the_knob_back(monkeypatch):
    # A free swing lags 0.1-0.2 mm; the jamb holds the hand from waypoint 20 (5 deg) on.
    assert _push_held(monkeypatch, [0.0002] * 40) == (False, 40)
    assert _push_held(monkeypatch, [0.0002] * 19 + [0.0005, 0.0011, 0.0023]) == (True, 21)


def test_a_knob_swung_to_its_end_with_a_digit_on_the_lining_is_turned_back(monkeypatch):
    assert _push_held(monkeypatch, [0.0002] * 40, beside=swing.FRAME_TOUCH + 40.0) == (True, 40)
    assert _push_held(monkeypatch, [0.0002] * 40, beside=2.0) == (False, 40)
    # A bar is not turned.
    assert _push_held(monkeypatch, [0.0002] * 40, handle_type="pull_handle", beside=60.0) == (False, 40)


def test_a_held_push_swing_stops_where_a_pad_is_pressed_hard(monkeypatch):
    """A digit caught between a bar and the jamb's lining: the pad's force climbs while the
    stiff arm lags less than a millimetre; the swing stops at the second of three waypoints
    beyond PAD_GUARD of the pad's limit (about 103 N), a bar is not turned back."""
    from toolkit.robot import gripper
    guard = swing.PAD_GUARD * gripper.pad_force_limit()
    assert 60.0 < guard < 150.0
    lags = [0.0002] * 40
    assert _push_held(monkeypatch, lags, [15.0] * 12 + [guard + 20.0] + [230.0] * 27, "pull_handle") == (False, 14)
    assert _push_held(monkeypatch, lags, [15.0] * 40, "pull_handle") == (False, 40)
    # One waypoint's impulse (a contact being made) does not stop it.
    assert _push_held(monkeypatch, lags, [15.0] * 5 + [300.0] + [15.0] * 34, "pull_handle") == (False, 40)
    assert _push_held(monkeypatch, lags, [15.0] * 5 + [guard + 1.0] * 35) == (True, 7)
    # Stick-slip: the force comes and goes.
    assert _push_held(monkeypatch, lags, [15.0] * 5 + [guard + 30.0, 20.0, guard + 50.0] + [15.0] * 32) == (True, 8)


class _Wrist:
    """The hand RADIUS from the vertical hinge through the origin, on the x axis; the
    handle pressing on it with `force` (N, world) at every step."""

    def __init__(self, force):
        self.force = np.asarray(force, float)

    def tcp_pose(self):
        return _pose(0.0)

    def wrist_force(self):
        return self.force


def _yield(force, steps, ahead=None, grip=(0.0, 0.0, 1.0)):
    """The base's correction after `steps` physics steps; ahead(shift): the commanded TCP's
    lead (m, world) on the measured one (default: the hand follows its command); grip: the
    grip's axis in the TCP frame (default: a vertical bar)."""
    comply = None

    def tcp_cmd(_q):
        T = _pose(0.0)
        T[:3, 3] += [0.0, 0.0, 0.0] if ahead is None else ahead(comply.shift)
        return T

    robot = SimpleNamespace(dof=10, base_q=np.array([0, 1, 2]), tcp_pose=tcp_cmd)
    ctx = SimpleNamespace(sensors=_Wrist(force), robot=robot, ctrl=SimpleNamespace(q_cmd=np.zeros(10)))
    comply = swing.RadialYield(ctx, np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array(grip))
    for _ in range(steps):
        q = comply()
    return q


def test_the_carried_base_yields_along_the_leaf_to_the_handles_push():
    # 110 N pushing the hand away from the hinge, for 0.1 s: 5e-4 (m/s)/N beyond the
    # 10 N deadband is 0.05 m/s, 5 mm in 0.1 s, along +x only.
    q = _yield([110.0, 0.0, 0.0], 24)
    assert q[0] == pytest.approx(0.005, abs=2e-4) and abs(q[1]) < 1e-9 and not np.any(q[2:])
    # Toward the hinge, the other way.
    assert _yield([-110.0, 0.0, 0.0], 24)[0] == pytest.approx(-0.005, abs=2e-4)


def test_the_pull_along_the_arc_and_a_light_push_move_nothing():
    # The leaf's resistance along the arc (y) is what the carry must overcome: no yield.
    assert not np.any(_yield([0.0, -80.0, 0.0], 240))
    assert not np.any(_yield([swing.RADIAL_DEADBAND - 1.0, 0.0, 0.0], 240))


def test_the_yield_is_bounded():
    q = _yield([500.0, 0.0, 0.0], 240 * 10)
    assert np.linalg.norm(q[:2]) == pytest.approx(swing.RADIAL_SHIFT, rel=1e-6)


def test_a_push_the_hand_does_not_give_way_to_stops_the_yield():
    # The hand held where it is: the command runs ahead of it by the whole shift, and the
    # shift stops RADIAL_LAG on (within a step's worth).
    q = _yield([110.0, 0.0, 0.0], 240, ahead=lambda shift: np.append(shift, 0.0))
    assert q[0] == pytest.approx(swing.RADIAL_LAG, abs=swing.RADIAL_SPEED / 240 + 1e-9)
    # A command already behind the hand (toward the hinge) yields outward as usual.
    q = _yield([110.0, 0.0, 0.0], 24, ahead=lambda shift: np.array([-0.01, 0.0, 0.0]))
    assert q[0] == pytest.approx(0.005, abs=2e-4)


def test_a_grip_along_the_leaf_does_not_yield_along_it():
    # A lever or a horizontal bar, its axis along the hinge-to-hand direction: the push
    # along it has no part across the grip.
    assert not np.any(_yield([110.0, 0.0, 0.0], 240, grip=(1.0, 0.0, 0.0)))
    # Turned 60 deg (a lever pressed down): the push's part across it (3/4 of it, sin^2 60
    # deg) beyond the deadband, along that part.
    q = _yield([110.0, 0.0, 0.0], 24, grip=(0.5, 0.0, math.sqrt(3) / 2))
    assert q[0] == pytest.approx(0.75 * 5e-4 * (0.75 * 110.0 - 10.0) * 0.1, rel=0.05)


@pytest.mark.slow
def test_a_digit_caught_on_the_lining_is_eased_off_at_once():
    """A knob 59 mm from the latch edge of a push door (standard s000180), with perception in
    the loop: 5 deg into the swing the thumb, brought round to the latch side by the turn,
    meets the jamb's lining and the swing stops. Held where it stopped, the thumb stayed
    wedged with 290 N until the knob's turn back began and the held force broke the
    datasheet limit; eased back along the arc at once it stays within it, and the palm
    pushes the door open."""
    import json
    from pathlib import Path

    from generators.config import DatasetConfig
    from generators.scene.spec import SceneSpec
    from toolkit.robot import gripper
    from toolkit.trials.monitor import SUSTAIN_SAMPLES, held_force
    from toolkit.trials.trial import run_trial

    path = Path(__file__).parent / "fixtures" / "trial_scenes" / "s000180.json"
    spec = SceneSpec.from_dict(json.loads(path.read_text()))
    assert spec.handle["type"] == "knob" and spec.door["opening"] == "push"
    r = run_trial(None, "", oracle=False, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    stopped = [e for e in r.events if e["kind"] == "swing" and "held_back" in e]
    assert stopped, [e["message"] for e in r.events]
    swing_forces = [list(s.forces.values()) for s in r.samples if s.step == "swing"]
    held = max(held_force(swing_forces[i:i + SUSTAIN_SAMPLES])
               for i in range(len(swing_forces) - SUSTAIN_SAMPLES + 1))
    assert held <= gripper.pad_force_limit(), held
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)


@pytest.mark.slow
def test_fingertips_that_uncurl_onto_the_leaf_behind_a_pulled_knob_draw_the_hand_back():
    """A knob on a pull door (standard set s000199), the oracle's plan: once the door gave,
    the grip settled to the way's own distal target and the uncurling tips, behind the knob,
    pressed the leaf back from 5.4 to 3.9 deg with a pad at 230-290 N for 0.25 s
    (finger_overload). Drawn back along the approach while a digit presses beside the knob,
    the hand keeps the leaf from closing and the pads within their limit."""
    import json
    from pathlib import Path

    from generators.config import DatasetConfig
    from generators.scene.spec import SceneSpec
    from toolkit.robot import gripper
    from toolkit.trials.trial import run_trial

    path = Path(__file__).parent / "fixtures" / "trial_scenes" / "s000199.json"
    spec = SceneSpec.from_dict(json.loads(path.read_text()))
    assert spec.handle["type"] == "knob" and spec.door["opening"] == "pull"
    r = run_trial(None, "", oracle=True, spec=spec, dataset_config=DatasetConfig(), time_limit=40.0)
    swing_samples = [s for s in r.samples if s.step == "swing"]
    assert swing_samples, [e["message"] for e in r.events]
    t0, a0 = swing_samples[0].t, swing_samples[0].hinge
    early = [s.hinge for s in swing_samples if s.t <= t0 + 0.5]
    # rad: the leaf does not go back toward shut by more than a few tenths of a degree.
    assert min(early) >= a0 - math.radians(0.3), (math.degrees(a0), math.degrees(min(early)))
    assert r.max_finger_force_sustained <= gripper.pad_force_limit(), r.max_finger_force_sustained
    assert r.success, (r.cause, r.message)
