"""Mixed fleets (``EnvConfig.fleet``): each UAV flies its own vehicle profile, bodies touch
within ``r_i + r_j``, and a fleet of one vehicle flies bit for bit as that vehicle."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

import dwenv
from dwenv.core import engine, neighbors, observation
from dwenv.core.neighbor_list import NeighborMemo
from dwenv.physics import DownwashParams, QuadrotorParams, UAVState, jet_hits, step
from dwenv.physics.dynamics import fleet_dynamics, vehicle_dynamics
from dwenv.physics.vehicles import get_vehicle

SMALL, LARGE = "crazyflie", "crazyflie_large"  # r_uav 0.0691 and 0.0901 m


def _scene(n, seed=0, b=2, spread=3.0):
    rng = np.random.default_rng(seed)
    pos = rng.uniform([0, 0, 1], [spread, spread, 1 + spread / 2], size=(b, n, 3))
    return UAVState.at_rest(pos), rng.uniform(-4, 4, size=(b, n, 3))


def test_a_fleet_of_one_vehicle_flies_bit_for_bit_as_that_vehicle():
    quad, dw = QuadrotorParams.for_vehicle(SMALL), DownwashParams.for_vehicle(SMALL)
    state, cmd = _scene(12, spread=0.8)  # close enough for jets to hit
    ref, info_ref = state, None
    got = state
    for _ in range(30):
        ref, info_ref = step(ref, cmd, 0.01, quad, dw)
        got, info = step(got, cmd, 0.01, quad, dw, vehicles=[SMALL] * 12)
    np.testing.assert_array_equal(got.pos, ref.pos)
    np.testing.assert_array_equal(got.att, ref.att)
    np.testing.assert_array_equal(info.thrust, info_ref.thrust)
    assert np.abs(info_ref.dw_lin).max() > 0  # the jets were part of it


def test_each_uav_of_a_mixed_fleet_flies_its_own_vehicles_dynamics():
    """UAVs far apart (no jet reaches another) fly exactly as each would alone with its
    own vehicle's dynamics: tilt limit, thrust limit and attitude response."""
    fleet = [SMALL, LARGE, "paper", SMALL]
    pos = np.array([[[0.0, 0, 5], [20, 0, 5], [0, 20, 5], [20, 20, 5]]])
    cmd = np.array([[[9.0, -4, 12], [9.0, -4, 12], [9.0, -4, 12], [-3.0, 2, -5]]])
    base = QuadrotorParams()  # the fleet-wide g, thrust_min_ratio and dynamics
    state = UAVState.at_rest(pos)
    for _ in range(40):
        state, _ = step(state, cmd, 0.01, base, DownwashParams(), vehicles=fleet)
    for k, v in enumerate(fleet):
        alone = UAVState.at_rest(pos[:, k:k + 1])
        for _ in range(40):
            alone, _ = step(alone, cmd[:, k:k + 1], 0.01, vehicle_dynamics(base, v), None)
        np.testing.assert_array_equal(state.pos[:, k], alone.pos[:, 0])
        np.testing.assert_array_equal(state.att[:, k], alone.att[:, 0])
    # and the vehicles do differ: the same command, another climb (thrust-to-weight 1.9
    # against 2.1) and another attitude (25 against 10 rad/s)
    assert state.pos[0, 1, 2] - 5 > state.pos[0, 0, 2] - 5 > 0
    assert not np.array_equal(state.att[0, 0], state.att[0, 2])


def test_fleet_dynamics_take_each_profile_and_refuse_a_wrong_length():
    quad = QuadrotorParams()
    arrays = fleet_dynamics(quad, 2, (SMALL, LARGE))
    assert arrays["w2"].tolist() == [get_vehicle(SMALL).att_omega ** 2,
                                     get_vehicle(LARGE).att_omega ** 2]
    assert arrays["t_max"][1] == get_vehicle(LARGE).thrust_to_weight * quad.g
    with pytest.raises(ValueError, match="vehicles has 1 entries: expected one per UAV"):
        fleet_dynamics(quad, 2, (SMALL,))
    fast = dataclasses.replace(get_vehicle(SMALL), name="fast", att_omega=400.0)
    state, cmd = _scene(2, b=1)
    with pytest.raises(ValueError, match="vehicle 'fast'.*use substeps >= 8"):
        step(state, cmd, 0.01, quad, None, vehicles=(SMALL, fast))


