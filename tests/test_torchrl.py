"""TorchRL's PettingZooWrapper route (docs/ENV.md), where torchrl installs beside the pinned torch.

Skipped cleanly where torchrl (or torch) is absent: ``pip install torchrl`` alongside
``torch==2.13.0`` (measured: torchrl 0.15.0 with tensordict 0.15.7 keeps torch as it is).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("torchrl", reason="torchrl is not installed (pip install torchrl)")

import dwenv  # noqa: E402


def _wrapped(**kw):
    from torchrl.envs.libs.pettingzoo import PettingZooWrapper

    pz = dwenv.parallel_env(scenario="random", scenario_params={"n": 3}, max_time=0.3, **kw)
    return pz, PettingZooWrapper(env=pz, return_state=True, use_mask=False, seed=7)


def test_torchrl_wrapper_specs_and_rollout():
    from torchrl.envs.utils import check_env_specs

    pz, env = _wrapped()
    assert env.group_map == {"uav": ["uav_0", "uav_1", "uav_2"]}  # one group, by name prefix
    check_env_specs(env)
    td = env.rollout(100, break_when_any_done=True)
    # the episode truncates at max_time = 0.3 s, 30 steps of 0.01 s
    assert td.batch_size[0] == 30
    assert td["next", "uav", "reward"].shape == (30, 3, 1)
    assert td["uav", "observation"].shape == (30, 3, pz.observation_space("uav_0").shape[0])
    assert td["state"].shape == (30, pz.state_space.shape[0])
    assert bool(td["next", "uav", "truncated"][-1].all())
    assert not bool(td["next", "uav", "done"][:-1].any())


def test_torchrl_wrapper_sees_what_the_env_sees():
    """The wrapper's episodes are the env's own for the same seed, bit for bit.

    TorchRL seeds by one ``reset(seed=7)`` when it is built; its later resets carry no
    seed, so they continue that generator as a plain env's would.
    """
    pz, env = _wrapped()
    td = env.reset()
    plain = dwenv.parallel_env(scenario="random", scenario_params={"n": 3}, max_time=0.3)
    plain.reset(seed=7)
    own, _ = plain.reset()
    got = td["uav", "observation"].numpy()
    np.testing.assert_array_equal(got, np.stack([own[f"uav_{i}"] for i in range(3)]))
