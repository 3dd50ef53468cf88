"""Shield: ORCA filtering a learned policy's actions only where a neighbour is close."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from dwenv import EnvConfig
from dwenv.core import engine
from dwenv.evaluation import no_reward
from dwenv.shapes import Shape
from dwenv.shield import ShieldSpec, shield_actions


def test_spec_validation_names_the_bad_value_and_the_dict_form_round_trips():
    for bad in (0.0, -1.0, float("nan"), float("inf"), True, "0.5"):
        with pytest.raises(ValueError, match=r"ShieldSpec.tau = .*: must be a finite number > 0"):
            ShieldSpec(tau=bad)
    with pytest.raises(ValueError, match="ShieldSpec.shape = 0.35"):
        ShieldSpec(shape=0.35)
    with pytest.raises(ValueError, match="ShieldSpec.max_neighbors = 0"):
        ShieldSpec(max_neighbors=0)
    spec = ShieldSpec(Shape("cylinder", 0.3, 1.0), 0.4, 1.5, 6)
    assert ShieldSpec.from_dict(spec.to_dict()) == spec
    assert ShieldSpec.from_dict({}) == ShieldSpec()
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['radius'\]"):
        ShieldSpec.from_dict({"radius": 0.3})
    with pytest.raises(ValueError, match="shield.shape = 0.3"):
        ShieldSpec.from_dict({"shape": 0.3})
    with pytest.raises(ValueError, match="shield = 1: must be a dict"):
        ShieldSpec.from_dict(1)


def test_strong_jet_shield_validates_round_trips_and_is_chosen_by_the_force_law():
    tall = ShieldSpec(Shape("cylinder", 0.4, 3.0), tau=1.0)
    spec = ShieldSpec(strong_jet=tall)
    assert ShieldSpec.from_dict(spec.to_dict()) == spec
    assert "strong_jet" not in ShieldSpec().to_dict()  # older entries stay as they were
    for bad in (0.4, ShieldSpec(strong_jet=tall)):
        with pytest.raises(ValueError, match=r"ShieldSpec.strong_jet = .*: must be None or a "
                           "ShieldSpec without a strong_jet of its own"):
            ShieldSpec(strong_jet=bad)
    paper = {"force_model": "paper", "overlap": "paper", "torque_model": "paper",
             "torque_sign": "paper"}
    strong = {"jet": False, "bounded": True, "paper": True, "gpd": True, "omnidrones": True}
    for law, want in strong.items():
        params = paper if law == "paper" else {"force_model": law}
        cfg = EnvConfig.from_kwargs(downwash_params=params)
        assert cfg.strong_downwash is want, law
        assert spec.for_config(cfg) is (tall if want else spec)
    off = EnvConfig.from_kwargs(downwash=False, downwash_params={"force_model": "bounded"})
    assert not off.strong_downwash and spec.for_config(off) is spec
    # under the bounded law a pair 0.6 m apart, one above the other, each wishing to close
    # it: the tall cylinder moves the wish, the default sphere (0.35 m) does not
    start = [[0.0, 0.0, 1.0], [0.0, 0.0, 1.6]]
    cfg = EnvConfig(start=start, goal=start, downwash_params={"force_model": "bounded"})
    state = engine.reset(cfg, [np.random.default_rng(0)])
    close = np.array([[[0.0, 0.0, 0.2], [0.0, 0.0, -0.2]]])
    np.testing.assert_array_equal(shield_actions(cfg, state, close, ShieldSpec()), close)
    moved = shield_actions(cfg, state, close, spec)
    assert not np.array_equal(moved, close)
    np.testing.assert_array_equal(moved, shield_actions(cfg, state, close, tall))
    measured = replace(cfg, downwash_params=replace(cfg.downwash_params, force_model="jet"))
    np.testing.assert_array_equal(shield_actions(measured, state, close, spec), close)


def _pair(gap: float):
    """Two UAVs ``gap`` m apart on the x axis, level and still, goals swapped."""
    start = [[0.0, 0.0, 1.5], [gap, 0.0, 1.5]]
    cfg = EnvConfig(start=start, goal=start[::-1], downwash=False, max_time=4.0,
                    terminate_on_collision=False)
    return cfg, engine.reset(cfg, [np.random.default_rng(0)])


def test_actions_far_from_every_neighbour_pass_bit_for_bit():
    cfg, state = _pair(6.0)
    rng = np.random.default_rng(1)
    for _ in range(3):
        own = rng.uniform(-1, 1, state.uav.pos.shape)
        np.testing.assert_array_equal(shield_actions(cfg, state, own, ShieldSpec()), own)


def _head_on(spec, speed: float):
    """Both UAVs of ``_pair(3.0)`` fly at each other at ``speed`` m/s each, tracking the
    velocity straight at the other (what a network that ignores its neighbour would ask),
    through ``spec``'s shield (``None``: none): the closest centre distance and the first
    (step, distance) at which the shield changed an action."""
    from dwenv.policy import acceleration_to_action

    cfg, state = _pair(3.0)
    closest, first_change = np.inf, None
    for k in range(cfg.max_steps):
        d = state.uav.pos[0, 1] - state.uav.pos[0, 0]
        toward = np.stack([d, -d])[None] / np.linalg.norm(d) * speed
        own = acceleration_to_action(cfg, cfg.velocity_gain * (toward - state.uav.vel))
        act = own if spec is None else shield_actions(cfg, state, own, spec)
        if first_change is None and not np.array_equal(act, own):
            first_change = (k, float(np.linalg.norm(d)))
        state, _, _ = engine.step(cfg, state, act, reward_fn=no_reward)
        closest = min(closest, float(np.linalg.norm(state.uav.pos[0, 1] - state.uav.pos[0, 0])))
    return closest, first_change


def test_a_head_on_pair_that_collides_alone_stays_apart_when_shielded():
    """At 0.5 m/s alone the pair touches (centres < 0.30 m apart); shielded it never
    comes within the 0.30 m of contact, and the shield changes nothing until the pair is
    close. (Faster, a 0.5 s horizon is shorter than the vehicle's response and it still
    touches: 0.22 m at 0.75-1.5 m/s; a leading shield keeps it apart, below.)"""
    alone, _ = _head_on(None, 0.5)
    shielded, (step, at) = _head_on(ShieldSpec(), 0.5)
    assert alone < 0.30
    assert shielded > 0.30
    assert step > 0 and at < 2.0  # flown unfiltered until the pair is within a few tau


def test_a_leading_shield_starts_earlier_and_keeps_a_faster_head_on_pair_apart():
    """At 0.75-1.5 m/s each the 0.5 s horizon alone lets the pair touch (0.21-0.23 m);
    built 0.15 s ahead (``lead``) the half-spaces start filtering farther away and keep
    it apart at every speed (0.35-0.38 m); 0.25 s ahead, the committed model's, keeps it
    apart at 0.75 m/s (0.36 m) and closer to it at 1-1.5 m/s (0.27-0.28 m: within 0.25
    s of meeting, the pair looks as if it had passed)."""
    for speed in (0.75, 1.0, 1.5):
        plain, (_, plain_at) = _head_on(ShieldSpec(), speed)
        short, (_, short_at) = _head_on(ShieldSpec(lead=0.15), speed)
        lead, (_, lead_at) = _head_on(ShieldSpec(lead=0.25), speed)
        assert plain < 0.25 and short > 0.34 and lead > 0.27, speed
        assert (lead > 0.30) is (speed < 1.0), speed
        assert plain_at < short_at < lead_at, speed


def test_lead_validates_round_trips_and_builds_the_half_spaces_from_where_uavs_will_be():
    for bad in (-0.1, float("nan"), float("inf"), "0.2", True):
        with pytest.raises(ValueError, match=r"ShieldSpec.lead = .*: must be a finite number "
                           ">= 0"):
            ShieldSpec(lead=bad)
    spec = ShieldSpec(lead=0.25, strong_jet=ShieldSpec(Shape("cylinder", 0.4, 3.0), 1.0))
    assert ShieldSpec.from_dict(spec.to_dict()) == spec
    assert spec.to_dict()["lead"] == 0.25 and "lead" not in spec.to_dict()["strong_jet"]
    assert "lead" not in ShieldSpec().to_dict()  # older entries stay as they were
    cfg, state = _pair(1.0)
    wish = np.array([[[0.6, 0.1, 0.0], [-0.6, 0.0, 0.05]]])
    lead, plain = ShieldSpec(lead=0.25), ShieldSpec()
    # a still pair is where it will be: bit for bit the plain shield
    np.testing.assert_array_equal(shield_actions(cfg, state, wish, lead),
                                  shield_actions(cfg, state, wish, plain))
    # closing at 0.8 m/s from 1 m: the half-spaces of the pair moved on by 0.25 s
    vel = np.array([[[0.4, 0.0, 0.0], [-0.4, 0.0, 0.0]]])
    moving = replace(state, uav=replace(state.uav, vel=vel))
    on = replace(moving, uav=replace(moving.uav, pos=moving.uav.pos + 0.25 * vel))
    np.testing.assert_array_equal(shield_actions(cfg, moving, wish, lead),
                                  shield_actions(cfg, on, wish, plain))
    assert not np.allclose(shield_actions(cfg, moving, wish, lead),
                           shield_actions(cfg, moving, wish, plain))


def test_the_shield_needs_acceleration_actions():
    cfg, state = _pair(6.0)
    vel_cfg = cfg.replace(action_type="velocity")
    with pytest.raises(ValueError, match="action_type = 'velocity'"):
        shield_actions(vel_cfg, state, np.zeros(state.uav.pos.shape), ShieldSpec())


def test_committed_shield_model_reads_its_shield_and_flies_the_network_away_from_others():
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy
    from dwenv.models import resolve

    assert resolve("distilled_sets_shield").read_bytes() == resolve("distilled_sets").read_bytes()
    shielded, plain = SB3Policy("distilled_sets_shield"), SB3Policy("distilled_sets_handover_yield")
    assert shielded.shield == ShieldSpec(Shape("sphere", 0.35), 0.5, 2.0, 10)
    assert plain.shield is None and shielded.handover == plain.handover
    with pytest.raises(ValueError, match="SB3Policy shield = 0.35"):
        SB3Policy("distilled_sets_handover_yield", shield=0.35)
    cfg = EnvConfig(scenario="paper")
    state = engine.reset(cfg, [np.random.default_rng(300000)])
    for p in (shielded, plain):
        p.reset(cfg, state)
    a, b = shielded.act(cfg, state), plain.act(cfg, state)
    # the shield filters the network's own actions, before the handover's blend: where
    # it leaves them alone the two models fly the same, bit for bit, and elsewhere not
    net = SB3Policy("distilled_sets")
    net.reset(cfg, state)
    own = net.act(cfg, state)
    kept = (shield_actions(cfg, state, own, shielded.shield) == own).all(axis=-1)[0]
    assert 0 < kept.sum() < kept.size
    np.testing.assert_array_equal(a[0, kept], b[0, kept])
    assert not np.array_equal(a[0, ~kept], b[0, ~kept])


def test_committed_strong_jet_model_is_the_shield_model_under_the_measured_jet():
    """distilled_sets_shield_strong flies distilled_sets_shield bit for bit where the
    downwash cannot out-push the vehicle, and its tall cylinder where it can."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy

    strong, shield = SB3Policy("distilled_sets_shield_strong"), SB3Policy("distilled_sets_shield")
    assert strong.shield == ShieldSpec(strong_jet=ShieldSpec(Shape("cylinder", 0.4, 3.0), 1.0))
    assert strong.handover == shield.handover and strong.residual is None
    literal = {"force_model": "paper", "overlap": "paper", "torque_model": "paper",
               "torque_sign": "paper"}
    for params, same in (({}, True), (literal, False)):
        cfg = EnvConfig.from_kwargs(scenario="paper", downwash_params=params)
        state = engine.reset(cfg, [np.random.default_rng(300000)])
        for p in (strong, shield):
            p.reset(cfg, state)
        for _ in range(3):
            a, b = strong.act(cfg, state), shield.act(cfg, state)
            assert np.array_equal(a, b) is same
            state = engine.step(cfg, state, a, reward_fn=no_reward)[0]


