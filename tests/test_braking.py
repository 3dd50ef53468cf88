"""Pair braking: a UAV closing on a neighbour faster than it can still stop brakes away."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dwenv import EnvConfig
from dwenv.braking import PairBraking, brake_actions, braking
from dwenv.core import engine
from dwenv.evaluation import no_reward


def _closing(speed: float, gap: float = 1.0):
    """UAVs 0 and 1 ``gap`` m apart on the x axis flying at each other at ``speed`` m/s
    each, UAV 2 far away and still."""
    start = [[0.0, 0.0, 1.5], [gap, 0.0, 1.5], [5.0, 5.0, 1.5]]
    cfg = EnvConfig(start=start, goal=start, downwash=False)
    state = engine.reset(cfg, [np.random.default_rng(0)])
    vel = np.array([[[speed, 0.0, 0.0], [-speed, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    return cfg, replace(state, uav=replace(state.uav, vel=vel))


def test_spec_validation_names_the_bad_value_and_the_entry_round_trips():
    for bad in (-0.1, float("nan"), float("inf"), "2", True):
        with pytest.raises(ValueError, match=r"PairBraking.threshold = .*: must be a finite "
                           "number >= 0"):
            PairBraking(threshold=bad)
    for name in ("clearance", "reach"):
        with pytest.raises(ValueError, match=rf"PairBraking.{name} = 0.0: must be a finite "
                           "number > 0"):
            PairBraking(**{name: 0.0})
    spec = PairBraking(1.5, 0.35, 2.0)
    assert PairBraking.from_dict(spec.to_dict()) == spec
    assert PairBraking.from_dict({}) == PairBraking()
    with pytest.raises(ValueError, match=r"braking has unknown key\(s\) \['gain'\]"):
        PairBraking.from_dict({"gain": 1.0})


def test_a_pair_too_fast_to_stop_brakes_away_and_the_others_keep_their_action():
    action = np.array([[[0.4, 0.1, 0.0], [-0.4, 0.0, 0.1], [0.2, -0.3, 0.5]]])
    # closing at 2.0 m/s from 1 m: each needs 2^2 / (4 * 0.68) = 1.47 m/s^2 < 2: untouched
    cfg, slow = _closing(1.0)
    np.testing.assert_array_equal(brake_actions(cfg, slow, action, PairBraking()), action)
    # at 2.4 m/s each needs 2.4^2 / (4 * 0.68) = 2.12 m/s^2: each adds it away from the other
    cfg, fast = _closing(1.2)
    need, away = braking(fast, PairBraking())
    assert need[0, 0, 1] == pytest.approx(2.4**2 / (4 * 0.68), rel=1e-12) == need[0, 1, 0]
    np.testing.assert_allclose(away[0, 0, 1], [-1.0, 0.0, 0.0], atol=1e-15)
    assert need[0, 2].max() == 0.0 and need[0, :, 2].max() == 0.0
    out = brake_actions(cfg, fast, action, PairBraking())
    want = action[0, :2] * cfg.a_max + np.array([[-1.0, 0, 0], [1.0, 0, 0]]) * need[0, 0, 1]
    np.testing.assert_allclose(out[0, :2] * cfg.a_max, want, rtol=1e-12)
    np.testing.assert_array_equal(out[0, 2], action[0, 2])  # far away: bit for bit
    # the same pair moving apart, or beyond reach, or under a higher threshold: untouched
    apart = replace(fast, uav=replace(fast.uav, vel=-fast.uav.vel))
    for state, spec in ((apart, PairBraking()), (fast, PairBraking(reach=0.9)),
                        (fast, PairBraking(threshold=2.2))):
        np.testing.assert_array_equal(brake_actions(cfg, state, action, spec), action)


def test_braking_is_capped_at_a_max_and_limited_as_the_env_limits_it():
    cfg, touching = _closing(0.5, gap=0.31)  # within the clearance: the gap floored, 1 mm
    need, _ = braking(touching, PairBraking())
    assert need[0, 0, 1] == pytest.approx(1.0**2 / (4 * 1e-3), rel=1e-12)
    out = brake_actions(cfg, touching, np.array([[[1.0, 1.0, 1.0], [0.0, 0.0, 0.0],
                                                  [0.0, 0.0, 0.0]]]), PairBraking())
    assert np.linalg.norm(out[0, 0]) == pytest.approx(1.0, rel=1e-12)
    np.testing.assert_allclose(out[0, 1] * cfg.a_max, [cfg.a_max, 0.0, 0.0], rtol=1e-12)
    with pytest.raises(ValueError, match="action_type = 'velocity'"):
        brake_actions(cfg.replace(action_type="velocity"), touching, np.zeros((1, 3, 3)),
                      PairBraking())


def test_committed_braking_model_is_its_base_wherever_no_pair_brakes(beside):
    """distilled_sets_shield_comp_yield_lead_brake is distilled_sets_shield_comp_yield_lead
    with pair braking: the same entries otherwise, the same actions on every UAV with no
    pair to brake for over a validation episode, and on validation episode seed 100363
    (where the base collides UAVs 4 and 18 at 2.12 s) no collision."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy

    mine, base = SB3Policy("distilled_sets_shield_comp_yield_lead_brake"), SB3Policy(
        "distilled_sets_shield_comp_yield_lead")
    assert mine.braking == PairBraking(2.0, 0.32, 1.5) and base.braking is None
    with pytest.raises(ValueError, match="SB3Policy braking = 2.0: must be a "
                       "dwenv.braking.PairBraking or None"):
        SB3Policy("distilled_sets_shield_comp_yield_lead", braking=2.0)
    assert (mine.shield, mine.handover, mine.compensation, mine.goal_yield) == (
        base.shield, base.handover, base.compensation, base.goal_yield)
    cfg = EnvConfig()

    def idle(state):
        return ~(braking(state, mine.braking)[0] > mine.braking.threshold).any(axis=-1)[0]

    end = beside(cfg, 100363, mine, SB3Policy("distilled_sets_shield_comp_yield_lead"), idle,
                 until=3.0)
    assert not end.done[0] and not end.collided[0].any()
    state = engine.reset(cfg, [np.random.default_rng(100363)])
    base.reset(cfg, state)
    while not state.done[0]:
        state = engine.step(cfg, state, base.act(cfg, state), reward_fn=no_reward)[0]
    assert state.steps[0] == 212 and state.collided[0].nonzero()[0].tolist() == [4, 18]


