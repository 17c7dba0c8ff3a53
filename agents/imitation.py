"""A warm start by imitation: behaviour cloning of a classical controller.

Before reinforcement learning, the actor is fitted by least squares to the
actions a classical *expert* takes on the training satellites (behaviour
cloning), so that fine-tuning starts from a controller that already holds
the attitude instead of from one that tumbles.

The expert (:data:`EXPERTS`, each for one environment,
:data:`EXPERT_ENV_IDS`: ``"lqg"``, :class:`baselines.lqg.LQGBaseline` on
Earth pointing; ``"paper-maneuver"``,
:class:`baselines.maneuver.ManeuverBaseline` with the nonlinear one-way
decoupling, the registry's ``paper-maneuver``, on ``Maneuver-v0``) is
designed for the nominal satellite *at the agent's decision period*
(``control_period`` = decision period): it decides at the instants the
agent decides, and its filters assume the zero-order hold the agent's
action gets, so its actions are ones the agent can reproduce.  The expert drives
``n_envs`` training satellites (the training environment: its
randomisation, initial ranges and episode length) for ``orbits`` orbits;
each satellite restarts its expert when its episode ends
(:class:`agents.residual.RowResetController`).  Recorded per decision:
the agent observation the actor will see (the stacked history, whose
action part is the expert's actions in agent units) and the target, the
expert's action in agent units, clipped to ``[-1, 1]``.

The observation-normalisation statistics of the training environment's
``VecNormalize`` are set from the expert's data and then kept fixed
(:data:`FROZEN_COUNT`), the actor (``mlp_extractor.policy_net``
and ``action_net``) is fitted to the targets by Adam on the mean squared
error (or, ``fit="linear"``, its linear skip path by least squares:
:func:`_fit_linear`), and the Gaussian's ``log_std`` is set to ``log_std``
(the exploration fine-tuning starts with).

Covering the states the learner will visit (its small errors compound
over a day): DART (``noise``: the expert's satellites execute its action
plus Gaussian noise) and DAgger (``dagger_iterations``: the fitted actor
drives new satellites, the expert labels every state, the actor is
refitted on everything so far).  In both the executed action is not the
expert's, and its filter (the LQG's Kalman filter; the rate filters,
yaw-rate pseudo-measurement and yaw observer of ``ManeuverBaseline``),
which predicts with the torque it believes was applied, is told the wheel
torque actually executed (:func:`_tell_applied`); otherwise it reads the
difference as a torque disturbance and its labels drift.

While the critic is untrained its advantages are noise, and PPO's first
updates can undo the imitation; ``actor_freeze_timesteps`` (a
hyperparameter) keeps the actor fixed while the critic learns
(:func:`set_actor_trainable`, called at rollout boundaries).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from baselines.registry import CONTROLLERS, make_controller

from .spec import AgentSpec

__all__ = ["EXPERTS", "EXPERT_ENV_IDS", "FITS", "WarmStart", "collect_expert_data", "make_expert", "set_actor_trainable", "warm_start"]

#: Experts: registered controllers (:data:`baselines.registry.CONTROLLERS`), by their registry names.
EXPERTS = ("lqg", "paper-maneuver")

#: The environment each expert reads the observations of (the registry's).
EXPERT_ENV_IDS = {name: CONTROLLERS[name].env_id for name in EXPERTS}

#: How the actor is fitted to the expert's actions (:class:`WarmStart`).
FITS = ("adam", "linear")

#: Ridge term of the linear fit, as a share of the mean diagonal of the
#: normal equations: numerical only (normalised columns that are constant in
#: the data, such as a sensor flag that never dropped, make them singular).
LINEAR_RIDGE = 1e-6

#: The observation statistics' sample count after a warm start: so large
#: that ``VecNormalize``'s running updates leave them where imitation set them.
FROZEN_COUNT = 1e15


@dataclass(frozen=True)
class WarmStart:
    """Behaviour-cloning settings (the hyperparameter file's ``warm_start``).

    Attributes:
        expert: a name of :data:`EXPERTS`.
        n_envs: satellites the expert drives.
        orbits: how long it drives them, orbits.
        epochs: passes over the data.
        batch_size: samples per Adam step.
        learning_rate: Adam's step size.
        log_std: the Gaussian's log standard deviation afterwards (agent units).
        dagger_iterations: DAgger rounds after the first fit: the actor
            drives new satellites, the expert labels the states it reaches,
            and the actor is refitted on all the data so far.
        dagger_epochs: passes over the aggregated data in each round.
        noise: standard deviation (agent units) of Gaussian noise added to
            the action the expert's satellites execute (DART, Laskey et
            al. 2017): the data then covers the states just off the
            expert's path, labelled with the expert's own action.  The
            expert's filter takes the noise for the torque noise it models.
        fit: ``"adam"``: the whole actor by Adam on the mean squared error
            (``epochs``, ``dagger_epochs``, ``batch_size``,
            ``learning_rate``); ``"linear"``: the actor's linear skip path
            (``policy_kwargs: actor_skip=True``) by linear least squares on
            all the data so far (:func:`_fit_linear`), the MLP's share of the
            action net set to zero, so the actor is a linear map of its
            normalised observation (the Adam settings are then unused).
    """

    expert: str = "lqg"
    n_envs: int = 32
    orbits: float = 2.0
    epochs: int = 20
    batch_size: int = 256
    learning_rate: float = 1e-3
    log_std: float = -2.5
    dagger_iterations: int = 0
    dagger_epochs: int = 10
    noise: float = 0.0
    fit: str = "adam"

    def __post_init__(self):
        if self.fit not in FITS:
            raise ValueError(f"warm_start.fit={self.fit!r}: must be one of {FITS}")
        if self.expert not in EXPERTS:
            raise ValueError(f"warm_start.expert={self.expert!r}: must be one of {EXPERTS}")
        for name in ("n_envs", "epochs", "batch_size", "dagger_iterations", "dagger_epochs"):
            v = getattr(self, name)
            low = 0 if name == "dagger_iterations" else 1
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < low:
                raise ValueError(f"warm_start.{name}={v!r}: must be an integer >= {low}")
        for name in ("orbits", "learning_rate"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"warm_start.{name}={v!r}: must be positive")
        if not np.isfinite(self.noise) or self.noise < 0:
            raise ValueError(f"warm_start.noise={self.noise!r}: must be >= 0")
        if not np.isfinite(self.log_std):
            raise ValueError(f"warm_start.log_std={self.log_std!r}: must be finite")

    @classmethod
    def from_dict(cls, d) -> "WarmStart":
        if isinstance(d, str):
            return cls(expert=d)
        if not isinstance(d, dict):
            raise ValueError(f"warm_start={d!r}: must be an expert's name or a mapping")
        return cls(**d)


def make_expert(name: str, decision_period_s: float, observation_names):
    """A fresh expert for the nominal satellite (not the randomised truth)
    deciding every ``decision_period_s`` seconds and holding its action."""
    from sat_attitude_env import SatelliteConfig

    if name not in EXPERTS:
        raise ValueError(f"expert {name!r}: must be one of {EXPERTS}")
    base = SatelliteConfig()
    steps = decision_period_s / base.control_period
    config = base.replace(control_period=float(decision_period_s), substeps=int(round(base.substeps * steps)))
    return make_controller(name, config, observation_names=observation_names)


def collect_expert_data(spec: AgentSpec, env_id: str, env_kwargs: dict, settings: WarmStart, seed: int,
                        actor=None):
    """``(obs, targets, stats)``: training observations ``(m, d)`` (agent
    observation, then any privileged truth) and expert actions in agent
    units ``(m, 6)`` from ``settings.n_envs`` satellites over
    ``settings.orbits`` orbits; ``stats`` summarises the episodes.  The
    expert's actions drive the satellites, or, given ``actor`` (training
    observations -> agent actions), the actor's do (DAgger) while the
    expert, still assuming its own actions, labels each state."""
    from .residual import RowResetController
    from .vec_env import make_training_env

    if EXPERT_ENV_IDS[settings.expert] != env_id:
        fits = sorted(n for n, env in EXPERT_ENV_IDS.items() if env == env_id)
        raise ValueError(f"warm_start.expert={settings.expert!r} is made for {EXPERT_ENV_IDS[settings.expert]}, "
                         f"not {env_id}" + (f"; for {env_id}: {fits}" if fits else ""))
    venv = make_training_env(env_id, settings.n_envs, env_kwargs, spec.to_dict(), normalize=None, monitor=False,
                             seed=seed)
    try:
        sat = venv.venv
        sim = sat.sim
        names = sim.observation_names
        period = sim.config.control_period * sat.hold
        expert = RowResetController(lambda: make_expert(settings.expert, period, names), venv.num_envs)
        scale = spec.action_scale
        steps = int(np.ceil(settings.orbits * sim.config.orbit_period / period))
        obs = venv.reset()
        restart = np.ones(venv.num_envs, dtype=bool)
        rng = np.random.default_rng(seed)
        xs, ys = [], []
        episodes = terminations = 0
        for _ in range(steps):
            raw = venv.history.obs[:, -1]
            wanted = expert.act(raw, restart)
            target = np.clip(wanted / scale, -1.0, 1.0).astype(np.float32)
            xs.append(obs)
            ys.append(target)
            executed = target if actor is None else actor(obs)
            if settings.noise:
                executed = np.clip(executed + settings.noise * rng.standard_normal(executed.shape), -1.0, 1.0)
            _tell_applied(expert.controller, executed * scale)
            obs, _, dones, infos = venv.step(executed)
            restart = dones.copy()
            episodes += int(dones.sum())
            terminations += sum(1 for i in np.flatnonzero(dones) if not infos[i]["TimeLimit.truncated"])
        return (np.concatenate(xs), np.concatenate(ys),
                {"samples": int(steps * venv.num_envs), "episodes_ended": episodes, "terminations": terminations})
    finally:
        venv.close()


def _tell_applied(expert, executed: np.ndarray) -> None:
    """Tell the expert's filter the wheel torque the satellites will really get
    (``executed``, environment units) instead of its own
    (:meth:`baselines.lqg.LQGBaseline.set_executed_wheel_action`,
    :meth:`baselines.maneuver.ManeuverBaseline.set_executed_wheel_action`), so that
    its next prediction, and so its next label, is of the state the
    executed actions lead to (DAgger, DART).  The coils' difference (their
    torque, ~1e-5 N m, a fraction of whose error matters) is left as the
    expert's.  Without this the expert takes the agent's deviations for an
    unknown torque and its labels drift (measured: DAgger rounds then
    diverged, for the LQG)."""
    expert.set_executed_wheel_action(executed[:, :3])


def _actor_parameters(policy) -> list:
    return list(policy.mlp_extractor.policy_net.parameters()) + list(policy.action_net.parameters())


def set_actor_trainable(model, trainable: bool) -> None:
    """Freeze (``False``) or release the actor of a PPO-family ``model``
    (``policy_net``, ``action_net`` and ``log_std``); frozen parameters get
    no gradient, so the optimiser leaves them as they are."""
    policy = model.policy
    for p in _actor_parameters(policy) + [policy.log_std]:
        p.requires_grad_(trainable)


def warm_start(model, venv, spec: AgentSpec, env_id: str, env_kwargs: dict, settings: WarmStart,
               seed: int, on_round=None) -> dict:
    """Behaviour cloning of ``model``'s actor (see the module docstring);
    sets ``venv``'s ``VecNormalize`` observation statistics.  After each
    fit (round ``k``, 0 the first) ``on_round(decisions, k)`` is called
    with the decisions simulated so far.  Returns a summary (samples and
    loss per round, wall clock) for the run manifest."""
    import torch as th
    from stable_baselines3.common.vec_env import VecNormalize

    from .rundir import find_layer

    t0 = time.perf_counter()
    policy = model.policy
    if not hasattr(policy, "mlp_extractor") or hasattr(policy, "lstm_actor"):
        raise ValueError(f"warm_start: behaviour cloning is implemented for PPO's MLP actor, not "
                         f"{type(policy).__name__}")
    if settings.fit == "linear" and not getattr(policy.mlp_extractor, "actor_skip", False):
        raise ValueError("warm_start.fit='linear' fits the actor's linear skip path: needs policy "
                         "AsymmetricMlpPolicy with policy_kwargs actor_skip=True")
    x, y, stats = collect_expert_data(spec, env_id, env_kwargs, settings, seed)
    norm = find_layer(venv, VecNormalize)
    actor_dim = spec.actor_dim(_env_obs_dim(venv))
    if norm is not None and norm.norm_obs:
        # From the expert's data, fixed for every round and for fine-tuning:
        # the actor's inputs must keep meaning what they meant when it was
        # fitted (fine-tuning's first rollouts, from an actor still far from
        # the expert, would otherwise move them and undo the imitation).
        norm.obs_rms.mean = x.mean(axis=0, dtype=np.float64)
        norm.obs_rms.var = x.var(axis=0, dtype=np.float64)
        norm.obs_rms.count = FROZEN_COUNT
        mean, std = norm.obs_rms.mean[:actor_dim], np.sqrt(norm.obs_rms.var[:actor_dim] + norm.epsilon)
        clip = norm.clip_obs
    else:
        mean, std, clip = np.zeros(actor_dim), np.ones(actor_dim), np.inf

    def normalise(obs):
        return np.clip((obs[:, :actor_dim] - mean) / std, -clip, clip).astype(np.float32)

    def act(obs):
        with th.no_grad():
            out = policy.action_net(policy.mlp_extractor.forward_actor(th.as_tensor(normalise(obs))))
        return np.clip(out.numpy(), -1.0, 1.0)

    xs, ys = [normalise(x)], [y.astype(np.float32)]
    del x
    optimiser = th.optim.Adam(_actor_parameters(policy), lr=settings.learning_rate)
    generator = th.Generator().manual_seed(int(seed))
    def fit(epochs):
        if settings.fit == "linear":
            return _fit_linear(policy, xs, ys)
        return _fit(policy, optimiser, generator, xs, ys, epochs, settings.batch_size)

    rounds = [{"samples": stats["samples"], "terminations": stats["terminations"], "mse": fit(settings.epochs)}]
    if on_round is not None:
        on_round(stats["samples"], 0)
    for k in range(settings.dagger_iterations):
        # New satellites each round (seeds offset by the round).
        xk, yk, sk = collect_expert_data(spec, env_id, env_kwargs, settings, seed + 7919 * (k + 1), actor=act)
        xs.append(normalise(xk))
        ys.append(yk.astype(np.float32))
        del xk
        rounds.append({"samples": sk["samples"], "terminations": sk["terminations"],
                       "mse": fit(settings.dagger_epochs)})
        if on_round is not None:
            on_round(sum(r["samples"] for r in rounds), k + 1)
    with th.no_grad():
        policy.log_std.fill_(float(settings.log_std))
    return {"settings": asdict(settings), "rounds": rounds, "final_mse": rounds[-1]["mse"],
            "target_rms": float(np.sqrt(np.mean(np.square(ys[0], dtype=np.float64)))),
            "wall_clock_s": time.perf_counter() - t0}


def _fit(policy, optimiser, generator, xs: list, ys: list, epochs: int, batch_size: int) -> float:
    """Adam on the mean squared error of the actor's mean action over the
    data ``xs`` (normalised actor observations) -> ``ys``; the last epoch's loss."""
    import torch as th

    xa, ya = th.as_tensor(np.concatenate(xs)), th.as_tensor(np.concatenate(ys))
    loss = float("nan")
    policy.set_training_mode(True)
    for _ in range(epochs):
        order = th.randperm(len(xa), generator=generator)
        total = 0.0
        for start in range(0, len(xa), batch_size):
            idx = order[start:start + batch_size]
            pred = policy.action_net(policy.mlp_extractor.forward_actor(xa[idx]))
            batch_loss = th.mean((pred - ya[idx]) ** 2)
            optimiser.zero_grad()
            batch_loss.backward()
            optimiser.step()
            total += float(batch_loss.detach()) * len(idx)
        loss = total / len(xa)
    policy.set_training_mode(False)
    return loss


