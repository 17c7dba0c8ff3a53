"""The classical controllers' base (:class:`Controller`), in the style of
SB3's ``predict``/``_predict``: the base checks and batches the
observation, sizes the memory to the batch, un-batches the action, and
takes the wheel action a satellite executed; a controller writes only its
law (:meth:`Controller._act`) and its memory (:meth:`Controller._reset`).
:func:`fault_columns` finds the optional fault flags of the observation.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
from numba import njit

from sat_attitude_env.observation import VALID_NAME, WHEEL_VALID_NAMES, ObservationLayout

__all__ = ["Controller", "observation_batch", "observation_columns", "validate_observation",
           "validate_wheel_action", "fault_columns"]


@njit(cache=True)
def _first_non_finite(obs):
    """Row of the first non-finite entry of ``obs`` ``(n, k)``, or -1 (one
    compiled pass: cheaper than numpy's per-call overhead at small ``n``)."""
    for i in range(obs.shape[0]):
        for j in range(obs.shape[1]):
            if not math.isfinite(obs[i, j]):
                return i
    return -1


def observation_columns(observation_names, needed, full_state: bool = False) -> tuple:
    """``(names, index)``: the environment's observation names (default:
    ``EarthPointing-v0``'s, or the full-state layout's) and the column of
    each of the ``needed`` names; ``ValueError`` naming any that is missing.
    A controller reads its inputs by name, so extra entries are ignored."""
    if observation_names is None:
        observation_names = ObservationLayout(full_state=full_state).names()
    names = tuple(observation_names)
    missing = [k for k in needed if k not in names]
    if missing:
        raise ValueError(f"observation_names lack {missing} (got {names})")
    return names, {k: names.index(k) for k in needed}


def fault_columns(observation_names) -> tuple:
    """``(earth_sensor_valid, (wheel_valid_1, wheel_valid_2, wheel_valid_3))``:
    the columns of the optional validity flags in ``observation_names``
    (:data:`~sat_attitude_env.observation.VALID_NAME`,
    :data:`WHEEL_VALID_NAMES`), -1 for each that is absent (absent: always
    valid).  A flag is read as set when it is >= 0.5."""
    names = tuple(observation_names)

    def column(name):
        return names.index(name) if name in names else -1

    return column(VALID_NAME), tuple(column(name) for name in WHEEL_VALID_NAMES)


def validate_observation(observation, obs_dim: int) -> tuple:
    """``(array (n, obs_dim) float64, batched)``; ``ValueError`` on a wrong
    shape, a dtype that is not real (complex, bool, string, object) or a
    non-finite entry."""
    try:
        obs = np.asarray(observation)
    except (TypeError, ValueError):
        obs = None
    if obs is None or obs.dtype.kind not in "fiu":
        kind = type(observation).__name__ if obs is None else f"dtype {obs.dtype}"
        raise ValueError(f"observation must be a real array of shape (n, {obs_dim}) or "
                         f"({obs_dim},), got {kind}")
    obs = obs.astype(np.float64, copy=False)
    batched = obs.ndim == 2
    if obs.ndim == 1:
        obs = obs[None, :]
    if obs.ndim != 2 or obs.shape[1] != obs_dim or obs.shape[0] < 1:
        raise ValueError(f"observation must have shape (n, {obs_dim}) or ({obs_dim},), "
                         f"got {np.shape(observation)}")
    if _first_non_finite(obs) >= 0:
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(obs))[0])
        raise ValueError(f"observation must be finite, got {obs[bad]!r} at index "
                         f"{bad if batched else bad[1:]}")
    return obs, batched


def validate_wheel_action(wheel_action, n: int) -> np.ndarray:
    """``wheel_action`` (``(n, 3)``, or ``(3,)`` for one satellite) as a
    float64 ``(n, 3)`` array, for a controller's ``set_executed_wheel_action``;
    ``ValueError`` on another shape or a non-finite entry."""
    given = wheel_action
    wheel_action = np.asarray(wheel_action)
    if wheel_action.dtype.kind not in "fiu":
        raise ValueError(f"wheel_action must be a real array of shape ({n}, 3), got dtype {wheel_action.dtype}")
    wheel_action = wheel_action.astype(np.float64, copy=False)
    if wheel_action.shape == (3,):
        wheel_action = wheel_action[None]
    if wheel_action.shape != (n, 3):
        raise ValueError(f"wheel_action of shape {np.shape(given)}: must be ({n}, 3) (or (3,) for "
                         "one satellite), the satellites of the last act()")
    if not np.all(np.isfinite(wheel_action)):
        raise ValueError(f"wheel_action={given!r}: must be finite")
    return wheel_action


