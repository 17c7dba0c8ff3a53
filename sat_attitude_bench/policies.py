"""Policies by name for the benchmark and the command line: a registered
controller (:data:`baselines.registry.CONTROLLERS`) built from a scenario's
nominal satellite, or a learned agent (a shipped name or a path)."""

from __future__ import annotations

import importlib.util
import os
import sys
from typing import Optional, Sequence

from agents.policy import is_shipped_name, load_policy, pretrained_names
from baselines.registry import CONTROLLERS, flies_on, make_controller, observation_names_of
from sat_attitude_env import FULL_STATE_ENV_ID
from sat_attitude_env.scenarios import get_scenario

__all__ = ["AGENTS_EXTRA_HINT", "agents_extra_missing", "check_agent_names", "load_agents", "resolve_policy",
           "row_metadata"]

AGENTS_EXTRA_HINT = 'pip install "sat-attitude-env[agents]"'


def _installed(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ImportError:  # an import hook that refuses the name
        return False


def agents_extra_missing() -> list:
    """The modules of the ``agents`` extra that are not installed."""
    return [m for m in ("torch", "stable_baselines3", "sb3_contrib") if not _installed(m)]


def check_agent_names(names: Sequence[str]) -> None:
    """``ValueError`` naming every entry of ``names`` that is neither a
    shipped agent nor a directory."""
    shipped = pretrained_names()
    missing = sorted(n for n in names if not is_shipped_name(n) and not os.path.isdir(n))
    if missing:
        raise ValueError(f"agent path(s) {missing} do not exist (or are not directories); name a model or run "
                         f"directory, or a shipped agent: {shipped}")
    unknown = sorted(n for n in names if is_shipped_name(n) and n not in shipped and not os.path.isdir(n))
    if unknown:
        raise ValueError(f"unknown shipped agent(s) {unknown}; shipped: {shipped} "
                         "(or name a model or run directory)")


def load_agents(names: Optional[Sequence[str]] = None, trust_pickles: bool = False) -> list:
    """Learned agents as policies, each once, in the order given.

    ``names``: shipped agent names or model/run directories (default: every
    shipped agent; a shipped name always means the shipped agent, even if a
    directory of that name exists here; retraining them is
    :func:`sat_attitude_bench.benchmark.retrain_agent`'s).  Without the ``agents`` extra: ``[]`` for
    the default (a note on stderr), ``ImportError`` when agents were named.
    ``trust_pickles``: let a directory with only pickled files load
    (``--trust-pickles``; see :func:`agents.load_policy`).
    """
    if names is not None and not names:
        return []
    missing = agents_extra_missing()
    if missing:
        message = f"learned agents need {', '.join(missing)}: {AGENTS_EXTRA_HINT}"
        if names is None:
            print(f"note: no agent rows; {message}", file=sys.stderr)
            return []
        raise ImportError(message)
    shipped = pretrained_names()
    names = list(dict.fromkeys(shipped if names is None else names))
    check_agent_names(names)
    policies = []
    for name in names:
        if name not in shipped:
            policies.append(load_policy(name, name=os.path.normpath(name), trust_pickles=trust_pickles))
        else:
            policies.append(load_policy(name, name=name))
    return policies


def row_metadata(policy, controller: Optional[str] = None) -> dict:
    """The ``stage`` and ``sees_yaw`` keys of a table row: from the registry
    for the registered ``controller``, else (a learned agent) no stage, and
    seeing yaw only when it is meant for the full-state environment."""
    if controller is not None:
        spec = CONTROLLERS[controller]
        return {"stage": spec.stage, "sees_yaw": spec.sees_yaw}
    return {"stage": None, "sees_yaw": getattr(policy, "env_id", None) == FULL_STATE_ENV_ID}


def resolve_policy(name: str, scenario="paper", observation_names: Optional[Sequence[str]] = None,
                   trust_pickles: bool = False):
    """The policy ``name`` for ``scenario``: a registered controller designed
    from the scenario's nominal satellite, else a learned agent (a shipped
    name or a directory; ``scenario=None``: any agent, whatever it flies).
    A policy made for another environment than the scenario's raises
    ``ValueError``.  ``trust_pickles``: as :func:`load_agents`."""
    if name in CONTROLLERS:
        if not flies_on(CONTROLLERS[name].env_id, scenario):
            raise ValueError(f"controller {name!r} is made for {CONTROLLERS[name].env_id} and cannot fly "
                             f"scenario {get_scenario(scenario).name!r}")
        if observation_names is None and scenario is not None:
            observation_names = observation_names_of(
                scenario, full_state=CONTROLLERS[name].env_id == FULL_STATE_ENV_ID)
        return make_controller(name, get_scenario(scenario).nominal, observation_names=observation_names)
    if not is_shipped_name(name) and not os.path.isdir(name):
        raise ValueError(f"policy {name!r}: the path does not exist (or is not a directory); name a controller "
                         f"({', '.join(CONTROLLERS)}), a shipped agent ({', '.join(pretrained_names()) or 'none'}) "
                         "or an agent directory")
    if name not in pretrained_names() and not os.path.isdir(name):
        raise ValueError(f"unknown policy {name!r}: not a controller ({', '.join(CONTROLLERS)}), a shipped "
                         f"agent ({', '.join(pretrained_names()) or 'none'}) or a directory")
    agent = load_agents([name], trust_pickles=trust_pickles)[0]
    if scenario is not None and not flies_on(agent.env_id, scenario):
        raise ValueError(f"agent {name!r} is made for {agent.env_id} and cannot fly scenario "
                         f"{get_scenario(scenario).name!r}")
    return agent