def test_committed_leading_model_keeps_a_pair_apart_its_base_collides():
    """distilled_sets_shield_comp_yield_lead is distilled_sets_shield_comp_yield with
    the shield's half-spaces built 0.25 s ahead: the same entries otherwise, its
    strong-jet shield unchanged (so under the paper profile the two fly the same, bit
    for bit), and on validation episode seed 100101 it keeps a travelling UAV (17,
    closing at 1.7 m/s) off a hovering one (9) that its base collides with at 1.95 s."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy

    lead, base = SB3Policy("distilled_sets_shield_comp_yield_lead"), SB3Policy(
        "distilled_sets_shield_comp_yield")
    assert lead.shield == replace(base.shield, lead=0.25) and lead.shield.strong_jet.lead == 0
    assert (lead.handover, lead.compensation, lead.goal_yield) == (
        base.handover, base.compensation, base.goal_yield)
    literal = {"force_model": "paper", "overlap": "paper", "torque_model": "paper",
               "torque_sign": "paper"}
    cfg = EnvConfig.from_kwargs(scenario="paper", downwash_params=literal)
    state = engine.reset(cfg, [np.random.default_rng(300000)])
    for p in (lead, base):
        p.reset(cfg, state)
    for _ in range(3):
        a = lead.act(cfg, state)
        np.testing.assert_array_equal(a, base.act(cfg, state))
        state = engine.step(cfg, state, a, reward_fn=no_reward)[0]

    def fly(policy, steps):
        cfg = EnvConfig()
        state = engine.reset(cfg, [np.random.default_rng(100101)])
        policy.reset(cfg, state)
        for _ in range(steps):
            if state.done[0]:
                break
            state = engine.step(cfg, state, policy.act(cfg, state), reward_fn=no_reward)[0]
        return state

    hit = fly(base, 250)
    assert hit.done[0] and hit.steps[0] == 195 and hit.collided[0].nonzero()[0].tolist() == [9, 17]
    kept = fly(lead, 250)
    assert not kept.done[0] and not kept.collided[0].any()


def test_a_leading_shield_finds_the_same_neighbours_through_the_state_lists():
    """From GRID_FROM UAVs on ORCA takes its neighbours from the state's kept lists
    (``neighbor_memo``); queried at the led positions, between queries at the present
    ones, they give the actions the search without lists gives."""
    cfg = EnvConfig.from_kwargs(scenario="swarm", scenario_params={"n": 200, "spacing": 0.5})
    state = engine.reset(cfg, [np.random.default_rng(0)])
    rng = np.random.default_rng(1)
    state = replace(state, uav=replace(state.uav, vel=rng.uniform(-1, 1, state.uav.pos.shape)))
    wish = rng.uniform(-1, 1, state.uav.pos.shape)
    lead = ShieldSpec(lead=0.25)
    listed = shield_actions(cfg, state, wish, lead)
    plain = shield_actions(cfg, state, wish, ShieldSpec())
    again = shield_actions(cfg, state, wish, lead)
    alone = shield_actions(cfg, replace(state, neighbor_memo=None), wish, lead)
    assert state.neighbor_memo.queries > 0
    np.testing.assert_array_equal(listed, alone)
    np.testing.assert_array_equal(again, alone)
    assert not np.array_equal(listed, plain) and (listed != wish).any(axis=-1).sum() > 100


_LITERAL = {"force_model": "paper", "overlap": "paper", "torque_model": "paper",
            "torque_sign": "paper"}
_TALL = Shape("cylinder", 0.4, 3.0)


def test_sized_for_validates_round_trips_and_keeps_the_reference_vehicles_floats():
    with pytest.raises(ValueError, match=r"ShieldSpec.sized_for = 'bee': must be None or one "
                       r"of \['crazyflie', 'crazyflie_large', 'paper'\]"):
        ShieldSpec(sized_for="bee")
    with pytest.raises(ValueError, match=r"ShieldSpec.sized_for = \['paper'\]: must be None"):
        ShieldSpec(sized_for=["paper"])
    spec = ShieldSpec(strong_jet=ShieldSpec(_TALL, tau=1.0, sized_for="paper"))
    assert ShieldSpec.from_dict(spec.to_dict()) == spec
    assert "sized_for" not in ShieldSpec().to_dict()  # older entries stay as they were
    # the paper vehicle alone: the shape itself, and the shield's floats bit for bit
    start = [[0.0, 0.0, 1.0], [0.2, 0.0, 1.6]]
    cfg = EnvConfig(start=start, goal=start, downwash_params=_LITERAL)
    assert cfg.sized_shape(_TALL, "paper") is _TALL
    state = engine.reset(cfg, [np.random.default_rng(0)])
    close = np.array([[[0.1, 0.0, 0.2], [0.0, 0.1, -0.2]]])
    plain = shield_actions(cfg, state, close, ShieldSpec(_TALL, tau=1.0))
    assert not np.array_equal(plain, close)
    np.testing.assert_array_equal(shield_actions(cfg, state, close, spec), plain)


def test_a_sized_shape_scales_with_the_bodies_and_with_how_deep_each_jet_reaches():
    """One other vehicle: the radius by r_uav / r_ref exactly, a cylinder's height by its
    jet reach over the reference's (under the literal law, the same ratio to 1e-4); a
    mixed fleet: one cylinder per pair, R[a, b] / R_ref of the reference's half-height
    below a and R[b, a] / R_ref above it, the same set seen from either UAV."""
    from dwenv.physics.downwash import pair_reach
    from dwenv.physics.vehicles import get_vehicle

    ref = get_vehicle("paper")
    large = EnvConfig(vehicle="crazyflie_large", downwash_params=_LITERAL)
    r = get_vehicle("crazyflie_large").r_uav
    got = large.sized_shape(_TALL, "paper")
    assert got.kind == "cylinder" and got.r_alpha == 0.4 * ((r + r) / (2 * ref.r_uav))
    reach = [pair_reach(large.downwash_params, v, v, large.a_max, large.quad.g)
             for v in (get_vehicle("crazyflie_large"), ref)]
    assert got.h_alpha == pytest.approx(3.0 * reach[0] / reach[1], rel=1e-12)
    assert got.h_alpha == pytest.approx(3.0 * r / ref.r_uav, rel=1e-4)
    ball = large.sized_shape(Shape("sphere", 0.35), "paper")
    grow = (r + r) / (2 * ref.r_uav)  # the contact distances' ratio
    assert (ball.kind, ball.r_alpha, ball.h_alpha) == ("sphere", 0.35 * grow, 1.2)
    assert large.sized_shape(_TALL, "paper") is got  # built once per config and shape

    mixed = EnvConfig(vehicle="paper", fleet={"paper": 0.5, "crazyflie_large": 0.5},
                      downwash_params=_LITERAL)
    pc = mixed.sized_shape(_TALL, "paper")
    assert pc.names == ("paper", "crazyflie_large") and pc.kind.tolist() == [0] * 10 + [1] * 10
    assert (pc.radius[0, 0], pc.half_height[0, 0], pc.offset[0, 0]) == (0.4, 1.5, 0.0)
    np.testing.assert_array_equal(pc.radius, pc.radius.T)
    np.testing.assert_array_equal(pc.half_height, pc.half_height.T)
    np.testing.assert_array_equal(pc.offset, -pc.offset.T)
    deep = pc.reach[0, 1] / pc.reach[0, 0]  # 1 kg over 67 g, against 1 kg over 1 kg
    assert deep > 2.0
    assert pc.offset[0, 1] - pc.half_height[0, 1] == pytest.approx(-1.5 * deep)
    assert pc.offset[0, 1] + pc.half_height[0, 1] == pytest.approx(
        1.5 * pc.reach[1, 0] / pc.reach[0, 0])
    assert pc.radius[0, 1] == pytest.approx(0.4 * (ref.r_uav + r) / (2 * ref.r_uav))
    for bad in (0.4, [0.4]):
        with pytest.raises(ValueError, match=r"shape = \[?0.4\]?: must be a dwenv.Shape"):
            mixed.sized_shape(bad, "paper")
    for bad in ("bee", ["paper"]):
        with pytest.raises(ValueError, match=r"reference = .*: must be one of"):
            mixed.sized_shape(_TALL, bad)


def test_orca_with_uniform_pair_shapes_is_orca_with_that_shape_bit_for_bit():
    from dwenv.baselines.orca import orca_velocities
    from dwenv.config import PairColumns

    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 1.5, (2, 8, 3))
    vel = rng.uniform(-1, 1, (2, 8, 3))
    pref = rng.uniform(-1, 1, (2, 8, 3))
    for shape in (Shape("cylinder", 0.4, 1.0), Shape("sphere", 0.35)):
        full = np.full((2, 2), 1.0)
        pc = PairColumns(kind=np.array([0, 1] * 4), radius=full * shape.r_alpha,
                         half_height=full * shape.half_height, offset=full * 0.0,
                         reach=full, names=("a", "b"))
        want = orca_velocities(pos, vel, pref, shape, 2.0, 1.0, 1.0)
        got = orca_velocities(pos, vel, pref, Shape(shape.kind, 9.0, 9.0), 2.0, 1.0, 1.0,
                              shape_pairs=pc)
        for w, g in zip(want, got, strict=True):
            np.testing.assert_array_equal(g, w)
    with pytest.raises(ValueError, match="shape_pairs are for 8 UAVs: expected 4"):
        orca_velocities(pos[:, :4], vel[:, :4], pref[:, :4], shape, 2.0, 1.0, 1.0,
                        shape_pairs=pc)
    with pytest.raises(ValueError, match="shape_pairs is a Shape: must be a"):
        orca_velocities(pos, vel, pref, shape, 2.0, 1.0, 1.0, shape_pairs=shape)


def test_a_sized_strong_shield_lets_small_vehicles_pass_beside_a_jet_they_can_pass():
    """Two crazyflie_large under the literal law, 0.3 m apart sideways and 1 m apart in
    height, holding still: inside the paper vehicle's 0.4 m x 3.0 m cylinder (the shield
    moves them), outside the one sized for them (0.24 m x 1.80 m: left alone); and
    in a mixed fleet the pair's own cylinder is flown (a UAV 0.3 m beside a paper
    vehicle's jet, 1.2 m below it, is inside that pair's 0.32 m x 1.95 m deep column)."""
    start = [[0.0, 0.0, 1.0], [0.3, 0.0, 2.0]]
    cfg = EnvConfig(vehicle="crazyflie_large", start=start, goal=start,
                    downwash_params=_LITERAL)
    assert cfg.strong_downwash
    state = engine.reset(cfg, [np.random.default_rng(0)])
    still = np.zeros((1, 2, 3))
    plain = ShieldSpec(strong_jet=ShieldSpec(_TALL, tau=1.0))
    sized = ShieldSpec(strong_jet=ShieldSpec(_TALL, tau=1.0, sized_for="paper"))
    assert not np.array_equal(shield_actions(cfg, state, still, plain), still)
    np.testing.assert_array_equal(shield_actions(cfg, state, still, sized), still)
    start = [[0.0, 0.0, 1.0], [0.3, 0.0, 2.2]]
    mixed = EnvConfig(vehicle="paper", fleet=["crazyflie_large", "paper"], start=start,
                      goal=start, downwash_params=_LITERAL)
    state = engine.reset(mixed, [np.random.default_rng(0)])
    moved = shield_actions(mixed, state, still, sized)
    assert not np.array_equal(moved, still)
    small = dict(vehicle="crazyflie_large", fleet=["crazyflie_large", "crazyflie"],
                 start=start, goal=start, downwash_params=_LITERAL)
    state = engine.reset(EnvConfig(**small), [np.random.default_rng(0)])
    np.testing.assert_array_equal(shield_actions(EnvConfig(**small), state, still, sized),
                                  still)


def test_committed_sized_model_is_model_a_bit_for_bit_on_the_paper_vehicle():
    """distilled_sets_shield_comp_yield_lead_brake_sized is model (a) with its strong-jet
    shield sized for the vehicles flown: every other entry the same, and on the paper
    vehicle under the literal law (where that shield flies) the same actions, step by
    step; on crazyflie_large the shield it flies is 0.24 m by 1.80 m."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy
    from dwenv.shield import ShieldSpec

    sized = SB3Policy("distilled_sets_shield_comp_yield_lead_brake_sized")
    base = SB3Policy("distilled_sets_shield_comp_yield_lead_brake")
    assert sized.shield == replace(base.shield, strong_jet=replace(
        base.shield.strong_jet, sized_for="paper"))
    assert (sized.handover, sized.compensation, sized.goal_yield, sized.braking) == (
        base.handover, base.compensation, base.goal_yield, base.braking)
    cfg = EnvConfig(downwash_params=_LITERAL)
    assert cfg.strong_downwash
    states = [engine.reset(cfg, [np.random.default_rng(100100)]) for _ in range(2)]
    for policy, state in zip((sized, base), states, strict=True):
        policy.reset(cfg, state)
    pos = states[0].uav.pos[0]
    assert _TALL.contains(pos[:, None] - pos[None]).any()  # pairs the tall shield keeps apart
    for _ in range(60):
        acts = [p.act(cfg, s) for p, s in zip((sized, base), states, strict=True)]
        np.testing.assert_array_equal(acts[0], acts[1])
        states = [engine.step(cfg, s, a, reward_fn=no_reward)[0]
                  for s, a in zip(states, acts, strict=True)]
    small = EnvConfig(vehicle="crazyflie_large", downwash_params=_LITERAL)
    spec = sized.shield.for_config(small)
    assert isinstance(spec, ShieldSpec)
    got = small.sized_shape(spec.shape, spec.sized_for)
    assert (round(got.r_alpha, 3), round(got.h_alpha, 2)) == (0.24, 1.80)


