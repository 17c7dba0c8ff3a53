"""An asymmetric actor-critic for PPO: the critic reads the simulator's truth.

Yaw is never measured and the disturbance is unknown, so the actor must
act on its observation history; but the value of a state (how far the
satellite will drift) is a function of the true attitude, rates, wheel
momenta and disturbance, which the simulator knows during training.  A
critic given that truth learns a far better baseline for the advantage
than one that must infer it from the same history as the actor (Pinto et
al., "Asymmetric actor critic for image-based robot learning", 2018).

The training observation is ``[agent observation | privileged truth]``
(:class:`agents.wrappers.VecAgentWrapper` appends ``AgentSpec.privileged``
from the simulator's info).  :class:`AsymmetricActorCriticPolicy` is a
Stable-Baselines3 ``ActorCriticPolicy`` with separate feature extractors:
the actor's, :class:`ActorSlice`, keeps only the first ``actor_dim``
columns (the agent observation), the critic's reads them all.  The actor
therefore never sees the truth, and at run time
(:class:`agents.policy.AgentPolicy`) it is given the agent observation
alone.
"""

from __future__ import annotations

import gymnasium as gym
import torch as th
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor, FlattenExtractor, MlpExtractor
from torch import nn

__all__ = ["ActorSlice", "AsymmetricActorCriticPolicy"]


class ActorSlice(BaseFeaturesExtractor):
    """The first ``actor_dim`` columns of a flat observation (no arithmetic)."""

    def __init__(self, observation_space: gym.spaces.Box, actor_dim: int):
        actor_dim = int(actor_dim)
        full = int(observation_space.shape[0])
        if not 0 < actor_dim <= full:
            raise ValueError(f"actor_dim={actor_dim}: must be in [1, {full}] (the observation size)")
        super().__init__(observation_space, actor_dim)
        self.actor_dim = actor_dim

    def forward(self, observations: th.Tensor) -> th.Tensor:
        return observations[:, :self.actor_dim]


class _AsymmetricMlpExtractor(nn.Module):
    """``MlpExtractor``'s two towers on inputs of different sizes.  With
    ``actor_skip`` the actor's latent is ``[features | policy_net(features)]``,
    so the action net (linear) adds a linear map of the observation to the
    MLP's output."""

    def __init__(self, actor_dim: int, critic_dim: int, net_arch, activation_fn, device, actor_skip=False):
        super().__init__()
        pi = MlpExtractor(actor_dim, net_arch=net_arch, activation_fn=activation_fn, device=device)
        vf = MlpExtractor(critic_dim, net_arch=net_arch, activation_fn=activation_fn, device=device)
        self.policy_net, self.value_net = pi.policy_net, vf.value_net
        self.actor_skip = bool(actor_skip)
        self.latent_dim_pi = pi.latent_dim_pi + (actor_dim if self.actor_skip else 0)
        self.latent_dim_vf = vf.latent_dim_vf

    def forward_actor(self, features: th.Tensor) -> th.Tensor:
        if self.actor_skip:
            return th.cat([features, self.policy_net(features)], dim=1)
        return self.policy_net(features)

    def forward_critic(self, features: th.Tensor) -> th.Tensor:
        return self.value_net(features)

    def forward(self, features):
        pi_features, vf_features = features
        return self.forward_actor(pi_features), self.forward_critic(vf_features)


class AsymmetricActorCriticPolicy(ActorCriticPolicy):
    """PPO policy whose actor reads the first ``actor_dim`` observation
    columns and whose critic reads the whole observation (see the module
    docstring).  ``actor_skip`` (``policy_kwargs``): the actor's mean is a
    linear map of its observation plus the MLP's output, a path on which
    behaviour cloning can fit a linear expert (the LQG's filter and
    feedback are linear in the observation and action history) exactly.
    Other arguments as ``ActorCriticPolicy``'s."""

    def __init__(self, observation_space, action_space, lr_schedule, actor_dim: int, actor_skip: bool = False,
                 **kwargs):
        if not isinstance(actor_skip, bool):
            raise ValueError(f"actor_skip={actor_skip!r}: must be True or False")
        self.actor_dim = int(actor_dim)
        self.actor_skip = actor_skip
        for key in ("features_extractor_class", "features_extractor_kwargs", "share_features_extractor"):
            kwargs.pop(key, None)
        super().__init__(observation_space, action_space, lr_schedule, features_extractor_class=ActorSlice,
                         features_extractor_kwargs={"actor_dim": self.actor_dim}, share_features_extractor=False,
                         **kwargs)

    def _build_mlp_extractor(self) -> None:
        # Called from ActorCriticPolicy._build, after both extractors were
        # made as ActorSlice: the critic's becomes the full observation.
        self.vf_features_extractor = FlattenExtractor(self.observation_space)
        self.mlp_extractor = _AsymmetricMlpExtractor(self.actor_dim, self.vf_features_extractor.features_dim,
                                                     self.net_arch, self.activation_fn, self.device,
                                                     actor_skip=self.actor_skip)

    def _get_constructor_parameters(self) -> dict:
        data = super()._get_constructor_parameters()
        data["actor_dim"] = self.actor_dim
        data["actor_skip"] = self.actor_skip
        for key in ("features_extractor_class", "features_extractor_kwargs"):
            data.pop(key, None)
        return data
