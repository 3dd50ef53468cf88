"""Which neighbours a UAV observes: the euclidean and the jet-column metrics."""

from __future__ import annotations

import numpy as np
import pytest

from dwenv import EnvConfig
from dwenv.core import engine, observe
from dwenv.core.observation import SELF_FEATURES, nearest_neighbors, neighbor_vertical_scale
from dwenv.physics import DownwashParams

# UAV 0 has UAV 1 straight below it at 0.8 m and UAV 2 beside it at 0.5 m
START = [[0.0, 0.0, 2.0], [0.0, 0.0, 1.2], [0.5, 0.0, 2.0]]
GOAL = [[0.0, 0.0, 2.0], [0.0, 0.0, 1.2], [0.5, 0.0, 2.0]]


def _first_neighbor_offset(metric: str) -> np.ndarray:
    # the bounded law's jet column (0.84 m half-height): a tall column ranks the UAV below
    cfg = EnvConfig(start=START, goal=GOAL, n_neighbors=1, neighbor_metric=metric,
                    downwash_params=DownwashParams.bounded())
    state = engine.reset(cfg, [np.random.default_rng(0)])
    obs = observe(cfg, state)
    k0 = len(SELF_FEATURES)
    return obs[0, 0, k0:k0 + 3]


def test_euclidean_metric_sees_the_uav_beside_first():
    np.testing.assert_allclose(_first_neighbor_offset("euclidean"), [0.5, 0.0, 0.0], atol=1e-6)


def test_jet_metric_sees_the_uav_below_first():
    # in jet-column units: below 0.8 / 0.84 = 0.95, beside 0.5 / 0.45 = 1.11
    np.testing.assert_allclose(_first_neighbor_offset("jet"), [0.0, 0.0, -0.8], atol=1e-6)
    cfg = EnvConfig(neighbor_metric="jet", downwash_params=DownwashParams.bounded())
    col = cfg.jet_column
    assert neighbor_vertical_scale(cfg) == pytest.approx(col.r_alpha / col.half_height)
    assert neighbor_vertical_scale(EnvConfig()) == 1.0


def test_vertical_scale_one_is_the_euclidean_ranking_and_range_stays_3d():
    rng = np.random.default_rng(4)
    pos = rng.uniform(0, 3, (2, 9, 3))
    a = nearest_neighbors(pos, 4, 1.5)
    b = nearest_neighbors(pos, 4, 1.5, vertical_scale=1.0)
    np.testing.assert_array_equal(a[0], b[0])
    idx, valid = nearest_neighbors(pos, 4, 1.5, vertical_scale=0.2)
    d = np.linalg.norm(np.take_along_axis(pos[:, None], idx[..., None], axis=2)
                       - pos[:, :, None], axis=-1)
    np.testing.assert_array_equal(valid, d < 1.5)  # validity is the 3D sensing range


def test_bad_metric_is_rejected():
    with pytest.raises(ValueError, match="neighbor_metric = 'manhattan'"):
        EnvConfig(neighbor_metric="manhattan")


def test_altitude_cap_caps_only_the_altitude_feature():
    # UAV 0 at 2.0 m, UAV 1 at 1.2 m, UAV 2 at 2.0 m: a cap of 1.5 m reads 1.5, 1.2, 1.5
    plain = EnvConfig(start=START, goal=GOAL, n_neighbors=2)
    capped = plain.replace(altitude_cap=1.5)
    state = engine.reset(plain, [np.random.default_rng(0)])
    a, b = observe(plain, state), observe(capped, state)
    z = SELF_FEATURES.index("altitude")
    np.testing.assert_array_equal(a[0, :, z], np.float32([2.0, 1.2, 2.0]))
    np.testing.assert_array_equal(b[0, :, z], np.float32([1.5, 1.2, 1.5]))
    keep = np.ones(a.shape[-1], dtype=bool)
    keep[z] = False
    np.testing.assert_array_equal(a[..., keep], b[..., keep])  # every other feature, bit for bit
    above = plain.replace(altitude_cap=4.0)  # above every UAV: the plain observation
    np.testing.assert_array_equal(observe(above, state), a)


def test_goal_cap_scales_only_the_goal_offsets_beyond_it():
    # goals 8 m, 3 m and 0 m away: a cap of 5 m reads UAV 0's offset 5 m long, the same
    # direction, and leaves the others' bits
    goal = [[8.0 * 0.6, 8.0 * 0.8, 2.0], [0.0, 3.0, 1.2], [0.5, 0.0, 2.0]]
    plain = EnvConfig(start=START, goal=goal, n_neighbors=2)
    capped = plain.replace(goal_cap=5.0)
    state = engine.reset(plain, [np.random.default_rng(0)])
    a, b = observe(plain, state), observe(capped, state)
    g = slice(SELF_FEATURES.index("goal_dx"), SELF_FEATURES.index("goal_dz") + 1)
    np.testing.assert_array_equal(a[0, 0, g], np.float32([4.8, 6.4, 0.0]))
    np.testing.assert_allclose(b[0, 0, g], [3.0, 4.0, 0.0], rtol=1e-6)
    np.testing.assert_array_equal(b[0, 1:, g], a[0, 1:, g])  # within the cap: bit for bit
    keep = np.ones(a.shape[-1], dtype=bool)
    keep[g] = False
    np.testing.assert_array_equal(a[..., keep], b[..., keep])  # every other feature
    np.testing.assert_array_equal(observe(plain.replace(goal_cap=8.5), state), a)


@pytest.mark.parametrize("field", ["altitude_cap", "goal_cap"])
@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "4"])
def test_bad_observation_cap_is_rejected(field, bad):
    with pytest.raises(ValueError, match=rf"EnvConfig.{field} = .*must be None or a finite "
                                         r"number > 0"):
        EnvConfig(**{field: bad})
