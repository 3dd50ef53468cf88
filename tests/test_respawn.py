"""Respawning collided UAVs in training: the engine's ``respawn`` and the VecEnv's
per-UAV lives (docs/RL.md, "Respawning collided UAVs")."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dwenv.config import EnvConfig
from dwenv.core import engine
from dwenv.physics import UAVState

# A and B fly 1 m in x; C holds its start. No two starts touch.
START = [[0.0, 0.0, 1.0], [2.0, 0.0, 1.0], [4.0, 4.0, 1.0]]
GOAL = [[1.0, 0.0, 1.0], [3.0, 0.0, 1.0], [4.0, 4.0, 1.0]]


def config(**kw) -> EnvConfig:
    return EnvConfig.from_kwargs(start=START, goal=GOAL, terminate_on_collision=False, **kw)


def moved(state, **where):
    """``state`` with UAVs placed at new positions, e.g. ``moved(s, 0=(x, y, z))``."""
    pos = state.uav.pos.copy()
    for i, p in where.items():
        pos[0, int(i[1:])] = p
    return dataclasses.replace(state, uav=dataclasses.replace(state.uav, pos=pos))


def planted_collision(cfg):
    """A and B in contact mid-flight, away from every start, after one control step."""
    state = engine.reset(cfg, [np.random.default_rng(0)])
    state = moved(state, u0=(1.0, 1.0, 1.0), u1=(1.2, 1.0, 1.0))
    state, _, ev = engine.control_step(cfg, state, np.zeros((1, 3, 3)))
    assert ev.collided_now[0].tolist() == [True, True, False]
    return state


def test_collided_uavs_return_to_their_starts_and_start_over():
    cfg = config()
    state = planted_collision(cfg)
    state = dataclasses.replace(state, uav=dataclasses.replace(
        state.uav, vel=np.full((1, 3, 3), 0.3), att=np.full((1, 3, 2), 0.1)))
    new, back = engine.respawn(cfg, state, state.collided)
    assert back[0].tolist() == [True, True, False]
    np.testing.assert_array_equal(new.uav.pos[0, :2], np.asarray(START)[:2])
    assert (new.uav.vel[0, :2] == 0).all() and (new.uav.att[0, :2] == 0).all()
    assert not new.collided.any() and not new.arrived[0, :2].any()
    np.testing.assert_allclose(new.dist[0, :2], [1.0, 1.0])
    # the third UAV, the clock and the episode's counts go on untouched
    np.testing.assert_array_equal(new.uav.pos[0, 2], state.uav.pos[0, 2])
    np.testing.assert_array_equal(new.uav.vel[0, 2], state.uav.vel[0, 2])
    assert new.t[0] == state.t[0] and new.steps[0] == state.steps[0]
    assert new.stats.collisions[0] == state.stats.collisions[0] == 1
    # with the collision gone, the episode can still succeed
    fly = dataclasses.replace(new, uav=UAVState.at_rest(np.asarray(GOAL)[None]))
    _, _, ev = engine.control_step(cfg, fly, np.zeros((1, 3, 3)))
    assert ev.success_now[0] and ev.terminated[0]


def test_a_start_in_contact_with_another_uav_makes_the_uav_wait():
    cfg = config()
    state = planted_collision(cfg)
    state = moved(state, u2=(0.1, 0.0, 1.0))  # C now sits on A's start
    new, back = engine.respawn(cfg, state, state.collided)
    assert back[0].tolist() == [False, True, False]
    assert new.collided[0].tolist() == [True, False, False]
    np.testing.assert_array_equal(new.uav.pos[0, 0], state.uav.pos[0, 0])
    # once C has moved away, A returns
    new = moved(new, u2=(4.0, 4.0, 1.0))
    new, back = engine.respawn(cfg, new, new.collided)
    assert back[0].tolist() == [True, False, False] and not new.collided.any()


def test_ended_episodes_and_unflagged_uavs_are_left_alone():
    cfg = config()
    state = planted_collision(cfg)
    done = dataclasses.replace(state, done=np.array([True]))
    new, back = engine.respawn(cfg, done, done.collided)
    assert not back.any() and new is done
    new, back = engine.respawn(cfg, state, np.zeros((1, 3), dtype=bool))
    assert not back.any() and new is state


def test_a_ground_crash_is_forgotten_by_the_new_life():
    cfg = config()
    state = engine.reset(cfg, [np.random.default_rng(0)])
    state = moved(state, u0=(0.5, 0.0, 0.001))
    state = dataclasses.replace(state, uav=dataclasses.replace(
        state.uav, vel=np.array([[[0.0, 0.0, -1.0], [0, 0, 0], [0, 0, 0]]])))
    state, _, ev = engine.control_step(cfg, state, np.zeros((1, 3, 3)))
    assert ev.ground_now[0, 0] and state.stats.ground[0, 0]
    new, back = engine.respawn(cfg, state, state.collided)
    assert back[0].tolist() == [True, False, False] and not new.stats.ground[0, 0]
    # so a second crash in the new life counts as a collision again
    new = moved(new, u0=(0.5, 0.0, 0.001))
    new = dataclasses.replace(new, uav=dataclasses.replace(
        new.uav, vel=np.array([[[0.0, 0.0, -1.0], [0, 0, 0], [0, 0, 0]]])))
    _, _, ev = engine.control_step(cfg, new, np.zeros((1, 3, 3)))
    assert ev.ground_now[0, 0] and ev.collided_now[0, 0]


# -- the VecEnv ----------------------------------------------------------------------------

def _venv(respawn: bool, **kw):
    pytest.importorskip("stable_baselines3")
    from dwenv.sb3 import DownwashVecEnv

    cfg = EnvConfig.from_kwargs(start=START, goal=GOAL,
                                terminate_on_collision=not respawn, **kw)
    venv = DownwashVecEnv(cfg, n_envs=2, respawn=respawn)
    venv.seed(0)
    venv.reset()
    return venv


def _plant(venv):
    """Copy 0's A and B in contact, as in :func:`planted_collision`."""
    s = venv.core_state
    pos = s.uav.pos.copy()
    pos[0, 0], pos[0, 1] = (1.0, 1.0, 1.0), (1.2, 1.0, 1.0)
    venv._state = dataclasses.replace(s, uav=dataclasses.replace(s.uav, pos=pos))


