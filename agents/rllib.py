"""RLlib entry point.  Ray's workers do not see the Gymnasium registry, so
RLlib builds environments through its own registry::

    from agents.rllib import register_rllib_env
    register_rllib_env()   # ray.tune.registry.register_env under the Gymnasium ids
    config = PPOConfig().environment("sat_attitude_env/EarthPointing-v0",
                                     env_config={"episode_orbits": 0.5})

Needs Ray (the ``distributed`` extra) only for :func:`register_rllib_env`.
"""

from __future__ import annotations

from typing import Mapping, Optional

import gymnasium as gym

# Importing sat_attitude_env registers the ids, in every worker that imports this module.
from sat_attitude_env import ENV_ID, FULL_STATE_ENV_ID

__all__ = ["make_rllib_env", "register_rllib_env"]


def make_rllib_env(env_config: Optional[Mapping] = None):
    """A Gymnasium environment from an RLlib ``env_config``.

    ``env_config`` (a dict or RLlib ``EnvContext``) may name the environment
    with ``"env_id"`` (default ``sat_attitude_env/EarthPointing-v0``); every
    other key is a keyword of that environment (``SatelliteConfig`` fields,
    ``observe_last_action``, ...), validated as by ``gymnasium.make``.
    """
    kwargs = dict(env_config or {})
    env_id = kwargs.pop("env_id", ENV_ID)
    return gym.make(env_id, **kwargs)


def register_rllib_env() -> tuple:
    """Register :func:`make_rllib_env` with Ray under both environment ids
    (``ray.tune.registry.register_env``); returns the ids."""
    try:
        from ray.tune.registry import register_env
    except ImportError as e:
        raise ImportError('register_rllib_env needs Ray: pip install "sat-attitude-env[distributed]"') from e
    register_env(ENV_ID, make_rllib_env)
    register_env(FULL_STATE_ENV_ID,
                 lambda cfg: make_rllib_env({"env_id": FULL_STATE_ENV_ID, **dict(cfg or {})}))
    return ENV_ID, FULL_STATE_ENV_ID
