"""What an agent is, apart from its network: :class:`AgentSpec` (history,
low-pass filter bank, decision period, action scaling, training reward,
base controller) and :class:`HistoryBuffer`, the batched history (and
filter states) both the training wrappers
(:mod:`agents.wrappers`) and the evaluation policy (:mod:`agents.policy`)
use.  Needs only numpy and Gymnasium, so loading a policy's description
never imports the training stack.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Optional

import numpy as np
from gymnasium import spaces

__all__ = ["ACTION_DIM", "PRIVILEGED_KEYS", "AgentSpec", "HistoryBuffer"]

ACTION_DIM = 6

#: Simulator truth an asymmetric critic may read (each 3 numbers, SI units):
#: attitude (rad, body against orbit frame), body rate (rad/s), wheel momentum
#: (N m s), disturbance torque (N m), and on the maneuver task the tracking
#: error (rad, body against desired frame) and tracking rate (rad/s, body rate
#: relative to the desired frame); an environment without them refuses them.
PRIVILEGED_KEYS = ("attitude", "body_rate", "wheel_momentum", "disturbance_torque", "tracking_error",
                   "tracking_rate")


@dataclass(frozen=True)
class AgentSpec:
    """How an agent sees and drives the environment.

    Attributes:
        history: observations stacked (``k >= 1``; 1 = the current one only).
        include_actions: also stack the last ``history`` actions.
        decision_period: control periods each action is held (integer >= 1).
        wheel_scale: environment wheel command per unit agent action
            (fraction of ``max_wheel_torque``), in (0, 1].
        coil_scale: environment coil command per unit agent action
            (fraction of ``max_dipole``), in [0, 1]; 0 switches the coils off.
        reward_scales: training-only reward shaping: when given, the
            attitude term of the reward becomes the mean over these scales
            ``s`` (rad) of ``1 / (1 + |psi|^2 / s^2)``, from the true
            attitude in the simulator's info (on the maneuver task the
            tracking error, body against desired frame, the angles its
            reward scores); the effort terms are kept.
            Empty: the environment's reward.  Evaluation always scores the
            environment's own reward and angles.
        residual: name of a base controller (``"paper"`` on Earth
            pointing, ``"maneuver"`` on the maneuver task, see
            :mod:`agents.residual`) whose action the agent's is added to,
            or empty for a standalone agent.
        filters: time constants ``tau`` (s, each > 0, distinct) of a fixed
            bank of first-order low-pass filters (exponential moving
            averages) the actor also reads: for each ``tau``, one state per
            observation channel and, with ``include_actions``, per
            component of the agent's previous action (agent units).  They
            give the actor memory beyond the ``history`` window (the LQG's
            estimator integrates its sensors over ~1000-2000 s).  Updated
            once per decision, from the values the history stacks at that
            decision (see :class:`HistoryBuffer`).  Empty (default): no
            filters, and the agent observation is the history alone.
        privileged: training-only truth for an asymmetric critic
            (:mod:`agents.asymmetric`): names of :data:`PRIVILEGED_KEYS`
            appended, from the simulator's info at the same instant, after
            the agent observation during training.  The actor never reads
            them; at run time the agent is given its observation alone.
    """

    history: int = 1
    include_actions: bool = False
    decision_period: int = 1
    wheel_scale: float = 1.0
    coil_scale: float = 1.0
    reward_scales: tuple = ()
    residual: str = ""
    privileged: tuple = ()
    filters: tuple = ()

    def __post_init__(self):
        for name in ("history", "decision_period"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"AgentSpec.{name}={v!r}: must be an integer >= 1")
            object.__setattr__(self, name, int(v))
        if not isinstance(self.include_actions, bool):
            raise ValueError(f"AgentSpec.include_actions={self.include_actions!r}: must be True or False")
        if not 0.0 < float(self.wheel_scale) <= 1.0:
            raise ValueError(f"AgentSpec.wheel_scale={self.wheel_scale!r}: must be in (0, 1]")
        if not 0.0 <= float(self.coil_scale) <= 1.0:
            raise ValueError(f"AgentSpec.coil_scale={self.coil_scale!r}: must be in [0, 1]")
        object.__setattr__(self, "wheel_scale", float(self.wheel_scale))
        object.__setattr__(self, "coil_scale", float(self.coil_scale))
        scales = tuple(float(x) for x in (self.reward_scales or ()))
        if any(not np.isfinite(x) or x <= 0 for x in scales):
            raise ValueError(f"AgentSpec.reward_scales={self.reward_scales!r}: must be positive angles, rad")
        object.__setattr__(self, "reward_scales", scales)
        if self.residual:
            from .residual import BASE_CONTROLLERS

            if self.residual not in BASE_CONTROLLERS:
                raise ValueError(f"AgentSpec.residual={self.residual!r}: must be '' or one of {BASE_CONTROLLERS}")

        privileged = tuple(self.privileged or ())
        bad = [k for k in privileged if k not in PRIVILEGED_KEYS] + (
            ["(repeated)"] if len(set(privileged)) != len(privileged) else [])
        if bad:
            raise ValueError(f"AgentSpec.privileged={self.privileged!r}: must be distinct names of "
                             f"{PRIVILEGED_KEYS}, got {bad}")
        object.__setattr__(self, "privileged", privileged)

        if isinstance(self.filters, (str, bytes)) or not np.iterable(self.filters):
            raise ValueError(f"AgentSpec.filters={self.filters!r}: must be a list of time constants, s")
        try:
            taus = tuple(float(x) for x in self.filters)
        except (TypeError, ValueError):
            raise ValueError(f"AgentSpec.filters={self.filters!r}: must be a list of time constants, s") from None
        if any(isinstance(x, bool) for x in self.filters) or any(not np.isfinite(x) or x <= 0 for x in taus) \
                or len(set(taus)) != len(taus):
            raise ValueError(f"AgentSpec.filters={self.filters!r}: must be distinct positive time constants, s")
        object.__setattr__(self, "filters", taus)

    @classmethod
    def from_dict(cls, d: dict) -> "AgentSpec":
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown agent setting(s) {unknown}; valid: {sorted(known)}")
        return cls(**d)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["reward_scales"] = list(self.reward_scales)
        d["privileged"] = list(self.privileged)
        # Without filters the manifest is the one written before they existed.
        if self.filters:
            d["filters"] = list(self.filters)
        else:
            del d["filters"]
        return d

    def actor_dim(self, env_obs_dim: int) -> int:
        """Size of the agent observation the actor reads: the history, then
        the filter states (``len(filters)`` per channel)."""
        return (self.history + len(self.filters)) * (int(env_obs_dim) + (ACTION_DIM if self.include_actions else 0))

    def filter_gains(self, control_period: float) -> np.ndarray:
        """Per-decision gains ``g = 1 - exp(-T / tau)`` of :attr:`filters`
        (float64, one per ``tau``), ``T = decision_period * control_period``
        (s) the time between decisions: the exact discretisation of
        ``dx/dt = (u - x) / tau`` for an input ``u`` held between decisions."""
        period = float(control_period)
        if not np.isfinite(period) or period <= 0:
            raise ValueError(f"control_period={control_period!r}: must be a positive time, s")
        # libm's expm1, one value at a time: numpy's dispatches to SIMD code
        # on AVX-512 CPUs whose last bit differs (in 8% of arguments).
        return np.array([-math.expm1(-self.decision_period * period / tau) for tau in self.filters])

    @property
    def privileged_dim(self) -> int:
        """Size of the privileged truth appended in training (3 per key)."""
        return 3 * len(self.privileged)

    def shaped_reward(self, attitude: np.ndarray, reward_terms_effort: np.ndarray) -> np.ndarray:
        """The ``reward_scales`` reward from true ``attitude`` ``(n, 3)`` rad
        (the tracking error on the maneuver task) and the environment's
        effort terms ``(n,)`` (see the attribute)."""
        e2 = np.sum(np.square(attitude), axis=-1)[..., None]
        scales = np.asarray(self.reward_scales)
        return np.mean(1.0 / (1.0 + e2 / scales**2), axis=-1) + reward_terms_effort

    @property
    def action_scale(self) -> np.ndarray:
        """Per-component factor from agent action to environment action."""
        return np.array([self.wheel_scale] * 3 + [self.coil_scale] * 3)

    def observation_space(self, env_space: spaces.Box) -> spaces.Box:
        """The model's observation space given the environment's: the agent
        observation, then (in training only) the privileged truth."""
        low = [np.tile(env_space.low, self.history)]
        high = [np.tile(env_space.high, self.history)]
        if self.include_actions:
            low.append(-np.ones(ACTION_DIM * self.history, dtype=np.float32))
            high.append(np.ones(ACTION_DIM * self.history, dtype=np.float32))
        if self.filters:
            # A low-pass state is a weighted mean of its inputs: in their bounds.
            m = len(self.filters)
            low.append(np.tile(env_space.low, m))
            high.append(np.tile(env_space.high, m))
            if self.include_actions:
                low.append(-np.ones(ACTION_DIM * m, dtype=np.float32))
                high.append(np.ones(ACTION_DIM * m, dtype=np.float32))
        if self.privileged:
            low.append(np.full(self.privileged_dim, -np.inf, dtype=np.float32))
            high.append(np.full(self.privileged_dim, np.inf, dtype=np.float32))
        return spaces.Box(np.concatenate(low).astype(np.float32), np.concatenate(high).astype(np.float32),
                          dtype=np.float32)


class HistoryBuffer:
    """The last ``k`` observations (and actions) of ``n`` satellites, and
    the low-pass filter states of :attr:`AgentSpec.filters`.

    Arrays are batched along the first axis; :meth:`reset` restarts the
    rows in ``mask``, :meth:`push` appends one decision, :meth:`stacked`
    gives the agent observations ``(n, k*d [+ k*6] [+ m*d [+ m*6]])`` in
    float32: the observation history, the action history, then the ``m``
    filters' observation states (filter-major: all ``d`` channels of the
    first ``tau``, then the next) and their action states.

    Filters: at every :meth:`push` of observation ``o`` and action ``a``
    (the values the history stacks, rounded to float32),
    ``x <- x + g * (u - x)`` per filter in float64 with ``g`` of
    :meth:`AgentSpec.filter_gains` (``control_period``, s, the
    environment's, required when there are filters).  They run at the
    decision period because the actor only ever sees the observations at
    decision instants (training's action-repeat layer returns the last
    one, and the expert it imitates decides at the same instants); the
    same arithmetic in training and at evaluation keeps the two
    bit-identical.  A reset sets the observation states to the first
    observation and the action states to zero, as the history is filled.
    """

    def __init__(self, n: int, obs_dim: int, spec: AgentSpec, control_period: Optional[float] = None):
        self.spec = spec
        self.obs = np.zeros((n, spec.history, obs_dim), dtype=np.float32)
        self.act = np.zeros((n, spec.history, ACTION_DIM), dtype=np.float32)
        self.filt_obs = self.filt_act = self._gain = None
        if spec.filters:
            if control_period is None:
                raise ValueError(f"AgentSpec.filters={list(spec.filters)}: the history needs the "
                                 "environment's control_period (s)")
            self._gain = spec.filter_gains(control_period)[:, None]
            m = len(spec.filters)
            self.filt_obs = np.zeros((n, m, obs_dim))
            self.filt_act = np.zeros((n, m, ACTION_DIM))

    def reset(self, obs: np.ndarray, mask: Optional[np.ndarray] = None) -> None:
        rows = slice(None) if mask is None else mask
        self.obs[rows] = np.asarray(obs, dtype=np.float32)[rows][:, None, :]
        self.act[rows] = 0.0
        if self._gain is not None:
            self.filt_obs[rows] = self.obs[rows, -1][:, None, :]
            self.filt_act[rows] = 0.0

    def push(self, obs: np.ndarray, action: np.ndarray) -> None:
        self.obs[:, :-1] = self.obs[:, 1:]
        self.obs[:, -1] = obs
        self.act[:, :-1] = self.act[:, 1:]
        self.act[:, -1] = action
        if self._gain is not None:
            # From the float32 values just stored: what the history holds.
            self.filt_obs += self._gain * (self.obs[:, -1][:, None, :] - self.filt_obs)
            self.filt_act += self._gain * (self.act[:, -1][:, None, :] - self.filt_act)

    def stacked(self, rows=slice(None)) -> np.ndarray:
        n = self.obs[rows].shape[0]
        parts = [self.obs[rows].reshape(n, -1)]
        if self.spec.include_actions:
            parts.append(self.act[rows].reshape(n, -1))
        if self._gain is not None:
            parts.append(self.filt_obs[rows].reshape(n, -1).astype(np.float32))
            if self.spec.include_actions:
                parts.append(self.filt_act[rows].reshape(n, -1).astype(np.float32))
        return np.concatenate(parts, axis=1)

    def get_state(self) -> dict:
        """Copies of the buffers (the filter states only when there are filters)."""
        state = {"obs": self.obs.copy(), "act": self.act.copy()}
        if self._gain is not None:
            state |= {"filt_obs": self.filt_obs.copy(), "filt_act": self.filt_act.copy()}
        return state

    def set_state(self, state: dict) -> None:
        self.obs[...] = state["obs"]
        self.act[...] = state["act"]
        if self._gain is not None:
            self.filt_obs[...] = state["filt_obs"]
            self.filt_act[...] = state["filt_act"]
