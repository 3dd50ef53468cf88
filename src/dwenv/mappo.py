"""A centralised critic for SB3's PPO (MAPPO style): the value network reads more than
the actor (docs/RL.md, "The centralised critic"). Needs the ``train`` extra.

The VecEnv (``DownwashVecEnv(..., critic=True)``) appends each slot's critic block
(:mod:`dwenv.core.critic`) to its observation. :class:`CentralCriticPolicy` is an
``ActorCriticPolicy`` whose actor network reads only the first ``actor_dim`` features,
the decentralised observation, and whose value network reads them all. PPO itself is
SB3's, unchanged. A deployed actor needs only its own observation: ``SB3Policy`` fills
the critic block with zeros, which the actor never reads.
"""

from __future__ import annotations

import torch
from stable_baselines3.common.policies import ActorCriticPolicy
from torch import nn


def _mlp(in_dim: int, sizes, activation_fn) -> tuple[nn.Sequential, int]:
    layers: list[nn.Module] = []
    for size in sizes:
        layers += [nn.Linear(in_dim, size), activation_fn()]
        in_dim = size
    return nn.Sequential(*layers), in_dim


class SplitMlpExtractor(nn.Module):
    """SB3's ``MlpExtractor`` contract (``forward_actor``, ``forward_critic``,
    ``latent_dim_pi``, ``latent_dim_vf``) with the policy network on the first
    ``actor_dim`` features only and the value network on all of them; no shared layers.

    Args:
        actor_dim: Features the actor reads (the leading block of the observation).
        feature_dim: All features (actor block, then critic block).
        net_arch: Hidden sizes, one list for both networks or ``dict(pi=..., vf=...)``.
        activation_fn: Activation class between layers.
    """

    def __init__(self, actor_dim: int, feature_dim: int, net_arch, activation_fn,
                 device: torch.device | str = "auto"):
        super().__init__()
        if not 0 < actor_dim <= feature_dim:
            raise ValueError(f"actor_dim = {actor_dim!r}: must be in [1, {feature_dim}]")
        pi_sizes, vf_sizes = (net_arch.get("pi", []), net_arch.get("vf", [])) if isinstance(
            net_arch, dict) else (net_arch, net_arch)
        self.actor_dim = actor_dim
        self.policy_net, self.latent_dim_pi = _mlp(actor_dim, pi_sizes, activation_fn)
        self.value_net, self.latent_dim_vf = _mlp(feature_dim, vf_sizes, activation_fn)

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.forward_actor(features), self.forward_critic(features)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        return self.policy_net(features[..., : self.actor_dim])

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        return self.value_net(features)


class CentralCriticPolicy(ActorCriticPolicy):
    """``ActorCriticPolicy`` with a centralised critic: ``PPO(CentralCriticPolicy, venv,
    policy_kwargs=dict(actor_dim=venv.actor_dim))`` on a ``DownwashVecEnv(critic=True)``.

    The actor's action depends only on the first ``actor_dim`` observation features; the
    value depends on all of them.
    """

    def __init__(self, *args, actor_dim: int, **kwargs):
        self.actor_dim = actor_dim
        super().__init__(*args, **kwargs)

    def _build_mlp_extractor(self) -> None:
        self.mlp_extractor = SplitMlpExtractor(self.actor_dim, self.features_dim,
                                               self.net_arch, self.activation_fn, self.device)
