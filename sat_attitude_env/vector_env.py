"""A native vectorised environment: ``n`` satellites stepped by the same
compiled episode step as the single environment, plus autoreset.

:class:`SatelliteVectorEnv` is the base every task's vector environment
shares; a task's declares its parts, as its single environment does.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .env import info_slices, make_config, validate_action, validate_info_keys
from .episode import OBSERVE, SKIP, STEP, EarthPointingTask
from .observation import ObservationLayout
from .params import describe_satellite

__all__ = ["EarthPointingVectorEnv", "SatelliteVectorEnv"]


class SatelliteVectorEnv(VectorEnv):
    """``num_envs`` satellites of a task in one batched simulation (see
    :class:`EarthPointingVectorEnv` for the conventions).  Subclasses call
    :meth:`_setup` with their task's parts."""

    def _setup(self, task, num_envs, autoreset_mode, render_mode, info_keys) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be an integer >= 1")
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: the vector environment does not render;"
                             " render a single environment instead")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode={autoreset_mode!r}: must be 'NextStep' or 'SameStep'") from None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode={autoreset_mode!r}: must be 'NextStep' or 'SameStep'")
        self._task = task
        self._step = task.step
        self.config, self.layout = task.config, task.layout
        self.num_envs = n = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        self.observation_names = task.params.names
        self.info_keys = validate_info_keys(info_keys, task.info_keys)
        self._params = task.params
        self.single_observation_space = spaces.Box(task.params.low, task.params.high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._state = task.empty_state(n)
        self._vectors, self._scalars = info_slices(self.info_keys, task)
        self._terms = "reward_terms" in self.info_keys
        self._terms_column = task.truth["reward_terms"][0]
        self._finite_column = task.truth["state_finite"][0]
        self._rngs: list = [None] * n
        self._drawn: list = [None] * n
        self._all = np.ones(n, dtype=bool)
        self._all.setflags(write=False)  # shared by every info's masks
        # info with its Gymnasium masks laid out once: a step copies the
        # template and fills in the arrays (cheaper than building it).
        self._template = {}
        for key in self.info_keys:
            if key != "reward_terms":
                self._template[key] = None
                self._template["_" + key] = self._all
        self._terms_template = {"attitude": None, "wheel_effort": None, "coil_effort": None,
                                "_attitude": self._all, "_wheel_effort": self._all, "_coil_effort": self._all}
        self._step_all = np.full(n, STEP, dtype=np.int8)
        self._options = task.options(None)
        self._started = False
        # NextStep autoreset: which sub-environments reset on the next step,
        # and whether any does (the common case, none, costs no array test).
        self._autoreset = np.zeros(n, dtype=bool)
        self._pending = False

    # Gymnasium API

    def reset(self, *, seed=None, options: Optional[dict] = None):
        """Reset every sub-environment.  ``seed`` an int (sub-environment
        ``i`` gets ``seed + i``), a list of ``num_envs`` ints or ``None``s,
        or ``None``; ``options`` as for the single environment, applied to
        all sub-environments (and to later autoresets)."""
        n = self.num_envs
        seeds = self._seeds(seed)
        self._options = self._task.options(options)
        if seed is None or isinstance(seed, (int, np.integer)):
            super().reset(seed=None if seed is None else int(seed))
        # As gymnasium.Env.reset: a None seed keeps a sub-environment's
        # generator going (fresh entropy only for the very first reset).
        self._rngs = [seeding.np_random(s)[0] if s is not None or rng is None else rng
                      for s, rng in zip(seeds, self._rngs)]
        for i in range(n):
            self._start_episode(i)
        self._started = True
        self._pending = False
        obs, _, _, truth, _ = self._step(self._params, self._state, self._state.last_action,
                                           np.full(n, OBSERVE, dtype=np.int8))
        return obs, self._info(truth, None)

    def step(self, actions):
        n = self.num_envs
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = validate_action(actions, batch=n)
        resetting = self._autoreset if self._pending else None
        if resetting is not None:
            if not np.isfinite(a[~resetting]).all():
                self._step(self._params, self._state, a, np.where(resetting, SKIP, STEP).astype(np.int8))
            for i in np.flatnonzero(resetting):
                self._start_episode(i)
            mode = np.where(resetting, OBSERVE, STEP).astype(np.int8)
        else:
            mode = self._step_all
        obs, reward, flags, truth, (ended_count, not_finite) = self._step(self._params, self._state, a, mode)
        terminated, truncated = flags[0], flags[1]
        info = self._info(truth, self._all if resetting is None else ~resetting)
        if not_finite:
            finite = truth[:, self._finite_column] != 0.0
            info["state_finite"], info["_state_finite"] = finite, ~finite
        self._pending = False
        if ended_count:
            ended = terminated | truncated
            info["is_success"] = flags[2]
            info["_is_success"] = ended
            if self.autoreset_mode is AutoresetMode.SAME_STEP:
                obs, info = self._reset_same_step(ended, obs, info, truth)
            else:
                self._autoreset = ended
                self._pending = True
        return obs, reward, terminated, truncated, info

    @property
    def state(self) -> np.ndarray:
        """A copy of the physical states ``(num_envs, 10)`` (:mod:`sat_attitude_env.dynamics`)."""
        return self._state.x.copy()

    @property
    def satellites(self) -> list:
        """Each sub-environment's satellite as its current episode drew it
        (randomised parameters and faults included), as the single
        environment's ``satellite``:
        :func:`sat_attitude_env.params.describe_satellite`."""
        return [describe_satellite(row) for row in self._state.episode.sat]

    # Internals

    def _seeds(self, seed) -> list:
        n = self.num_envs
        if seed is None:
            return [None] * n
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + i for i in range(n)]
        if isinstance(seed, (list, tuple, np.ndarray)):
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed list has {len(seeds)} entries, expected num_envs={n}")
            for s in seeds:
                if s is not None and (isinstance(s, bool) or not isinstance(s, (int, np.integer)) or s < 0):
                    raise ValueError(f"seed list entries must be non-negative integers or None, got {s!r}")
            return [None if s is None else int(s) for s in seeds]
        raise ValueError(f"seed must be a non-negative integer, a list of num_envs={n} of them, "
                         f"or None; got {seed!r}")

    def _start_episode(self, i: int) -> None:
        self._drawn[i] = self._task.begin(self._state, i, self._rngs[i], self._options)

    def _info(self, truth, mask):
        info = self._template.copy()
        for key, lo, hi in self._vectors:
            info[key] = truth[:, lo:hi]
        for key, k in self._scalars:
            info[key] = truth[:, k]
        if mask is not None and self._terms:
            k = self._terms_column
            terms = self._terms_template.copy()
            terms["attitude"], terms["wheel_effort"], terms["coil_effort"] = (
                truth[:, k], truth[:, k + 1], truth[:, k + 2])
            if mask is not self._all:
                terms["_attitude"] = terms["_wheel_effort"] = terms["_coil_effort"] = mask
            info["reward_terms"] = terms
            info["_reward_terms"] = mask
        return info

    def _reset_same_step(self, ended, obs, info, truth):
        idx = np.flatnonzero(ended)
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in idx:
            final_obs[i] = obs[i].copy()
        final_info = dict(info)
        for key in list(final_info):
            if key.startswith("_"):
                final_info[key] = ended.copy()
        if "reward_terms" in final_info:
            final_info["reward_terms"] = {key: (ended.copy() if key.startswith("_") else value)
                                          for key, value in final_info["reward_terms"].items()}
        for i in idx:
            self._start_episode(i)
        new_obs, _, _, new_truth, _ = self._step(self._params, self._state, self._state.last_action,
                                                   np.where(ended, OBSERVE, SKIP).astype(np.int8))
        obs = obs.copy()
        obs[idx] = new_obs[idx]
        truth = truth.copy()
        truth[idx] = new_truth[idx]
        keep = ~ended
        info = self._info(truth, keep if self._terms else None)
        info["final_obs"], info["_final_obs"] = final_obs, ended.copy()
        info["final_info"], info["_final_info"] = final_info, ended.copy()
        return obs, info


