"""Push compensation: a UAV pushed down harder than the threshold climbs against it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dwenv import EnvConfig
from dwenv.compensation import PushCompensation, compensate
from dwenv.core import engine
from dwenv.evaluation import no_reward


def _pushed_pair(**config):
    """Two UAVs, one 0.3 m above the other, after one step of hovering: the lower one
    feels the upper one's jet (about 3 m/s^2 under the measured jet)."""
    start = [[0.0, 0.0, 1.0], [0.0, 0.0, 1.3]]
    cfg = EnvConfig(start=start, goal=start, **config)
    state = engine.reset(cfg, [np.random.default_rng(0)])
    state = engine.step(cfg, state, np.zeros((1, 2, 3)), reward_fn=no_reward)[0]
    return cfg, state


def test_spec_validation_names_the_bad_value():
    for bad in (-0.1, float("nan"), float("inf"), "1", True):
        with pytest.raises(ValueError, match=r"PushCompensation.threshold = .*: must be a "
                           "finite number >= 0"):
            PushCompensation(threshold=bad)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match=r"PushCompensation.gain = .*: must be a finite "
                           "number > 0"):
            PushCompensation(gain=bad)
    with pytest.raises(ValueError, match="PushCompensation.sink_gain = -1"):
        PushCompensation(sink_gain=-1)
    with pytest.raises(ValueError, match="PushCompensation.below = 0"):
        PushCompensation(below=0)


def test_a_pushed_uav_climbs_against_its_push_and_the_others_keep_their_action():
    cfg, state = _pushed_pair()
    push = -state.dw_lin[0, :, 2]
    assert push[0] > 2.0 and push[1] == 0.0  # the lower UAV is pushed, the upper is not
    action = np.array([[[0.9, 0.0, -0.7], [0.3, -0.2, 0.1]]])
    out = compensate(cfg, state, action, PushCompensation())
    np.testing.assert_array_equal(out[0, 1], action[0, 1])  # not pushed: bit for bit
    acc = out[0, 0] * cfg.a_max
    assert acc[2] == pytest.approx(push[0], rel=1e-12)  # the push, against a descent wish
    assert np.linalg.norm(acc) <= cfg.a_max * (1 + 1e-12)
    # the horizontal wish keeps its direction, shortened to what the vertical leaves
    assert acc[1] == 0.0 and acc[0] == pytest.approx(
        np.sqrt(cfg.a_max**2 - push[0] ** 2), rel=1e-12)
    # a wish to climb harder than the push is kept as it is
    climb = np.array([[[0.0, 0.0, 0.9], [0.0, 0.0, 0.0]]])
    np.testing.assert_array_equal(compensate(cfg, state, climb, PushCompensation()), climb)
    # a threshold above the push, or a height limit below the UAV: nothing changes
    for spec in (PushCompensation(threshold=float(push[0]) + 0.01), PushCompensation(below=0.9)):
        np.testing.assert_array_equal(compensate(cfg, state, action, spec), action)
    # below the limit it acts; a sink gain adds to the push, capped at a_max
    assert compensate(cfg, state, action, PushCompensation(below=1.1))[0, 0, 2] == out[0, 0, 2]
    sinking = replace(state, uav=replace(state.uav, vel=np.array([[[0, 0, -1.0], [0, 0, 0]]])))
    fast = compensate(cfg, sinking, action, PushCompensation(sink_gain=1.5))
    assert fast[0, 0, 2] * cfg.a_max == pytest.approx(min(push[0] + 1.5, cfg.a_max), rel=1e-12)
    strong = compensate(cfg, sinking, action, PushCompensation(sink_gain=10.0))
    np.testing.assert_array_equal(strong[0, 0], [0.0, 0.0, 1.0])


def test_compensation_needs_acceleration_actions():
    cfg, state = _pushed_pair()
    with pytest.raises(ValueError, match="action_type = 'velocity': push compensation"):
        compensate(cfg.replace(action_type="velocity"), state, np.zeros((1, 2, 3)),
                   PushCompensation())


def test_committed_model_is_the_strong_jet_model_where_no_push_exceeds_its_threshold(beside):
    """distilled_sets_shield_comp is distilled_sets_shield_strong with push compensation:
    the same actions while no UAV feels more than 1 m/s^2, and on the validation episode
    where the latter's hovering UAV 2 is pushed into the ground (seed 100108, 2.75 s) it
    keeps every UAV off the ground."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy

    comp, strong = SB3Policy("distilled_sets_shield_comp"), SB3Policy("distilled_sets_shield_strong")
    assert comp.compensation == PushCompensation(threshold=1.0)
    assert (comp.shield, comp.handover) == (strong.shield, strong.handover)
    cfg = EnvConfig(scenario="paper")
    crashed = {}
    for name, policy in (("comp", comp), ("strong", strong)):
        state = beside(cfg, 100108, policy, SB3Policy("distilled_sets_shield_strong"),
                       lambda s: -s.dw_lin[0, :, 2] <= 1.0, until=3.0)
        crashed[name] = bool(state.stats.ground[0].any())
    assert crashed == {"comp": False, "strong": True}


def test_any_policy_takes_compensation_as_a_planner_parameter():
    from dwenv.compensation import Compensated
    from dwenv.policy import make_policy

    cfg, state = _pushed_pair()
    plain = make_policy("orca_jet", params={"tau": 0.8})
    wrapped = make_policy("orca_jet", params={"tau": 0.8, "compensation": 1.0})
    assert isinstance(wrapped, Compensated) and wrapped.spec == PushCompensation(1.0)
    assert wrapped.policy.params == plain.params  # the other parameters reach the planner
    for p in (plain, wrapped):
        p.reset(cfg, state)
    own = plain.act(cfg, state)
    np.testing.assert_array_equal(wrapped.act(cfg, state),
                                  compensate(cfg, state, own, PushCompensation(1.0)))
    assert make_policy("nav", params={"compensation": {"threshold": 0.5, "gain": 0.8}}).spec \
        == PushCompensation(0.5, 0.8)
    for bad in ("1", True, [1.0]):
        with pytest.raises(ValueError, match=r"compensation = .*: must be a threshold"):
            make_policy("orca", params={"compensation": bad})
    with pytest.raises(ValueError, match="PushCompensation.threshold = -1.0"):
        make_policy("orca", params={"compensation": -1.0})
    with pytest.raises(ValueError, match=r"policy 'nav' takes no planner parameters"):
        make_policy("nav", params={"tau": 0.8, "compensation": 1.0})

    class Bare:  # a policy without compact(keep): the wrapper has none either
        def reset(self, config, state):
            pass

        def act(self, config, state):
            return np.zeros(state.uav.pos.shape)

    assert not hasattr(Compensated(Bare(), PushCompensation()), "compact")
    assert hasattr(wrapped, "compact")
