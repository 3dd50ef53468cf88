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
