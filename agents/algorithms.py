"""The training algorithms, one registry entry each.

Adding an algorithm is one :func:`register_algorithm` call here (and its
hyperparameter file under ``agents/hyperparams/``): ``sat-attitude train
--algo`` offers every registered name, training builds the class from the
entry, the run manifest records ``recurrent``, and :func:`agents.load_policy`
loads a model with the class its manifest names.

This module imports nothing heavy: the classes are imported by the
entry's factory when first asked for, so the command line can list the
names without torch installed.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

__all__ = ["Algorithm", "ALGORITHMS", "register_algorithm", "get_algorithm", "algorithm_names"]


@dataclass(frozen=True)
class Algorithm:
    """One trainable algorithm.

    Attributes:
        name: the ``--algo`` value and the manifest's ``algo``.
        load_class: returns the Stable-Baselines3-style class (``learn``,
            ``save``, ``load``, ``predict``); imports it on call.
        hyperparams: default hyperparameter file, a name in ``agents/hyperparams/``.
        policy: default policy when the file names none.
        recurrent: the policy keeps a hidden state (``predict`` takes
            ``state`` and ``episode_start``).
        summary: one line for the command line's help.
    """

    name: str
    load_class: Callable[[], type]
    hyperparams: str
    policy: str = "MlpPolicy"
    recurrent: bool = False
    summary: str = ""


#: Registered algorithms by name, in registration order.
ALGORITHMS: dict = {}


def register_algorithm(algorithm: Algorithm) -> Algorithm:
    """Add ``algorithm``; ``ValueError`` for a name already registered."""
    if algorithm.name in ALGORITHMS:
        raise ValueError(f"algorithm {algorithm.name!r} is already registered")
    ALGORITHMS[algorithm.name] = algorithm
    return algorithm


def get_algorithm(name: str) -> Algorithm:
    """The entry for ``name``; ``ValueError`` naming the choices otherwise."""
    try:
        return ALGORITHMS[name]
    except (KeyError, TypeError):
        raise ValueError(f"algo={name!r}: must be one of {algorithm_names()}") from None


def algorithm_names() -> tuple:
    """The registered names, in registration order."""
    return tuple(ALGORITHMS)


def _ppo():
    from stable_baselines3 import PPO

    return PPO


def _sac():
    from stable_baselines3 import SAC

    return SAC


def _recurrent_ppo():
    from sb3_contrib import RecurrentPPO

    return RecurrentPPO


register_algorithm(Algorithm("ppo", _ppo, "ppo.yml", summary="PPO (Stable-Baselines3)"))
register_algorithm(Algorithm("sac", _sac, "sac.yml", summary="SAC (Stable-Baselines3)"))
register_algorithm(Algorithm("recurrent_ppo", _recurrent_ppo, "recurrent_ppo.yml", policy="MlpLstmPolicy",
                             recurrent=True, summary="RecurrentPPO, LSTM policy (sb3-contrib)"))
