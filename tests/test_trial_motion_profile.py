"""The free-motion time law of the trials' trajectory controller (toolkit.trials.controller):
rest to rest, cruising at the velocity limit between smooth starts and stops."""
from __future__ import annotations

import numpy as np
import pytest

from toolkit.trials.controller import ramp_profile


@pytest.mark.parametrize("dur,ramp", [(1.2, 0.4), (3.5, 0.4), (0.8, 0.4)])
def test_ramp_profile_goes_rest_to_rest_and_cruises_at_the_limit(dur, ramp):
    t = np.linspace(0.0, dur, 4001)
    b, bd = np.array([ramp_profile(x, dur, ramp) for x in t]).T
    assert b[0] == pytest.approx(0.0, abs=1e-12) and b[-1] == pytest.approx(1.0, abs=1e-12)
    assert bd[0] == pytest.approx(0.0, abs=1e-12) and bd[-1] == pytest.approx(0.0, abs=1e-12)
    assert np.all(np.diff(b) >= -1e-12)
    # The rate is the path's derivative (numerically, to the grid's resolution).
    np.testing.assert_allclose(np.gradient(b, t), bd, atol=2e-3 / (dur - ramp) * 10)
    # Cruise between the ramps at 1 / (dur - ramp) of the path per second, never faster:
    # a joint's peak speed is its share of the path over (dur - ramp).
    cruise = (t > ramp + 1e-9) & (t < dur - ramp - 1e-9)
    np.testing.assert_allclose(bd[cruise], 1.0 / (dur - ramp), rtol=1e-9)
    assert bd.max() <= 1.0 / (dur - ramp) + 1e-12
