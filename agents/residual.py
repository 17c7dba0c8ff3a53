"""Residual agents: a learned correction on top of a classical controller.

The base controller runs every 1-s control period on the raw observation;
the agent adds its held, scaled action every ``decision_period`` periods.
The sum is clipped to ``[-1, 1]``.  Base controllers are registered
controllers (:data:`baselines.registry.CONTROLLERS`), by their registry
names, each flying its registered environment:

* ``"paper"``: :class:`baselines.paper.PaperBaseline`, the paper's stage 2
  on the nominal satellite, with the ``"kalman2"`` rate filter the shipped
  residual agent was trained on (the registry's default filter has since
  gained an unknown-torque state, and a residual trained on that base would
  need a name of its own); Earth pointing.
* ``"paper-maneuver"``: :class:`baselines.maneuver.ManeuverBaseline` with the
  nonlinear one-way decoupling, the paper's method in the desired frame, as
  registered; the maneuver task.  ``"maneuver"`` is the name the shipped
  ``ppo_residual_maneuver`` agent records for it.

Training steps many satellites in one batch and restarts each when its own
episode ends, so the base controller must restart single rows of its
batched state: :class:`RowResetController` does that for any batched
:class:`~sat_attitude_env.policy.Policy` whose state is numpy arrays with one row
per satellite (plain attributes, tuples of them, or nested objects), by
running a fresh instance on the restarted rows and copying its state in.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from baselines.registry import CONTROLLERS

__all__ = ["BASE_CONTROLLERS", "BASE_ENV_IDS", "check_base_controller", "make_base_controller",
           "RowResetController"]

#: Each base controller's constructor arguments that differ from the registry's.
_DIFFERENCES = {"paper": {"rate_filter": "kalman2"}, "paper-maneuver": {}}
#: Older names agents were saved with, and the registry name each means.
_RENAMED = {"maneuver": "paper-maneuver"}
#: The names an agent's ``residual`` may give.
BASE_CONTROLLERS = tuple(_DIFFERENCES) + tuple(_RENAMED)


def _registry_name(name: str) -> str:
    if name not in BASE_CONTROLLERS:
        raise ValueError(f"residual base controller {name!r}: must be one of {BASE_CONTROLLERS}")
    return _RENAMED.get(name, name)


#: The environment each base controller reads the observations of (the registry's).
BASE_ENV_IDS = {name: CONTROLLERS[_registry_name(name)].env_id for name in BASE_CONTROLLERS}


def make_base_controller(name: str):
    """A fresh base controller by name (see :data:`BASE_CONTROLLERS`) for the
    nominal satellite."""
    spec = CONTROLLERS[_registry_name(name)]
    return spec.factory(None, **_DIFFERENCES[spec.name])


def check_base_controller(name: str, env_id: str) -> None:
    """``ValueError`` unless ``name`` is a base controller made for
    ``env_id`` (it reads that environment's observation layout)."""
    _registry_name(name)
    if BASE_ENV_IDS[name] != env_id:
        fits = sorted(n for n, env in BASE_ENV_IDS.items() if env == env_id and n not in _RENAMED)
        raise ValueError(f"residual base controller {name!r} is made for {BASE_ENV_IDS[name]}, not {env_id}"
                         + (f"; for {env_id}: {fits}" if fits else ""))


def _merge_rows(target, source, rows: np.ndarray, n: int, depth: int = 0):
    """Copy ``source``'s state into rows ``rows`` of ``target``'s (``n`` rows)."""
    if depth > 4:
        return target
    if isinstance(target, np.ndarray):
        if (target.ndim >= 1 and target.shape[0] == n and isinstance(source, np.ndarray)
                and source.shape == (rows.size,) + target.shape[1:]):
            out = target.copy()
            out[rows] = source
            return out
        return target
    if isinstance(target, tuple) and isinstance(source, tuple) and len(target) == len(source):
        merged = tuple(_merge_rows(t, s, rows, n, depth + 1) for t, s in zip(target, source))
        return target if all(m is t for m, t in zip(merged, target)) else merged
    if hasattr(target, "__dict__") and type(target) is type(source) and not isinstance(target, type):
        for key, value in list(vars(target).items()):
            if key in vars(source):
                merged = _merge_rows(value, vars(source)[key], rows, n, depth + 1)
                if merged is not value:
                    setattr(target, key, merged)
        return target
    return target


class RowResetController:
    """A batched controller whose rows can restart independently.

    ``act(obs, restart)``: actions ``(n, 6)`` for observations ``(n, d)``;
    rows where the boolean ``restart`` is true begin a new episode at this
    observation (as a freshly reset controller would).
    """

    def __init__(self, factory: Callable[[], object], num_envs: int):
        self.factory = factory
        self.num_envs = int(num_envs)
        self.controller = None

    def act(self, obs: np.ndarray, restart: np.ndarray) -> np.ndarray:
        n = self.num_envs
        restart = np.asarray(restart, dtype=bool)
        if self.controller is None or restart.all():
            self.controller = self.factory()
            self.controller.reset(num_envs=n)
            return np.asarray(self.controller.act(obs), dtype=np.float64)
        if not restart.any():
            return np.asarray(self.controller.act(obs), dtype=np.float64)
        rows = np.flatnonzero(restart)
        action = np.asarray(self.controller.act(obs), dtype=np.float64)
        fresh = self.factory()
        fresh.reset(num_envs=rows.size)
        action[rows] = fresh.act(obs[rows])
        _merge_rows(self.controller, fresh, rows, n)
        return action
