"""The Gymnasium environment: a thin adapter over the pure physics."""

from __future__ import annotations

import collections
import math
from typing import Any, Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .config import SatelliteConfig
from .dynamics import limit_commands, rk4_step
from .observation import ObservationLayout, is_finite_state, measure
from .sensors import NoiseBlocks
from .task import draw_episode, out_of_bounds, reward_terms, validate_options

__all__ = ["EarthPointingEnv", "validate_action", "make_config"]

_INFO_VECTORS = ("attitude", "body_rate", "wheel_momentum", "wheel_torque", "dipole",
                 "magnetic_field", "disturbance_torque")


def make_config(config: Optional[SatelliteConfig], fields: dict) -> SatelliteConfig:
    """The environment's config: ``config`` (default: the paper's satellite)
    with the named ``fields`` replaced and validated."""
    if config is None:
        return SatelliteConfig.from_kwargs(**fields)
    if not isinstance(config, SatelliteConfig):
        raise TypeError(f"config must be a SatelliteConfig or None, got {type(config).__name__}")
    SatelliteConfig.check_field_names(fields)
    return config.replace(**fields)


def validate_action(action, batch: Optional[int] = None) -> np.ndarray:
    """``action`` as float64, shape ``(6,)`` (or ``(batch, 6)``); a wrong shape
    or a non-finite entry raises ``ValueError`` naming the problem."""
    shape = (6,) if batch is None else (batch, 6)
    try:
        a = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"action must be a real array of shape {shape}, got {action!r}") from None
    if a.shape != shape:
        raise ValueError(f"action must have shape {shape}, got {a.shape}")
    if not np.isfinite(a).all():
        bad = np.argwhere(~np.isfinite(a))[0]
        raise ValueError(f"action must be finite, got {a[tuple(bad)]!r} at index {tuple(int(i) for i in bad)}")
    return a