def _fit_linear(policy, xs: list, ys: list) -> float:
    """Linear least squares of the targets ``ys`` on ``[xs, 1]`` (the
    normalised actor observations) by the normal equations in float64 with
    a :data:`LINEAR_RIDGE` term, written into the action net's columns of
    the skip path and its bias; the columns of the MLP's latent are set to
    zero.  Returns the mean squared error of the fit on the data.  (numpy's
    SVD least squares would hold the whole design matrix in float64; the
    normal equations are accumulated one block of samples at a time.)"""
    import torch as th

    d = xs[0].shape[1]
    gram = np.zeros((d + 1, d + 1))
    cross = np.zeros((d + 1, ys[0].shape[1]))
    n = 0
    for x, y in zip(xs, ys):
        a = np.hstack([x.astype(np.float64), np.ones((len(x), 1))])
        gram += a.T @ a
        cross += a.T @ y.astype(np.float64)
        n += len(x)
    ridge = LINEAR_RIDGE * np.trace(gram) / (d + 1)
    w = np.linalg.solve(gram + ridge * np.eye(d + 1), cross)
    with th.no_grad():
        weight = policy.action_net.weight
        weight.zero_()
        weight[:, :d] = th.as_tensor(w[:d].T, dtype=weight.dtype)
        policy.action_net.bias.copy_(th.as_tensor(w[d], dtype=weight.dtype))
        total = 0.0
        for x, y in zip(xs, ys):
            pred = policy.action_net(policy.mlp_extractor.forward_actor(th.as_tensor(x)))
            total += float(th.sum((pred - th.as_tensor(y)) ** 2)) / y.shape[1]
    return total / n


def _env_obs_dim(venv) -> int:
    """The environment observation size under the agent layers of ``venv``."""
    from .rundir import find_layer
    from .wrappers import VecAgentWrapper

    return find_layer(venv, VecAgentWrapper).venv.observation_space.shape[0]
