"""What an agent is, apart from its network: :class:`AgentSpec` (history,
decision period, action scaling, training reward, base controller) and
:class:`HistoryBuffer`, the batched history both the training wrappers
(:mod:`agents.wrappers`) and the evaluation policy (:mod:`agents.policy`)
use.  Needs only numpy and Gymnasium, so loading a policy's description
never imports the training stack.
"""

from __future__ import annotations

import dataclasses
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
        return d

    def actor_dim(self, env_obs_dim: int) -> int:
        """Size of the agent observation the actor reads."""
        return self.history * (int(env_obs_dim) + (ACTION_DIM if self.include_actions else 0))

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
        if self.privileged:
            low.append(np.full(self.privileged_dim, -np.inf, dtype=np.float32))
            high.append(np.full(self.privileged_dim, np.inf, dtype=np.float32))
        return spaces.Box(np.concatenate(low).astype(np.float32), np.concatenate(high).astype(np.float32),
                          dtype=np.float32)


class HistoryBuffer:
    """The last ``k`` observations (and actions) of ``n`` satellites.

    Arrays are batched along the first axis; :meth:`reset` restarts the
    rows in ``mask``, :meth:`push` appends one decision, :meth:`stacked`
    gives the agent observations ``(n, k*d [+ k*6])`` in float32.
    """

    def __init__(self, n: int, obs_dim: int, spec: AgentSpec):
        self.spec = spec
        self.obs = np.zeros((n, spec.history, obs_dim), dtype=np.float32)
        self.act = np.zeros((n, spec.history, ACTION_DIM), dtype=np.float32)

    def reset(self, obs: np.ndarray, mask: Optional[np.ndarray] = None) -> None:
        rows = slice(None) if mask is None else mask
        self.obs[rows] = np.asarray(obs, dtype=np.float32)[rows][:, None, :]
        self.act[rows] = 0.0

    def push(self, obs: np.ndarray, action: np.ndarray) -> None:
        self.obs[:, :-1] = self.obs[:, 1:]
        self.obs[:, -1] = obs
        self.act[:, :-1] = self.act[:, 1:]
        self.act[:, -1] = action

    def stacked(self, rows=slice(None)) -> np.ndarray:
        parts = [self.obs[rows].reshape(self.obs[rows].shape[0], -1)]
        if self.spec.include_actions:
            parts.append(self.act[rows].reshape(self.act[rows].shape[0], -1))
        return np.concatenate(parts, axis=1)
