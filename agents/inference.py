"""The deterministic actor of a trained model, called without ``predict()``.

Evaluation asks a policy for one decision every ``decision_period``
seconds for a handful of satellites: a few 128-256 wide layers on five
rows.  Stable-Baselines3's ``predict()`` spends most of its ~200 us per
call around that arithmetic (observation checks and conversion, a
distribution object, the LSTM state converted to numpy and back), which
dominated the benchmark.  :class:`DirectActor` calls the same torch
modules in the same order under ``torch.inference_mode``, so its actions
are the ones ``model.predict(obs, deterministic=True)`` returns, bit for
bit (the same kernels on the same shapes; tested for PPO, SAC,
RecurrentPPO and the residual agent), at ~1/5 of the cost.

The path reproduced, per algorithm (Stable-Baselines3 2.x / sb3-contrib):

* PPO (``ActorCriticPolicy``): flatten, ``mlp_extractor.policy_net``,
  ``action_net`` (the Gaussian's mean), clipped to the action space.  For
  :class:`agents.asymmetric.AsymmetricActorCriticPolicy` ``act`` keeps
  the actor's columns, as its ``ActorSlice`` does.
* SAC (``SACPolicy``): flatten, ``actor.latent_pi``, ``actor.mu``,
  ``tanh``, mapped from ``[-1, 1]`` to the action space as ``predict``
  does (``unscale_action``).
* RecurrentPPO (``RecurrentActorCriticPolicy``): flatten, ``lstm_actor``
  through the policy's own ``_process_sequence`` (state zeroed where an
  episode starts), ``mlp_extractor.policy_net``, ``action_net``, clipped.

Anything else (another features extractor, gSDE, a shared LSTM, a policy
class not listed) raises :class:`UnsupportedActor`, and
:class:`agents.policy.AgentPolicy` then acts through ``predict()``.
"""

from __future__ import annotations

from typing import Optional

import numpy as np

__all__ = ["DirectActor", "UnsupportedActor", "extract_actor"]


class UnsupportedActor(Exception):
    """The model's actor is not one :func:`extract_actor` reproduces."""


class DirectActor:
    """``act(obs, episode_start)`` -> deterministic actions ``(n, act_dim)``,
    float32, exactly as ``model.predict(obs, deterministic=True)`` gives them.

    For a recurrent actor the LSTM state (torch tensors ``(layers, n,
    hidden)``) is kept here; :meth:`reset` clears it.
    """

    def __init__(self, kind: str, policy, low, high, columns: Optional[int] = None):
        import torch

        self._torch = torch
        self.kind = kind
        self.columns = columns  # an ActorSlice's: the actor reads the first ``columns``
        self.policy = policy
        self.low = np.asarray(low, dtype=np.float32)
        self.high = np.asarray(high, dtype=np.float32)
        self.state: Optional[tuple] = None

    @property
    def recurrent(self) -> bool:
        return self.kind == "recurrent"

    def reset(self) -> None:
        self.state = None

    def act(self, obs: np.ndarray, episode_start: Optional[np.ndarray] = None) -> np.ndarray:
        torch, policy = self._torch, self.policy
        x = np.asarray(obs, dtype=np.float32)
        if self.columns is not None:
            x = x[:, :self.columns]
        x = np.ascontiguousarray(x)
        with torch.inference_mode():
            features = torch.from_numpy(x.reshape(len(x), -1))
            if self.kind == "sac":
                actor = policy.actor
                out = torch.tanh(actor.mu(actor.latent_pi(features))).numpy()
                # Stable-Baselines3's unscale_action, in numpy as predict() does it.
                return self.low + (0.5 * (out + 1.0) * (self.high - self.low))
            if self.kind == "recurrent":
                features = self._lstm(features, episode_start)
            out = policy.action_net(policy.mlp_extractor.forward_actor(features)).numpy()
        return np.clip(out, self.low, self.high)

    def _lstm(self, features, episode_start):
        torch, policy = self._torch, self.policy
        n = features.shape[0]
        if self.state is None or self.state[0].shape[1] != n:
            shape = (policy.lstm_actor.num_layers, n, policy.lstm_actor.hidden_size)
            self.state = (torch.zeros(shape), torch.zeros(shape))
        starts = np.zeros(n, dtype=np.float32) if episode_start is None else np.asarray(episode_start, np.float32)
        latent, self.state = policy._process_sequence(features, self.state, torch.from_numpy(starts),
                                                      policy.lstm_actor)
        return latent


def extract_actor(model) -> DirectActor:
    """The deterministic actor of an SB3 PPO, SAC or RecurrentPPO ``model``
    (see the module docstring); raises :class:`UnsupportedActor`."""
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import FlattenExtractor
    from stable_baselines3.sac.policies import SACPolicy

    policy = model.policy
    space = model.action_space
    if getattr(space, "low", None) is None:
        raise UnsupportedActor(f"action space {space} is not a Box")
    if getattr(policy, "use_sde", False):
        raise UnsupportedActor("gSDE policies are not reproduced")
    if isinstance(policy, SACPolicy):
        kind, extractor = "sac", policy.actor.features_extractor
    elif isinstance(policy, ActorCriticPolicy):
        kind, extractor = "mlp", policy.pi_features_extractor
        if getattr(policy, "squash_output", False):
            raise UnsupportedActor("squashed on-policy actors are not reproduced")
        if hasattr(policy, "lstm_actor"):
            if getattr(policy, "shared_lstm", False):
                raise UnsupportedActor("a shared LSTM is not reproduced")
            kind = "recurrent"
    else:
        raise UnsupportedActor(f"policy {type(policy).__name__} is not reproduced")
    from .asymmetric import ActorSlice

    if type(extractor) is ActorSlice:
        # An asymmetric critic's policy: the actor reads the first actor_dim
        # columns (AgentPolicy gives it only those).
        return DirectActor(kind, policy, space.low, space.high, columns=extractor.actor_dim)
    if type(extractor) is not FlattenExtractor:
        raise UnsupportedActor(f"features extractor {type(extractor).__name__} is not reproduced")
    return DirectActor(kind, policy, space.low, space.high)
