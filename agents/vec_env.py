"""Stable-Baselines3 ``VecEnv`` over the native batched simulator.

SB3 cannot drive a Gymnasium ``VectorEnv`` directly: it expects same-step
autoreset, the last observation of a finished episode in
``infos[i]["terminal_observation"]``, ``infos[i]["TimeLimit.truncated"]``
telling truncation from termination (so bootstrapping stays right), seeds
set through :meth:`VecEnv.seed` and used at the next :meth:`reset`, and a
list of per-environment info dicts.  :class:`SatVecEnv` provides exactly
that on top of the environment's native vector env
(:class:`~sat_attitude_env.EarthPointingVectorEnv`, or the maneuver task's)
in ``"SameStep"`` mode, without giving up its batched physics.

:func:`make_training_env` stacks the agent-side layers on it (action
scaling, history, episode statistics, normalisation) in the order
:mod:`agents.policy` replays at evaluation time.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable, Optional, Sequence

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecMonitor, VecNormalize

from sat_attitude_env import ENV_ID

from .spec import AgentSpec
from .wrappers import VecAgentWrapper

__all__ = ["SatVecEnv", "env_kwargs_for", "vector_env_class", "make_training_env", "agent_sat_vec_env",
           "vec_env_state", "set_vec_env_state"]

#: SB3's bound for a seed drawn when none is given (2**31 - 1).
_SEED_SPACE = 2**31 - 1


def _sat_spec(env_id: str):
    """The registration of ``env_id``; ``ValueError`` unless it is one of
    this package's environments with a native vector entry point."""
    import sat_attitude_env  # noqa: F401  (registers the ids)

    try:
        spec = gym.spec(env_id)
    except gym.error.Error as e:
        raise ValueError(f"unknown environment id {env_id!r}: {e}") from None
    entry = spec.vector_entry_point
    if not isinstance(entry, str) or not entry.startswith("sat_attitude_env."):
        raise ValueError(f"{env_id!r} is not a sat_attitude_env environment "
                         f"(vector entry point {entry!r})")
    return spec


def env_kwargs_for(env_id: str, env_kwargs: Optional[dict] = None) -> dict:
    """Keyword arguments of the registered ``env_id`` merged with
    ``env_kwargs`` (the latter win); raises ``ValueError`` for an id that is
    not one of this package's environments."""
    return dict(_sat_spec(env_id).kwargs) | dict(env_kwargs or {})


def vector_env_class(env_id: str) -> type:
    """The native vector env class registered for ``env_id``
    (:class:`~sat_attitude_env.EarthPointingVectorEnv` for Earth pointing)."""
    from gymnasium.envs.registration import load_env_creator

    return load_env_creator(_sat_spec(env_id).vector_entry_point)