def test_fleet_config_is_normalised_and_checked():
    cfg = dwenv.EnvConfig(vehicle=LARGE, fleet={LARGE: 10, SMALL: 10})
    assert cfg.fleet == (LARGE,) * 10 + (SMALL,) * 10
    assert cfg.body_radii.tolist() == [get_vehicle(LARGE).r_uav] * 10 + [
        get_vehicle(SMALL).r_uav] * 10
    assert cfg.vehicles_label == f"10 x {LARGE} + 10 x {SMALL} (reference {LARGE})"
    assert dwenv.EnvConfig().body_radii is None and dwenv.EnvConfig().vehicles_label == "paper"
    # a list, and Vehicle objects, are taken as they are
    own = dataclasses.replace(get_vehicle(SMALL), name="mine", att_omega=20.0)
    cfg = dwenv.EnvConfig(vehicle=SMALL, fleet=[SMALL, own] * 10)
    assert cfg.fleet[1] is own
    bad = [
        (dict(fleet={"paper": 3}), r"counts 3 UAVs: the scenario has 20"),
        (dict(fleet=["paper"] * 19), r"has 19 entries: the scenario has 20"),
        (dict(fleet=["paper"] * 19 + ["jumbo"]), r"fleet\[19\] = 'jumbo': must be a Vehicle"),
        (dict(fleet={"paper": 20.5}), r"fleet\['paper'\] = 20.5: a share must be in \[0, 1\]"),
        (dict(fleet={"paper": -1}), r"fleet\['paper'\] = -1: must be an integer >= 0"),
        (dict(fleet={"paper": 0.5, SMALL: 0.4}), r"shares sum to 0.9, not 1"),
        (dict(fleet={"paper": 0.5, SMALL: 10}), r"mixes counts \(integers\) and shares"),
        (dict(fleet={"paper": float("nan")}), r"fleet\['paper'\] = nan: a share must be"),
        (dict(fleet="paper"), r"must be one vehicle profile per UAV"),
        (dict(fleet={SMALL: 20}), r"vehicle = 'paper' is not in the fleet \('crazyflie',\)"),
        (dict(vehicle=SMALL, fleet={SMALL: 20}, quad={"att_omega": 12.0}),
         r"quad.att_omega = 12.0: a mixed fleet flies each vehicle's own"),
        (dict(vehicle=SMALL, fleet={SMALL: 20}, downwash_params={"jet_efficiency": 0.5}),
         r"downwash_params.jet_efficiency = 0.5: a mixed fleet"),
        (dict(vehicle=SMALL, fleet=[SMALL] * 19 + [dataclasses.replace(own, att_omega=400.0)]),
         r"fleet vehicle 'mine'.*substeps"),
    ]
    for kwargs, match in bad:
        with pytest.raises(ValueError, match=match):
            dwenv.EnvConfig(**kwargs)


def test_fleet_shares_fit_any_fleet_size():
    """{name: share}: floor(share N) each, the rest to the largest remainders (the earlier
    profile on a tie), UAVs in the order given; the same fleet as the counts it resolves
    to; one override carried across the sizes of a generalisation set."""
    from dwenv.config import _fleet_counts
    from dwenv.curriculum import paper_mix
    from dwenv.overrides import build_config

    assert _fleet_counts({LARGE: 0.5, SMALL: 0.5}, 10) == {LARGE: 5, SMALL: 5}
    assert _fleet_counts({LARGE: 0.5, SMALL: 0.5}, 5) == {LARGE: 3, SMALL: 2}  # a tie
    assert _fleet_counts({LARGE: 1 / 3, SMALL: 2 / 3}, 20) == {LARGE: 7, SMALL: 13}
    assert _fleet_counts({LARGE: 0.1, SMALL: 0.2, "paper": 0.7}, 3) == {
        LARGE: 0, SMALL: 1, "paper": 2}
    assert _fleet_counts({LARGE: 1.0, SMALL: 0.0}, 7) == {LARGE: 7, SMALL: 0}
    shares = dwenv.EnvConfig(vehicle=LARGE, fleet={LARGE: 0.5, SMALL: 0.5})
    assert shares == dwenv.EnvConfig(vehicle=LARGE, fleet={LARGE: 10, SMALL: 10})
    over = {"vehicle": LARGE, "fleet": {LARGE: 0.25, SMALL: 0.75}}
    for n in (4, 10, 30):
        cfg = build_config({}, {**paper_mix([n])[0], **over})
        assert cfg.n_uavs == n and cfg.fleet.count(LARGE) == round(n / 4 + 0.01)
        assert cfg.fleet == tuple(sorted(cfg.fleet, key=(LARGE, SMALL).index))


