"""The threaded downwash kernel: the one-thread kernel's forces bit for bit."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest

from dwenv.physics import DownwashParams, downwash_effect
from dwenv.physics import threads as thr
from dwenv.physics.rotation import rotation_matrix


def _scene(rng, b, n, tilt):
    side = 2.0 * (n / 20) ** (1 / 3)
    pos = rng.uniform([0, 0, 0.5], [side, side, 0.5 + side / 2], size=(b, n, 3))
    pos[:, :8, :2] = pos[:, :1, :2]  # a stack in one column
    pos[:, 8:12, 2] = pos[:, 8:9, 2]  # four at one height (ties in depth)
    rot = rotation_matrix(rng.uniform(-tilt, tilt, size=(b, n, 2)))
    thrust = rng.uniform(0.0, 20.0, size=(b, n))
    thrust[:, 3] = 0.0  # one without a jet
    return pos, rot, thrust


def _threaded(pos, rot, thrust, params, vehicles, n_threads, search="auto"):
    """The threaded kernel called with ``n_threads`` as its share count, whatever
    numba was started with (the shares, waves and order do not depend on the threads
    that run them)."""
    from dwenv.physics import downwash as dw

    saved = thr._threads
    calls = []
    real = dw._downwash_kernel_threads

    def spy(*args):
        calls.append(args[-3])
        return real(*args)

    thr._threads = n_threads
    dw._downwash_kernel_threads = spy
    saved_set = dw.numba.set_num_threads
    dw.numba.set_num_threads = lambda n: None  # the shares, not numba's pool, vary here
    try:
        out = downwash_effect(pos, rot, thrust, params, vehicles=vehicles, search=search)
    finally:
        thr._threads = saved
        dw._downwash_kernel_threads = real
        dw.numba.set_num_threads = saved_set
    return out, calls


LAWS = {
    "jet": DownwashParams(),
    "jet_add": replace(DownwashParams(), stack_rule="add"),
    "jet_attenuate": replace(DownwashParams(), stack_rule="attenuate"),
    "bounded": DownwashParams.bounded(),
    "paper": DownwashParams.paper(),
    "gpd": DownwashParams(force_model="gpd"),
    "omnidrones": DownwashParams(force_model="omnidrones"),
    "upright": replace(DownwashParams(), tilt=False),
}


@pytest.mark.parametrize("law", sorted(LAWS))
def test_threaded_kernel_equals_one_thread_bit_for_bit(law):
    """Both of its ways: whole episodes per thread (a batch of at least the threads)
    and one large episode's sources shared in waves (fewer episodes than threads, from
    ``THREADED_FROM`` UAVs; 700 UAVs make several waves). A mixed fleet, tilted jets,
    stacked columns, ties in depth and a UAV without thrust; share counts that do not
    divide the batch or the waves."""
    params = LAWS[law]
    rng = np.random.default_rng(7)
    for b, n, tilt, n_threads in ((5, 20, 0.4, 2), (9, 30, 1.2, 4), (1, 700, 0.5, 3),
                                  (2, 90, 0.3, 3), (1, 64, 0.2, 2)):
        pos, rot, thrust = _scene(rng, b, n, tilt)
        vehicles = [("crazyflie", "paper", "crazyflie_large")[k % 3] for k in range(n)]
        for veh in (None, vehicles):
            one = downwash_effect(pos, rot, thrust, params, vehicles=veh)
            (lin, ang), calls = _threaded(pos, rot, thrust, params, veh, n_threads)
            assert calls == [n_threads], (b, n)
            assert np.array_equal(one[0], lin) and np.array_equal(one[1], ang), (law, b, n)
            assert np.count_nonzero(lin) > 0
    waves = 1 + (700 - 1) // max(4 * 3, min(700, 100_000 // 700))
    assert waves > 1  # the 700-UAV case above spans several waves


def test_threads_are_used_only_where_they_pay():
    """A lone small episode stays on the one-thread kernel; the same forces."""
    rng = np.random.default_rng(3)
    pos, rot, thrust = _scene(rng, 1, 20, 0.3)
    (lin, ang), calls = _threaded(pos, rot, thrust, DownwashParams(), None, 2)
    assert calls == []
    one = downwash_effect(pos, rot, thrust, DownwashParams())
    assert np.array_equal(one[0], lin) and np.array_equal(one[1], ang)


@pytest.mark.skipif(thr.max_threads() < 2, reason="numba was started with one thread")
def test_set_threads_flies_the_same_episode():
    """An env episode at N = 100 (the swarm scenario) on two real threads: the same
    trajectory, bit for bit, as on one."""
    import dwenv

    def fly():
        env = dwenv.parallel_env(scenario="swarm", scenario_params={"n": 100},
                                 max_time=0.5)
        env.reset(seed=4)
        rng = np.random.default_rng(0)
        path = []
        while env.agents:
            env.step({a: rng.uniform(-1, 1, 3) for a in env.agents})
            s = env.unwrapped._state
            path.append(np.concatenate([s.uav.pos, s.uav.vel, s.dw_lin], axis=-1))
        return np.stack(path)

    one = fly()
    thr.set_threads(2)
    try:
        two = fly()
    finally:
        thr.set_threads(1)
    assert np.array_equal(one, two)


def test_bad_thread_counts_are_named():
    top = thr.max_threads()
    for bad in (0, -1, top + 1, 1.5, "2", True):
        with pytest.raises(ValueError, match=rf"threads = {bad!r}: must be an integer in "
                                             rf"\[1, {top}\]"):
            thr.set_threads(bad)
    assert thr.get_threads() == 1
    code = "import dwenv.physics"
    for raw, msg in (("two", "DWENV_THREADS = 'two': must be an integer"),
                     ("0", "DWENV_THREADS = 0: must be an integer in")):
        run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                             env={"DWENV_THREADS": raw, "PATH": ""}, check=False)
        assert run.returncode != 0 and msg in run.stderr, run.stderr
