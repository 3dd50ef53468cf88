"""Shared test helpers."""

import pytest


class WholeBatch:
    """A policy seen without ``compact()``: the evaluator flies its whole batch to the end
    of the longest episode (the reference that compaction must reproduce bit for bit)."""

    def __init__(self, policy):
        self.policy = policy

    def reset(self, config, state):
        self.policy.reset(config, state)

    def act(self, config, state):
        return self.policy.act(config, state)


@pytest.fixture
def whole_batch():
    return WholeBatch


def fly_beside(config, seed, policy, base, same, until=None):
    """Fly one episode of ``config`` (rng ``seed``) with ``policy``, its ``base`` (a
    fresh policy of what ``policy`` adds a layer to) asked for its actions on the same
    states, asserting they are equal on the UAVs where ``same(state)`` (``(N,)`` bool,
    the layer idle) holds; until the episode ends or ``until`` s. Returns the last state."""
    import numpy as np

    from dwenv.core import engine
    from dwenv.evaluation import no_reward

    state = engine.reset(config, [np.random.default_rng(seed)])
    policy.reset(config, state)
    base.reset(config, state)
    while not state.done[0] and (until is None or state.t[0] < until):
        keep = same(state)
        a = policy.act(config, state)
        np.testing.assert_array_equal(a[0, keep], base.act(config, state)[0, keep])
        state = engine.step(config, state, a, reward_fn=no_reward)[0]
    return state


@pytest.fixture
def beside():
    return fly_beside