def _pair(d, fleet, vehicle):
    """Two UAVs d apart sideways at one height, still: do they collide in the first step?"""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the touching starts are the point
        cfg = dwenv.EnvConfig(start=[[0, 0, 1], [d, 0, 1]], goal=[[0, 0, 1], [d, 0, 1]],
                              vehicle=vehicle, fleet=fleet, downwash=False)
    state = engine.reset(cfg, [np.random.default_rng(0)])
    _, _, events = engine.step(cfg, state, np.zeros((1, 2, 3)))
    return len(events.collision_pairs) > 0


def test_bodies_touch_within_the_sum_of_their_own_radii():
    r_s, r_l = get_vehicle(SMALL).r_uav, get_vehicle(LARGE).r_uav
    between = 0.5 * (2 * r_s + r_s + r_l)  # beyond two small bodies, within small + large
    assert not _pair(between, None, SMALL)
    assert _pair(between, [LARGE, SMALL], LARGE)
    beyond = 0.5 * (r_s + r_l + 2 * r_l)  # beyond small + large, within two large bodies
    assert _pair(beyond, None, LARGE)
    assert not _pair(beyond, [LARGE, SMALL], LARGE)
    # the config warns of the mixed pair with its own sum
    with pytest.warns(UserWarning, match=r"r_0 \+ r_1 = 0.1592"):
        dwenv.EnvConfig(start=[[0, 0, 1], [between, 0, 1]], goal=[[5, 0, 1], [9, 0, 1]],
                        vehicle=LARGE, fleet=[LARGE, SMALL])


def test_proximity_and_jet_hits_of_a_fleet_equal_brute_force():
    n = 90
    fleet = [SMALL, LARGE, "paper"] * 30
    radii = np.array([get_vehicle(v).r_uav for v in fleet])
    state, _ = _scene(n, seed=3, spread=1.6)
    pos = state.pos
    shape = dwenv.EnvConfig().interaction
    contacts, closest, depth = neighbors.proximity(pos, 0.3, 0.05, shape, radii=radii)
    rel = pos[:, None] - pos[:, :, None]
    reach = (radii[:, None] + radii[None, :]) ** 2
    touch = (rel[..., 0] ** 2 + rel[..., 1] ** 2 < reach) & (np.abs(rel[..., 2]) < 0.05)
    want = np.argwhere(np.triu(touch, 1))
    np.testing.assert_array_equal(contacts, want)
    assert len(want) > 0
    memo = NeighborMemo()
    for _ in range(2):  # a build, then the kept lists
        got = memo.proximity(pos, 0.3, 0.05, shape, np.full(2, 0.5), radii=radii)
        np.testing.assert_array_equal(got[0], contacts)
        np.testing.assert_array_equal(got[2], depth)
    params = DownwashParams()
    rot = np.broadcast_to(np.eye(3), pos.shape[:-1] + (3, 3))
    grid = jet_hits(pos, rot, params, search="grid", vehicles=fleet)
    np.testing.assert_array_equal(grid, jet_hits(pos, rot, params, search="all_pairs",
                                                 vehicles=fleet))
    below = rel[..., 2] < 0
    within = rel[..., 0] ** 2 + rel[..., 1] ** 2 < reach
    np.testing.assert_array_equal(grid, below & within)
    assert not np.array_equal(grid, jet_hits(pos, rot, params))  # 2 r_uav for every pair