def test_vecenv_respawn_ends_only_the_collided_slots():
    venv = _venv(respawn=True, action_repeat=2)
    venv.step(np.zeros((6, 3)))
    _plant(venv)
    obs, rew, done, infos = venv.step(np.zeros((6, 3)))
    assert done.tolist() == [True, True, False, False, False, False]
    for k in (0, 1):
        info = infos[k]
        assert info["respawned"] and info["TimeLimit.truncated"] is False
        assert info["episode"]["l"] == 2 and info["episode"]["r"] == pytest.approx(rew[k])
        # the terminal observation is where the UAV collided, the next one its start
        assert not np.array_equal(info["terminal_observation"], obs[k])
    assert infos[2] == {} and not venv.core_state.done.any()
    np.testing.assert_array_equal(venv.core_state.uav.pos[0, :2], np.asarray(START)[:2])
    np.testing.assert_array_equal(obs.reshape(2, 3, -1)[0], venv._observe()[0])
    # a new life counts its own length: B's second life ends one env step later
    _plant(venv)
    _, _, done, infos = venv.step(np.zeros((6, 3)))
    assert done[:2].all() and infos[1]["episode"]["l"] == 1


def test_vecenv_without_respawn_ends_the_whole_copy():
    venv = _venv(respawn=False)
    venv.step(np.zeros((6, 3)))
    _plant(venv)
    _, _, done, infos = venv.step(np.zeros((6, 3)))
    assert done.tolist() == [True, True, True, False, False, False]
    assert all("episode_stats" in infos[k] for k in range(3))


def test_vecenv_respawn_needs_episodes_that_go_on_after_a_collision():
    pytest.importorskip("stable_baselines3")
    from dwenv.sb3 import DownwashVecEnv

    with pytest.raises(ValueError, match="terminate_on_collision=False"):
        DownwashVecEnv(EnvConfig.from_kwargs(start=START, goal=GOAL), n_envs=1, respawn=True)
    with pytest.raises(ValueError, match="respawn = 1"):
        DownwashVecEnv(config(), n_envs=1, respawn=1)


def test_train_args_respawn_turns_training_collisions_off():
    pytest.importorskip("stable_baselines3")
    from dwenv.training import TrainArgs

    args = TrainArgs(respawn_collided=True)
    assert args.env_config(training=True).terminate_on_collision is False
    assert args.env_config().terminate_on_collision is True  # held-out evaluations
    assert TrainArgs().env_config(training=True).terminate_on_collision is True