def test_a_mixed_fleet_is_strong_where_any_vehicles_jet_out_pushes_another():
    """Under the measured jet no vehicle out-pushes its own kind, but a paper vehicle
    out-pushes a crazyflie_large (2.83 m down) and a crazyflie_large a crazyflie (0.30
    m): those fleets fly a shield's strong_jet; a fleet of two close vehicles does not."""
    from dwenv.physics.vehicles import get_vehicle

    spec = ShieldSpec(strong_jet=ShieldSpec(_TALL, tau=1.0))
    for fleet in ({"paper": 0.5, "crazyflie_large": 0.5},
                  {"crazyflie_large": 0.5, "crazyflie": 0.5}):
        cfg = EnvConfig(vehicle=next(iter(fleet)), fleet=fleet)
        assert cfg.strong_downwash and spec.for_config(cfg) is spec.strong_jet
        assert not EnvConfig(vehicle=next(iter(fleet))).strong_downwash
        assert not EnvConfig(vehicle=next(iter(fleet)), fleet=fleet,
                             downwash=False).strong_downwash
    twin = replace(get_vehicle("paper"), name="paper_light", mass=0.9)  # 1.1x: 3.9 m/s^2
    cfg = EnvConfig(vehicle="paper", fleet=[get_vehicle("paper"), twin] * 10)
    assert not cfg.strong_downwash and spec.for_config(cfg) is spec