def test_a_mixed_fleet_in_the_parallel_env_is_deterministic_and_observes_pair_radii():
    kw = dict(config=dwenv.EnvConfig(vehicle="paper", fleet=["paper", SMALL] * 10,
                                     max_time=1.0))
    runs = []
    for _ in range(2):
        env = dwenv.parallel_env(**kw)
        obs, _ = env.reset(seed=4)
        trace = []
        rng = np.random.default_rng(0)
        while env.agents:
            obs, *_ = env.step({a: rng.uniform(-1, 1, 3) for a in env.agents})
            trace.append(np.stack([obs[a] for a in env.possible_agents]))
        runs.append(np.stack(trace))
    np.testing.assert_array_equal(runs[0], runs[1])
    # the observation's in-its-jet flag uses the pair's radii, as state.in_jet does: a
    # small UAV 0.5 m below a paper one, 0.2 m (then 0.25 m) from its axis; the pair's
    # radius is 0.15 + 0.069 = 0.219 m, a homogeneous fleet's 0.3 m
    for side, in_fleet in ((0.2, True), (0.25, False)):
        cfg = dwenv.EnvConfig(start=[[0, 0, 2], [side, 0, 1.5]], goal=[[0, 0, 2], [3, 0, 1.5]],
                              vehicle="paper", fleet=["paper", SMALL])
        state = engine.reset(cfg, [np.random.default_rng(1)])
        obs = observation.observe(cfg, state)
        assert state.in_jet[0, 0, 1] == in_fleet
        assert obs[0, 1, 12 + 6] == (1.0 if in_fleet else 0.0)  # UAV 1's first slot: UAV 0
        assert dataclasses.replace(state, fleet=None).in_jet[0, 0, 1]


def test_the_viewer_draws_each_body_at_its_own_radius():
    cfg = dwenv.EnvConfig(vehicle="paper", fleet=["paper", SMALL] * 10, render_mode="rgb_array")
    from dwenv.rendering.viewer import Viewer

    viewer = Viewer(cfg)
    np.testing.assert_array_equal(viewer.r_uav, cfg.body_radii)
    env = dwenv.parallel_env(config=cfg)
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3


def test_a_mixed_fleet_passes_the_pettingzoo_api_test():
    from pettingzoo.test import parallel_api_test

    cfg = dwenv.EnvConfig(vehicle=LARGE, fleet=[LARGE, SMALL] * 3, scenario="swap",
                          scenario_params={"n": 6})
    with pytest.warns(UserWarning, match=r"reset options \['options'\] are not read"):
        parallel_api_test(dwenv.parallel_env(config=cfg), num_cycles=60)


