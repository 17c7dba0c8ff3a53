"""The policy interface every controller implements, classical or learned.

A policy sees only observations (and the nominal model it was built with),
never ``info`` or the true state.  It is stateful between calls and batched
like Stable-Baselines3's ``predict``: an observation of shape
``(n, obs_dim)`` gives actions ``(n, 6)`` for ``n`` independent satellites;
an unbatched ``(obs_dim,)`` observation gives ``(6,)``.

Optional attributes the evaluator (:mod:`sat_attitude_env.evaluation`)
reads when present:

* ``config``: the nominal :class:`~sat_attitude_env.SatelliteConfig` the
  policy was designed for; its ``control_period`` and ``orbit_period`` must
  match the simulated ones;
* ``observation_names``: the observation entries the policy reads, in its
  order; the evaluator hands it those columns of the environment's
  observation;
* ``env_id``: the environment id it is meant for (the full-state one makes
  the evaluator simulate ``EarthPointingFullState-v0``);
* ``yaw_estimate()``: the ``(n,)`` yaw estimates of ``diagnostics()``
  without building the dict (read every step, so it should not copy).
"""

from __future__ import annotations

from typing import Optional, Protocol, runtime_checkable

import numpy as np

__all__ = ["Policy"]


@runtime_checkable
class Policy(Protocol):
    """What the evaluation harness needs of a controller."""

    #: Shown in tables and JSON.
    name: str

    def reset(self, seed: Optional[int] = None, num_envs: int = 1) -> None:
        """Clear every internal state before a new batch of episodes."""

    def act(self, observation: np.ndarray) -> np.ndarray:
        """Normalised action(s) in ``[-1, 1]`` for the observation(s)."""

    def diagnostics(self) -> dict:
        """Internal estimates, e.g. ``{"yaw_estimate": (n,) rad,
        "yaw_rate_estimate": (n,) rad/s}``; may be empty."""
