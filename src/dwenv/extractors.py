"""SB3 features extractors for dwenv's networks (needs the ``train`` extra)."""

from __future__ import annotations

import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


class Standardize(BaseFeaturesExtractor):
    """``(obs - mean) / std`` with constants frozen when the network is made.

    The observation mixes metres, m/s, radians and m/s^2 whose scales differ by 10x; a
    distilled student (:mod:`dwenv.dagger`) fits its teacher's actions with about 10% less
    error on standardised inputs. The constants are buffers, saved with the weights.
    """

    def __init__(self, observation_space, mean, std):
        super().__init__(observation_space, observation_space.shape[0])
        if len(mean) != observation_space.shape[0] or len(std) != len(mean):
            raise ValueError(f"Standardize: mean ({len(mean)}) and std ({len(std)}) must have "
                             f"one entry per feature ({observation_space.shape[0]})")
        self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.tensor(std, dtype=torch.float32))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.mean) / self.std


class NeighborSets(BaseFeaturesExtractor):
    """A permutation-invariant reading of the neighbour block (Deep Sets style).

    The observation is the own block (12 features, 13 with ``size``: the layout of
    ``EnvConfig.observe_size``) then ``n_neighbors`` slots of 8 (9), ``valid`` the eighth
    (``dwenv.core.observation``). Each valid slot goes, with the own
    block, through one shared encoder (two ReLU layers of ``width``); the encodings are
    pooled by their sum and their elementwise max over the valid slots (0 where none is
    valid), and the features are ``[own, sum, max]`` (``own + 2 width``), which the policy's
    ``net_arch`` layers read. Every neighbour is read by the same weights, so what is
    learned about one slot holds for all, whatever their order or number. With ``mean``
    and ``std`` the input is standardised first, as :class:`Standardize` does; the
    ``valid`` flags are read before it.
    """

    def __init__(self, observation_space, n_neighbors: int, width: int = 128, mean=None,
                 std=None, size: bool = False):
        dim = observation_space.shape[0]
        own_w, slot_w = 12 + size, 8 + size
        own = dim - slot_w * n_neighbors
        if n_neighbors < 1 or own != own_w:
            raise ValueError(f"NeighborSets: an observation of {dim} features is not {own_w} "
                             f"own features and {n_neighbors} neighbour slots of {slot_w} "
                             "(n_neighbors must be the observation's, >= 1; size its "
                             "observe_size)")
        if width < 1:
            raise ValueError(f"NeighborSets: width = {width!r}: must be >= 1")
        super().__init__(observation_space, own_w + 2 * width)
        self.n_neighbors = n_neighbors
        self.own_w, self.slot_w = own_w, slot_w
        if (mean is None) != (std is None) or (mean is not None and not
                                               (len(mean) == len(std) == dim)):
            raise ValueError(f"NeighborSets: mean and std must both be given, with one entry "
                             f"per feature ({dim}), or neither")
        mean = [0.0] * dim if mean is None else mean
        std = [1.0] * dim if std is None else std
        self.register_buffer("mean", torch.tensor(mean, dtype=torch.float32))
        self.register_buffer("std", torch.tensor(std, dtype=torch.float32))
        self.encoder = torch.nn.Sequential(torch.nn.Linear(own_w + slot_w, width),
                                           torch.nn.ReLU(), torch.nn.Linear(width, width),
                                           torch.nn.ReLU())

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        k, own_w, slot_w = self.n_neighbors, self.own_w, self.slot_w
        valid = obs[:, own_w:].reshape(-1, k, slot_w)[..., 7:8] > 0.5  # (B, K, 1)
        x = (obs - self.mean) / self.std
        own = x[:, :own_w]
        slots = x[:, own_w:].reshape(-1, k, slot_w)
        h = self.encoder(torch.cat([own[:, None, :].expand(-1, k, -1), slots], dim=-1))
        h = h * valid  # an empty slot adds 0 to the sum and, as h >= 0 (ReLU), to the max
        return torch.cat([own, h.sum(dim=1), h.amax(dim=1)], dim=-1)