def test_the_cli_flies_a_fleet_given_by_counts(tmp_path, capsys):
    from dwenv.cli import main

    assert main(["eval", "--policy", "orca", "--episodes", "2", "--no-progress",
                 "--vehicle", LARGE, "--set", f"fleet.{LARGE}=10", "--set", f"fleet.{SMALL}=10",
                 "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert f"vehicle 10 x {LARGE} + 10 x {SMALL} (reference {LARGE})" in out
    import json

    record = json.loads(next(tmp_path.glob("*.json")).read_text())
    assert record["config"]["fleet"] == [LARGE] * 10 + [SMALL] * 10


def test_a_recorded_fleet_replays_with_each_body_at_its_radius(tmp_path):
    from dwenv.rendering.recorder import EpisodeRecorder, replay

    cfg = dwenv.EnvConfig(vehicle="paper", fleet=["paper", SMALL] * 2, scenario="swap",
                          scenario_params={"n": 4}, max_time=0.05)
    env = dwenv.parallel_env(config=cfg)
    env.reset(seed=0)
    rec = EpisodeRecorder(cfg)
    rec.add(env.unwrapped.core_state)
    while env.agents:
        env.step({a: np.zeros(3) for a in env.agents})
        rec.add(env.unwrapped.core_state)
    path = rec.save(tmp_path / "fleet.npz")
    import json

    meta = json.loads(str(np.load(path)["meta"]))
    assert meta["r_uav"] == cfg.body_radii.tolist()
    gif = replay(path, tmp_path / "fleet.gif")
    assert Path(gif).stat().st_size > 0


def test_fleet_labels_keep_the_order_and_sweep_cells_show_them():
    from dwenv.config import fleet_label
    from dwenv.sweep.spec import Cell

    assert fleet_label([LARGE] * 20) == f"20 x {LARGE}"
    assert fleet_label([LARGE] * 10 + [SMALL] * 10) == f"10 x {LARGE} + 10 x {SMALL}"
    assert fleet_label([LARGE, SMALL] * 10) == f"10 x ({LARGE} + {SMALL})"
    assert fleet_label([LARGE, LARGE, SMALL] * 5) == f"5 x (2 x {LARGE} + {SMALL})"
    assert fleet_label([LARGE, SMALL, SMALL]) == f"{LARGE} + 2 x {SMALL}"
    labels = []
    for fleet in ({LARGE: 10, SMALL: 10}, {SMALL: 10, LARGE: 10}, [LARGE, SMALL] * 10):
        cell = Cell("orca", "vehicle", {"vehicle": LARGE, "fleet": fleet}, {}, 1, 0)
        label = cell.label()
        assert not any(k.startswith("fleet.") for k in label)
        labels.append(label["fleet"])
    assert labels == [f"10 x {LARGE} + 10 x {SMALL}", f"10 x {SMALL} + 10 x {LARGE}",
                      f"10 x ({LARGE} + {SMALL})"]
    # shares in a spec's base fit every fleet size of its grid
    from dwenv.sweep.spec import load_spec

    spec = load_spec({"episodes": 1, "policies": ["orca"],
                      "base": {"vehicle": LARGE, "fleet": {LARGE: 0.5, SMALL: 0.5}},
                      "grid": {"scenario_params.n_hover": [2, 5], "scenario_params.n_travel": [3]}})
    got = sorted((c.config().n_uavs, c.label()["fleet"]) for c in spec.expand())
    assert got == [(5, f"3 x {LARGE} + 2 x {SMALL}"), (8, f"4 x {LARGE} + 4 x {SMALL}")]


def test_observe_size_appends_each_bodys_radius_and_changes_nothing_else():
    fleet = ["paper", SMALL] * 10
    base = dwenv.EnvConfig(vehicle="paper", fleet=fleet)
    cfg = base.replace(observe_size=True)
    assert observation.obs_dim(cfg) == 13 + 9 * 6 and observation.obs_dim(base) == 12 + 8 * 6
    assert observation.self_features(cfg)[-1] == observation.neighbor_features(cfg)[-1] == "r_uav"
    env = dwenv.parallel_env(config=cfg)
    assert env.observation_space("uav_0").shape == (67,)
    state = engine.reset(cfg, [np.random.default_rng(2)])
    for _ in range(20):
        state, _, _ = engine.step(cfg, state, np.random.default_rng(3).uniform(-1, 1, (1, 20, 3)))
    got, want = observation.observe(cfg, state)[0], observation.observe(base, state)[0]
    idx, valid = observation.observed_neighbors(cfg, state)
    np.testing.assert_array_equal(got[:, :12], want[:, :12])
    slots, ref = got[:, 13:].reshape(20, 6, 9), want[:, 12:].reshape(20, 6, 8)
    np.testing.assert_array_equal(slots[..., :8], ref)
    radii = cfg.body_radii.astype(np.float32)
    np.testing.assert_array_equal(got[:, 12], radii)
    np.testing.assert_array_equal(slots[..., 8], np.where(valid[0], radii[idx[0]], 0.0))
    assert valid.any()  # the scene has neighbours
    # the global state (env.state()): each UAV's 14 as before, then its radius
    assert observation.state_dim(cfg) == 15 * 20 and observation.state_dim(base) == 14 * 20
    assert env.state_space.shape == (300,) and observation.state_features(cfg)[-1] == "r_uav"
    full = observation.global_state(state, cfg)[0].reshape(20, 15)
    np.testing.assert_array_equal(full[:, :14],
                                  observation.global_state(state, base)[0].reshape(20, 14))
    np.testing.assert_array_equal(full[:, 14], radii)
    env.reset(seed=0)
    assert env.state().shape == (300,) and env.state()[14::15].tolist() == radii.tolist()
    # a homogeneous fleet observes its one radius
    one = dwenv.EnvConfig(observe_size=True)
    assert (observation.observe(one, engine.reset(one, [np.random.default_rng(0)]))[0, :, 12]
            == np.float32(0.15)).all()
    with pytest.raises(ValueError, match="observe_size"):
        dwenv.EnvConfig(observe_size="yes")


def test_learned_models_keep_the_size_layout_they_were_trained_with():
    import torch
    from gymnasium import spaces

    from dwenv.dagger import contact_weights
    from dwenv.extractors import NeighborSets
    from dwenv.learned import observation_options, observed_neighbors

    assert observed_neighbors(13 + 9 * 6, False, size=True) == 6
    assert observed_neighbors(13 + 9 * 6, False) is None  # no layout without sizes fits
    assert observed_neighbors(12 + 8 * 6, False) == 6
    args = {"n_neighbors": 6, "env": {"observe_size": True, "n_neighbors": 4}}
    assert observation_options(args) == {"n_neighbors": 4, "observe_size": True}
    ext = NeighborSets(spaces.Box(-1, 1, (13 + 9 * 4,)), n_neighbors=4, width=8, size=True)
    obs = torch.zeros(2, 13 + 9 * 4)
    obs[:, 13 + 7] = 1.0  # the first slot valid (its flag is the eighth of nine)
    assert ext(obs).shape == (2, 13 + 16)
    with pytest.raises(ValueError, match="not 12 own features and 4 neighbour slots of 8"):
        NeighborSets(spaces.Box(-1, 1, (13 + 9 * 4,)), n_neighbors=4, width=8)
    rows = np.zeros((2, 13 + 9 * 2), np.float32)
    rows[0, 13 + 7] = 1.0  # row 0: a valid neighbour at 0 m
    np.testing.assert_array_equal(contact_weights(rows, 2, 0.3, 5.0, size=True), [5.0, 1.0])


def test_a_model_trained_observing_sizes_flies_a_fleet_that_does_not_ask_for_them():
    import stable_baselines3 as sb3
    import torch

    from dwenv.evaluation import evaluate
    from dwenv.learned import SB3Policy
    from dwenv.sb3 import DownwashVecEnv

    torch.set_num_threads(1)
    cfg = dwenv.EnvConfig(vehicle=LARGE, fleet=[LARGE, SMALL] * 2, scenario="swap",
                          scenario_params={"n": 4}, max_time=1.0, observe_size=True)
    venv = DownwashVecEnv(cfg, n_envs=2)
    model = sb3.PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=0)
    plain = cfg.replace(observe_size=False)
    res = evaluate(SB3Policy(model, observation={"observe_size": True}), plain, episodes=2,
                   progress=False)
    assert res.aggregates["episodes"] == 2
    with pytest.raises(ValueError, match="must match"):  # 13 + 9 K inputs read as 12 + 8 K
        evaluate(SB3Policy(model), plain, episodes=1, progress=False)


def test_scenario_spacing_is_sized_for_the_largest_body():
    """The paper and random scenarios' body distances that are not given are at least two
    of the largest body's radii: a custom 0.21 m vehicle, alone or in a fleet, starts
    with no two bodies touching; every built-in profile keeps the defaults; a
    min_separation given is flown as given, with a warning when bodies may touch."""
    big = dataclasses.replace(get_vehicle("paper"), name="big", rotor_radius=0.12)
    assert big.r_uav == pytest.approx(0.21)
    for vehicle in ("paper", SMALL, LARGE):
        assert get_vehicle(vehicle).r_uav <= 0.15
        sc = dwenv.EnvConfig(vehicle=vehicle).scenario_obj
        assert (sc.min_separation, sc.jet_clearance) == (0.3, 0.3)
        assert dwenv.EnvConfig(vehicle=vehicle, scenario="random").scenario_obj.min_separation == 0.4
    for kwargs in (dict(vehicle=big), dict(vehicle="paper", fleet={"paper": 0.5, big: 0.5})):
        cfg = dwenv.EnvConfig(**kwargs)
        sc = cfg.scenario_obj
        assert (sc.min_separation, sc.jet_clearance) == (2 * big.r_uav,) * 2
        assert dwenv.EnvConfig(scenario="random", **kwargs).scenario_obj.min_separation == (
            2 * big.r_uav)
        for seed in range(5):
            state = engine.reset(cfg, [np.random.default_rng(seed)])
            assert len(engine._collisions(cfg, state.uav.pos)) == 0
            p = state.uav.pos[0]
            h = np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1)
            assert h[np.triu_indices(len(p), 1)].min() >= 2 * big.r_uav
    with pytest.warns(UserWarning, match=r"min_separation = 0.3 is below .* \(0.42 m\)"):
        cfg = dwenv.EnvConfig(vehicle=big, scenario_params={"min_separation": 0.3})
    assert (cfg.scenario_obj.min_separation, cfg.scenario_obj.jet_clearance) == (0.3, 0.42)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a jet clearance given is a choice, not a contact
        cfg = dwenv.EnvConfig(vehicle=big, scenario_params={"jet_clearance": 0.0})
    assert (cfg.scenario_obj.min_separation, cfg.scenario_obj.jet_clearance) == (0.42, 0.0)