class SatVecEnv(VecEnv):
    """``num_envs`` satellites as one SB3 ``VecEnv``.

    Arguments:
        num_envs: number of satellites simulated together.
        env_id: a registered ``sat_attitude_env`` id (Earth pointing, with or
            without measured yaw, or ``sat_attitude_env/Maneuver-v0``); its
            registered keyword arguments (e.g. ``full_state``) are applied
            first, and its native vector env is simulated.
        info_keys: keys of the simulator's ``info`` (e.g. ``"attitude"``)
            copied into every per-environment info dict; empty by default
            because copying costs time every step.  For a finished episode
            the values of its last step are given.  ``"effort_reward"`` is
            the sum of the reward's wheel and coil effort terms.  The
            simulator is built with only these keys (its ``info_keys``), so
            it does not assemble the rest of its info.
        **env_kwargs: everything the vector env takes (``SatelliteConfig``
            fields, ``observe_last_action``, the maneuver task's ``maneuver``
            ...).

    The action-repeat layer (one for every agent): each step holds the
    action for ``hold`` control periods of the simulator.  The reward is
    the **mean over the held periods** of the per-period reward (the
    environment's, or ``reward_fn(error (n, 3), effort (n,))`` of the
    truth, e.g. :meth:`agents.spec.AgentSpec.shaped_reward`; ``error`` is
    :attr:`error_key` of the info: the attitude for Earth pointing, the
    tracking error, body against desired frame, on the maneuver task), the same rule
    as :class:`agents.wrappers.AgentWrapper` on one environment.  An episode
    ends at the first period that ends it: its reward is the mean over its
    periods, its flags and info those of that period; the satellite then
    runs the rest of the hold in its new episode with no action (with the
    base controller alone, for a residual agent).  With ``residual`` (a
    name of :data:`agents.residual.BASE_CONTROLLERS`) the actions are
    corrections: in every period the base controller acts on the raw
    observation and the held correction is added.

    ``last_info`` is the simulator's info of the last reset or step (for
    a satellite whose episode just ended: its new episode's first instant),
    read by :class:`agents.wrappers.VecAgentWrapper` for the critic's
    privileged truth.

    Seeding follows SB3: :meth:`seed` stores ``seed + i`` for
    sub-environment ``i``, used by the next :meth:`reset` only.  A reset
    without stored seeds continues each satellite's own generator (as a
    Gymnasium environment's unseeded reset does); the generators are part
    of the simulator, which is the checkpointed state, so a resumed run
    continues exactly as an uninterrupted one.
    """

    def __init__(self, num_envs: int = 8, env_id: str = ENV_ID, info_keys: Iterable[str] = (),
                 residual: str = "", hold: int = 1, reward_fn: Optional[Callable] = None, **env_kwargs: Any):
        kwargs = env_kwargs_for(env_id, env_kwargs)
        kwargs.pop("autoreset_mode", None)
        self.env_id = env_id
        self.env_kwargs = kwargs
        self.info_keys = tuple(info_keys)
        kwargs.pop("info_keys", None)
        if isinstance(hold, bool) or not isinstance(hold, (int, np.integer)) or hold < 1:
            raise ValueError(f"hold={hold!r}: must be an integer >= 1")
        self.reward_fn = reward_fn
        from sat_attitude_env import ManeuverVectorEnv

        vector_cls = vector_env_class(env_id)
        #: The truth the environment's reward scores, and ``reward_fn`` is given.
        self.error_key = "tracking_error" if issubclass(vector_cls, ManeuverVectorEnv) else "attitude"
        # The simulator builds only the info read here (the cheap path for training).
        needed = self.info_keys + ((self.error_key, "reward_terms") if reward_fn is not None else ())
        sim_keys = tuple(dict.fromkeys("reward_terms" if k == "effort_reward" else k for k in needed))
        self.sim = vector_cls(num_envs, autoreset_mode="SameStep", info_keys=sim_keys, **kwargs)
        self.render_mode = None
        self._actions: Optional[np.ndarray] = None
        self.residual, self.hold = residual, int(hold)
        if residual:
            from .residual import RowResetController, check_base_controller, make_base_controller

            check_base_controller(residual, env_id)  # validates the name and its environment
            self._base = RowResetController(lambda: make_base_controller(residual), num_envs)
            self._restart = np.ones(num_envs, dtype=bool)
        self._obs = None
        super().__init__(num_envs, self.sim.single_observation_space, self.sim.single_action_space)

    @property
    def config(self):
        """The simulator's :class:`~sat_attitude_env.SatelliteConfig`."""
        return self.sim.config

    # VecEnv API

    def reset(self):
        seeds = list(self._seeds)
        if all(s is None for s in seeds):
            seeds = None
        elif any(s is None for s in seeds):
            raise ValueError(f"seed() must seed every sub-environment, got {seeds}")
        options = self._options[0] if self._options and self._options[0] else None
        obs, info = self.sim.reset(seed=seeds, options=options)
        self.last_info = info
        self._obs = obs
        if self.residual:
            self._restart[:] = True
        self.reset_infos = self._split_info(info, None)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, -1)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        if self.residual or self.hold > 1:
            return self._step_held()
        obs, reward, terminated, truncated, info = self.sim.step(self._actions)
        self.last_info = info
        self._obs = obs
        self._actions = None
        dones = terminated | truncated
        if self.reward_fn is not None:
            reward = self._period_reward(info, reward, dones)
        infos = self._split_info(info, dones)
        if dones.any():
            final_obs = info["final_obs"]
            final_info = info["final_info"]
            success = final_info.get("is_success")
            for i in np.flatnonzero(dones):
                infos[i]["terminal_observation"] = final_obs[i]
                infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
                if success is not None:
                    infos[i]["is_success"] = bool(success[i])
                for key in self.info_keys:
                    infos[i][key] = np.copy(self._info_value(final_info, key)[i])
        return obs, reward.astype(np.float32), dones, infos

    def _period_reward(self, info: dict, reward: np.ndarray, done: np.ndarray) -> np.ndarray:
        """One control period's reward: the environment's, or ``reward_fn``
        of the truth :attr:`error_key` and the effort terms (a finished
        episode's last values for rows in ``done``)."""
        if self.reward_fn is None:
            return reward
        key = self.error_key
        error, effort = info[key], self._info_value(info, "effort_reward")
        if done.any():
            final = info["final_info"]
            error = np.where(done[:, None], self._info_value(final, key), error)
            effort = np.where(done, self._info_value(final, "effort_reward"), effort)
        return self.reward_fn(error, effort)

    def _step_held(self):
        """``hold`` control periods with the action held (added to the base
        controller's, for a residual agent); the reward is the mean over the
        periods of the episode the action was taken in."""
        n = self.num_envs
        held, self._actions = self._actions, None
        ended = np.zeros(n, dtype=bool)
        total = np.zeros(n)
        periods = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        success = np.zeros(n, dtype=bool)
        final_obs = [None] * n
        values = {}
        for _ in range(self.hold):
            live = ~ended
            # A finished episode's satellite runs the rest of the hold in its
            # new episode without the old action (on the base controller alone).
            action = np.where(ended[:, None], 0.0, held)
            if self.residual:
                base = self._base.act(self._obs, self._restart)
                self._restart[:] = False
                # In float32, as AgentPolicy and AgentWrapper add them.
                action = np.clip(base.astype(np.float32) + action.astype(np.float32), -1.0, 1.0)
            obs, r, term, trunc, info = self.sim.step(action)
            done = term | trunc
            r = self._period_reward(info, r, done)
            total += np.where(live, r, 0.0)
            periods += live
            for key in self.info_keys:
                v = self._info_value(info, key)
                if done.any():
                    v = np.where(done.reshape((n,) + (1,) * (np.ndim(v) - 1)),
                                 self._info_value(info["final_info"], key), v)
                values[key] = v if key not in values else np.where(
                    live.reshape((n,) + (1,) * (np.ndim(v) - 1)), v, values[key])
            for i in np.flatnonzero(done & live):
                final_obs[i] = info["final_obs"][i]
                terminated[i] = term[i]
                success[i] = bool(info["final_info"].get("is_success", np.zeros(n, bool))[i])
            ended |= done
            if self.residual:
                self._restart |= done
            self._obs = obs
        self.last_info = info
        infos = [{"TimeLimit.truncated": False} for _ in range(n)]
        for key, v in values.items():
            for i in range(n):
                infos[i][key] = np.copy(v[i])
        for i in np.flatnonzero(ended):
            infos[i]["terminal_observation"] = final_obs[i]
            infos[i]["TimeLimit.truncated"] = not terminated[i]
            infos[i]["is_success"] = bool(success[i])
        return self._obs.copy(), (total / periods).astype(np.float32), ended, infos

    def close(self) -> None:
        self.sim.close()

    def seed(self, seed: Optional[int] = None) -> Sequence[Optional[int]]:
        if seed is None:
            seed = int(np.random.randint(0, _SEED_SPACE))
        return super().seed(int(seed))

    def get_attr(self, attr_name: str, indices=None) -> list:
        # One simulator serves every index; its attributes are shared.
        target = self if attr_name in ("render_mode", "env_id", "env_kwargs") else self.sim
        value = getattr(target, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        if list(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError("SatVecEnv shares one simulator: set_attr applies to every index only")
        setattr(self.sim, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        result = getattr(self.sim, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list:
        return [False for _ in self._get_indices(indices)]

    def get_images(self):
        return [None for _ in range(self.num_envs)]

    # Checkpointing: the simulator is plain numpy and Generators, so it pickles.

    def get_state(self) -> dict:
        """Everything needed to continue bit for bit (see :func:`vec_env_state`)."""
        state = {"sim": self.sim}
        state["obs"] = self._obs
        if self.residual:
            state |= {"base": self._base.controller, "restart": self._restart.copy()}
        return state

    def set_state(self, state: dict) -> None:
        sim = state["sim"]
        if sim.num_envs != self.num_envs or sim.config != self.sim.config:
            raise ValueError("checkpointed simulator does not match this environment "
                             f"(num_envs {sim.num_envs} vs {self.num_envs}, or another config)")
        self.sim = sim
        self._obs = state.get("obs")
        if self.residual:
            self._base.controller = state["base"]
            self._restart = state["restart"].copy()

    # Internals

    @staticmethod
    def _info_value(info: dict, key: str):
        if key == "effort_reward":
            terms = info.get("reward_terms")
            return None if terms is None else terms["wheel_effort"] + terms["coil_effort"]
        return info[key]

    def _split_info(self, info: dict, dones) -> list:
        infos = [{} for _ in range(self.num_envs)]
        if self.info_keys:
            for key in self.info_keys:
                values = self._info_value(info, key)
                if values is None:
                    continue
                for i in range(self.num_envs):
                    infos[i][key] = np.copy(values[i])
        if dones is not None:
            for i in range(self.num_envs):
                infos[i]["TimeLimit.truncated"] = False
        return infos


def _layers(venv):
    layers = []
    while True:
        layers.append(venv)
        if not hasattr(venv, "venv"):
            return layers
        venv = venv.venv


def vec_env_state(venv) -> dict:
    """The state of a stack of VecEnv layers that training must restore to
    continue exactly: the simulator and its random streams, history buffers,
    episode statistics and normalisation statistics.  Layers are matched by
    position and class name when restored by :func:`set_vec_env_state`."""
    state = []
    for layer in _layers(venv):
        if hasattr(layer, "get_state"):
            s = layer.get_state()
        elif isinstance(layer, VecNormalize):
            s = {k: getattr(layer, k) for k in ("obs_rms", "ret_rms", "returns", "old_obs", "old_reward")}
        elif isinstance(layer, VecMonitor):
            s = {k: getattr(layer, k) for k in ("episode_returns", "episode_lengths", "episode_count")}
        else:
            s = None
        state.append((type(layer).__name__, s))
    return {"layers": state}


def set_vec_env_state(venv, state: dict) -> None:
    """Restore what :func:`vec_env_state` saved into an identically built stack."""
    layers = _layers(venv)
    saved = state["layers"]
    names = [type(layer).__name__ for layer in layers]
    if names != [name for name, _ in saved]:
        raise ValueError(f"checkpointed environment layers {[n for n, _ in saved]} do not match {names}")
    for layer, (_, s) in zip(layers, saved):
        if s is None:
            continue
        if hasattr(layer, "set_state"):
            layer.set_state(s)
        else:
            for key, value in s.items():
                setattr(layer, key, value)


def agent_sat_vec_env(n_envs: int, env_id: str, env_kwargs: Optional[dict], spec,
                      info_keys: Iterable[str] = ()) -> SatVecEnv:
    """The :class:`SatVecEnv` an agent with ``spec`` steps: its action held
    for ``spec.decision_period`` control periods (over the base controller,
    for a residual agent), rewarded by ``spec``'s training reward."""
    kwargs = env_kwargs_for(env_id, env_kwargs)
    if isinstance(kwargs.get("randomization"), dict):
        # Hyperparameter files (YAML) give the randomisation as a mapping.
        from sat_attitude_env import DomainRandomization

        kwargs["randomization"] = DomainRandomization(**{
            k: tuple(v) if isinstance(v, list) else v for k, v in kwargs["randomization"].items()})
    reward_fn = spec.shaped_reward if spec.reward_scales else None
    return SatVecEnv(n_envs, env_id, info_keys=info_keys, residual=spec.residual, hold=spec.decision_period,
                     reward_fn=reward_fn, **kwargs)


def make_training_env(
    env_id: str = ENV_ID,
    n_envs: int = 8,
    env_kwargs: Optional[dict] = None,
    agent: Optional[dict] = None,
    normalize: Optional[dict] = None,
    gamma: float = 0.99,
    seed: Optional[int] = None,
    monitor: bool = True,
):
    """The vectorised training environment with the agent-side layers.

    Order (inside out): :class:`SatVecEnv` (the action held for the
    agent's decision period, the training reward) → action scaling → history → ``VecMonitor`` (episode return and length,
    in the original reward) → ``VecNormalize`` (when ``normalize`` is a
    dict of its keyword arguments; ``gamma`` is the agent's).

    ``agent`` holds the agent settings of :class:`agents.wrappers.AgentSpec`
    (as a dict).  Returns the outermost VecEnv.
    """
    spec = AgentSpec.from_dict(agent or {})
    info_keys = spec.privileged
    venv = VecAgentWrapper(agent_sat_vec_env(n_envs, env_id, env_kwargs, spec, info_keys), spec)
    if monitor:
        venv = VecMonitor(venv)
    if normalize is not None:
        venv = VecNormalize(venv, gamma=gamma, **normalize)
    if seed is not None:
        venv.seed(seed)
    return venv
