"""The speed governor: a UAV far from its goal and faster than the limit slows back to
it; every other UAV keeps its action bit for bit."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dwenv import EnvConfig
from dwenv.core import engine
from dwenv.evaluation import no_reward
from dwenv.governor import SpeedGovernor, govern_actions, governed


def _flying(vel):
    """Three UAVs far apart (no downwash) with the velocities ``vel`` (3 x 3, m/s); UAVs
    0 and 1 have goals 200 m away, UAV 2's lies 4 m away."""
    start = [[0.0, 0.0, 10.0], [20.0, 0.0, 10.0], [0.0, 20.0, 10.0]]
    goal = [[200.0, 0.0, 10.0], [20.0, 200.0, 10.0], [4.0, 20.0, 10.0]]
    cfg = EnvConfig(start=start, goal=goal, downwash=False, max_time=60.0)
    state = engine.reset(cfg, [np.random.default_rng(0)])
    return cfg, replace(state, uav=replace(state.uav, vel=np.array([vel], dtype=float)))


def test_spec_validation_names_the_bad_value_and_the_entry_round_trips():
    for name in ("limit", "gain"):
        for bad in (0.0, -1.0, float("nan"), float("inf"), "3", True):
            with pytest.raises(ValueError, match=rf"SpeedGovernor.{name} = .*: must be a "
                               "finite number > 0"):
                SpeedGovernor(**{name: bad})
    for bad in (-0.5, float("nan"), float("inf"), None):
        with pytest.raises(ValueError, match=r"SpeedGovernor.beyond = .*: must be a finite "
                           "number >= 0"):
            SpeedGovernor(beyond=bad)
    spec = SpeedGovernor(2.5, 4.0, 6.0)
    assert SpeedGovernor.from_dict(spec.to_dict()) == spec
    assert SpeedGovernor.from_dict({}) == SpeedGovernor()
    with pytest.raises(ValueError, match=r"governor has unknown key\(s\) \['reach'\]"):
        SpeedGovernor.from_dict({"reach": 1.0})


def test_only_a_uav_far_from_its_goal_and_over_the_limit_is_governed():
    # UAV 0 at 5 m/s along x commanding more speed and some y; UAV 1 exactly at the
    # limit; UAV 2 as fast as UAV 0 but 4 m from its goal
    cfg, state = _flying([[5.0, 0.0, 0.0], [0.0, 3.0, 0.0], [5.0, 0.0, 0.0]])
    action = np.array([[[0.3, 0.2, 0.1], [0.0, 0.9, 0.0], [0.7, -0.7, 0.1]]])
    spec = SpeedGovernor(limit=3.0, gain=0.5, beyond=6.0)
    np.testing.assert_array_equal(governed(state, spec), [[True, False, False]])
    out = govern_actions(cfg, state, action, spec)
    np.testing.assert_array_equal(out[0, 1:], action[0, 1:])  # the others: bit for bit
    acc = out[0, 0] * cfg.a_max
    # along the velocity: -gain * overspeed = -1 m/s^2; across it: kept
    np.testing.assert_allclose(acc, [-1.0, 0.2 * cfg.a_max, 0.1 * cfg.a_max], rtol=1e-12)
    # beyond = 0: UAV 2 too
    everyone = govern_actions(cfg, state, action, replace(spec, beyond=0.0))
    np.testing.assert_allclose(everyone[0, 2, 0] * cfg.a_max, -1.0, rtol=1e-12)
    np.testing.assert_array_equal(everyone[0, 1], action[0, 1])
    # already slowing harder than that: the same command
    slowing = action.copy()
    slowing[0, 0, 0] = -0.6
    np.testing.assert_allclose(govern_actions(cfg, state, slowing, spec), slowing, rtol=1e-15)
    # a strong overspeed: the deceleration is limited to a_max, like any command
    hard = govern_actions(cfg, state, action, SpeedGovernor(limit=3.0, gain=50.0))
    assert np.linalg.norm(hard[0, 0]) == pytest.approx(1.0, rel=1e-12)
    assert hard[0, 0, 0] < -0.9
    # nobody governed: the actions unchanged
    np.testing.assert_array_equal(govern_actions(cfg, state, action, SpeedGovernor(6.0)),
                                  action)
    with pytest.raises(ValueError, match="action_type = 'velocity': the speed governor"):
        govern_actions(cfg.replace(action_type="velocity"), state, action, spec)


def test_a_governed_uav_flown_full_ahead_settles_near_its_limit():
    """Flown in the env with a full-ahead command, a UAV starting at 6 m/s slows and then
    holds its speed within 0.3 m/s of the 3 m/s limit; ungoverned it speeds up."""
    cfg, state = _flying([[6.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    ahead = np.zeros((1, 3, 3))
    ahead[0, 0, 0] = 1.0
    spec = SpeedGovernor(limit=3.0)
    free = state
    speeds = []
    for _ in range(400):
        state, _, _ = engine.step(cfg, state, govern_actions(cfg, state, ahead, spec),
                                  reward_fn=no_reward)
        free, _, _ = engine.step(cfg, free, ahead, reward_fn=no_reward)
        speeds.append(float(np.linalg.norm(state.uav.vel[0, 0])))
    assert max(speeds[200:]) < 3.3 and min(speeds[200:]) > 2.7
    assert np.linalg.norm(free.uav.vel[0, 0]) > 6.0