def observation_batch(policy, observation, started: bool) -> tuple:
    """``(obs, batched)`` for a controller's ``act``: the observation
    checked by :func:`validate_observation` against ``policy.obs_dim``, the
    controller reset to its batch size if that changed before it
    ``started``; a change once started is a ``ValueError`` (it would mix
    satellites' memories)."""
    obs, batched = validate_observation(observation, policy.obs_dim)
    n = obs.shape[0]
    if n != policy._n:
        if started:
            raise ValueError(f"observation batch of {n} satellites, but the policy is running "
                             f"{policy._n}; call reset(num_envs={n}) first")
        policy.reset(num_envs=n)
    return obs, batched


class Controller:
    """Base of the classical controllers (the
    :class:`~sat_attitude_env.policy.Policy` protocol).

    A subclass sets ``config`` (its nominal
    :class:`~sat_attitude_env.config.SatelliteConfig`), reads its columns
    with :meth:`_read_columns`, calls :meth:`reset` at the end of its
    ``__init__`` and writes:

    * ``_reset(n)``: its memory for ``n`` satellites;
    * ``_act(obs)``: float32 ``(n, 6)`` actions for the checked ``(n,
      obs_dim)`` float64 observations;
    * optionally ``_absorb_wheel_torque(torque)``: take ``(n, 3)`` N m of
      wheel torque beyond what ``act`` commanded (for
      :meth:`set_executed_wheel_action`).
    """

    name = "Controller"
    #: The environment id this controller is meant for.
    env_id: str = ""

    def _read_columns(self, observation_names, needed, full_state: bool = False) -> dict:
        """Set ``observation_names`` and ``obs_dim``; return the column of
        each ``needed`` name (:func:`observation_columns`)."""
        self.observation_names, index = observation_columns(observation_names, needed, full_state)
        self.obs_dim = len(self.observation_names)
        return index

    def reset(self, seed: Optional[int] = None, num_envs: int = 1) -> None:
        """Clear every internal state for ``num_envs`` satellites (``seed`` is
        accepted for the protocol; the controller draws nothing)."""
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be an integer >= 1")
        self._n = int(num_envs)
        self._steps = 0
        # The wheel part of the last action act() returned (normalised).
        self._wheel_action = np.zeros((self._n, 3))
        self._reset(self._n)

    def _reset(self, n: int) -> None:
        raise NotImplementedError

    def act(self, observation) -> np.ndarray:
        """Normalised actions ``(n, 6)`` float32 for observations ``(n,
        obs_dim)`` (or ``(6,)`` for ``(obs_dim,)``)."""
        obs, batched = observation_batch(self, observation, self._steps > 0)
        action = self._act(obs)
        self._wheel_action = action[:, :3].astype(np.float64)
        self._steps += 1
        return action if batched else action[0]

    def _act(self, obs: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def set_executed_wheel_action(self, wheel_action) -> None:
        """Tell the controller the wheel action the satellites executed over
        the period :meth:`act` just decided, when it is not the one ``act``
        returned (an agent or exploration noise drove them: DAgger, DART).

        ``wheel_action`` ``(n, 3)`` (or ``(3,)`` for one satellite):
        normalised wheel torques, clipped to ``[-1, 1]`` as the simulator
        clips them, times ``max_wheel_torque`` of the nominal config (N m).
        The controller's known body torque of the period then carries the
        wheel torque actually executed, so the difference is not taken for
        an unknown disturbance; the wheel momentum limits (they bind only
        at saturated wheels) and the coils are left as ``act`` computed
        them.  Telling the action ``act`` returned changes nothing.  Call it
        between an ``act`` and the next; ``ValueError`` before the first
        ``act``, for another batch size, a non-finite entry or a controller
        that cannot take it.
        """
        wheel_action = validate_wheel_action(wheel_action, self._n)
        if not self._steps:
            raise ValueError("set_executed_wheel_action before act(): no period has been decided")
        executed = np.clip(wheel_action, -1.0, 1.0)
        self._absorb_wheel_torque((executed - self._wheel_action) * self.config.max_wheel_torque)
        self._wheel_action = executed

    def _absorb_wheel_torque(self, torque: np.ndarray) -> None:
        raise ValueError(f"{type(self).__name__} does not take an executed wheel action")