def test_jet_column_reward_reads_each_pairs_column_in_a_mixed_fleet():
    """The jet_column term in a mixed fleet: a 67 g UAV 2 m under a 1 kg one lies deep in
    their pair's column (the heavy jet out-pushes a_max down to 2.83 m), both charged
    alike, where the reference vehicle's column (0.30 m tall) reads nothing; two UAVs
    of one vehicle read that vehicle's jet_column, the same float; the reward adds
    weight x dt x depth."""
    from dwenv.core.reward import jet_column_penetration, pair_penetration, shape_penetration

    start = [[0, 0, 3.0], [0, 0, 1.0], [5, 0, 1.0], [5.1, 0.05, 1.17], [9, 9, 1.0]]
    cfg = dwenv.EnvConfig(vehicle="paper", fleet=["paper", LARGE, LARGE, LARGE, "paper"],
                          start=start, goal=[[x + 1, y, z] for x, y, z in start])
    pc = cfg.pair_jet_columns
    pos = np.array(start, float)[None]
    pen = jet_column_penetration(cfg, pos)
    assert shape_penetration(cfg, pos, cfg.jet_column)[0, :2].tolist() == [0.0, 0.0]
    # the light one's view of the heavy one, 2 m above: the column centred offset[1, 0] up
    depth = 1.0 - abs(2.0 - pc.offset[1, 0]) / pc.half_height[1, 0]
    assert pc.offset[1, 0] > 1.0 and 0.4 < depth < 0.7
    assert pen[0, 0] == pen[0, 1] == pytest.approx(depth, rel=1e-12)
    # two crazyflie_large 0.112 m apart sideways, 0.17 m in height: their own jet_column
    own = dwenv.EnvConfig(vehicle=LARGE).jet_column
    want = own.penetration(pos[0, 3] - pos[0, 2])
    assert pen[0, 2] == pen[0, 3] == want > 0.0
    assert pen[0, 4] == 0.0  # alone
    np.testing.assert_array_equal(pair_penetration(np.repeat(pos, 3, axis=0), pc),
                                  np.repeat(pen, 3, axis=0))
    with pytest.raises(ValueError, match="columns are for 5 UAVs, pos holds 4"):
        pair_penetration(pos[:, :4], pc)
    # the reward: weight x dt x depth on top of the same reward without the term
    weighted = dataclasses.replace(cfg, reward=dataclasses.replace(cfg.reward, jet_column=-2.0))
    hover = np.zeros((1, 5, 3))
    s0 = engine.reset(cfg, [np.random.default_rng(0)])
    s1 = engine.reset(weighted, [np.random.default_rng(0)])
    _, r0, _ = engine.step(cfg, s0, hover)
    s1b, r1, _ = engine.step(weighted, s1, hover)
    np.testing.assert_allclose(r1 - r0, -2.0 * cfg.dt * jet_column_penetration(cfg, s1b.uav.pos),
                               rtol=1e-12, atol=1e-15)