class EarthPointingVectorEnv(SatelliteVectorEnv):
    """``num_envs`` independent copies of
    :class:`~sat_attitude_env.env.EarthPointingEnv` in one batched simulation.

    Sub-environment ``i`` behaves exactly as a single environment reset with
    seed ``seed + i`` and given the same actions: same draws, same
    trajectory, same observations (the tests check it).  Observations,
    rewards and flags are batched along the first axis; ``info`` holds the
    single environment's keys as ``(num_envs, ...)`` arrays with Gymnasium's
    ``_key`` masks.

    Autoreset follows Gymnasium 1.x: with ``autoreset_mode="NextStep"``
    (default) the step after an episode ends resets that sub-environment,
    ignores its action and returns its first observation with reward 0;
    ``"SameStep"`` resets at once and puts the last observation and info in
    ``info["final_obs"]`` and ``info["final_info"]``.

    Arguments: ``num_envs`` plus everything
    :class:`~sat_attitude_env.env.EarthPointingEnv` takes (except rendering).
    """

    def __init__(
        self,
        num_envs: int = 1,
        config=None,
        full_state: bool = False,
        observe_last_action: bool = False,
        observe_magnetometer: bool = False,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        render_mode: Optional[str] = None,
        info_keys=None,
        **config_fields: Any,
    ):
        config = make_config(config, config_fields)
        layout = ObservationLayout.from_flags(full_state, observe_last_action, observe_magnetometer)
        self._setup(EarthPointingTask(config, layout), num_envs, autoreset_mode, render_mode, info_keys)
