"""Each scenario's invariants: counts, placement, separation, goals, seeding."""

from __future__ import annotations

import numpy as np
import pytest

from dwenv.scenarios import (
    Fig4Scenario,
    PaperScenario,
    RandomScenario,
    StackScenario,
    SwapScenario,
    make_scenario,
    place_separated,
)


def pairwise_min(p):
    d = np.linalg.norm(p[:, None] - p[None], axis=-1)
    d[np.diag_indices(len(p))] = np.inf
    return d.min()


def pairwise_min_horizontal(p):
    d = np.linalg.norm(p[:, None, :2] - p[None, :, :2], axis=-1)
    d[np.diag_indices(len(p))] = np.inf
    return d.min()


@pytest.mark.parametrize("side", ["x", "random"])
def test_paper_scenario(side):
    sc = PaperScenario(side=side)
    rng = np.random.default_rng(0)
    for _ in range(50):
        s = sc.sample(rng)
        assert s.start.shape == (20, 3) and s.hovering.sum() == 10
        np.testing.assert_array_equal(s.start[s.hovering], s.goal[s.hovering])
        for p in (s.start, s.goal):
            assert pairwise_min(p) >= 0.3 - 1e-12
            # no UAV starts or ends inside another's jet column (eq. 9: within 2 r_uav)
            assert pairwise_min_horizontal(p) >= 0.3 - 1e-12
            assert (p[:, 2] >= 1.0).all() and (p[:, 2] <= 2.0).all()
        hov = s.start[s.hovering]
        assert (hov[:, :2] >= -1e-12).all() and (hov[:, :2] <= 2 + 1e-12).all()
        tr = ~s.hovering
        # crossing UAVs start in a 1 m slab before one face and end in one beyond the
        # opposite face: along the crossing axis they travel 2 to 4 m
        axis = np.abs(s.goal[tr] - s.start[tr]).argmax(axis=1)
        assert (axis == axis[0]).all()
        along = np.abs(s.goal[tr, axis[0]] - s.start[tr, axis[0]])
        assert (along >= 2.0 - 1e-12).all() and (along <= 4.0 + 1e-12).all()
        if side == "x":
            assert ((s.start[tr, 0] >= -1) & (s.start[tr, 0] <= 0)).all()
            assert ((s.goal[tr, 0] >= 2) & (s.goal[tr, 0] <= 3)).all()
            assert ((s.start[tr, 1] >= 0) & (s.start[tr, 1] <= 2)).all()


def test_paper_scenario_on_faces_with_stacks():
    """travel_depth=0, jet_clearance=0: the first release's faces, stacks allowed."""
    sc = PaperScenario(travel_depth=0.0, jet_clearance=0.0)
    s = sc.sample(np.random.default_rng(1))
    tr = ~s.hovering
    assert np.allclose(s.start[tr, 0], 0.0) and np.allclose(s.goal[tr, 0], 2.0)
    assert pairwise_min(s.start) >= 0.3 - 1e-12
    stacked = [pairwise_min_horizontal(PaperScenario(travel_depth=0.0, jet_clearance=0.0)
                                       .sample(np.random.default_rng(k)).start) < 0.3
               for k in range(20)]
    assert any(stacked)


def test_paper_scenario_rejects_bad_clearance():
    with pytest.raises(ValueError, match="jet_clearance"):
        PaperScenario(jet_clearance=-0.1)
    with pytest.raises(ValueError, match="travel_depth"):
        PaperScenario(travel_depth=float("nan"))


def test_scenarios_are_seeded():
    for sc in (PaperScenario(), SwapScenario(), StackScenario(), RandomScenario()):
        a = sc.sample(np.random.default_rng(3))
        b = sc.sample(np.random.default_rng(3))
        assert np.array_equal(a.start, b.start) and np.array_equal(a.goal, b.goal)


def test_fig4_scenario():
    s = Fig4Scenario().sample(np.random.default_rng(0))
    np.testing.assert_array_equal(s.start, [[0, 1, 1.8], [1, 1, 1.5]])
    np.testing.assert_array_equal(s.goal, [[2, 1, 1.8], [1, 1, 1.5]])
    assert s.hovering.tolist() == [False, True]


@pytest.mark.parametrize("sphere", [False, True])
def test_swap_goes_antipodal(sphere):
    sc = SwapScenario(n=12, radius=1.2, centre=(0, 0, 2.0), sphere=sphere)
    s = sc.sample(np.random.default_rng(1))
    np.testing.assert_allclose(s.start + s.goal, np.tile([0, 0, 4.0], (12, 1)), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(s.start - [0, 0, 2.0], axis=1), 1.2)
    if not sphere:
        np.testing.assert_allclose(s.start[:, 2], 2.0)
    else:
        assert np.ptp(s.start[:, 2]) > 1.5


