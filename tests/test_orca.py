"""ORCA: VO geometry against brute force, the LP against a generic solver, holonomic
safety, the neighbour grid, and agreement with RVO2 (pyrvo) in 2D."""

from __future__ import annotations

import numpy as np
import pytest

import dwenv
from dwenv.baselines.orca import OrcaParams, OrcaPolicy, orca_velocities, preferred_velocity
from dwenv.baselines.orca_lp import solve
from dwenv.baselines.orca_planes import cylinder_signed_distance, sphere_plane
from dwenv.core.neighbors import nearest_within
from dwenv.evaluation import evaluate
from dwenv.shapes import Shape

R, H, TAU = 0.45, 0.6, 0.3
TS = np.linspace(1e-5, TAU, 4001)


def in_vo(p, v, kind, ts=TS):
    """Brute force: does t v enter p + D for some sampled t in (0, tau]?"""
    rel = p[None] - ts[:, None] * v[None]
    if kind == "sphere":
        return bool((np.linalg.norm(rel, axis=1) < R).any())
    return bool(((np.hypot(rel[:, 0], rel[:, 1]) < R) & (np.abs(rel[:, 2]) < H)).any())


def sphere_sd(p, v):
    q = np.zeros((1, 3))
    n = np.zeros((1, 3))
    sphere_plane(*p, *v, R, 1 / TAU, 100.0, 0.0, 0.0, 0.0, q, n, 0)
    return -2 * q[0] @ n[0], n[0]  # u = 2 q (vel_A = 0) and sd = -u.n


def cyl_sd(p, v):
    sd, nx, ny, nz = cylinder_signed_distance(*p, *v, R, H, 1 / TAU, True)
    return sd, np.array([nx, ny, nz])


def random_pairs(kind, count, seed):
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < count:
        p = rng.uniform(-2, 2, 3)
        v = rng.uniform(-5, 5, 3)
        overlapping = (np.linalg.norm(p) <= R) if kind == "sphere" else (
            np.hypot(p[0], p[1]) < R and abs(p[2]) < H)
        if not overlapping:
            out.append((p, v))
    return out


@pytest.mark.parametrize("kind, sd_fn", [("sphere", sphere_sd), ("cylinder", cyl_sd)])
def test_vo_membership_matches_brute_force(kind, sd_fn):
    for p, v in random_pairs(kind, 1500, seed=1):
        sd, _ = sd_fn(p, v)
        if abs(sd) > 1e-3:  # sampling in t resolves the boundary to about that
            assert (sd < 0) == in_vo(p, v, kind), (p, v, sd)


