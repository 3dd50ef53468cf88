"""Handover: a learned policy whose final approach a scripted planner flies."""

from __future__ import annotations

import numpy as np
import pytest

from dwenv import EnvConfig
from dwenv.core import engine
from dwenv.handover import HandoverSpec, blend
from dwenv.policy import make_policy
from dwenv.shapes import Shape

SMALL = dict(scenario="random", scenario_params=dict(n=4, size=(2.0, 2.0, 1.0)), max_time=1.0)


def test_spec_validation_names_the_bad_value():
    with pytest.raises(ValueError, match="HandoverSpec.base = 'magic'"):
        HandoverSpec("magic")
    for bad in (0.0, -0.1, float("nan"), float("inf"), True, "0.3"):
        with pytest.raises(ValueError, match=r"HandoverSpec.radius = .*: must be a distance > 0"):
            HandoverSpec("orca", bad)
    with pytest.raises(ValueError, match="HandoverSpec.rule = 'fast'"):
        HandoverSpec("orca", 0.3, "fast")
    with pytest.raises(ValueError, match="HandoverSpec.base_shape"):
        HandoverSpec("orca", 0.3, "paper", {"kind": "sphere"})


def test_dict_form_round_trips_and_refuses_unknown_keys():
    spec = HandoverSpec("orca_jet", 0.3, "paper", Shape("sphere", 0.5))
    assert HandoverSpec.from_dict(spec.to_dict()) == spec
    assert HandoverSpec.from_dict({"base": "orca"}) == HandoverSpec("orca")
    assert HandoverSpec.from_dict({"shape": None}).base_shape is None
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['fade'\]"):
        HandoverSpec.from_dict({"fade": 0.3})
    with pytest.raises(ValueError, match=r"handover.shape = \{'radius': 0.5\}"):
        HandoverSpec.from_dict({"shape": {"radius": 0.5}})
    with pytest.raises(ValueError, match="Shape.r_alpha"):
        HandoverSpec.from_dict({"shape": {"kind": "sphere", "r_alpha": -1.0}})
    with pytest.raises(ValueError, match="handover = 0.3: must be a dict"):
        HandoverSpec.from_dict(0.3)


def test_planner_parameters_reach_the_planner_and_round_trip():
    spec = HandoverSpec("orca_jet", 0.3, "vehicle", Shape("sphere", 0.6), {"arrived_share": 1.0})
    assert spec.params == (("arrived_share", 1.0),)
    assert HandoverSpec.from_dict(spec.to_dict()) == spec
    assert spec.to_dict()["params"] == {"arrived_share": 1.0}
    assert "params" not in HandoverSpec().to_dict()  # the older models' entries stay as they were
    base = spec.make_base()
    assert base.params.arrived_share == 1.0 and base.params.jet_column
    with pytest.raises(ValueError, match=r"unknown OrcaParams field\(s\) \['share'\]"):
        HandoverSpec("orca_jet", params={"share": 1.0})
    with pytest.raises(ValueError, match="arrived_share = 2"):
        HandoverSpec("orca_jet", params={"arrived_share": 2})
    with pytest.raises(ValueError, match="handover.params = 0.35"):
        HandoverSpec.from_dict({"params": 0.35})
    with pytest.raises(ValueError, match="HandoverSpec.params"):
        HandoverSpec(params=[("arrived_share", 1.0)])


def test_blend_is_the_model_far_out_and_the_planner_at_the_goal():
    own = np.array([[[0.8, 0.0, -0.4], [0.8, 0.0, -0.4], [0.8, 0.0, -0.4]]])
    planner = np.array([[[0.0, 0.6, 0.2], [0.0, 0.6, 0.2], [0.0, 0.6, 0.2]]])
    out = blend(own, planner, np.array([[1.0, 0.0, 0.25]]))
    np.testing.assert_array_equal(out[0, 0], own[0, 0])
    np.testing.assert_array_equal(out[0, 1], planner[0, 1])
    np.testing.assert_allclose(out[0, 2], [0.2, 0.45, 0.05])
    assert np.abs(blend(np.full((1, 1, 3), 3.0), np.ones((1, 1, 3)), np.ones((1, 1)))).max() == 1


def test_weight_is_the_goal_distance_over_the_radius_capped_at_one():
    cfg = EnvConfig(**SMALL)
    state = engine.reset(cfg, [np.random.default_rng(3)])
    w = HandoverSpec("orca", 0.3).weight(state)
    np.testing.assert_array_equal(w, np.minimum(1.0, state.dist / 0.3))
    assert ((w >= 0) & (w <= 1)).all()


class Constant:
    """Stands in for an SB3 model whose mean action is a constant."""

    def __init__(self, dim, value):
        import gymnasium as gym

        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        self.value = np.asarray(value, dtype=np.float32)

    def predict(self, obs, deterministic=True):
        return np.tile(self.value, (obs.shape[0], 1)), None


