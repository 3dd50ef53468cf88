"""Downwash force and torque against hand-computed values of the paper's equations."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dwenv.physics import DownwashParams, downwash_effect, jet_acceleration, rotation_matrix

G = 9.81
PAPER = DownwashParams.paper()
DEFAULT = DownwashParams.bounded()  # the pre-calibration default; "jet": test_jet_model.py
JET = DownwashParams()


def two_uavs(top, bottom, att_top=(0.0, 0.0), att_bottom=(0.0, 0.0), thrust=G):
    pos = np.array([[top, bottom]], dtype=float)
    rot = rotation_matrix(np.array([[att_top, att_bottom]], dtype=float))
    return pos, rot, np.full((1, 2), thrust)


def paper_reference(pos, rot, thrust, params):
    """Eqs. 9-13 one pair at a time, written straight from the paper.

    Returns the accelerations and the smallest vertical gap of any hit.
    """
    n = pos.shape[0]
    out = np.zeros((n, 3))
    min_gap = np.inf
    for i in range(n):  # UAV 1, the top one
        for j in range(n):  # UAV 2
            if i == j:
                continue
            d = rot[i].T @ (pos[j] - pos[i])  # eq. 9
            if d[2] < 0 and d[0] ** 2 + d[1] ** 2 <= (2 * params.r_uav) ** 2:
                min_gap = min(min_gap, -d[2])
                a_dw = -25 * params.c_d * params.exposed_area / (2 * math.pi * d[2] ** 2) \
                    * thrust[i]  # eq. 10
                out[j] += a_dw * rot[i] @ np.array([0.0, 0.0, 1.0])  # eqs. 11-13
    return out, min_gap


def test_magnitude_under_hovering_uav_at_paper_gap():
    pos, rot, thrust = two_uavs((1, 1, 1.8), (1, 1, 1.5))
    lin, ang = downwash_effect(pos, rot, thrust, PAPER)
    # eq. 10 by hand: 25 * 1.28 * pi * 0.15^2 / (2 pi 0.3^2) * 9.81 = 0.36 * 9.81 / 0.09
    expected = 25 * 1.28 * 0.15**2 / (2 * 0.09) * G
    assert expected == pytest.approx(39.24)
    np.testing.assert_allclose(lin[0, 1], [0.0, 0.0, -expected], rtol=1e-12)
    np.testing.assert_array_equal(lin[0, 0], 0.0)  # nothing on the UAV above
    np.testing.assert_array_equal(ang, 0.0)  # centred hit: no torque


def test_bounded_force_saturates_at_the_jet_momentum():
    # Under the gap where eq. 10 exceeds T/m (0.6 m here) the push is the thrust itself.
    pos, rot, thrust = two_uavs((1, 1, 1.8), (1, 1, 1.5))
    lin, _ = downwash_effect(pos, rot, thrust, DEFAULT)
    np.testing.assert_allclose(lin[0, 1], [0, 0, -G], rtol=1e-12)
    # Far away it is the paper's law.
    gaps = np.array([0.8, 1.0, 2.0])
    np.testing.assert_allclose(jet_acceleration(gaps, G, DEFAULT),
                               jet_acceleration(gaps, G, PAPER), rtol=1e-12)
    # Bounded everywhere, even at zero gap; continuous at the crossover.
    gaps = np.linspace(1e-9, 3.0, 3001)
    a = jet_acceleration(gaps, G, DEFAULT)
    assert a.max() <= G + 1e-12
    assert np.abs(np.diff(a)).max() < 0.05


def test_near_field_wake_cap_binds_for_large_rotors():
    # With rotors that push a slow, wide wake, the cap is 1/2 c_d A_exert rho v_i^2 (eq. 4).
    p = DownwashParams.bounded(rotor_radius=0.14)
    expected = p.c_d * p.exposed_area / (4 * p.rotor_area) * G
    assert expected < G
    assert jet_acceleration(0.01, G, p) == pytest.approx(expected, rel=1e-12)


def test_paper_overlap_edge_is_two_radii():
    for dx, hit in ((0.299, True), (0.301, False)):
        pos, rot, thrust = two_uavs((1, 1, 1.8), (1 + dx, 1, 1.5))
        lin, _ = downwash_effect(pos, rot, thrust, PAPER)
        assert (lin[0, 1, 2] < 0) == hit


def test_area_overlap_fades_to_zero_at_two_radii():
    fr = []
    for dx in (0.0, 0.1, 0.2, 0.29, 0.3, 0.31):
        pos, rot, thrust = two_uavs((1, 1, 1.8), (1 + dx, 1, 1.5))
        lin, _ = downwash_effect(pos, rot, thrust, replace(PAPER, overlap="area"))
        fr.append(-lin[0, 1, 2])
    full = 25 * 1.28 * 0.15**2 / (2 * 0.09) * G
    assert fr[0] == pytest.approx(full)
    assert all(a > b for a, b in zip(fr[:4], fr[1:4], strict=False))
    # lens area of two r = 0.15 discs 0.2 m apart over pi r^2
    lens = 2 * 0.15**2 * math.acos(0.2 / 0.3) - 0.1 * math.sqrt(4 * 0.15**2 - 0.2**2)
    assert fr[2] == pytest.approx(full * lens / (math.pi * 0.15**2))
    assert fr[4] == 0.0 and fr[5] == 0.0


def test_no_effect_on_uav_above_or_level():
    pos, rot, thrust = two_uavs((1, 1, 1.5), (1, 1, 1.8))
    lin, ang = downwash_effect(pos, rot, thrust, PAPER)
    # UAV 0 is below UAV 1 now: only UAV 0 is hit.
    assert lin[0, 0, 2] < 0
    np.testing.assert_array_equal(lin[0, 1], 0)
    pos, rot, thrust = two_uavs((1, 1, 1.5), (1.1, 1, 1.5))
    lin, _ = downwash_effect(pos, rot, thrust, PAPER)
    np.testing.assert_array_equal(lin, 0)


def test_superposition_of_two_jets():
    pos = np.array([[[1, 1, 1.8], [1.05, 1, 2.1], [1, 1, 1.5]]], dtype=float)
    rot = rotation_matrix(np.zeros((1, 3, 2)))
    thrust = np.full((1, 3), G)
    for params in (PAPER, DEFAULT):
        lin, ang = downwash_effect(pos, rot, thrust, params)
        single = np.zeros_like(lin)
        for src in (0, 1):
            keep = [src, 2]
            l2, a2 = downwash_effect(pos[:, keep], rot[:, keep], thrust[:, keep], params)
            single[0, 2] += l2[0, 1]
        # The bottom UAV (2) feels the sum of both jets; UAV 0 also feels UAV 1's jet.
        np.testing.assert_allclose(lin[0, 2], single[0, 2], rtol=1e-12)
        assert lin[0, 0, 2] < 0


def test_tilted_jet_pushes_along_negative_body_axis():
    att_top = (0.1, -0.25)
    pos, rot, thrust = two_uavs((1, 1, 1.8), (1, 1, 1.5), att_top=att_top)
    # Put the bottom UAV on the top UAV's body axis, 0.3 m down it.
    axis = rot[0, 0, :, 2]
    pos[0, 1] = pos[0, 0] - 0.3 * axis
    lin, _ = downwash_effect(pos, rot, thrust, PAPER)
    expected = 25 * 1.28 * 0.15**2 / (2 * 0.09) * G
    np.testing.assert_allclose(lin[0, 1], -expected * axis, rtol=1e-12)
    assert abs(lin[0, 1, 0]) > 0.2 * expected  # a clear horizontal part
    # With tilt off the same UAV feels a vertical jet.
    lin_v, _ = downwash_effect(pos, rot, thrust, replace(PAPER, tilt=False))
    np.testing.assert_array_equal(lin_v[0, 1, :2], 0.0)


def test_linear_part_equals_eqs_9_to_13_exactly():
    rng = np.random.default_rng(7)
    compared = 0
    while compared < 20:
        n = 8
        pos = rng.uniform([0, 0, 0], [0.6, 0.6, 1.5], size=(n, 3))
        att = rng.uniform(-0.4, 0.4, size=(n, 2))
        rot = rotation_matrix(att)
        thrust = rng.uniform(5, 15, size=n)
        ref, min_gap = paper_reference(pos, rot, thrust, PAPER)
        if not np.isfinite(min_gap) or min_gap < PAPER.z_min:
            continue  # no hit, or one inside the documented singularity guard
        lin, _ = downwash_effect(pos[None], rot[None], thrust[None], PAPER)
        np.testing.assert_allclose(lin[0], ref, rtol=1e-13, atol=0)
        compared += 1


def test_singularity_guard_floors_the_gap():
    pos, rot, thrust = two_uavs((1, 1, 1.8), (1, 1, 1.8 - 0.01))
    lin, _ = downwash_effect(pos, rot, thrust, PAPER)
    expected = 25 * 1.28 * 0.15**2 / (2 * PAPER.z_min**2) * G
    np.testing.assert_allclose(lin[0, 1, 2], -expected, rtol=1e-12)


@pytest.mark.parametrize("model", ["vector", "paper"])
def test_torque_zero_centred_and_growing_with_offset(model):
    params = replace(PAPER, torque_model=model, torque_sign="physical")
    mags = []
    for dy in (0.0, 0.05, 0.1, 0.2):
        pos, rot, thrust = two_uavs((1, 1, 1.8), (1, 1 + dy, 1.5))
        _, ang = downwash_effect(pos, rot, thrust, params)
        mags.append(np.abs(ang[0, 1]).sum())
        np.testing.assert_array_equal(ang[0, 0], 0.0)
    assert mags[0] == 0.0
    assert mags[1] < mags[2] < mags[3]


def test_torque_sign_and_eq17_magnitude():
    # Bottom UAV offset +y from the top one: the jet hits its -y side.
    pos, rot, thrust = two_uavs((1, 1, 1.8), (1, 1.1, 1.5))
    a = 25 * 1.28 * 0.15**2 / (2 * 0.09) * G
    alpha = 2 * 0.1 * a / 0.15**2  # eq. 17 with L = d/2, I = m r^2 / 4
    _, vec = downwash_effect(pos, rot, thrust, replace(PAPER, torque_model="vector",
                                                       torque_sign="physical"))
    # r x F: pushing the -y side down is a positive roll (thrust axis tilts to -y).
    np.testing.assert_allclose(vec[0, 1], [alpha, 0.0], rtol=1e-12, atol=1e-9)
    _, pap = downwash_effect(pos, rot, thrust, PAPER)  # eq. 18 and its sign rule
    np.testing.assert_allclose(pap[0, 1], [-alpha, 0.0], rtol=1e-12)
    _, phys = downwash_effect(pos, rot, thrust, replace(PAPER, torque_sign="physical"))
    np.testing.assert_allclose(phys[0, 1], [alpha, 0.0], rtol=1e-12)
    # Offset +x: r x F gives a negative pitch; the paper's rule a positive one.
    pos, rot, thrust = two_uavs((1, 1, 1.8), (1.1, 1, 1.5))
    _, vec = downwash_effect(pos, rot, thrust, replace(PAPER, torque_model="vector",
                                                       torque_sign="physical"))
    np.testing.assert_allclose(vec[0, 1], [0.0, -alpha], rtol=1e-12, atol=1e-9)
    _, pap = downwash_effect(pos, rot, thrust, PAPER)
    np.testing.assert_allclose(pap[0, 1], [0.0, alpha], rtol=1e-12)


def test_paper_torque_diagonal_uses_sqrt2():
    # beta = 45 deg: eq. 18 puts sqrt(2) alpha on both axes; tau = r x F splits alpha.
    d = 0.1
    pos, rot, thrust = two_uavs((1, 1, 1.8), (1 + d, 1 + d, 1.5))
    a = 25 * 1.28 * 0.15**2 / (2 * 0.09) * G
    alpha = 2 * math.hypot(d, d) * a / 0.15**2
    _, pap = downwash_effect(pos, rot, thrust, PAPER)
    np.testing.assert_allclose(pap[0, 1], [-math.sqrt(2) * alpha, math.sqrt(2) * alpha])
    _, vec = downwash_effect(pos, rot, thrust, replace(PAPER, torque_model="vector",
                                                       torque_sign="physical"))
    np.testing.assert_allclose(vec[0, 1], [alpha / math.sqrt(2), -alpha / math.sqrt(2)])


def test_torque_off_gives_zero():
    pos, rot, thrust = two_uavs((1, 1, 1.8), (1.1, 1.05, 1.5))
    _, ang = downwash_effect(pos, rot, thrust, replace(DEFAULT, torque=False))
    np.testing.assert_array_equal(ang, 0.0)


def test_batch_copies_equal_single():
    rng = np.random.default_rng(3)
    pos = rng.uniform(0, 1, size=(1, 12, 3))
    rot = rotation_matrix(rng.uniform(-0.3, 0.3, size=(1, 12, 2)))
    thrust = rng.uniform(5, 15, size=(1, 12))
    lin1, ang1 = downwash_effect(pos, rot, thrust, DEFAULT)
    k = 5
    lin, ang = downwash_effect(np.repeat(pos, k, 0), np.repeat(rot, k, 0),
                               np.repeat(thrust, k, 0), DEFAULT)
    for b in range(k):
        np.testing.assert_array_equal(lin[b], lin1[0])
        np.testing.assert_array_equal(ang[b], ang1[0])
    # extra leading dims are flattened and restored
    lin2, _ = downwash_effect(np.repeat(pos, 6, 0).reshape(2, 3, 12, 3),
                              np.repeat(rot, 6, 0).reshape(2, 3, 12, 3, 3),
                              np.repeat(thrust, 6, 0).reshape(2, 3, 12), DEFAULT)
    assert lin2.shape == (2, 3, 12, 3)
    np.testing.assert_array_equal(lin2[1, 2], lin1[0])


def test_shape_errors_name_the_argument():
    pos, rot, thrust = two_uavs((1, 1, 1.8), (1, 1, 1.5))
    with pytest.raises(ValueError, match="rot has shape"):
        downwash_effect(pos, rot[..., :2], thrust, DEFAULT)
    with pytest.raises(ValueError, match="thrust_per_mass has shape"):
        downwash_effect(pos, rot, thrust[:, :1], DEFAULT)
    with pytest.raises(ValueError, match="pos has shape"):
        downwash_effect(pos[..., :2], rot, thrust, DEFAULT)


finite = st.floats(-3.0, 3.0, allow_nan=False)
all_models = st.sampled_from([DEFAULT, PAPER, replace(DEFAULT, torque_model="paper"),
                              replace(PAPER, overlap="area", torque_model="vector"), JET,
                              replace(JET, stack_rule="add"), DownwashParams(force_model="gpd"),
                              DownwashParams(force_model="omnidrones")])


@settings(max_examples=80, deadline=None)
@given(st.lists(st.tuples(finite, finite, finite, st.floats(-0.6, 0.6), st.floats(-0.6, 0.6)),
                min_size=2, max_size=7),
       st.floats(0.0, 30.0), st.floats(0.0, 1e-3), all_models)
def test_finite_for_any_finite_state(uavs, thrust, tiny_gap, params):
    arr = np.array(uavs, dtype=float)
    pos = arr[:, :3].copy()
    pos[1] = pos[0] + np.array([0.01, 0.0, -tiny_gap])  # a vertical gap near zero
    rot = rotation_matrix(arr[:, 3:])
    lin, ang = downwash_effect(pos[None], rot[None], np.full((1, len(uavs)), thrust), params)
    assert np.isfinite(lin).all() and np.isfinite(ang).all()


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1), st.integers(2, 9), all_models)
def test_permuting_uavs_permutes_outputs(seed, n, params):
    rng = np.random.default_rng(seed)
    pos = rng.uniform([0, 0, 0], [0.5, 0.5, 1.0], size=(1, n, 3))
    rot = rotation_matrix(rng.uniform(-0.3, 0.3, size=(1, n, 2)))
    thrust = rng.uniform(0, 20, size=(1, n))
    lin, ang = downwash_effect(pos, rot, thrust, params)
    perm = rng.permutation(n)
    lin_p, ang_p = downwash_effect(pos[:, perm], rot[:, perm], thrust[:, perm], params)
    np.testing.assert_allclose(lin_p, lin[:, perm], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(ang_p, ang[:, perm], rtol=1e-12, atol=1e-9)


def test_params_errors_name_field_and_range():
    with pytest.raises(ValueError, match=r"DownwashParams.r_uav = -1.*> 0"):
        DownwashParams(r_uav=-1)
    with pytest.raises(ValueError, match=r"force_model = 'huge'.*\('jet', 'gpd', 'omnidrones', "
                       r"'bounded', 'paper'\)"):
        DownwashParams(force_model="huge")
    with pytest.raises(ValueError, match=r"z_min = 0.5"):
        DownwashParams(z_min=0.5)
    with pytest.raises(ValueError, match=r"tilt = 1.*True or False"):
        DownwashParams(tilt=1)
    assert DownwashParams(r_uav=0.2).exposed_area == pytest.approx(math.pi * 0.04)


def test_jet_hits_matches_where_force_acts():
    rng = np.random.default_rng(5)
    from dwenv.physics import jet_hits

    for params in (DEFAULT, replace(DEFAULT, tilt=False)):
        pos = rng.uniform([0, 0, 0], [0.8, 0.8, 1.5], size=(3, 9, 3))
        rot = rotation_matrix(rng.uniform(-0.3, 0.3, size=(3, 9, 2)))
        hits = jet_hits(pos, rot, params)
        assert hits.shape == (3, 9, 9) and not hits[:, range(9), range(9)].any()
        for i in range(9):
            thrust = np.zeros((3, 9))
            thrust[:, i] = G  # only UAV i blows
            lin, _ = downwash_effect(pos, rot, thrust, params)
            pushed = np.linalg.norm(lin, axis=-1) > 0
            np.testing.assert_array_equal(pushed, hits[:, i, :])
        assert hits.any()


@pytest.mark.parametrize("model", ["jet", "bounded", "paper", "gpd"])
@pytest.mark.parametrize("stack_rule", ["shadow", "add"])
def test_grid_search_equals_all_pairs_bit_for_bit(model, stack_rule):
    """The column grid only skips pairs the exact tests reject and visits the rest in
    index order, so forces and torques equal the all-pairs kernel's to the bit: tilted
    jets, stacked columns (equal depths), a mixed fleet and sparse outliers included."""
    from dwenv.physics.downwash import downwash_effect
    from dwenv.physics.rotation import rotation_matrix

    rng = np.random.default_rng(11)
    base = {"bounded": DownwashParams.bounded(), "paper": DownwashParams.paper()}.get(
        model, DownwashParams(force_model=model))
    params = replace(base, stack_rule=stack_rule) if model == "jet" else base
    for n, tilt in ((80, 0.0), (200, 0.5), (400, 1.2)):
        side = 2.0 * (n / 20) ** (1 / 3)
        pos = rng.uniform([0, 0, 0.5], [side, side, 0.5 + side / 2], size=(3, n, 3))
        pos[:, :10, :2] = pos[:, :1, :2]  # a stack: 10 UAVs in one column
        pos[:, 10:15, 2] = pos[:, 10:11, 2]  # 5 at one height (ties in depth)
        pos[:, -1] = [50.0, -40.0, 30.0]  # one far away (a sparse, wide grid)
        rot = rotation_matrix(rng.uniform(-tilt, tilt, size=(3, n, 2)))
        thrust = rng.uniform(0.0, 20.0, size=(3, n))
        thrust[:, 5] = 0.0
        vehicles = ["crazyflie" if k % 3 else "crazyflie_large" for k in range(n)]
        for veh in (None, vehicles):
            a = downwash_effect(pos, rot, thrust, params, vehicles=veh, search="all_pairs")
            g = downwash_effect(pos, rot, thrust, params, vehicles=veh, search="grid")
            assert np.array_equal(a[0], g[0]) and np.array_equal(a[1], g[1]), (n, tilt, veh)
            assert np.count_nonzero(a[0]) > 0
    with pytest.raises(ValueError, match="search = 'kd': must be one of"):
        downwash_effect(pos, rot, thrust, params, search="kd")


@settings(max_examples=300, deadline=None)
@given(wx=st.floats(-3, 3), wy=st.floats(-3, 3), tilt=st.floats(0, 1.4),
       heading=st.floats(0, 2 * math.pi), big_r=st.floats(0.01, 1.5),
       rb=st.sampled_from([0.0, 0.05, 0.2256, 0.6]), depth_max=st.floats(0.0, 20.0))
def test_depth_interval_holds_every_depth_the_cone_covers(wx, wy, tilt, heading, big_r, rb,
                                                          depth_max):
    """The grid's per-column depth band: every sampled depth at which the cone's reach
    covers the point lies in the returned interval, and its ends are (nearly) covered.

    Called, as the kernel calls it, with the reach widened by a rounding margin: at a
    point exactly on the cone's edge the quadratic's roots and a direct evaluation of
    the distance can disagree in the last bits (found by this test: a tilt of 3e-49 rad
    and a point exactly at the reach, where every depth is covered to rounding and the
    roots give depth 0 alone)."""
    from dwenv.physics.downwash import _depth_interval

    s_tilt = math.sin(tilt)
    hx, hy = s_tilt * math.cos(heading), s_tilt * math.sin(heading)
    wide = big_r + 1e-7 * (1.0 + big_r + depth_max)  # as _cone_candidates' tol
    lo, hi = _depth_interval(wx, wy, hx, hy, hx * hx + hy * hy, wide, rb, depth_max)
    d = np.linspace(0.0, depth_max, 4001)
    gap = np.hypot(wx + d * hx, wy + d * hy) - (big_r + rb * d)
    covered = d[gap <= 0.0]
    if covered.size:
        assert lo - 1e-9 <= covered.min() and covered.max() <= hi + 1e-9
    if lo <= hi:  # no wider than the covered depths (to the sampling's step)
        step = depth_max / 4000 + 1e-9
        for end in (lo, hi):
            g = math.hypot(wx + end * hx, wy + end * hy) - (wide + rb * end)
            assert g <= 1e-9 * (1 + depth_max) + step * (s_tilt + rb)
    else:
        assert covered.size == 0


@pytest.mark.parametrize("model", ["jet", "bounded"])
def test_grid_equals_all_pairs_dense_and_sparse(model):
    """Columns of several UAVs each (a scene ten times the benchmark's density), one UAV
    a column (sparse), tilts near the point where the cone search gives up, sources at
    the scene's edges: the same bits as all pairs."""
    from dwenv.physics.downwash import downwash_effect, jet_hits
    from dwenv.physics.rotation import rotation_matrix

    rng = np.random.default_rng(23)
    params = DownwashParams(force_model=model)
    for n, side, tilt in ((300, 1.5, 0.4), (300, 20.0, 0.4), (200, 3.0, 1.45)):
        pos = rng.uniform([0, 0, 0.2], [side, side, 0.2 + side / 2], size=(2, n, 3))
        pos[:, :4, :2] = [[0.0, 0.0], [side, side], [0.0, side], [side, 0.0]]  # corners
        rot = rotation_matrix(rng.uniform(-tilt, tilt, size=(2, n, 2)))
        thrust = rng.uniform(2.0, 20.0, size=(2, n))
        a = downwash_effect(pos, rot, thrust, params, search="all_pairs")
        g = downwash_effect(pos, rot, thrust, params, search="grid")
        assert np.array_equal(a[0], g[0]) and np.array_equal(a[1], g[1]), (n, side, tilt)
        assert np.count_nonzero(a[0]) > 0
        h = jet_hits(pos, rot, params, search="all_pairs")
        assert np.array_equal(h, jet_hits(pos, rot, params, search="grid"))


def test_jet_hits_grid_equals_all_pairs():
    from dwenv.physics.downwash import jet_hits
    from dwenv.physics.rotation import rotation_matrix

    rng = np.random.default_rng(5)
    for n, tilt in ((100, 0.0), (300, 0.6)):
        pos = rng.uniform([0, 0, 0.5], [4, 4, 2.5], size=(2, n, 3))
        pos[:, :8, :2] = pos[:, :1, :2]
        rot = rotation_matrix(rng.uniform(-tilt, tilt, size=(2, n, 2)))
        for params in (DownwashParams(), replace(DownwashParams(), tilt=False)):
            a = jet_hits(pos, rot, params, search="all_pairs")
            assert a.sum() > 0
            assert np.array_equal(a, jet_hits(pos, rot, params, search="grid"))


def test_stack_order_sorts_hits_by_depth_then_index():
    """The shadow rule's order: by depth, equal depths by UAV index (the order all-pairs
    finds them in), on runs with many ties and on distinct depths, against Python's sort."""
    from dwenv.physics.downwash import _sort_hits

    rng = np.random.default_rng(5)
    for n in (0, 1, 2, 7, 56, 300):
        for depths in (rng.uniform(0.0, 3.0, n), rng.integers(0, 4, n).astype(float)):
            idx = rng.permutation(10 * n + 1)[:n].astype(np.int64)
            order = np.full(n + 3, -1, dtype=np.int64)
            _sort_hits(depths, idx, order, n)
            expected = sorted(range(n), key=lambda k: (depths[k], idx[k]))
            assert order[:n].tolist() == expected
            assert (order[n:] == -1).all()