def test_orca_with_a_pair_override_flies_its_region_for_the_pairs_it_names_only():
    """PairOverride: naming no pair changes nothing bit for bit; naming every pair is
    ORCA with its shape and horizon bit for bit (lead 0) and from positions lead s on
    (to rounding); naming one pair of vehicles changes only the UAVs of such pairs; bad
    tables are refused by name."""
    from dwenv.baselines.orca import PairOverride, orca_velocities

    rng = np.random.default_rng(5)
    pos = rng.uniform(0, 1.2, (2, 8, 3))
    vel = rng.uniform(-1, 1, (2, 8, 3))
    pref = rng.uniform(-1, 1, (2, 8, 3))
    main, tall = Shape("sphere", 0.35), Shape("cylinder", 0.4, 1.6)
    kind = np.array([0, 1] * 4)
    base = orca_velocities(pos, vel, pref, main, 2.0, 0.5, 0.5)
    none = PairOverride(use=np.zeros((2, 2), bool), shape=tall, tau=1.0, kind=kind)
    for w, g in zip(base, orca_velocities(pos, vel, pref, main, 2.0, 0.5, 0.5,
                                          override=none), strict=True):
        np.testing.assert_array_equal(g, w)
    every = replace(none, use=np.ones((2, 2), bool))
    want = orca_velocities(pos, vel, pref, tall, 2.0, 1.0, 1.0)
    for w, g in zip(want, orca_velocities(pos, vel, pref, main, 2.0, 0.5, 0.5,
                                          override=every), strict=True):
        np.testing.assert_array_equal(g, w)
    led = orca_velocities(pos + 0.2 * vel, vel, pref, tall, 2.0, 1.0, 1.0)[0]
    got = orca_velocities(pos, vel, pref, main, 2.0, 0.5, 0.5,
                          override=replace(every, lead=0.2))[0]
    np.testing.assert_allclose(got, led, rtol=0, atol=1e-9)
    # two UAVs of vehicle 0 and one of vehicle 1, far apart: only the 0-1 pair is named
    scene = np.array([[[0.0, 0.0, 1.0], [0.1, 0.0, 1.6], [3.0, 0.0, 1.0], [3.1, 0.0, 1.6]]])
    still = np.zeros_like(scene)
    cross = PairOverride(use=np.array([[False, True], [True, False]]), shape=tall, tau=1.0,
                         kind=np.array([0, 0, 0, 1]))
    out = orca_velocities(scene, still, still, main, 2.0, 0.5, 0.5, override=cross)[0]
    np.testing.assert_array_equal(out[0, :2], 0.0)  # 0-0: 0.6 m apart, outside the sphere
    assert np.abs(out[0, 2:]).max() > 0.05  # 0-1: inside the cylinder, pushed apart
    for bad, match in ((dict(use=np.array([[True, True], [False, True]])), "symmetric"),
                       (dict(use=np.ones((2, 3), bool)), "square"),
                       (dict(tau=0.0), "tau"), (dict(lead=np.nan), "lead"),
                       (dict(kind=None), "exactly one of columns")):
        with pytest.raises(ValueError, match=match):
            replace(cross, **bad)
    with pytest.raises(ValueError, match="PairOverride is for 4 UAVs: expected 8"):
        orca_velocities(pos, vel, pref, main, 2.0, 0.5, 0.5, override=cross)
    with pytest.raises(ValueError, match="override is a Shape"):
        orca_velocities(pos, vel, pref, main, 2.0, 0.5, 0.5, override=tall)