def test_sb3_policy_hands_over_inside_the_radius_only():
    pytest.importorskip("stable_baselines3")
    from dwenv.core.observation import obs_dim
    from dwenv.learned import SB3Policy

    cfg = EnvConfig(**SMALL)
    state = engine.reset(cfg, [np.random.default_rng(3)])
    radius = 0.3
    assert (state.dist[0, 2:] > radius).all()  # UAVs 2 and 3 fly the model's action
    state.goal[0, 0] = state.uav.pos[0, 0]  # UAV 0 at its goal: the planner's alone
    state.goal[0, 1] = state.uav.pos[0, 1] + [0.15, 0.0, 0.0]  # UAV 1 halfway in
    state.dist[...] = np.linalg.norm(state.goal - state.uav.pos, axis=-1)
    spec = HandoverSpec("orca", radius, "vehicle", Shape("sphere", 0.5))
    policy = SB3Policy(Constant(obs_dim(cfg), [0.5, -0.5, 0.1]), handover=spec)
    policy.reset(cfg, state)
    got = policy.act(cfg, state)
    planner = make_policy("orca", rule="vehicle")
    pcfg = cfg.replace(r_alpha=0.5)
    planner.reset(pcfg, state)
    want = planner.act(pcfg, state)
    w = np.minimum(1.0, state.dist / radius)
    np.testing.assert_allclose(w[0], [0.0, 0.5, 1.0, 1.0])
    for i in range(4):
        if w[0, i] == 1:
            np.testing.assert_allclose(got[0, i], [0.5, -0.5, 0.1], rtol=1e-6)
        elif w[0, i] == 0:
            np.testing.assert_array_equal(got[0, i], want[0, i])
        else:
            np.testing.assert_allclose(got[0, i], w[0, i] * np.array([0.5, -0.5, 0.1])
                                       + (1 - w[0, i]) * want[0, i], rtol=1e-6)
    with pytest.raises(ValueError, match="SB3Policy handover = 0.3"):
        SB3Policy(Constant(obs_dim(cfg), [0, 0, 0]), handover=0.3)


def test_saved_handover_is_read_from_the_training_arguments():
    from dwenv.learned import handover_spec

    assert handover_spec({"scenario": "paper"}) is None
    assert handover_spec(None) is None
    spec = handover_spec({"scenario": "paper", "handover": {"base": "orca_jet", "radius": 0.3}})
    assert spec == HandoverSpec("orca_jet", 0.3)


def test_committed_handover_model_is_distilled_sets_with_a_handover():
    """The same weights as distilled_sets, landed by its teacher's planner within 0.3 m."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy
    from dwenv.models import resolve

    for name in ("distilled_sets_handover", "distilled_sets_handover_vehicle",
                 "distilled_sets_handover_yield"):
        assert resolve(name).read_bytes() == resolve("distilled_sets").read_bytes()
    hand, plain = SB3Policy("distilled_sets_handover"), SB3Policy("distilled_sets")
    vehicle = SB3Policy("distilled_sets_handover_vehicle")
    assert plain.handover is None and plain.residual is None and hand.residual is None
    assert hand.handover == HandoverSpec("orca_jet", 0.3, "paper", Shape("sphere", 0.5))
    # model (a) since the nineteenth session: the same, landed by orca_jet with the
    # vehicle's horizons and a sphere of 0.6 m (chosen on validation seeds, docs/RL.md)
    assert vehicle.residual is None
    assert vehicle.handover == HandoverSpec("orca_jet", 0.3, "vehicle", Shape("sphere", 0.6))
    # model (a) since the twentieth session: that landing, its arrived UAVs stepping aside
    yld = SB3Policy("distilled_sets_handover_yield")
    assert yld.residual is None
    assert yld.handover == HandoverSpec("orca_jet", 0.3, "vehicle", Shape("sphere", 0.6),
                                        {"arrived_share": 1.0})
    # away from every goal the two fly the same actions, bit for bit
    cfg = EnvConfig(scenario="paper")
    state = engine.reset(cfg, [np.random.default_rng(300000)])
    far = state.dist[0] > 0.3
    assert far.sum() >= 5
    for p in (hand, plain, vehicle, yld):
        p.reset(cfg, state)
    a, b, c = hand.act(cfg, state), plain.act(cfg, state), vehicle.act(cfg, state)
    d = yld.act(cfg, state)
    np.testing.assert_array_equal(a[0, far], b[0, far])
    np.testing.assert_array_equal(c[0, far], b[0, far])
    np.testing.assert_array_equal(d[0, far], b[0, far])
    assert not np.array_equal(a[0, ~far], b[0, ~far])
    assert not np.array_equal(c[0, ~far], a[0, ~far])  # another planner lands them
    # at the start the hovering UAVs (arrived) step aside for the travelling ones
    assert not np.array_equal(d[0, ~far], c[0, ~far])


def test_handover_flight_is_the_same_alone_or_batched_and_repeats():
    """Each episode's floats do not depend on the episodes flown beside it, and the same
    seeds give the same records."""
    pytest.importorskip("stable_baselines3")
    from dwenv.evaluation import evaluate
    from dwenv.learned import SB3Policy

    cfg = EnvConfig(scenario="paper", scenario_params={"n_hover": 3, "n_travel": 3},
                    max_time=1.5)
    one = evaluate(SB3Policy("distilled_sets_handover"), cfg, 3, 11, batch_size=1,
                   progress=False).records
    three = evaluate(SB3Policy("distilled_sets_handover"), cfg, 3, 11, batch_size=3,
                     progress=False).records
    again = evaluate(SB3Policy("distilled_sets_handover"), cfg, 3, 11, batch_size=3,
                     progress=False).records
    assert one == three == again
    plain = evaluate(SB3Policy("distilled_sets"), cfg, 3, 11, progress=False).records
    assert [r["path_length"] for r in plain] != [r["path_length"] for r in three]