def _tables(state, spec: PairBraking):
    """The numpy tables pair braking was computed with until the thirty-fourth session
    (``(B, N, N)``): the reference the compiled pairs must equal bit for bit."""
    pos, vel = state.uav.pos, state.uav.vel
    rel = pos[:, None, :, :] - pos[:, :, None, :]  # [b, i, j] = p_j - p_i
    closing_vel = vel[:, None, :, :] - vel[:, :, None, :]
    dist = np.linalg.norm(rel, axis=-1)
    n = pos.shape[1]
    dist[:, np.arange(n), np.arange(n)] = np.inf
    toward = rel / np.maximum(dist, 1e-300)[..., None]
    closing = -(toward * closing_vel).sum(axis=-1)
    gap = np.maximum(dist - spec.clearance, 1e-3)
    need = np.where((closing > 0.0) & (dist < spec.reach), closing ** 2 / (4.0 * gap), 0.0)
    return need, -toward


@pytest.mark.filterwarnings("ignore:EnvConfig.*touch:UserWarning")
def test_compiled_pairs_equal_the_numpy_tables_bit_for_bit():
    """Crowded random scenes (3 episodes of 60 UAVs in a 3 m cube, 0.5-3 m/s, some pairs
    on one axis or at one height, so some distances are exact and some pushes have zero
    components): the tables and the actions of the compiled pairs are numpy's floats."""
    rng = np.random.default_rng(7)
    start = rng.uniform(0.5, 3.5, size=(60, 3))
    start[1] = start[0] + [0.4, 0.0, 0.0]  # on one axis: an exact distance, zero components
    start[3, 2] = start[2, 2]  # at one height
    cfg = EnvConfig(start=start.tolist(), goal=start.tolist(), downwash=False)
    state = engine.reset(cfg, [np.random.default_rng(0)] * 3)
    pos = state.uav.pos + rng.normal(scale=0.05, size=state.uav.pos.shape)
    pos[:, 1] = pos[:, 0] + [0.4, 0.0, 0.0]
    vel = rng.normal(size=pos.shape) * rng.uniform(0.5, 3.0, size=pos.shape[:2] + (1,))
    vel[:, 0] = [1.5, 0.0, 0.0]
    vel[:, 1] = [-1.5, 0.0, 0.0]
    state = replace(state, uav=replace(state.uav, pos=pos, vel=vel))
    action = rng.uniform(-1.0, 1.0, size=pos.shape)
    for spec in (PairBraking(), PairBraking(0.5, 0.3, 0.8), PairBraking(0.0, 0.32, 2.5)):
        need, away = _tables(state, spec)
        got_need, got_away = braking(state, spec)
        np.testing.assert_array_equal(got_need, need)
        np.testing.assert_array_equal(np.signbit(got_away), np.signbit(away))
        np.testing.assert_array_equal(got_away, away)
        hit = need > spec.threshold
        assert 0 < hit.any(axis=-1).sum() < hit.size  # some UAVs brake, not all
        push = (away * np.where(hit, np.minimum(need, cfg.a_max), 0.0)[..., None]).sum(axis=2)
        from dwenv.policy import acceleration_to_action

        want = np.where(hit.any(axis=-1)[..., None],
                        acceleration_to_action(cfg, action * cfg.a_max + push), action)
        got = brake_actions(cfg, state, action, spec)
        np.testing.assert_array_equal(got, want)
        np.testing.assert_array_equal(np.signbit(got), np.signbit(want))