def test_strong_pairs_fly_the_strong_shield_only_between_vehicles_that_out_push():
    """ShieldSpec.strong_pairs in the Crazyflie mix under the measured jet, where only
    a crazyflie_large out-pushes a crazyflie: two crazyflie 0.1 m apart sideways and 0.6
    m in height, holding still, are inside the strong cylinder sized for them (moved by
    the shield that flies it for every pair) and outside the 0.35 m sphere (left alone
    with strong_pairs); a crazyflie_large over a crazyflie there is moved either way.
    Where every pair is strong (one vehicle, the literal law) it changes nothing."""
    sized = ShieldSpec(lead=0.25, strong_jet=ShieldSpec(_TALL, tau=1.0, sized_for="paper"))
    pairs = replace(sized, strong_pairs=True)
    assert ShieldSpec.from_dict(pairs.to_dict()) == pairs
    assert "strong_pairs" not in sized.to_dict()
    with pytest.raises(ValueError, match="strong_pairs = 1: must be True or False"):
        ShieldSpec(strong_jet=ShieldSpec(), strong_pairs=1)
    with pytest.raises(ValueError, match="strong_pairs = True needs a strong_jet"):
        ShieldSpec(strong_pairs=True)
    still = np.zeros((1, 2, 3))
    start = [[0.0, 0.0, 1.0], [0.1, 0.0, 1.6]]
    for fleet, moved_by_pairs in ((["crazyflie", "crazyflie", "crazyflie_large"], False),
                                  (["crazyflie", "crazyflie_large", "crazyflie"], True)):
        far = [[5.0, 5.0, 1.0]]  # the fleet's third vehicle, out of everyone's way
        cfg = EnvConfig(vehicle="crazyflie_large", fleet=fleet, start=start + far,
                        goal=start + far)
        assert cfg.strong_downwash and cfg.strong_pairs.tolist() == [[False, True],
                                                                     [True, False]]
        assert pairs.for_config(cfg) is pairs and sized.for_config(cfg) is sized.strong_jet
        assert pairs.pair_override(cfg) is pairs.pair_override(cfg)  # built once a config
        state = engine.reset(cfg, [np.random.default_rng(0)])
        hold = np.zeros((1, 3, 3))
        assert not np.array_equal(shield_actions(cfg, state, hold, sized), hold)
        got = shield_actions(cfg, state, hold, pairs)
        assert np.array_equal(got, hold) != moved_by_pairs
    for cfg in (EnvConfig(downwash_params=_LITERAL, start=start, goal=start),
                EnvConfig(vehicle="crazyflie_large", fleet=["crazyflie_large", "crazyflie"],
                          downwash_params=_LITERAL, start=start, goal=start)):
        assert cfg.strong_pairs is None or cfg.strong_pairs.all()
        assert pairs.pair_override(cfg) is None
        state = engine.reset(cfg, [np.random.default_rng(0)])
        np.testing.assert_array_equal(shield_actions(cfg, state, still, pairs),
                                      shield_actions(cfg, state, still, sized))
    assert EnvConfig(vehicle="crazyflie_large", fleet=["crazyflie_large", "crazyflie"],
                     downwash=False, start=start, goal=start).strong_pairs is None