def test_pair_jet_columns_follow_how_deep_each_vehicles_jet_reaches_the_other():
    """A mixed fleet's jet column per pair of vehicles: R[a, b] is where a's centred jet
    pushes b at a_max (the physics kernel's own push), floored at r_a + r_b; the region
    spans R[a, b] below to R[b, a] above, the same set from either side; one vehicle's
    own pair is its jet_column; a fleet of one vehicle keeps jet_column."""
    from dwenv.physics.downwash import downwash_effect, pair_reach
    from dwenv.physics.jet import jet_reach

    cfg = dwenv.EnvConfig(vehicle="paper", fleet={"paper": 0.5, LARGE: 0.5})
    pc = cfg.pair_jet_columns
    assert pc.names == ("paper", LARGE) and pc.kind.tolist() == [0] * 10 + [1] * 10
    heavy, light = get_vehicle("paper"), get_vehicle(LARGE)
    deep = pair_reach(cfg.downwash_params, heavy, light, cfg.a_max, cfg.quad.g)
    assert pc.reach[0, 1] == deep and 2.5 < deep < 3.2  # 1 kg over 67 g: 2.83 m
    assert pc.reach[1, 0] == heavy.r_uav + light.r_uav  # 67 g over 1 kg: the floor
    for gap, stronger in ((deep * 0.999, True), (deep * 1.001, False)):
        lin, _ = downwash_effect([[0, 0, gap], [0, 0, 0]], np.broadcast_to(np.eye(3), (2, 3, 3)),
                                 [cfg.quad.g, 0.0], cfg.downwash_params, vehicles=[heavy, light])
        assert (np.linalg.norm(lin[1]) > cfg.a_max) == stronger
    np.testing.assert_array_equal(pc.radius, pc.radius.T)
    np.testing.assert_array_equal(pc.half_height, pc.half_height.T)
    np.testing.assert_array_equal(pc.offset, -pc.offset.T)
    # the offset of the light one from the heavy one: from 2.83 m below to 0.24 m above
    assert pc.offset[0, 1] - pc.half_height[0, 1] == pytest.approx(-deep)
    assert pc.offset[0, 1] + pc.half_height[0, 1] == pytest.approx(heavy.r_uav + light.r_uav)
    for k, name in enumerate(pc.names):  # one vehicle's own pair: its jet_column
        own = dwenv.EnvConfig(vehicle=name).jet_column
        assert (pc.radius[k, k], pc.half_height[k, k], pc.offset[k, k]) == (
            own.r_alpha, own.half_height, 0.0)
    assert dwenv.EnvConfig(vehicle=SMALL, fleet={SMALL: 20}).pair_jet_columns is None
    assert dwenv.EnvConfig().pair_jet_columns is None
    bounded = DownwashParams.for_vehicle(heavy).__class__(
        **{**dataclasses.asdict(DownwashParams.for_vehicle(heavy)), "force_model": "bounded"})
    assert pair_reach(bounded, heavy, heavy, 5.0, 9.81) == pytest.approx(
        jet_reach(bounded, 5.0, 9.81), abs=2e-6)


