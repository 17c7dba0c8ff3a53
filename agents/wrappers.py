"""Agent-side layers: what a learned controller adds between itself and the
environment every controller is scored on.

Yaw is not measured, so a memoryless policy of the current observation
cannot control it: yaw only shows through its coupling into roll
(gyroscopic ``H psi1_dot`` term, docs/physics.md §4) over hundreds of seconds.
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
observation and the action history with zeros.  With
``AgentSpec.filters`` the low-pass states of the same ``o`` (and ``a``)
follow, updated at every decision (:class:`HistoryBuffer`).

The environment action is ``a * (wheel_scale, wheel_scale, wheel_scale,
coil_scale, coil_scale, coil_scale)``: with ``wheel_scale = 0.01`` the
agent's full range is 1e-3 N m of the wheels' 0.1 N m, ten times the
largest torque the paper's loops ask for; the finer resolution is what
lets a Gaussian policy hold 1e-4 N m commands.

Decision period ``r``: the action is held for ``r`` control periods of
the 1-s environment, in training by one action-repeat layer
(:class:`agents.vec_env.SatVecEnv`'s ``hold``, for stand-alone and residual
agents alike; :class:`AgentWrapper` on one environment) whose reward is
the mean of the ``r`` periods' rewards; at evaluation the policy holds its
action for ``r`` steps of the benchmark environment and reads the
observation at each decision instant, so both see the same process.

Two implementations share one batched core, :class:`HistoryBuffer`:
:class:`VecAgentWrapper` (an SB3 ``VecEnvWrapper``, like ``VecFrameStack``
but with actions) for training, and :class:`AgentWrapper` (a
``gymnasium.Wrapper`` for one environment, e.g. as the RL Zoo's
``env_wrapper``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnvWrapper

from .spec import ACTION_DIM, AgentSpec, HistoryBuffer

__all__ = ["AgentSpec", "HistoryBuffer", "AgentWrapper", "VecAgentWrapper"]


def _clip_action(action, n=None) -> np.ndarray:
    a = np.asarray(action, dtype=np.float32)
    a = a.reshape((n, ACTION_DIM) if n is not None else (ACTION_DIM,))
    return np.clip(a, -1.0, 1.0)


class VecAgentWrapper(VecEnvWrapper):
    """SB3 ``VecEnvWrapper``: action scaling and history for a vectorised
    environment that already holds each action for the decision period and
    gives the training reward (:class:`agents.vec_env.SatVecEnv`).  ``terminal_observation`` in the infos is
    replaced by the agent's stacked observation of that last step, so value
    bootstrapping on truncation sees what the policy would have seen.
    With ``spec.privileged`` the simulator's truth of the same instant is
    appended to every observation (for an asymmetric critic; the
    simulator must give those info keys, as :func:`make_training_env` asks).
    """

    def __init__(self, venv, spec: AgentSpec):
        self.agent_spec = spec
        self._scale = spec.action_scale.astype(np.float32)
        period = venv.get_attr("config")[0].control_period if spec.filters else None
        self.history = HistoryBuffer(venv.num_envs, venv.observation_space.shape[0], spec, period)
        super().__init__(venv, observation_space=spec.observation_space(venv.observation_space),
                         action_space=spaces.Box(-1.0, 1.0, (ACTION_DIM,), dtype=np.float32))
        self._actions = None

    def reset(self):
        obs = self.venv.reset()
        self.history.reset(obs)
        return self._observation()

    def _observation(self, rows=slice(None), truth=None) -> np.ndarray:
        """The stacked agent observation, followed by the privileged truth
        (``AgentSpec.privileged``) of the current instant, or of ``truth``
        (a per-key mapping for ``rows``)."""
        stacked = self.history.stacked(rows)
        if not self.agent_spec.privileged:
            return stacked
        if truth is None:
            info = self.venv.last_info
            truth = {key: np.asarray(info[key])[rows] for key in self.agent_spec.privileged}
        parts = [stacked] + [np.asarray(truth[key], dtype=np.float32).reshape(len(stacked), -1)
                             for key in self.agent_spec.privileged]
        return np.concatenate(parts, axis=1)

    def step_async(self, actions):
        self._actions = _clip_action(actions, self.num_envs)
        self.venv.step_async(self._actions * self._scale)

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        finals = np.flatnonzero(dones)
        if finals.size:
            last = obs.copy()
            for i in finals:
                last[i] = infos[i]["terminal_observation"]
            self.history.push(last, self._actions)
            for i in finals:
                # infos hold the finished episode's last values (SatVecEnv).
                truth = {key: infos[i][key][None] for key in self.agent_spec.privileged}
                infos[i]["terminal_observation"] = self._observation([i], truth)[0]
            self.history.reset(obs, dones)
        else:
            self.history.push(obs, self._actions)
        return self._observation(), rewards, dones, infos

    def get_state(self) -> dict:
        return self.history.get_state()

    def set_state(self, state: dict) -> None:
        self.history.set_state(state)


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
        period = env.unwrapped.config.control_period if spec.filters else None
        self.history = HistoryBuffer(1, env.observation_space.shape[0], spec, period)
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
                # The angles the environment's reward scores: the tracking error
                # on the maneuver task, the attitude on Earth pointing.
                error = info["tracking_error"] if "tracking_error" in info else info["attitude"]
                reward = float(self.agent_spec.shaped_reward(
                    np.asarray(error), terms["wheel_effort"] + terms["coil_effort"]))
            total += float(reward)
            if terminated or truncated:
                break
        self.history.push(obs[None], a[None])
        return self.history.stacked()[0], total / (k + 1), terminated, truncated, info