def _fly_alike(policies, cfg, steps=30, seed=100100):
    """Fly two policies from one episode of ``cfg`` for ``steps`` steps, asserting the
    same actions at every step; returns their last states."""
    states = [engine.reset(cfg, [np.random.default_rng(seed)]) for _ in policies]
    for policy, state in zip(policies, states, strict=True):
        policy.reset(cfg, state)
    for _ in range(steps):
        acts = [p.act(cfg, s) for p, s in zip(policies, states, strict=True)]
        np.testing.assert_array_equal(acts[0], acts[1])
        states = [engine.step(cfg, s, a, reward_fn=no_reward)[0]
                  for s, a in zip(states, acts, strict=True)]
    return states


def _same_layers_but(new, base, **observation):
    """``new`` flies ``base``'s layers, with ``observation`` added to its observation
    settings."""
    assert new.observation == {**base.observation, **observation}
    assert (new.shield, new.handover, new.compensation, new.goal_yield, new.braking) == (
        base.shield, base.handover, base.compensation, base.goal_yield, base.braking)


def _first_actions(policies, cfg):
    """Each policy's first action on one episode of ``cfg``."""
    states = [engine.reset(cfg, [np.random.default_rng(0)]) for _ in policies]
    for policy, state in zip(policies, states, strict=True):
        policy.reset(cfg, state)
    return [p.act(cfg, s) for p, s in zip(policies, states, strict=True)]


