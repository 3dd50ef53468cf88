"""Goal yielding: an arrived UAV over a travelling UAV's goal steps aside, nobody else."""

from __future__ import annotations

import numpy as np
import pytest

from dwenv import EnvConfig
from dwenv.compensation import PushCompensation
from dwenv.core import engine
from dwenv.yielding import GoalYield, yield_actions, yielding


def test_spec_validation_names_the_bad_value():
    for name in ("radius", "reach", "gain"):
        for bad in (0.0, -1.0, float("nan"), True):
            with pytest.raises(ValueError, match=rf"GoalYield.{name} = .*: must be a finite "
                               "number > 0"):
                GoalYield(**{name: bad})
    with pytest.raises(ValueError, match=r"GoalYield.margin = -0.1: must be a finite number >= 0"):
        GoalYield(margin=-0.1)


@pytest.mark.parametrize(("cls", "entry", "spec"), [
    (GoalYield, "goal_yield", GoalYield(0.4, 0.8, 1.5, 0.0)),
    (PushCompensation, "compensation", PushCompensation(0.5, 0.8, 2.0, 0.7)),
])
def test_model_entries_round_trip_and_refuse_unknown_keys(cls, entry, spec):
    """A model json's ``"goal_yield"`` and ``"compensation"`` entries
    (``dwenv.validation.check_entry``, as the shield's and the handover's)."""
    assert cls.from_dict(spec.to_dict()) == spec
    assert cls.from_dict({}) == cls()
    with pytest.raises(ValueError, match=rf"{entry} has unknown key\(s\) \['r'\]: allowed are"):
        cls.from_dict({"r": 0.5})
    with pytest.raises(ValueError, match=f"{entry} = 1: must be a dict with keys"):
        cls.from_dict(1)


def _scene(b_goal, b_start):
    """UAV 0 hovers at its goal (arrived from the start) 1.6 m up; UAV 1 travels from
    ``b_start`` to ``b_goal``; UAV 2 hovers far away."""
    start = [[0.0, 0.0, 1.6], b_start, [3.0, 3.0, 1.6]]
    goal = [[0.0, 0.0, 1.6], b_goal, [3.0, 3.0, 1.6]]
    cfg = EnvConfig(start=start, goal=goal, downwash=False)
    return cfg, engine.reset(cfg, [np.random.default_rng(0)])


def test_an_arrived_uav_over_a_travellers_goal_steps_straight_away_from_it():
    cfg, state = _scene([0.35, 0.0, 1.0], [1.0, 0.0, 1.0])
    assert state.arrived[0].tolist() == [True, False, True]
    who, covered = yielding(state, GoalYield())
    assert who[0].tolist() == [True, False, False]
    np.testing.assert_array_equal(covered[0, 0], [0.35, 0.0, 1.0])
    action = np.full((1, 3, 3), 0.1)
    out = yield_actions(cfg, state, action, GoalYield())
    np.testing.assert_array_equal(out[0, 1:], action[0, 1:])  # the others: bit for bit
    # at rest, 0.35 m from the goal, to go to 0.55 m: away along -x at its own height
    want = cfg.velocity_gain * GoalYield().gain * 0.2 / cfg.a_max
    np.testing.assert_allclose(out[0, 0], [-min(want, 1.0), 0.0, 0.0], atol=1e-12)
    # through a shield: the step aside may be filtered, the others stay as they were
    from dwenv.shield import ShieldSpec

    shielded = yield_actions(cfg, state, action, GoalYield(), ShieldSpec())
    np.testing.assert_array_equal(shielded[0, 1:], action[0, 1:])
    # no yielding when the traveller is beyond reach, the goal not below the arrived UAV,
    # or the goal beyond the radius
    for b_goal, b_start, spec in (([0.35, 0.0, 1.0], [1.5, 0.0, 1.0], GoalYield()),
                                  ([0.35, 0.0, 1.8], [1.0, 0.0, 1.8], GoalYield()),
                                  ([0.35, 0.0, 1.0], [1.0, 0.0, 1.0], GoalYield(radius=0.3))):
        cfg, state = _scene(b_goal, b_start)
        assert not yielding(state, spec)[0].any()
        np.testing.assert_array_equal(yield_actions(cfg, state, action, spec), action)


