"""Agent-side layers: what a learned controller adds between itself and the
environment every controller is scored on.

Yaw is not measured, so a memoryless policy of the current observation
cannot control it: yaw only shows through its coupling into roll
(gyroscopic ``H psi1_dot`` term, PHYSICS.md §4) over hundreds of seconds.
An MLP agent therefore sees a *history*; and because the dynamics are slow
and the needed torques tiny, it also decides at a coarser *decision period*
and in *scaled* action units.  All three are described by one
:class:`AgentSpec`, recorded in the run manifest and replayed exactly by
:class:`agents.policy.AgentPolicy` at evaluation time.

The agent observation at decision ``t`` (``k = history``, ``d`` the
environment's observation size) is::

    [o_{t-k+1}, ..., o_t,  a_{t-k}, ..., a_{t-1}]     (actions if include_actions)

oldest first; ``o`` raw environment observations taken at decision
instants, ``a`` the agent's own actions in its scaled units ``[-1, 1]``.
After a reset the observation history is filled with the first
observation and the action history with zeros.

The environment action is ``a * (wheel_scale, wheel_scale, wheel_scale,
coil_scale, coil_scale, coil_scale)``: with ``wheel_scale = 0.01`` the
agent's full range is 1e-3 N m of the wheels' 0.1 N m, ten times the
largest torque the paper's loops ask for; the finer resolution is what
lets a Gaussian policy hold 1e-4 N m commands.

Decision period ``r`` (s): the action is held for ``r`` control periods of
the 1-s environment.  For training this hold is the simulator's own
zero-order hold (``control_period = r``, ``substeps = r``: the same RK4
steps, ``r`` times fewer Python calls); at evaluation the policy holds its
action for ``r`` steps of the benchmark environment and reads the
observation at each decision instant, so both see the same process.

Two implementations share one batched core, :class:`HistoryBuffer`:
:class:`VecAgentWrapper` (an SB3 ``VecEnvWrapper``, like ``VecFrameStack``
but with actions) for training, and :class:`AgentWrapper` (a
``gymnasium.Wrapper`` for one environment, e.g. as the RL Zoo's
``env_wrapper``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Optional

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper

__all__ = ["AgentSpec", "HistoryBuffer", "AgentWrapper", "VecAgentWrapper", "training_env_kwargs"]

ACTION_DIM = 6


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
            attitude in the simulator's info; the effort terms are kept.
            Empty: the environment's reward.  Evaluation always scores the
            environment's own reward and angles.
        residual: name of a base controller (``"paper"``, see
            :mod:`agents.residual`) whose action the agent's is added to,
            or empty for a standalone agent.
    """

    history: int = 1
    include_actions: bool = False
    decision_period: int = 1
    wheel_scale: float = 1.0
    coil_scale: float = 1.0
    reward_scales: tuple = ()
    residual: str = ""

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
        return d

    def shaped_reward(self, attitude: np.ndarray, reward_terms_effort: np.ndarray) -> np.ndarray:
        """The ``reward_scales`` reward from true ``attitude`` ``(n, 3)`` rad
        and the environment's effort terms ``(n,)`` (see the attribute)."""
        e2 = np.sum(np.square(attitude), axis=-1)[..., None]
        scales = np.asarray(self.reward_scales)
        return np.mean(1.0 / (1.0 + e2 / scales**2), axis=-1) + reward_terms_effort

    @property
    def action_scale(self) -> np.ndarray:
        """Per-component factor from agent action to environment action."""
        return np.array([self.wheel_scale] * 3 + [self.coil_scale] * 3)

    def observation_space(self, env_space: spaces.Box) -> spaces.Box:
        """The agent's observation space given the environment's."""
        low = [np.tile(env_space.low, self.history)]
        high = [np.tile(env_space.high, self.history)]
        if self.include_actions:
            low.append(-np.ones(ACTION_DIM * self.history, dtype=np.float32))
            high.append(np.ones(ACTION_DIM * self.history, dtype=np.float32))
        return spaces.Box(np.concatenate(low).astype(np.float32), np.concatenate(high).astype(np.float32),
                          dtype=np.float32)


def training_env_kwargs(env_kwargs: dict, spec: AgentSpec) -> dict:
    """Environment keyword arguments for training an agent with ``spec``:
    the decision period becomes the simulator's zero-order-hold period
    (``control_period`` and ``substeps`` multiplied by it).  A residual
    agent's base controller runs at the environment's own period instead."""
    out = dict(env_kwargs)
    if spec.decision_period > 1 and not spec.residual:
        from sat_attitude_env import SatelliteConfig

        base = SatelliteConfig()
        out["control_period"] = float(env_kwargs.get("control_period", base.control_period)) * spec.decision_period
        out["substeps"] = int(env_kwargs.get("substeps", base.substeps)) * spec.decision_period
    return out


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


