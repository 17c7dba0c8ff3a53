"""A native vectorised environment: ``n`` satellites stepped by the same batched
physics functions the single environment runs on scalars."""

from __future__ import annotations

from typing import Any, Optional

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .dynamics import limit_commands, params_from_config, rk4_step
from .env import make_config, validate_action
from .observation import ObservationLayout, measure
from .sensors import NoiseBlocks
from .task import draw_episode, out_of_bounds, reward_terms, validate_options

__all__ = ["EarthPointingVectorEnv"]

class EarthPointingVectorEnv(VectorEnv):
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
        **config_fields: Any,
    ):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be an integer >= 1")
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: the vector environment does not render;"
                             " render a single EarthPointingEnv instead")
        try:
            mode = AutoresetMode(autoreset_mode)
        except ValueError:
            raise ValueError(f"autoreset_mode={autoreset_mode!r}: must be 'NextStep' or 'SameStep'") from None
        if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode={autoreset_mode!r}: must be 'NextStep' or 'SameStep'")
        self.config = make_config(config, config_fields)
        self.num_envs = n = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {"autoreset_mode": mode, "render_modes": []}
        self.render_mode = None
        self.layout = ObservationLayout.from_flags(full_state, observe_last_action, observe_magnetometer)
        self.observation_names = self.layout.names()
        low, high = self.layout.bounds(self.config)
        self.single_observation_space = spaces.Box(low, high, dtype=np.float32)
        self.single_action_space = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self._noise = NoiseBlocks(n, self.layout.noise_channels(self.config))
        self._rngs: list = [None] * n
        self._all = np.ones(n, dtype=bool)
        self._q = self._w = self._h = None
        self._t0 = np.zeros(n)
        self._steps = np.zeros(n, dtype=np.int64)
        self._worst = np.zeros(n)
        self._last_action = np.zeros((n, 6))
        self._inertia = np.tile(np.array(self.config.inertia)[:, None], (1, n))
        self._bias = np.full(n, self.config.bias_momentum)
        self._dist_scale = np.full(n, self.config.disturbance_scale)
        self._sigma = np.full(n, self.config.earth_sensor_sigma)
        self._params = params_from_config(self.config)
        self._options: dict = {}
        self._autoreset = np.zeros(n, dtype=bool)

    # Gymnasium API

    def reset(self, *, seed=None, options: Optional[dict] = None):
        """Reset every sub-environment.  ``seed`` an int (sub-environment
        ``i`` gets ``seed + i``), a list of ``num_envs`` ints or ``None``s,
        or ``None``; ``options`` as for the single environment, applied to
        all sub-environments (and to later autoresets)."""
        n = self.num_envs
        self._options = validate_options(options, self.config)
        if seed is None or isinstance(seed, (int, np.integer)):
            super().reset(seed=None if seed is None else int(seed))
            seeds = [None if seed is None else int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"seed list has {len(seeds)} entries, expected num_envs={n}")
        # As gymnasium.Env.reset: a None seed keeps a sub-environment's
        # generator going (fresh entropy only for the very first reset).
        self._rngs = [seeding.np_random(s)[0] if s is not None or rng is None else rng
                      for s, rng in zip(seeds, self._rngs)]
        zeros = np.zeros(n)
        self._q = tuple(zeros.copy() for _ in range(4))
        self._w = tuple(zeros.copy() for _ in range(3))
        self._h = tuple(zeros.copy() for _ in range(3))
        for i in range(n):
            self._start_episode(i)
        self._autoreset[:] = False
        self._refresh_params()
        rows = self._noise.draw()
        obs, truth = self._measure(rows)
        zero3 = np.zeros((n, 3))
        return obs, self._info(truth, zero3, zero3, None, self._all)

    def step(self, actions):
        n = self.num_envs
        if self._q is None:
            raise RuntimeError("call reset() before step()")
        a = np.clip(validate_action(actions, batch=n), -1.0, 1.0)
        cfg, p = self.config, self._params
        cols = tuple(a[:, i] for i in range(6))
        tau, m = limit_commands(cols, self._h, p)
        with np.errstate(all="ignore"):  # non-finite states terminate below
            q, w, h = rk4_step(self._q, self._w, self._h, tau, m, self._time(), p)
        self._q, self._w, self._h = q, w, h
        self._steps += 1
        self._last_action = a

        resetting = self._autoreset if self.autoreset_mode is AutoresetMode.NEXT_STEP else None
        if resetting is not None and resetting.any():
            for i in np.flatnonzero(resetting):
                self._start_episode(i)
            self._refresh_params()
        rows = self._noise.draw()
        with np.errstate(all="ignore"):
            obs, truth = self._measure(rows)
        yaw, roll, pitch = truth["attitude"]
        finite = np.isfinite(np.stack(self._q + self._w + self._h)).all(axis=0)
        terminated = out_of_bounds(yaw, roll, pitch, cfg.attitude_limit) | ~finite
        truncated = ~terminated & (self._steps >= cfg.episode_steps)
        with np.errstate(all="ignore"):
            terms = reward_terms(yaw, roll, pitch, cols, cfg)
        terms = tuple(np.where(finite, x, 0.0) for x in terms)
        stepped = self._all if resetting is None else ~resetting
        if resetting is not None:
            terminated &= stepped
            truncated &= stepped
            terms = tuple(np.where(stepped, x, 0.0) for x in terms)
        reward = terms[0] + terms[1] + terms[2]
        settled = (self._steps * cfg.control_period > cfg.settle_time) & finite
        worst = np.maximum(np.maximum(np.abs(yaw), np.abs(roll)), np.abs(pitch))
        self._worst = np.where(settled, np.maximum(self._worst, worst), self._worst)
        ended = terminated | truncated
        info = self._info(truth, np.stack(tau, axis=1), np.stack(m, axis=1), terms, stepped)
        if resetting is not None:
            for key in ("wheel_torque", "dipole"):
                info[key][resetting] = 0.0
        if (~finite).any():
            info["state_finite"], info["_state_finite"] = finite, ~finite
        if ended.any():
            info["is_success"] = ended & ~terminated & (self._worst <= cfg.success_tolerance)
            info["_is_success"] = ended.copy()
        if self.autoreset_mode is AutoresetMode.SAME_STEP and ended.any():
            obs, info = self._reset_same_step(ended, obs, info)
            self._autoreset = np.zeros(n, dtype=bool)
        else:
            self._autoreset = ended
        return obs, reward, terminated, truncated, info

    # Internals

    def _time(self):
        return self._t0 + self._steps * self.config.control_period

    def _start_episode(self, i: int) -> None:
        rng = self._rngs[i]
        ep = draw_episode(rng, self.config, self._options)
        self._noise.restart(i, rng)
        for arrays, values in ((self._q, ep.quaternion), (self._w, ep.body_rate), (self._h, ep.wheel_momentum)):
            for array, value in zip(arrays, values):
                array[i] = value
        self._t0[i] = ep.time
        self._steps[i] = 0
        self._worst[i] = 0.0
        self._last_action[i] = 0.0
        self._inertia[:, i] = ep.inertia
        self._bias[i] = ep.bias_momentum
        self._dist_scale[i] = ep.disturbance_scale
        self._sigma[i] = ep.sensor_sigma

    def _refresh_params(self) -> None:
        # Scalars run faster than arrays of one repeated value: keep
        # per-satellite arrays only where randomisation makes them differ.
        if self.config.randomization is not None:
            self._params = params_from_config(
                self.config, inertia=tuple(self._inertia), bias_momentum=self._bias,
                disturbance_scale=self._dist_scale,
            )

    def _measure(self, rows, index=None):
        sel = (lambda x: x) if index is None else (lambda x: x[index])
        p = self._params
        if self.config.randomization is not None and index is not None:
            p = params_from_config(
                self.config, inertia=tuple(self._inertia[:, index]),
                bias_momentum=self._bias[index], disturbance_scale=self._dist_scale[index],
            )
        q, w, h = (tuple(sel(x) for x in s) for s in (self._q, self._w, self._h))
        noise = tuple(sel(rows[:, k]) for k in range(rows.shape[1]))
        last = tuple(sel(self._last_action[:, k]) for k in range(6))
        comps, truth = measure(q, w, h, sel(self._time()), p, noise, sel(self._sigma), last,
                               self.layout, self.config)
        obs = np.empty((len(comps[0]), len(comps)), dtype=np.float32)
        for k, c in enumerate(comps):
            obs[:, k] = c
        # Every component is already clipped to its sensor's range; only a
        # non-finite state (about to terminate) needs a stand-in.
        finite = np.isfinite(obs).all(axis=1)
        if not finite.all():
            obs[~finite] = 0.0
        return obs, {key: np.stack(value, axis=1) if key != "attitude" else value
                     for key, value in truth.items()} | {"wheel_momentum": np.stack(h, axis=1)}

    def _info(self, truth, tau, m, terms, mask):
        info = {
            "attitude": np.stack(truth["attitude"], axis=1),
            "body_rate": truth["body_rate"],
            "wheel_momentum": truth["wheel_momentum"],
            "wheel_torque": tau,
            "dipole": m,
            "magnetic_field": truth["magnetic_field"],
            "disturbance_torque": truth["disturbance_torque"],
            "time": self._time().copy(),
        }
        for key in list(info):
            info["_" + key] = self._all
        if terms is not None:
            info["reward_terms"] = {
                "attitude": terms[0], "wheel_effort": terms[1], "coil_effort": terms[2],
                "_attitude": mask, "_wheel_effort": mask, "_coil_effort": mask,
            }
            info["_reward_terms"] = mask
        return info

    def _reset_same_step(self, ended, obs, info):
        idx = np.flatnonzero(ended)
        final_obs = np.full(self.num_envs, None, dtype=object)
        for i in idx:
            final_obs[i] = obs[i].copy()
        final_info = {key: value for key, value in info.items()}
        for key in list(final_info):
            if key.startswith("_"):
                final_info[key] = ended.copy()
        for i in idx:
            self._start_episode(i)
        self._refresh_params()
        rows = self._noise.draw(active=ended)
        new_obs, truth = self._measure(rows, idx)
        obs = obs.copy()
        obs[idx] = new_obs
        info = {key: (value.copy() if isinstance(value, np.ndarray) else value)
                for key, value in info.items()}
        info["attitude"][idx] = np.stack(truth["attitude"], axis=1)
        for key in ("body_rate", "wheel_momentum", "magnetic_field", "disturbance_torque"):
            info[key][idx] = truth[key]
        for key in ("wheel_torque", "dipole"):
            info[key][idx] = 0.0
        info["time"][idx] = self._time()[idx]
        keep = ~ended
        info["reward_terms"] = {k: (v & keep if k.startswith("_") else v)
                                for k, v in info["reward_terms"].items()}
        info["_reward_terms"] = keep
        for key in ("is_success", "_is_success", "state_finite", "_state_finite"):
            info.pop(key, None)
        info["final_obs"], info["_final_obs"] = final_obs, ended.copy()
        info["final_info"], info["_final_info"] = final_info, ended.copy()
        return obs, info