def test_committed_pairs_model_is_the_sized_model_with_strong_pairs():
    """distilled_sets_shield_comp_yield_lead_brake_sized_pairs: the sized model's entries
    with strong_pairs on its shield; in the Crazyflie mix under the measured jet it flies
    the strong cylinder for the mixed pairs alone, and where every pair is strong (the
    literal law) the same actions as the sized model, step by step."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy

    pairs = SB3Policy("distilled_sets_shield_comp_yield_lead_brake_sized_pairs")
    sized = SB3Policy("distilled_sets_shield_comp_yield_lead_brake_sized")
    assert pairs.shield == replace(sized.shield, strong_pairs=True)
    assert (pairs.handover, pairs.compensation, pairs.goal_yield, pairs.braking) == (
        sized.handover, sized.compensation, sized.goal_yield, sized.braking)
    mix = dict(vehicle="crazyflie_large", fleet={"crazyflie_large": 0.5, "crazyflie": 0.5})
    override = pairs.shield.pair_override(EnvConfig(**mix))
    assert override.use.tolist() == [[False, True], [True, False]] and override.lead == -0.25
    assert pairs.shield.pair_override(EnvConfig(**mix)) is not override  # per config
    cfg = EnvConfig(**mix, downwash_params=_LITERAL)
    assert cfg.strong_pairs.all() and pairs.shield.pair_override(cfg) is None
    _fly_alike((pairs, sized), cfg)


def test_committed_capped_model_reads_its_altitude_capped_at_4_m():
    """distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped: the per-pair model
    with ``altitude_cap = 4`` among its observation settings; below 4 m the same actions
    step by step, above it a different reading of the same state."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy

    capped = SB3Policy("distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped")
    pairs = SB3Policy("distilled_sets_shield_comp_yield_lead_brake_sized_pairs")
    _same_layers_but(capped, pairs, altitude_cap=4.0)
    cfg = EnvConfig()  # the paper scenario: every UAV below 2 m
    states = _fly_alike((capped, pairs), cfg)
    # the same scene 6 m higher: the capped model reads 4 m where the other reads 7-8 m
    start = np.asarray(states[0].uav.pos[0]) + [0.0, 0.0, 6.0]
    high = EnvConfig(start=start.tolist(), goal=(start + [1.0, 0.0, 0.0]).tolist())
    acts = _first_actions((capped, pairs), high)
    assert not np.array_equal(acts[0], acts[1])