def _clip_action(action, n=None) -> np.ndarray:
    a = np.asarray(action, dtype=np.float32)
    a = a.reshape((n, ACTION_DIM) if n is not None else (ACTION_DIM,))
    return np.clip(a, -1.0, 1.0)


class VecAgentWrapper(VecEnvWrapper):
    """SB3 ``VecEnvWrapper``: action scaling and history for a vectorised
    environment whose control period already is the decision period (see
    :func:`training_env_kwargs`).  ``terminal_observation`` in the infos is
    replaced by the agent's stacked observation of that last step, so value
    bootstrapping on truncation sees what the policy would have seen.
    """

    def __init__(self, venv, spec: AgentSpec):
        self.agent_spec = spec
        self._scale = spec.action_scale.astype(np.float32)
        self.history = HistoryBuffer(venv.num_envs, venv.observation_space.shape[0], spec)
        super().__init__(venv, observation_space=spec.observation_space(venv.observation_space),
                         action_space=spaces.Box(-1.0, 1.0, (ACTION_DIM,), dtype=np.float32))
        self._actions = None

    def reset(self):
        obs = self.venv.reset()
        self.history.reset(obs)
        return self.history.stacked()

    def step_async(self, actions):
        self._actions = _clip_action(actions, self.num_envs)
        self.venv.step_async(self._actions * self._scale)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        if self.agent_spec.reward_scales:
            rewards = self._shape(infos)
        finals = np.flatnonzero(dones)
        if finals.size:
            last = obs.copy()
            for i in finals:
                last[i] = infos[i]["terminal_observation"]
            self.history.push(last, self._actions)
            for i in finals:
                infos[i]["terminal_observation"] = self.history.stacked([i])[0]
            self.history.reset(obs, dones)
        else:
            self.history.push(obs, self._actions)
        return self.history.stacked(), rewards, dones, infos

    def _shape(self, infos) -> np.ndarray:
        try:
            attitude = np.array([info["attitude"] for info in infos])
            effort = np.array([info["effort_reward"] for info in infos])
        except KeyError:
            raise ValueError("reward_scales needs the simulator's truth: build the SatVecEnv with "
                             "info_keys=('attitude', 'effort_reward')") from None
        return self.agent_spec.shaped_reward(attitude, effort).astype(np.float32)

    def get_state(self) -> dict:
        return {"obs": self.history.obs.copy(), "act": self.history.act.copy()}

    def set_state(self, state: dict) -> None:
        self.history.obs[...] = state["obs"]
        self.history.act[...] = state["act"]


class AgentWrapper(gym.Wrapper):
    """The same agent layers for one Gymnasium environment running at its own
    control period: each action is scaled and held for
    ``spec.decision_period`` steps; the reward is the mean over those steps;
    the observation is the stacked history taken at decision instants.  The
    episode ends on the first sub-step that ends it.  A residual agent's base
    controller acts every step and the held correction is added.

    Usable as the RL Zoo's ``env_wrapper`` (``agents.wrappers.AgentWrapper``
    with keyword ``spec: {history: 8, ...}``) and to run a trained agent on
    the evaluation environment.
    """

    def __init__(self, env: gym.Env, spec=None, **spec_fields):
        super().__init__(env)
        if spec is None:
            spec = AgentSpec(**spec_fields)
        elif isinstance(spec, dict):
            spec = AgentSpec.from_dict(spec)
        self.agent_spec = spec
        self._scale = spec.action_scale
        self.history = HistoryBuffer(1, env.observation_space.shape[0], spec)
        self.observation_space = spec.observation_space(env.observation_space)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM,), dtype=np.float32)
        self._base = self._obs = None
        if spec.residual:
            from .residual import make_base_controller

            self._base = make_base_controller(spec.residual)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        if self._base is not None:
            self._base.reset(num_envs=1)
            self._obs = obs
        self.history.reset(obs[None])
        return self.history.stacked()[0], info

    def step(self, action):
        a = _clip_action(action)
        env_action = (a * self._scale).astype(np.float32)
        total = 0.0
        for k in range(self.agent_spec.decision_period):
            if self._base is not None:
                base = np.asarray(self._base.act(self._obs), dtype=np.float32)
                obs, reward, terminated, truncated, info = self.env.step(np.clip(base + env_action, -1, 1))
                self._obs = obs
            else:
                obs, reward, terminated, truncated, info = self.env.step(env_action)
            if self.agent_spec.reward_scales:
                terms = info["reward_terms"]
                reward = float(self.agent_spec.shaped_reward(
                    np.asarray(info["attitude"]), terms["wheel_effort"] + terms["coil_effort"]))
            total += float(reward)
            if terminated or truncated:
                break
        self.history.push(obs[None], a[None])
        return self.history.stacked()[0], total / (k + 1), terminated, truncated, info