def test_pair_reach_table_is_every_ordered_pairs_reach_once():
    """The table the pair columns, the sized shapes and strong_downwash read: pair_reach
    of every ordered pair, read-only, bisected once however many configs ask."""
    from dwenv.physics.downwash import pair_reach, pair_reach_table

    cfg = dwenv.EnvConfig(vehicle="paper", fleet={"paper": 0.5, LARGE: 0.5})
    profiles = (get_vehicle("paper"), get_vehicle(LARGE), get_vehicle(SMALL))
    table = pair_reach_table(cfg.downwash_params, profiles, cfg.a_max, cfg.quad.g)
    assert table.shape == (3, 3) and not table.flags.writeable
    for a, va in enumerate(profiles):
        for b, vb in enumerate(profiles):
            assert table[a, b] == pair_reach(cfg.downwash_params, va, vb, cfg.a_max,
                                             cfg.quad.g)
    assert table[0, 1] > 2.5 and table[1, 0] == 0.0 and table[1, 2] > 0.0  # measured jet
    again = dwenv.EnvConfig(vehicle="paper", fleet={"paper": 0.5, LARGE: 0.5})
    assert pair_reach_table(again.downwash_params, profiles, again.a_max,
                            again.quad.g) is table
    assert again.pair_jet_columns.reach[0, 1] == table[0, 1] and again.strong_downwash


def test_orca_jet_keeps_a_light_uav_out_of_a_heavy_ones_deep_column():
    """A Crazyflie crossing 1 m under a hovering 1 kg UAV: the reference's column (0.3 m
    tall) lets it pass straight under, into a 15 m/s^2 push; its pair's column (2.83 m
    below the heavy one) turns it aside."""
    from dwenv.evaluation import evaluate
    from dwenv.policy import make_policy

    kw = dict(vehicle="paper", fleet=["paper", LARGE], start=[[0, 0, 2.5], [-2, 0.05, 1.5]],
              goal=[[0, 0, 2.5], [2, 0.05, 1.5]], max_time=10.0)
    peaks = []
    for pairs in (True, False):
        cfg = dwenv.EnvConfig(**kw)
        if not pairs:
            cfg.__dict__["pair_jet_columns"] = None  # the reference vehicle's column
        rec = evaluate(make_policy("orca_jet"), cfg, 1, 0, progress=False).records[0]
        assert rec["success"] and rec["collisions"] == 0
        peaks.append(rec["dw_peak"])
    assert peaks[0] < 0.5 and peaks[1] > 10.0