def test_committed_goal_capped_model_reads_its_goal_within_6_m():
    """distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal: the capped
    model with ``goal_cap = 6`` among its observation settings; with every goal within 6
    m the same actions step by step, with a goal 15 m away a different reading."""
    pytest.importorskip("stable_baselines3")
    from dwenv.learned import SB3Policy

    goal = SB3Policy("distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal")
    capped = SB3Policy("distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped")
    _same_layers_but(goal, capped, goal_cap=6.0)
    states = _fly_alike((goal, capped), EnvConfig())  # the paper scenario: goals < 6 m
    start = np.asarray(states[0].uav.pos[0])
    far = EnvConfig(start=start.tolist(), goal=(start + [15.0, 0.0, 0.0]).tolist())
    acts = _first_actions((goal, capped), far)
    assert not np.array_equal(acts[0], acts[1])


def test_committed_governed_model_is_the_goal_capped_model_with_a_far_speed_governor():
    """..._capped_goal_governed: the capped-goal entry's layers and observation plus a
    speed governor of 2.5 m/s beyond 6 m of the goal; on the paper scenario (every goal
    within 6 m) the same actions step by step, with a goal 15 m away and a UAV already
    flying toward it at 4 m/s a slower command."""
    pytest.importorskip("stable_baselines3")
    from dwenv.governor import SpeedGovernor
    from dwenv.learned import SB3Policy

    governed = SB3Policy(
        "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal_governed")
    goal = SB3Policy("distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal")
    _same_layers_but(governed, goal)
    assert goal.governor is None
    assert governed.governor == SpeedGovernor(limit=2.5, gain=5.0, beyond=6.0)
    _fly_alike((governed, goal), EnvConfig())  # the paper scenario: goals < 6 m
    cfg = EnvConfig(start=[[0.0, 0.0, 2.0], [5.0, 5.0, 2.0]],
                    goal=[[15.0, 0.0, 2.0], [5.0, 5.0, 2.0]], max_time=60.0)
    states = [engine.reset(cfg, [np.random.default_rng(0)]) for _ in range(2)]
    fast = np.zeros((1, 2, 3))
    fast[0, 0, 0] = 4.0
    states = [replace(s, uav=replace(s.uav, vel=fast)) for s in states]
    for policy, state in zip((governed, goal), states, strict=True):
        policy.reset(cfg, state)
    acts = [p.act(cfg, s) for p, s in zip((governed, goal), states, strict=True)]
    assert acts[0][0, 0, 0] < acts[1][0, 0, 0]  # the governed UAV slows along x
    np.testing.assert_array_equal(acts[0][0, 1], acts[1][0, 1])  # the one at its goal


def test_committed_floor_model_is_the_governed_model_with_a_ground_barrier():
    """..._governed_floor: the governed entry's layers and observation plus a ground
    barrier (floor 0.3 m, rate 2 /s); high above the ground the same actions step by
    step, and a UAV diving at 1 m/s 0.6 m up commanded to climb."""
    pytest.importorskip("stable_baselines3")
    from dwenv.floor import GroundBarrier
    from dwenv.learned import SB3Policy

    name = "distilled_sets_shield_comp_yield_lead_brake_sized_pairs_capped_goal_governed"
    floor = SB3Policy(name + "_floor")
    governed = SB3Policy(name)
    _same_layers_but(floor, governed)
    assert floor.governor == governed.governor and governed.ground_barrier is None
    assert floor.ground_barrier == GroundBarrier(floor=0.3, rate=2.0)
    # an episode of the paper scenario lifted 3 m: nobody near the floor
    cfg = EnvConfig()
    states = []
    for policy in (floor, governed):
        s = engine.reset(cfg, [np.random.default_rng(100100)])
        up = np.array([0.0, 0.0, 3.0])
        s = replace(s, uav=replace(s.uav, pos=s.uav.pos + up), start=s.start + up,
                    goal=s.goal + up)
        policy.reset(cfg, s)
        states.append(s)
    for _ in range(30):
        acts = [p.act(cfg, s) for p, s in zip((floor, governed), states, strict=True)]
        np.testing.assert_array_equal(acts[0], acts[1])
        states = [engine.step(cfg, s, a, reward_fn=no_reward)[0]
                  for s, a in zip(states, acts, strict=True)]
    cfg = EnvConfig(start=[[0.0, 0.0, 0.6], [5.0, 5.0, 2.0]],
                    goal=[[2.0, 0.0, 0.6], [5.0, 5.0, 2.0]])
    states = [engine.reset(cfg, [np.random.default_rng(0)]) for _ in range(2)]
    diving = np.zeros((1, 2, 3))
    diving[0, 0, 2] = -1.0
    states = [replace(s, uav=replace(s.uav, vel=diving)) for s in states]
    for policy, state in zip((floor, governed), states, strict=True):
        policy.reset(cfg, state)
    acts = [p.act(cfg, s) for p, s in zip((floor, governed), states, strict=True)]
    # the barrier's bound: 2 x 2 x 1 - 4 x 0.3 = 2.8 m/s^2 up (no push felt yet)
    assert acts[0][0, 0, 2] * cfg.a_max == pytest.approx(max(2.8, acts[1][0, 0, 2] * cfg.a_max))
    np.testing.assert_array_equal(acts[0][0, 1], acts[1][0, 1])  # hovering high: the same