def test_stack_layers_cross_over_each_other():
    sc = StackScenario(n_layers=3, per_layer=4, gap=0.4, jitter=0.0)
    s = sc.sample(np.random.default_rng(0))
    assert s.start.shape == (12, 3)
    z = np.unique(np.round(s.start[:, 2], 6))
    np.testing.assert_allclose(np.diff(z), 0.4)
    dx = s.goal[:, 0] - s.start[:, 0]
    np.testing.assert_allclose(dx[:4], 3.0)
    np.testing.assert_allclose(dx[4:8], -3.0)


def test_random_scenario():
    sc = RandomScenario(n=30, size=(3, 3, 1.5), altitude=0.5, min_separation=0.35)
    s = sc.sample(np.random.default_rng(2))
    assert pairwise_min(s.start) >= 0.35 and pairwise_min(s.goal) >= 0.35
    assert (s.start[:, 2] >= 0.5).all() and (s.start[:, 2] <= 2.0).all()


def test_infeasible_placement_fails_fast_with_a_message():
    with pytest.raises(ValueError, match=r"cannot place 50 points 0.5 m apart"):
        place_separated(np.random.default_rng(0), 50, (0, 0, 0), (1, 1, 0), 0.5)


def test_paper_slab_too_small_names_travel_depth():
    # paper_mix at N = 100: the box grows with N, the 1 m slabs beside it only sideways,
    # and 50 travellers 0.3 m apart do not fit in 1 x 3.42 m seen from above
    sc = PaperScenario(n_hover=50, n_travel=50, size=(3.42, 3.42, 1.71))
    with pytest.raises(ValueError, match=r"n_travel = 50 .* travel_depth = 1.0 m x 3.42 m "
                                         r"slab .* holds about 34 .* raise travel_depth"):
        sc.sample(np.random.default_rng(0))
    deep = PaperScenario(n_hover=50, n_travel=50, size=(3.42, 3.42, 1.71), travel_depth=2.0)
    s = deep.sample(np.random.default_rng(0))
    travel = ~s.hovering
    assert pairwise_min_horizontal(s.start[travel]) >= 0.3
    assert (s.start[travel, 0] >= -2.0).all() and (s.start[travel, 0] <= 0.0).all()


def test_make_scenario_names():
    assert make_scenario("swap", n=3).n_uavs == 3
    with pytest.raises(ValueError, match="scenario = 'nope'"):
        make_scenario("nope")
    with pytest.raises(ValueError, match=r"SwapScenario.radius = 3"):
        SwapScenario(radius=3.0, sphere=True, centre=(0, 0, 2.0))


@pytest.mark.parametrize("start, goal", [("grid", "sphere"), ("cube", "wall"), ("wall", "grid")])
def test_swarm_formations_keep_their_spacing_and_are_seeded(start, goal):
    from dwenv.scenarios import SwarmScenario

    sc = SwarmScenario(n=200, spacing=1.2, start=start, goal=goal, jitter=0.1)
    a, b = sc.sample(np.random.default_rng(3)), sc.sample(np.random.default_rng(3))
    assert np.array_equal(a.goal, b.goal) and not a.hovering.any()
    for pts in (a.start, a.goal):
        d = np.linalg.norm(pts[:, None] - pts[None], axis=-1)
        np.fill_diagonal(d, np.inf)
        assert d.min() >= 1.2 * (0.85 if "sphere" in (start, goal) else 1.0) - 2 * 0.1 * 3**0.5
        assert pts[:, 2].min() == pytest.approx(1.0)
    # sorted assignment: the goals are a permutation of the formation, matched in order
    assert sorted(map(tuple, np.round(a.goal, 9))) == sorted(
        map(tuple, np.round(sc.sample(np.random.default_rng(3)).goal, 9)))
    other = sc.sample(np.random.default_rng(4))
    assert not np.array_equal(a.goal, other.goal)  # another episode turns the goal


def test_swarm_refuses_bad_params():
    from dwenv.scenarios import make_scenario

    with pytest.raises(ValueError, match=r"jitter = 0.8: must be in \[0, spacing / 2 = 0.75\)"):
        make_scenario("swarm", jitter=0.8)
    with pytest.raises(ValueError, match=r"jitter = 0.1: .* \(spacing = 0.1; a denser swarm "
                                         r"needs a smaller jitter too\)"):
        make_scenario("swarm", spacing=0.1)  # the default jitter, too wide for it
    assert make_scenario("swarm", spacing=0.1, jitter=0.02).spacing == 0.1
    with pytest.raises(ValueError, match="goal"):
        make_scenario("swarm", goal="helix")
