"""PettingZoo conformance of dwenv.parallel_env / dwenv.env, and the env's contract."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test, render_test

import dwenv
from dwenv.config import EnvConfig

SMALL = dict(scenario="random", scenario_params=dict(n=4, size=(2.0, 2.0, 1.0)), max_time=1.0)


@pytest.mark.parametrize("kw", [
    SMALL,
    dict(SMALL, shape="cylinder", action_type="velocity", n_neighbors=2),
    dict(scenario="fig4", max_time=0.5, n_neighbors=6, downwash=False),
    dict(scenario="paper", max_time=0.3),
])
def test_parallel_api(kw):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        parallel_api_test(dwenv.parallel_env(**kw), num_cycles=200)


def test_aec_api():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        api_test(dwenv.env(**SMALL), num_cycles=200)


def test_parallel_seed():
    parallel_seed_test(lambda: dwenv.parallel_env(**SMALL), num_cycles=100)


def test_render_modes(monkeypatch):
    # human mode needs a display (without one it raises, test_rendering.py); this
    # machine may have none, so the test lets the viewer believe it has one and draws
    # into matplotlib's non-interactive canvas.
    import matplotlib

    import dwenv.rendering.viewer as viewer

    matplotlib.use("Agg")
    monkeypatch.setattr(viewer, "_has_display", lambda: True)

    def make(render_mode=None):
        return dwenv.env(**dict(SMALL, max_time=0.2), render_mode=render_mode)

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # Agg cannot show a window
        render_test(make)


def test_rgb_frame_shape():
    e = dwenv.parallel_env(**SMALL, render_mode="rgb_array")
    e.reset(seed=0)
    frame = e.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 5  # something is drawn
    e.close()


def test_agents_spaces_metadata():
    e = dwenv.parallel_env(**SMALL)
    assert e.possible_agents == ["uav_0", "uav_1", "uav_2", "uav_3"]
    assert e.observation_space("uav_0") is e.observation_space("uav_0")
    assert e.action_space("uav_1").shape == (3,)
    assert e.observation_space("uav_0").shape == (12 + 6 * 8,)
    assert e.metadata["name"] == "dwenv_v0" and e.metadata["is_parallelizable"]
    obs, _ = e.reset(seed=3)
    assert e.state().shape == (4 * 14,)
    assert all(e.observation_space(a).contains(o) for a, o in obs.items())


def test_whole_episode_determinism():
    def roll(seed):
        e = dwenv.parallel_env(scenario="paper", max_time=2.0)
        obs, _ = e.reset(seed=seed)
        rng = np.random.default_rng(99)
        traj = [e.state()]
        while e.agents:
            obs, *_ = e.step({a: rng.uniform(-1, 1, 3) for a in e.agents})
            traj.append(e.state())
        return np.stack(traj)

    a, b, c = roll(5), roll(5), roll(6)
    assert a.shape[0] > 10
    assert np.array_equal(a, b)
    assert not np.array_equal(a[0], c[0])


def test_reset_without_seed_continues_the_generator():
    e = dwenv.parallel_env(**SMALL)
    e.reset(seed=1)
    s1 = e.state()
    e.reset()
    s2 = e.state()
    e.reset(seed=1)
    assert np.array_equal(e.state(), s1) and not np.array_equal(s1, s2)


def test_bad_input_errors():
    e = dwenv.parallel_env(**SMALL)
    with pytest.raises(RuntimeError, match="before reset"):
        e.step({a: np.zeros(3) for a in e.possible_agents})
    with pytest.raises(RuntimeError, match="before reset"):
        e.state()
    e.reset(seed=0)
    ok = {a: np.zeros(3) for a in e.agents}
    with pytest.raises(ValueError, match=r"action of uav_1 = \[nan, 0.0, 0.0\]"):
        e.step({**ok, "uav_1": np.array([np.nan, 0, 0])})
    with pytest.raises(ValueError, match=r"action of uav_2 = \[inf"):
        e.step({**ok, "uav_2": np.array([np.inf, 0, 0])})
    with pytest.raises(ValueError, match=r"action of uav_0 has shape \(2,\): expected \(3,\)"):
        e.step({**ok, "uav_0": np.zeros(2)})
    with pytest.raises(ValueError, match=r"unknown agent\(s\) \['uav_9'\]"):
        e.step({**ok, "uav_9": np.zeros(3)})
    with pytest.raises(ValueError, match=r"no action for live agent\(s\) \['uav_3'\]"):
        e.step({a: v for a, v in ok.items() if a != "uav_3"})
    with pytest.raises(ValueError, match=r"no action for live agent\(s\) \['uav_3'\]"):
        e.step({**ok, "uav_3": None})  # every agent named, one without an action
    with pytest.raises(ValueError, match=r"action of uav_1 = 'abc': expected 3 finite numbers"):
        e.step({**ok, "uav_1": "abc"})
    with pytest.raises(ValueError, match="unknown agent 'bob'"):
        e.observation_space("bob")
    # out-of-range finite actions are clipped, not rejected
    e.step({a: np.full(3, 7.0) for a in e.agents})


def test_reset_seeds():
    e = dwenv.parallel_env(**SMALL)
    for bad in (-1, 1.5, True, "3"):
        with pytest.raises(ValueError, match=rf"seed = {bad!r}: must be None or an integer >= 0"):
            e.reset(seed=bad)
    # a numpy integer (what rng.integers gives) seeds as the same int does
    a, b = e.reset(seed=np.int64(7))[0], e.reset(seed=7)[0]
    assert all(np.array_equal(a[k], b[k]) for k in a)
    with pytest.raises(ValueError, match=r"seed = -2: must be None or an integer >= 0"):
        dwenv.env(**SMALL).reset(seed=-2)


@pytest.mark.parametrize("kw, msg", [
    (dict(r_alpha=-0.1), r"EnvConfig.r_alpha = -0.1: must be a finite number > 0"),
    (dict(shape="cube"), r"Shape.kind = 'cube'"),
    (dict(dt=0.0), r"EnvConfig.dt = 0.0"),
    (dict(n_neighbors=-1), r"EnvConfig.n_neighbors = -1: must be an integer >= 0"),
    (dict(action_type="jerk"), r"action_type = 'jerk'"),
    (dict(scenario="maze"), r"scenario = 'maze': must be one of"),
    (dict(scenario="paper", scenario_params=dict(n_hover=-2)), r"n_hover = -2"),
    (dict(scenario="swap", scenario_params=dict(wings=2)),
     r"scenario_params for 'swap': unknown key\(s\) \['wings'\]; allowed: \['centre'"),
    (dict(render_mode="3d"), r"render_mode = '3d'"),
    (dict(max_time=float("nan")), r"max_time = nan"),
    (dict(velocity=1.0), r"unknown EnvConfig field\(s\) \['velocity'\]"),
    (dict(start=[[0, 0, 1]]), r"give both or neither"),
    (dict(start=[[0, 0, 1]], goal=[[0, 0]]), r"goal has shape \(1, 2\)"),
])
def test_config_errors(kw, msg):
    with pytest.raises(ValueError, match=msg):
        dwenv.parallel_env(**kw)


def test_explicit_start_and_goal():
    e = dwenv.parallel_env(start=[[0, 0, 1], [1, 0, 1]], goal=[[0, 0, 1], [2, 0, 1]])
    assert e.config.scenario == "explicit" and e.possible_agents == ["uav_0", "uav_1"]
    e.reset(seed=0)
    np.testing.assert_array_equal(e.core_state.hovering[0], [True, False])
    assert EnvConfig(start=[[0, 0, 1]], goal=[[1, 0, 1]]) == EnvConfig(start=[[0, 0, 1]],
                                                                       goal=[[1, 0, 1]])


def test_pettingzoo_max_cycles_test():
    import sys

    from pettingzoo.test import max_cycles_test

    max_cycles_test(sys.modules["dwenv"])
    e = dwenv.parallel_env(max_cycles=7)
    assert e.config.max_steps == 7
    with pytest.raises(ValueError, match=r"max_cycles = 0: must be an integer >= 1"):
        dwenv.parallel_env(max_cycles=0)


def test_readme_loop_is_reproducible():
    def loop():
        env = dwenv.parallel_env(scenario="paper", shape="cylinder", r_alpha=0.45,
                                 h_alpha=1.2, max_time=1.0)
        obs, infos = env.reset(seed=0)
        while env.agents:
            obs, rewards, terminations, truncations, infos = env.step(
                {a: env.action_space(a).sample() for a in env.agents})
        return infos["uav_0"]["episode_stats"], obs

    (a, obs_a), (b, obs_b) = loop(), loop()
    assert a == b
    for k in obs_a:
        np.testing.assert_array_equal(obs_a[k], obs_b[k])


def test_explicit_starts_or_goals_that_touch_are_warned_of():
    import warnings

    with pytest.warns(UserWarning, match=r"EnvConfig.goal\[0\] = \[1.0, 0.0, 1.0\] and goal\[1\] "
                                         r"= \[1.2, 0.0, 1.0\] touch \(closer than 2 r_uav = 0.3 "
                                         r"m sideways .*\): both cannot be reached"):
        dwenv.EnvConfig(start=[[0, 0, 1], [0, 1, 1]], goal=[[1, 0, 1], [1.2, 0, 1]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 0.3 m sideways, or stacked 0.3 m: no contact
        dwenv.EnvConfig(start=[[0, 0, 1], [0.3, 0, 1]], goal=[[0, 0, 2], [0, 0, 2.3]])
    cfg = dwenv.EnvConfig(start=[[0, 0, 1], [0, 1, 1]], goal=[[1, 0, 1], [1, 1, 1]])
    assert cfg.start == ((0.0, 0.0, 1.0), (0.0, 1.0, 1.0))  # plain floats, a readable repr
    assert type(cfg.start[0][0]) is float


def test_reset_options_set_this_episodes_starts_and_goals():
    """options={"start", "goal"}: that scene for one episode, the other part drawn as
    without it (the generator advanced the same), checked as an explicit config's are;
    an explicit config of the same scene flies the same floats; other keys are named."""
    import warnings

    kw = dict(scenario="swap", scenario_params={"n": 4}, max_time=2.0)
    start = np.array([[0, 0, 1], [1, 0, 1], [2, 0, 1], [3, 0, 1.0]])
    goal = start + [0.0, 2.0, 0.5]
    env = dwenv.parallel_env(**kw)
    env.reset(seed=1)
    drawn = env.unwrapped._state
    env.reset(seed=1, options={"start": start})
    s = env.unwrapped._state
    assert np.array_equal(s.start[0], start) and np.array_equal(s.goal, drawn.goal)
    assert not s.hovering.any()
    # the generator moves on as without options: the next episode is the same draw
    env.reset(seed=1)
    env.reset()
    second = env.unwrapped._state.start.copy()
    env.reset(seed=1, options={"start": start, "goal": goal})
    env.reset()
    assert np.array_equal(env.unwrapped._state.start, second)
    # the same floats as an explicit config of that scene
    acts = {a: np.array([0.3, -0.2, 0.1]) for a in env.possible_agents}
    explicit = dwenv.parallel_env(start=start, goal=goal, max_time=2.0)
    trajs = []
    for e, options in ((env, {"start": start, "goal": goal}), (explicit, None)):
        e.reset(seed=5, options=options)
        trajs.append([e.step(acts)[0]["uav_2"] for _ in range(30)])
    np.testing.assert_array_equal(np.array(trajs[0]), np.array(trajs[1]))
    env.reset(options={"start": start, "goal": start})
    assert env.unwrapped._state.hovering.all()  # goal == start: hovering
    bad = [({"start": start[:3]}, r"options\['start'\] has shape \(3, 3\): expected \(4, 3\)"),
           ({"goal": "x"}, r"options\['goal'\] = 'x': expected a \(4, 3\) array"),
           ({"start": start - [0, 0, 2]}, r"start\[0\] = \[0.0, 0.0, -1.0\]: z must be >= 0"),
           ({"goal": np.full((4, 3), np.nan)}, r"must be finite"),
           ([1], r"reset options = \[1\]: must be a dict")]
    for options, match in bad:
        with pytest.raises(ValueError, match=match):
            env.reset(options=options)
    with pytest.warns(UserWarning, match=r"options\['start'\]\[0\] = .* and start\[1\] .* touch"):
        env.reset(options={"start": start * [0.05, 1, 1]})
    with pytest.warns(UserWarning, match=r"reset options \['seed_me'\] are not read"):
        env.reset(options={"seed_me": 1})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env.reset(options={})
        env.reset(options=None)


def test_touching_starts_of_a_large_fleet_are_found_by_the_envs_own_contact_test():
    """From GRID_FROM UAVs the check is the env's grid contact test (no N x N arrays):
    the first pair, and how many there are."""
    g = np.stack(np.meshgrid(np.arange(10), np.arange(10), np.arange(2), indexing="ij"),
                 axis=-1).reshape(-1, 3) * 0.5 + [0.0, 0.0, 1.0]
    start = g.copy()
    for k in (150, 10, 60):  # 0.1 m beside the next UAV in y: three touching pairs
        start[k] = start[k + 2] - [0.0, 0.1, 0.0]
    with pytest.warns(UserWarning, match=r"EnvConfig.start\[10\] = .* and start\[12\] = "
                                         r".* touch .*\(3 such pairs\)"):
        dwenv.EnvConfig(start=start, goal=g + [0.0, 0.0, 5.0])