def test_committed_model_yields_where_the_comp_model_stays_stuck(beside):
    """distilled_sets_shield_comp_yield is distilled_sets_shield_comp with goal yielding:
    the same actions wherever no arrived UAV covers a travelling one's goal, and in the
    validation episode (seed 100156) where the latter's UAV 19 never reaches its goal (an
    arrived UAV hovers 0.35 m beside and 0.64 m above it) it does."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy

    mine, comp = SB3Policy("distilled_sets_shield_comp_yield"), SB3Policy("distilled_sets_shield_comp")
    assert mine.goal_yield == GoalYield()
    assert (mine.shield, mine.handover, mine.compensation) == (
        comp.shield, comp.handover, comp.compensation)
    cfg = EnvConfig(scenario="paper")
    reached = {}
    for name, policy in (("yield", mine), ("comp", comp)):
        state = beside(cfg, 100156, policy, SB3Policy("distilled_sets_shield_comp"),
                       lambda s: ~yielding(s, mine.goal_yield)[0][0])
        reached[name] = bool(state.arrived[0, 19])
    assert reached == {"yield": True, "comp": False}


def _tables(state, spec: GoalYield):
    """The numpy tables goal yielding was computed with until the thirty-fourth session:
    the reference the compiled pairs must equal."""
    pos, goal = state.uav.pos, state.goal
    gap = np.linalg.norm(pos[:, :, None, :2] - goal[:, None, :, :2], axis=-1)  # [b, A, T]
    covers = (state.arrived[:, :, None] & ~state.arrived[:, None, :]
              & (pos[:, :, None, 2] > goal[:, None, :, 2]) & (gap < spec.radius)
              & (state.dist[:, None, :] < spec.reach))
    n = pos.shape[1]
    covers[:, np.arange(n), np.arange(n)] = False
    nearest = np.where(covers, gap, np.inf).argmin(axis=-1)
    return covers.any(axis=-1), goal[np.arange(pos.shape[0])[:, None], nearest]


@pytest.mark.filterwarnings("ignore:EnvConfig.*touch:UserWarning")
def test_compiled_pairs_equal_the_numpy_tables():
    """Crowded random scenes (4 episodes of 80 UAVs, half arrived, goals 0.1-0.6 m from
    arrived UAVs, two goals at one distance from one UAV): the same UAVs step aside, from
    the same goals, as the tables say."""
    from dataclasses import replace

    rng = np.random.default_rng(3)
    start = rng.uniform(0.5, 2.5, size=(80, 3))
    goal = start.copy()
    goal[40:] = start[:40] + rng.uniform(-0.6, 0.6, size=(40, 3)) * [1, 1, 0.5]
    goal[41] = start[0] + [0.2, 0.0, -0.3]
    goal[42] = start[0] + [-0.2, 0.0, -0.4]  # as near to UAV 0 as goal 41
    cfg = EnvConfig(start=start.tolist(), goal=goal.tolist(), downwash=False)
    state = engine.reset(cfg, [np.random.default_rng(0)] * 4)
    arrived = rng.uniform(size=state.arrived.shape) < 0.5
    arrived[:, :40], arrived[:, 40:43] = True, False
    dist = rng.uniform(0.0, 1.5, size=state.dist.shape)
    dist[:, 41:43] = 0.5
    state = replace(state, arrived=arrived, dist=dist)
    for spec in (GoalYield(), GoalYield(radius=0.3, reach=0.6), GoalYield(radius=0.8)):
        who, covered = _tables(state, spec)
        got_who, got_covered = yielding(state, spec)
        assert 0 < who.sum() < who.size
        np.testing.assert_array_equal(got_who, who)
        np.testing.assert_array_equal(got_covered[who], covered[who])
    assert got_who[:, 0].all()
    np.testing.assert_array_equal(got_covered[:, 0], np.broadcast_to(goal[41], (4, 3)))
