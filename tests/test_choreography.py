"""The centralised choreography for the literal profile (dwenv.baselines.choreography)."""

import numpy as np
import pytest

import dwenv
from dwenv.baselines.choreography import (
    CLIMB,
    CONVERGE,
    DESCEND,
    SPREAD,
    ChoreographyParams,
    ChoreographyPolicy,
    _colour,
)
from dwenv.core import engine
from dwenv.curriculum import paper_mix
from dwenv.evaluation import evaluate, no_reward
from dwenv.overrides import merge
from dwenv.physics.params import PAPER_LITERAL
from dwenv.policy import make_policy


def _literal(n=10, density=1.0, **extra):
    entry = merge(paper_mix([n], (density,))[0], extra)
    return dwenv.EnvConfig(**merge({"downwash_params": dict(PAPER_LITERAL)}, entry))


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "1", True])
def test_params_are_validated_by_name(bad):
    with pytest.raises(ValueError, match="ChoreographyParams.lane_gap"):
        ChoreographyParams(lane_gap=bad)


def test_make_policy_builds_it_and_refuses_planner_parameters():
    assert isinstance(make_policy("choreography"), ChoreographyPolicy)
    with pytest.raises(ValueError, match="takes no planner parameters"):
        make_policy("choreography", params={"tau": 1.0})


@pytest.mark.parametrize("change, match", [
    ({"arrival_rule": "simultaneous"}, "latched"),
    ({"action_type": "velocity"}, "acceleration"),
    ({"scenario_params": {"altitude": 0.5}},
     r"lane would lie at z = 0\.1\d+ m: the lowest start or goal must be at least "
     r"lane_gap \+ 0.2 m = 0.55 m high"),
    ({"scenario_params": {"jet_clearance": 0.0}}, "apart sideways"),
])
def test_refuses_what_it_cannot_fly(change, match):
    config = _literal(**change)
    # seed 3 draws two starts closer than 2 r_uav sideways once jet_clearance is 0
    state = engine.reset(config, [np.random.default_rng(k) for k in range(4)])
    with pytest.raises(ValueError, match=match):
        ChoreographyPolicy().reset(config, state)


@pytest.mark.parametrize("name", ["lane_spacing", "slot_spacing", "column_gap"])
def test_refuses_spacings_within_the_bodies(name):
    config = _literal()
    state = engine.reset(config, [np.random.default_rng(0)])
    with pytest.raises(ValueError, match=rf"ChoreographyParams.{name} = 0.3: must exceed 2 r_uav"):
        ChoreographyPolicy(ChoreographyParams(**{name: 0.3})).reset(config, state)


def test_refuses_goal_shifts_beyond_the_arrival_tolerance():
    config = _literal()
    state = engine.reset(config, [np.random.default_rng(0)])
    with pytest.raises(ValueError, match="goal_offset \\+ settle = 0.11: must stay below"):
        ChoreographyPolicy(ChoreographyParams(goal_offset=0.08)).reset(config, state)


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


def test_colouring_separates_close_intervals_with_the_fewest_slots():
    lo, hi = np.array([0.0, 0.2, 0.7, 1.55, 3.0]), np.array([1.0, 0.4, 1.2, 2.0, 3.1])
    slot, count = _colour(lo, hi, 0.5)
    for i in range(5):
        for j in range(i):
            if slot[i] == slot[j]:  # apart by at least the gap
                assert max(lo[i], lo[j]) - min(hi[i], hi[j]) >= 0.5
    # [0, 1], [0.2, 0.4] and [0.7, 1.2] are pairwise closer than 0.5: three slots, no
    # more
    assert count == 3


@pytest.mark.parametrize("n, density", [(10, 1.0), (30, 1.0), (30, 0.5)])
def test_the_lane_moves_keep_every_pair_of_travellers_apart(n, density):
    """The construction's promise, on its own reference: through all five lane moves, at
    every instant, no two travellers come closer than 2 r_uav sideways, and each move
    ends where the next begins; the last ends within the arrival tolerance of the goal."""
    config = _literal(n, density)
    state = engine.reset(config, [np.random.default_rng(100000 + k) for k in range(8)])
    policy = ChoreographyPolicy()
    policy.reset(config, state)
    travel = ~state.hovering
    contact = 2.0 * config.vehicle_profile.r_uav
    closest = np.inf
    for k in range(SPREAD, CONVERGE + 1):
        policy.phase[:] = k
        for frac in np.linspace(0.0, 1.0, 201):
            ref, _, _ = policy.reference(frac * policy.duration[:, k])
            for e in range(ref.shape[0]):
                pts = ref[e, travel[e]]
                d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
                np.fill_diagonal(d, np.inf)
                closest = min(closest, d.min())
        np.testing.assert_allclose(ref, np.where(travel[..., None], policy.way[:, k],
                                                 ref), atol=1e-12)
    assert closest > contact
    goal = policy._to_frame(state.goal[..., :2])
    off = np.linalg.norm(policy.way[:, 5] - goal, axis=-1)[travel]
    assert off.max() <= policy.params.goal_offset + 1e-12
    assert off.max() > 0.0  # close goals were spread


def test_vertical_moves_keep_every_column_where_it_was():
    """Hovering UAVs climb and travellers descend straight down: their (x, y) stays at
    the start bit for bit (no jet reaches them, nothing tilts them)."""
    config = _literal()
    state = engine.reset(config, [np.random.default_rng(100000)])
    policy = ChoreographyPolicy()
    policy.reset(config, state)
    start = state.uav.pos.copy()
    steps = 0
    while policy.phase[0] == DESCEND:
        state, _, _ = engine.step(config, state, policy.act(config, state), reward_fn=no_reward)
        np.testing.assert_array_equal(state.uav.pos[..., :2], start[..., :2])
        steps += 1
    assert steps > 50
    hover = state.hovering
    z_lane = policy.z_lane[:, None]
    assert np.all(state.uav.pos[..., 2][hover] - z_lane > policy.params.clear_height)
    np.testing.assert_allclose(state.uav.pos[..., 2][~hover], np.broadcast_to(
        z_lane, hover.shape)[~hover], atol=0.03)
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
        13.03, 12.86, 13.78, 14.27, 14.21, 13.26]


def test_travellers_arrive_on_the_final_climb_in_time_at_n_30():
    """At N = 30, the paper's density, every traveller is latched on the last climb,
    all at one height, within the scenario's 20 s."""
    config = _literal(30)
    state = engine.reset(config, [np.random.default_rng(100000)])
    policy = ChoreographyPolicy()
    policy.reset(config, state)
    travel = ~state.hovering
    while not state.done[0]:
        before = state.arrived.copy()
        state, _, _ = engine.step(config, state, policy.act(config, state), reward_fn=no_reward)
        new = state.arrived & ~before
        assert np.all(policy.phase[np.flatnonzero(new.any(-1))] == CLIMB)
        if policy.phase[0] == CLIMB:
            z = state.uav.pos[0, travel[0], 2]
            assert z.max() - z.min() < 0.02  # one height
    assert state.success[0] and state.t[0] < config.max_time
    assert not state.collided.any()
