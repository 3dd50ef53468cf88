"""The centralised choreography for the literal profile (dwenv.baselines.choreography)."""

import numpy as np
import pytest

import dwenv
from dwenv.baselines.choreography import (
    CLIMB,
    DESCEND,
    HOVER,
    WAIT,
    ChoreographyParams,
    ChoreographyPolicy,
)
from dwenv.core import engine
from dwenv.curriculum import paper_mix
from dwenv.evaluation import evaluate, no_reward
from dwenv.overrides import merge
from dwenv.physics.params import PAPER_LITERAL
from dwenv.policy import make_policy


def _literal(n=10, **extra):
    entry = merge(paper_mix([n], (1.0,))[0], extra)
    return dwenv.EnvConfig(**merge({"downwash_params": dict(PAPER_LITERAL)}, entry))


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "1", True])
def test_params_are_validated_by_name(bad):
    with pytest.raises(ValueError, match="ChoreographyParams.lane_gap"):
        ChoreographyParams(lane_gap=bad)


def test_make_policy_builds_it_and_refuses_planner_parameters():
    assert isinstance(make_policy("choreography"), ChoreographyPolicy)
    with pytest.raises(ValueError, match="takes no planner parameters"):
        make_policy("choreography", params={"tau": 1.0})


@pytest.mark.parametrize("change, match", [({"arrival_rule": "simultaneous"}, "latched"),
                                           ({"action_type": "velocity"}, "acceleration")])
def test_refuses_what_it_cannot_fly(change, match):
    config = _literal(**change)
    state = engine.reset(config, [np.random.default_rng(0)])
    with pytest.raises(ValueError, match=match):
        ChoreographyPolicy().reset(config, state)


@pytest.mark.parametrize("name", ["lane_radius", "repulsion_radius"])
def test_refuses_radii_within_the_bodies(name):
    config = _literal()
    state = engine.reset(config, [np.random.default_rng(0)])
    with pytest.raises(ValueError, match=rf"ChoreographyParams.{name} = 0.3: must exceed 2 r_uav"):
        ChoreographyPolicy(ChoreographyParams(**{name: 0.3})).reset(config, state)


def test_the_frame_points_along_the_crossing():
    config = _literal(scenario_params={"side": "random"})
    state = engine.reset(config, [np.random.default_rng(k) for k in range(8)])
    policy = ChoreographyPolicy()
    policy.reset(config, state)
    travel = ~state.hovering
    shift = np.where(travel[..., None], state.goal - state.start, 0.0)[..., :2].sum(1)
    along = policy._vec_to_frame(shift[:, None, :])[:, 0]
    # x: the world axis nearest to the crossing (a quarter turn, to rounding)
    assert np.all(along[:, 0] > np.abs(along[:, 1]))
    np.testing.assert_allclose(np.abs(policy.rot), np.round(np.abs(policy.rot)), atol=1e-12)
    assert len({tuple(np.round(r[:, 0]).astype(int)) for r in policy.rot}) > 1  # sides drawn
    # the frame's inverse is the world: positions map back exactly (to rounding)
    back = np.einsum("bij,bnj->bni", policy.rot, policy._to_frame(state.start[..., :2]))
    np.testing.assert_allclose(back + policy.origin[:, None, :], state.start[..., :2],
                               atol=1e-12)


def test_vertical_moves_keep_every_column_where_it_was():
    """Hovering UAVs climb and travellers descend straight down: their (x, y) stays at
    the start bit for bit (no jet reaches them, nothing tilts them)."""
    config = _literal()
    state = engine.reset(config, [np.random.default_rng(100000)])
    policy = ChoreographyPolicy()
    policy.reset(config, state)
    start = state.uav.pos.copy()
    seen_descent = False
    for _ in range(150):
        state, _, _ = engine.step(config, state, policy.act(config, state), reward_fn=no_reward)
        vertical = np.isin(policy.mode, (WAIT, DESCEND, HOVER))
        np.testing.assert_array_equal(state.uav.pos[..., :2][vertical], start[..., :2][vertical])
        seen_descent |= bool((policy.mode == DESCEND).any())
    assert seen_descent
    hover = policy.mode == HOVER
    assert np.all(state.uav.pos[..., 2][hover] > start[..., 2][hover] + 1.0)
    assert not state.collided.any()
    assert np.all(state.dw_lin == 0.0)  # nobody has been under a jet


def test_golden_episodes_and_batch_independence():
    """Six literal-profile episodes at N = 10 (validation seeds): the same records flown
    one by one and three at a time (its memory follows the evaluator's compaction)."""
    config = _literal()
    runs = [evaluate(make_policy("choreography"), config, episodes=6, seed=100000,
                     batch_size=bs, progress=False).records for bs in (1, 3)]
    assert runs[0] == runs[1]
    assert [r["success"] for r in runs[0]] == [True] * 6
    assert [round(r["transition_time"], 2) for r in runs[0]] == [
        16.21, 14.81, 10.83, 19.03, 13.65, 15.65]


def test_climbers_leave_through_their_goal():
    config = _literal()
    state = engine.reset(config, [np.random.default_rng(100000)])
    policy = ChoreographyPolicy()
    policy.reset(config, state)
    while not state.done[0]:
        state, _, _ = engine.step(config, state, policy.act(config, state), reward_fn=no_reward)
        climbing = policy.mode == CLIMB
        # a climber holds its goal's (x, y) and is latched once above the goal's height
        above = climbing & (state.uav.pos[..., 2] > state.goal[..., 2] + 0.2)
        assert np.all(state.arrived[above])
    assert state.success[0]
