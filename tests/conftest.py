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
