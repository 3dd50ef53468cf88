"""The ground barrier: a UAV sinking toward the ground stops above the floor; every UAV
whose command already keeps it there keeps its action bit for bit."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dwenv import EnvConfig
from dwenv.core import engine
from dwenv.evaluation import no_reward
from dwenv.floor import GroundBarrier, barrier_actions, least_climb


def _sinking(z, vz, push=(0.0, 0.0, 0.0)):
    """Three UAVs far apart (no downwash) at heights ``z`` with vertical speeds ``vz``;
    ``push``: the downwash each felt in the last step (m/s^2)."""
    start = [[0.0, 0.0, z[0]], [20.0, 0.0, z[1]], [0.0, 20.0, z[2]]]
    cfg = EnvConfig(start=start, goal=[[x + 5.0, y, 2.0] for x, y, _ in start],
                    downwash=False, max_time=60.0)
    state = engine.reset(cfg, [np.random.default_rng(0)])
    vel = np.zeros((1, 3, 3))
    vel[0, :, 2] = vz
    dw = np.zeros((1, 3, 3))
    dw[0, :, :] = push
    return cfg, replace(state, uav=replace(state.uav, vel=vel), dw_lin=dw)


def test_spec_validation_names_the_bad_value_and_the_entry_round_trips():
    for bad in (0.0, -1.0, float("nan"), float("inf"), "3", True):
        with pytest.raises(ValueError, match=r"GroundBarrier.rate = .*: must be a finite "
                           "number > 0"):
            GroundBarrier(rate=bad)
    for bad in (-0.5, float("nan"), float("inf"), None):
        with pytest.raises(ValueError, match=r"GroundBarrier.floor = .*: must be a finite "
                           "number >= 0"):
            GroundBarrier(floor=bad)
    spec = GroundBarrier(0.4, 3.0)
    assert GroundBarrier.from_dict(spec.to_dict()) == spec
    assert GroundBarrier.from_dict({}) == GroundBarrier()
    with pytest.raises(ValueError, match=r"ground_barrier has unknown key\(s\) \['reach'\]"):
        GroundBarrier.from_dict({"reach": 1.0})


def test_only_a_uav_whose_command_would_cross_the_floor_is_held():
    # UAV 0 falls at 1 m/s 0.8 m up under a 2 m/s^2 push, commanding a descent; UAV 1
    # falls as fast 3 m up; UAV 2 hovers 0.8 m up
    cfg, state = _sinking([0.8, 3.0, 0.8], [-1.0, -1.0, 0.0], push=(0.0, 0.0, -2.0))
    action = np.array([[[0.6, 0.5, -0.2], [0.3, 0.0, -0.2], [0.1, 0.2, -0.1]]])
    spec = GroundBarrier(floor=0.3, rate=2.0)
    # -2 rate vz - rate^2 (z - floor) - push: 4 - 2 + 2 = 4; 4 - 10.8 + 2; -2 + 2
    np.testing.assert_allclose(least_climb(state, spec), [[4.0, -4.8, 0.0]], rtol=1e-12)
    out = barrier_actions(cfg, state, action, spec)
    np.testing.assert_array_equal(out[0, 1], action[0, 1])  # its command keeps it up
    acc = out[0, 0] * cfg.a_max
    assert acc[2] == pytest.approx(4.0, rel=1e-12)  # the bound itself
    # the horizontal part shortened to fit a_max = 5 around the 4 m/s^2 climb, its
    # direction kept
    assert np.linalg.norm(acc) == pytest.approx(cfg.a_max, rel=1e-12)
    assert acc[0] / acc[1] == pytest.approx(0.6 / 0.5, rel=1e-12)
    # UAV 2: its -0.5 m/s^2 command is below the 0 bound (the push would sink it)
    np.testing.assert_allclose(out[0, 2] * cfg.a_max, [0.5, 1.0, 0.0], atol=1e-12)
    # a bound beyond a_max (12 - 3.6 + 2 = 10.4 m/s^2): straight up at a_max
    deep = barrier_actions(cfg, state, action, GroundBarrier(floor=0.7, rate=6.0))
    np.testing.assert_allclose(deep[0, 0], [0.0, 0.0, 1.0], atol=1e-12)
    # nobody below the bound: the actions unchanged
    cfg2, high = _sinking([3.0, 3.0, 3.0], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(barrier_actions(cfg2, high, action, spec), action)
    with pytest.raises(ValueError, match="action_type = 'velocity': the ground barrier"):
        barrier_actions(cfg.replace(action_type="velocity"), state, action, spec)


def test_a_uav_diving_at_full_command_stops_above_the_floor():
    """Flown in the env with a full-down command from 1.5 m at 1 m/s, the held UAV never
    sinks below the floor (to within 2 cm of control lag) and settles on it; unheld it
    hits the ground."""
    cfg, state = _sinking([1.5, 3.0, 3.0], [-1.0, 0.0, 0.0])
    down = np.zeros((1, 3, 3))
    down[0, 0, 2] = -1.0
    spec = GroundBarrier(floor=0.3, rate=2.0)
    free = state
    heights = []
    for _ in range(300):
        state, _, _ = engine.step(cfg, state, barrier_actions(cfg, state, down, spec),
                                  reward_fn=no_reward)
        free, _, _ = engine.step(cfg, free, down, reward_fn=no_reward)
        heights.append(float(state.uav.pos[0, 0, 2]))
    assert min(heights) > 0.28 and abs(heights[-1] - 0.3) < 0.02
    assert not state.stats.ground[0, 0] and free.stats.ground[0, 0]