@pytest.mark.parametrize("kind, sd_fn", [("sphere", sphere_sd), ("cylinder", cyl_sd)])
def test_nearest_boundary_point_is_nearest(kind, sd_fn):
    """v + |sd| n is on the boundary, and no boundary point is nearer than |sd|."""
    rng = np.random.default_rng(2)
    dirs = rng.normal(size=(200, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    eps = 2e-3
    for p, v in random_pairs(kind, 150, seed=3):
        sd, n = sd_fn(p, v)
        if abs(sd) < 4 * eps:
            continue
        inside = sd < 0
        # moving |sd| + eps along -sd n crosses the boundary
        z_beyond = v - np.sign(sd) * (abs(sd) + eps) * n
        assert in_vo(p, z_beyond, kind) != inside
        # every point closer than |sd| - eps is on v's side
        for d in dirs[::10]:
            assert in_vo(p, v + (abs(sd) - eps) * d, kind) == inside


def test_cylinder_exterior_distance_matches_a_dense_search():
    """Outside, sd is the distance to VO = union over l >= 1/tau of l (p + D)."""
    lam = np.concatenate([np.linspace(1 / TAU, 60, 6000)])
    for p, v in random_pairs("cylinder", 80, seed=4):
        sd, _ = cyl_sd(p, v)
        if sd <= 0:
            continue
        c = lam[:, None] * p[None]
        rh, hh = lam * R, lam * H
        dh = v[None, :2] - c[:, :2]
        dist_h = np.linalg.norm(dh, axis=1)
        out_h = np.maximum(dist_h - rh, 0)
        out_v = np.maximum(np.abs(v[2] - c[:, 2]) - hh, 0)
        brute = np.sqrt(out_h**2 + out_v**2).min()
        assert sd == pytest.approx(brute, abs=2e-3)


def test_head_on_sphere_plane_is_finite():
    q = np.zeros((1, 3))
    n = np.zeros((1, 3))
    sphere_plane(3.0, 0.0, 0.0, 4.0, 0.0, 0.0, 1.0, 0.5, 100.0, 2.0, 0.0, 0.0, q, n, 0)
    assert np.isfinite(q).all() and np.isfinite(n).all()
    assert abs(n[0] @ [1, 0, 0]) < 1e-12  # normal to the line of approach


def test_lp_matches_a_generic_solver():
    from scipy.optimize import minimize

    rng = np.random.default_rng(5)
    checked = 0
    for _ in range(400):
        m = int(rng.integers(1, 6))
        n = rng.normal(size=(m, 3))
        n /= np.linalg.norm(n, axis=1, keepdims=True)
        q = rng.uniform(-1, 1, size=(m, 3))
        pref = rng.uniform(-2, 2, size=3)
        out = np.empty(3)
        feasible = solve(q, n, m, 1.5, pref, out)
        cons = [{"type": "ineq", "fun": lambda x, qi=q[i], ni=n[i]: (x - qi) @ ni}
                for i in range(m)]
        cons.append({"type": "ineq", "fun": lambda x: 1.5**2 - x @ x})
        ref = minimize(lambda x, o=pref: (x - o) @ (x - o), np.zeros(3), constraints=cons,
                       method="SLSQP", options={"ftol": 1e-12, "maxiter": 500})
        ref_ok = ref.success and all(c["fun"](ref.x) > -1e-7 for c in cons)
        if feasible:
            assert ((out - q) * n).sum(axis=1).min() > -1e-9 and out @ out <= 1.5**2 + 1e-9
        if feasible and ref_ok:
            np.testing.assert_allclose(out, ref.x, atol=1e-5)
            checked += 1
        if not feasible:
            assert not ref_ok or ((ref.x - q) * n).sum(axis=1).min() < 1e-6
    assert checked > 100


def test_lp_fallback_minimises_the_largest_violation():
    # two opposite half-spaces that cannot both hold: the fallback splits the difference
    q = np.array([[0.5, 0, 0], [-0.5, 0, 0]])
    n = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    out = np.empty(3)
    assert not solve(q, n, 2, 1.5, np.array([1.0, 0, 0]), out)
    assert abs(out[0]) < 1e-9


def simulate_holonomic(start, goal, shape, steps, dt=0.01, v_max=1.5):
    pos = np.array(start, float)[None]
    goal = np.array(goal, float)[None]
    vel = np.zeros_like(pos)
    gaps = []
    for _ in range(steps):
        pref = preferred_velocity(pos, goal, v_max, dt, None)
        vel, _ = orca_velocities(pos, vel, pref, shape, v_max, shape.r_alpha / v_max, dt)
        pos = pos + vel * dt
        gaps.append(np.linalg.norm(pos[0, 0] - pos[0, 1]))
    return np.array(gaps), pos


@pytest.mark.parametrize("shape", [Shape("sphere", 0.45), Shape("cylinder", 0.45, 1.2)])
@pytest.mark.parametrize("offset", [0.0, 0.02, 0.3])
def test_head_on_under_holonomic_motion_never_overlaps(shape, offset):
    gaps, pos = simulate_holonomic([[0, 0, 1.5], [3, offset, 1.5 + offset]],
                                   [[3, 0, 1.5], [0, offset, 1.5 + offset]], shape, 600)
    assert gaps.min() > shape.r_alpha - 1e-6
    assert np.isfinite(pos).all()


def test_neighbor_grid_matches_brute_force():
    rng = np.random.default_rng(6)
    pos = rng.uniform(0, 5, size=(300, 3))
    idx, count = nearest_within(pos, 10, 1.0)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    for i in range(300):
        within = np.flatnonzero(d[i] < 1.0)
        want = within[np.lexsort((within, d[i, within]))][:10]
        np.testing.assert_array_equal(idx[i, :count[i]], want)


@pytest.mark.parametrize("offset", [0.0, 1000.0])
def test_neighbor_grid_keeps_ties_on_a_lattice_far_from_the_origin(offset):
    # a flat lattice: many equal distances, and UAVs on cell boundaries, where a skipped
    # column must not hide an equally near UAV of lower index
    g = np.arange(12) * 0.5
    x, y = np.meshgrid(g, g, indexing="ij")
    pos = np.stack([x.ravel(), y.ravel(), np.ones(x.size)], -1) + offset
    idx, count = nearest_within(pos, 6, 1.0)
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    for i in range(len(pos)):
        within = np.flatnonzero(d[i] < 1.0)
        want = within[np.lexsort((within, d[i, within]))][:6]
        np.testing.assert_array_equal(idx[i, :count[i]], want)


def test_orca_params_validation():
    with pytest.raises(ValueError, match="velocity_source = 'x'"):
        OrcaParams(velocity_source="x")
    with pytest.raises(ValueError, match="tau = -1"):
        OrcaParams(tau=-1)


@pytest.mark.parametrize("shape", ["sphere", "cylinder"])
def test_orca_solves_an_easy_scenario(shape):
    cfg = dwenv.EnvConfig(start=[[0, 0, 1.5], [1, -1, 1.7]], goal=[[2, 0, 1.5], [1, 1, 1.7]],
                          shape=shape, arrival_rule="latched")
    rec = evaluate(OrcaPolicy(), cfg, episodes=1, progress=False).records[0]
    assert rec["success"] and rec["collisions"] == 0


def test_matches_rvo2_in_2d():
    pyrvo = pytest.importorskip("pyrvo")
    n, radius, dt, tau, v_max = 12, 0.2, 0.05, 1.0, 1.0
    ang = 2 * np.pi * np.arange(n) / n + 0.05 * np.sin(np.arange(n))  # jittered circle
    start = np.stack([3 * np.cos(ang), 3 * np.sin(ang)], axis=-1)
    goal = -start
    sim = pyrvo.RVOSimulator(dt, 10.0, 10, tau, tau, radius, v_max)
    for s in start:
        sim.add_agent((float(s[0]), float(s[1])))
    pos = np.concatenate([start, np.zeros((n, 1))], axis=1)[None]
    vel = np.zeros_like(pos)
    g3 = np.concatenate([goal, np.zeros((n, 1))], axis=1)[None]
    shape = Shape("sphere", 2 * radius)
    worst = 0.0
    for _ in range(60):
        pref = preferred_velocity(pos, g3, v_max, dt, None)
        for i in range(n):
            sim.set_agent_pref_velocity(i, (float(pref[0, i, 0]), float(pref[0, i, 1])))
        sim.do_step()
        vel, _ = orca_velocities(pos, vel, pref, shape, v_max, tau, dt, 10.0, 10)
        pos = pos + vel * dt
        theirs = np.array([[sim.get_agent_velocity(i).x, sim.get_agent_velocity(i).y]
                           for i in range(n)])
        worst = max(worst, np.abs(vel[0, :, :2] - theirs).max())
        assert np.abs(vel[0, :, 2]).max() == 0.0  # a planar scene stays planar
        # keep both on the same trajectory (float32 in RVO2 against float64 here)
        for i in range(n):
            sim.set_agent_position(i, (float(pos[0, i, 0]), float(pos[0, i, 1])))
            sim.set_agent_velocity(i, (float(vel[0, i, 0]), float(vel[0, i, 1])))
    assert worst < 1e-4


def test_jet_column_keeps_a_crossing_uav_out_of_the_column():
    """Holonomic crossing over a hovering UAV 0.55 m below the path: the sphere (r 0.5)
    lets it pass straight overhead; with the jet column (r 0.45, half-height 0.84) the
    pair never stands inside the column."""
    sphere = Shape("sphere", 0.5)
    column = Shape("cylinder", 0.45, 2 * 0.84)
    start = np.array([[[0.0, 1.0, 1.55]], [[1.5, 1.0, 1.0]]]).reshape(1, 2, 3)
    goal = np.array([[3.0, 1.0, 1.55], [1.5, 1.0, 1.0]])[None]

    def fly(col):
        pos, vel, inside = start.copy(), np.zeros_like(start), 0
        for _ in range(400):
            pref = preferred_velocity(pos, goal, 1.5, 0.01, 1.5)
            vel, _ = orca_velocities(pos, vel, pref, sphere, 1.5, 0.5 / 1.5, 0.5 / 1.5,
                                     column=col)
            pos = pos + vel * 0.01
            inside += int(column.contains(pos[:, 1] - pos[:, 0])[0])
        return inside, pos

    inside_plain, _ = fly(None)
    inside_jet, pos = fly(column)
    assert inside_plain > 20  # the sphere alone flies through the column
    assert inside_jet == 0 and np.isfinite(pos).all()


def test_orca_jet_policy_by_name():
    from dwenv.policy import make_policy

    pol = make_policy("orca_jet")
    assert isinstance(pol, OrcaPolicy) and pol.params.jet_column
    assert not make_policy("orca").params.jet_column


def test_arrived_share_makes_the_arrived_uav_step_aside_and_leaves_the_other_the_slack():
    sphere = Shape("sphere", 0.6)
    pos = np.array([[[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]]])
    pref = np.array([[[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    arrived = np.array([[False, True]])  # UAV 1 has arrived, UAV 0 is on its way

    def new(vel, share):
        kw = {} if share is None else dict(arrived=arrived, arrived_share=share)
        return orca_velocities(pos, vel, pref, sphere, 1.5, 1.26, 1.26, **kw)[0][0]

    # outside the velocity obstacle: the slack towards UAV 1, half of it each by default,
    # all of it UAV 0's with share 1
    still = np.zeros_like(pos)
    np.testing.assert_allclose(new(still, 1.0)[0], 2 * new(still, None)[0], rtol=1e-12)
    # on a collision course: half the change each by default, all of it UAV 1's with share 1
    closing = np.array([[[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    half, whole = new(closing, None), new(closing, 1.0)
    np.testing.assert_allclose(whole[0], closing[0, 0], atol=1e-12)  # UAV 0 keeps its way
    np.testing.assert_allclose(whole[1] - closing[0, 1], 2 * (half[1] - closing[0, 1]),
                               rtol=1e-12)
    # share 0.5 is ORCA's own reciprocity, bit for bit
    np.testing.assert_array_equal(new(closing, 0.5), half)


def test_arrived_share_is_validated_and_changes_nothing_between_equals():
    rng = np.random.default_rng(4)
    pos = rng.uniform(0, 2, (2, 8, 3))
    vel = rng.normal(0, 0.5, pos.shape)
    pref = rng.normal(0, 1.0, pos.shape)
    col = Shape("cylinder", 0.45, 0.6)
    for shape in (Shape("sphere", 0.5), Shape("cylinder", 0.5, 1.2)):
        plain, _ = orca_velocities(pos, vel, pref, shape, 1.5, 1.0, 1.0, column=col)
        for same in (np.zeros((2, 8), bool), np.ones((2, 8), bool)):
            got, _ = orca_velocities(pos, vel, pref, shape, 1.5, 1.0, 1.0, column=col,
                                     arrived=same, arrived_share=1.0)
            np.testing.assert_array_equal(got, plain)
    with pytest.raises(ValueError, match="give arrived and arrived_share together"):
        orca_velocities(pos, vel, pref, Shape("sphere", 0.5), 1.5, 1.0, 1.0, arrived_share=1.0)
    with pytest.raises(ValueError, match="arrived has shape"):
        orca_velocities(pos, vel, pref, Shape("sphere", 0.5), 1.5, 1.0, 1.0,
                        arrived=np.zeros(8, bool), arrived_share=1.0)
    for bad in (1.5, -0.1, True):
        with pytest.raises(ValueError, match=r"OrcaParams.arrived_share = .*: must be None"):
            OrcaParams(arrived_share=bad)