class EarthPointingEnv(gym.Env):
    """Earth-pointing bias-momentum satellite without a yaw sensor.

    ## Description

    A rigid satellite on a circular inclined orbit keeps its body axes on the
    rotating orbit frame (radial, along-track, orbit normal) with three
    reaction wheels, one of them carrying a 12 N m s pitch bias, and three
    magnetic torque coils.  Gravity gradient, the geomagnetic field and the
    paper's orbit-periodic disturbance act on it.  A two-axis earth sensor
    measures roll and pitch only; yaw, a rotation about the local vertical,
    is invisible to it.  Attitude error angles are yaw ``psi1`` (about
    ``b1``, radial), roll ``psi2`` (about ``b2``, along-track) and pitch
    ``psi3`` (about ``b3``, orbit normal).  Physics: ``PHYSICS.md``,
    equations in :mod:`sat_attitude_env.dynamics`.

    ## Action Space

    ``Box(-1, 1, (6,), float32)``; entries outside are clipped.

    | index | command | scaled by |
    |-------|---------|-----------|
    | 0-2 | wheel torque ``h_dot`` about b1, b2, b3 (N m) | ``max_wheel_torque`` |
    | 3-5 | coil dipole along b1, b2, b3 (A m^2) | ``max_dipole`` |

    Commands are held for one ``control_period``.  A wheel torque that would
    carry a wheel beyond ``max_wheel_momentum`` from its nominal momentum
    ``(0, 0, bias)`` within the period is cut to reach the limit exactly.
    A non-finite action or a wrong shape raises ``ValueError`` and leaves the
    state unchanged.

    ## Observation Space

    ``Box(low, high, (7,), float32)`` (names in ``observation_names``):

    | index | observation | unit | bounds |
    |-------|-------------|------|--------|
    | 0 | measured roll (earth sensor) | rad | +-``earth_sensor_range`` |
    | 1 | measured pitch (earth sensor) | rad | +-``earth_sensor_range`` |
    | 2-4 | wheel momenta (tachometers) | N m s | nominal +- ``max_wheel_momentum`` |
    | 5 | cos of orbit phase ``Omega t`` | - | [-1, 1] |
    | 6 | sin of orbit phase | - | [-1, 1] |

    ``EarthPointingFullState-v0`` appends the measured yaw (rad, same noise)
    at index 7.  ``observe_last_action=True`` appends the previous action (6
    entries); ``observe_magnetometer=True`` appends the body-frame field (T,
    3 entries, ``magnetometer_sigma`` noise).  True attitude is never
    observed.

    ## Rewards

    ``r = 1 / (1 + |psi|^2 / s^2) - w_wheel mean(a_wheel^2) - w_coil mean(a_coil^2)``
    with ``psi`` the *true* (yaw, roll, pitch) after the step,
    ``s = reward_angle_scale`` (1e-3 rad), ``a`` the clipped action and the
    weights ``wheel_effort_weight`` and ``coil_effort_weight`` (0.01 each).
    Each step's reward lies in ``[-(w_wheel + w_coil), 1]`` (``[-0.02, 1]`` by
    default); the terms are in
    ``info["reward_terms"]``.

    ## Starting State

    Yaw, roll, pitch uniform in +-``initial_attitude_range`` (5e-3 rad); body
    rate relative to the orbit frame uniform in +-``initial_rate_range``
    (1e-5 rad/s); wheel momenta uniform in +-``initial_wheel_range`` (0.1 N m
    s) about ``(0, 0, bias)``; time 0 (the ascending node).  ``reset``
    options ``attitude``, ``body_rate``, ``wheel_momentum`` and ``time`` set
    these exactly.  Domain randomisation (``randomization``) draws inertia,
    bias, disturbance and sensor-noise factors first.

    ## Episode End

    Terminated when any true angle exceeds ``attitude_limit`` (0.35 rad) or
    the state is no longer finite (then ``info["state_finite"]`` is False).
    Truncated after ``episode_orbits`` orbits (default 1, 6959 steps).  On the
    last step ``info["is_success"]`` is True when no termination happened
    and every true angle stayed within ``success_tolerance`` (2e-3 rad) after
    the episode's first ``settle_time`` (2000 s).

    ## Info

    The truth, for evaluation and never for the policy: ``attitude`` (yaw,
    roll, pitch, rad), ``body_rate`` (relative to the orbit frame, body axes,
    rad/s), ``wheel_momentum`` (N m s), ``wheel_torque`` and ``dipole`` (as
    applied during the step, after saturation; N m, A m^2),
    ``magnetic_field`` (body, T), ``disturbance_torque`` (body, N m),
    ``time`` (s), ``reward_terms``.

    ## Arguments

    Every :class:`~sat_attitude_env.SatelliteConfig` field is a keyword
    argument, or pass ``config=SatelliteConfig(...)``; plus
    ``render_mode`` (``None`` or ``"rgb_array"``), ``full_state``,
    ``observe_last_action``, ``observe_magnetometer``.

    >>> import gymnasium as gym
    >>> import sat_attitude_env
    >>> env = gym.make("sat_attitude_env/EarthPointing-v0", episode_orbits=0.5)
    >>> env.unwrapped.config.bias_momentum
    12.0
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape
    (7,)

    ## Version History

    * v0: first release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        render_mode: Optional[str] = None,
        config: Optional[SatelliteConfig] = None,
        full_state: bool = False,
        observe_last_action: bool = False,
        observe_magnetometer: bool = False,
        **config_fields: Any,
    ):
        self.config = make_config(config, config_fields)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode={render_mode!r}: must be None or 'rgb_array'")
        self.render_mode = render_mode
        self.layout = ObservationLayout.from_flags(full_state, observe_last_action, observe_magnetometer)
        self.observation_names = self.layout.names()
        low, high = self.layout.bounds(self.config)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        self._noise = NoiseBlocks(1, self.layout.noise_channels(self.config))
        self._episode = None
        self._history = collections.deque(maxlen=2000)

    # Gymnasium API

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        opts = validate_options(options, self.config)
        super().reset(seed=seed)
        ep = draw_episode(self.np_random, self.config, opts)
        self._noise.restart(0, self.np_random)
        self._episode = ep
        self._q, self._w, self._h = ep.quaternion, ep.body_rate, ep.wheel_momentum
        self._steps = 0
        self._worst_after_settle = 0.0
        self._last_action = (0.0,) * 6
        self._history.clear()
        t = self.time
        obs, truth = self._observe(t)
        zero = (0.0, 0.0, 0.0)
        return obs, self._info(truth, zero, zero, None, t)

    def step(self, action):
        if self._episode is None:
            raise RuntimeError("call reset() before step()")
        try:
            a0, a1, a2, a3, a4, a5 = np.asarray(action, dtype=np.float64).tolist()
            # A sum is finite exactly when every term is (these are bounded commands).
            valid = math.isfinite(a0 + a1 + a2 + a3 + a4 + a5)
        except (TypeError, ValueError):
            valid = False
        if not valid:
            validate_action(action)  # raises with the reason
        a = (min(1.0, max(-1.0, a0)), min(1.0, max(-1.0, a1)), min(1.0, max(-1.0, a2)),
             min(1.0, max(-1.0, a3)), min(1.0, max(-1.0, a4)), min(1.0, max(-1.0, a5)))
        ep, cfg = self._episode, self.config
        p = ep.params
        tau, m = limit_commands(a, self._h, p)
        self._q, self._w, self._h = rk4_step(self._q, self._w, self._h, tau, m, self.time, p)
        self._steps += 1
        t = self.time
        self._last_action = a
        finite = is_finite_state(self._q, self._w, self._h)
        obs, truth = self._observe(t, finite)
        yaw, roll, pitch = truth["attitude"]
        terminated = (not finite) or out_of_bounds(yaw, roll, pitch, cfg.attitude_limit)
        truncated = (not terminated) and self._steps >= cfg.episode_steps
        terms = reward_terms(yaw, roll, pitch, a, cfg) if finite else (0.0, 0.0, 0.0)
        if self._steps * cfg.control_period > cfg.settle_time:
            worst = max(abs(yaw), abs(roll), abs(pitch))
            if not worst <= self._worst_after_settle:
                self._worst_after_settle = worst
        info = self._info(truth, tau, m, terms, t)
        if not finite:
            info["state_finite"] = False
        if terminated or truncated:
            info["is_success"] = bool(
                not terminated and self._worst_after_settle <= cfg.success_tolerance
            )
        return obs, terms[0] + terms[1] + terms[2], bool(terminated), bool(truncated), info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; pass render_mode='rgb_array'")
            return None
        from .render import strip_chart

        return strip_chart(self._history, self.config)

    # Internals

    @property
    def time(self) -> float:
        """Simulation time since the ascending node, s."""
        return self._episode.time + self._steps * self.config.control_period

    def _observe(self, t, finite=True):
        ep = self._episode
        noise = self._noise.draw_first()
        obs, truth = measure(self._q, self._w, self._h, t, ep.params, noise,
                             ep.sensor_sigma, self._last_action, self.layout, self.config)
        if not finite:
            obs = [0.0] * len(obs)
        # Every component is already clipped to its sensor's range.
        obs = np.array(obs, dtype=np.float32)
        if self.render_mode is not None:
            self._history.append((t, truth["attitude"], (obs[0], obs[1]), self._h))
        return obs, truth

    def _info(self, truth, tau, m, terms, t):
        # One array, seven row views: a single numpy call per step.
        rows = np.array((truth["attitude"], truth["body_rate"], self._h, tau, m,
                         truth["magnetic_field"], truth["disturbance_torque"]))
        info = dict(zip(_INFO_VECTORS, rows))
        info["time"] = t
        if terms is not None:
            info["reward_terms"] = {"attitude": terms[0], "wheel_effort": terms[1],
                                    "coil_effort": terms[2]}
        return info
