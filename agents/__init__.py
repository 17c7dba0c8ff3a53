"""Learned controllers for the satellite: Stable-Baselines3 training
(:mod:`agents.train`), the SB3 ``VecEnv`` adapter (:mod:`agents.vec_env`),
agent-side wrappers (:mod:`agents.wrappers`) and the trained-model
``Policy`` for the evaluator (:mod:`agents.policy`)::

    from agents import load_policy, train, TrainArgs

Importing this package imports nothing heavy: those names load their
modules on first use (which need the ``agents`` extra,
``pip install "sat-attitude-env[agents]"``).  ``agents.train`` is the
training module and, called, its :func:`agents.train.train`.
"""

import importlib

__all__ = ["load_policy", "AgentPolicy", "AgentLoadError", "pretrained_names", "train", "TrainArgs",
           "TrainingInterrupted", "ALGORITHMS"]

#: Public name -> the submodule that defines it (imported on first access).
_LAZY = {"load_policy": "policy", "AgentPolicy": "policy", "pretrained_names": "policy",
         "TrainArgs": "train", "ALGORITHMS": "algorithms", "AgentLoadError": "errors",
         "TrainingInterrupted": "errors"}


def __getattr__(name):
    # PEP 562: `from agents import train` imports torch only when asked.
    if name == "train":
        # `agents.train` is the submodule (the import system sets it so once
        # it is loaded); calling it calls agents.train.train.
        return importlib.import_module(".train", __name__)
    if name in _LAZY:
        value = getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
