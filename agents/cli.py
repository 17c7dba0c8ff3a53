"""``sat-attitude train`` (and the agents' other subcommands).

Nothing here imports torch or Stable-Baselines3 (training imports them
when it starts), so ``sat-attitude --help`` works without the agents
extra and a missing dependency fails with the extra to install.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys

from sat_attitude_env import ENV_ID
from .parallel import run_grid
from sat_attitude_env.validation import (non_negative_float, non_negative_int, positive_float,
                                         positive_int)

from . import curves
from .algorithms import ALGORITHMS
from .errors import USER_ERRORS, TrainingInterrupted
from .imitation import EXPERTS
from .train import TrainArgs, train

__all__ = ["register", "require_agents_extra", "train_job"]

_EXTRA_HINT = 'pip install "sat-attitude-env[agents]"'


def require_agents_extra() -> None:
    """Raise ``SystemExit`` naming the extra when torch or SB3 is missing."""
    missing = []
    for module in ("torch", "stable_baselines3", "sb3_contrib", "yaml"):
        try:
            __import__(module)
        except ImportError:
            missing.append(module)
    if missing:
        raise SystemExit(f"sat-attitude: the agents need {', '.join(missing)}; install them with\n"
                         f"    {_EXTRA_HINT}")


def train_job(fields: dict) -> str:
    """One training run from :class:`~agents.train.TrainArgs` fields (a grid
    job: picklable, module level); returns its run directory."""
    train(TrainArgs(**fields))
    return fields["out"]


def _train(args) -> int:
    require_agents_extra()
    grid = {k: vars(args).pop(k) for k in ("seeds", "workers", "ray_address")}
    seeds = grid["seeds"] or ()
    twice = sorted({s for s in seeds if seeds.count(s) > 1})
    if twice:
        # Two runs of one seed would train into one seed_<S> directory.
        print(f"sat-attitude train: --seeds {' '.join(map(str, seeds))}: seed {twice[0]} is given twice",
              file=sys.stderr)
        return 2
    fields = {k: v for k, v in vars(args).items() if k not in ("func", "command")}
    fields["command"] = "sat-attitude " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    try:
        if grid["seeds"]:
            jobs = [dict(fields, seed=s, out=os.path.join(fields["out"], f"seed_{s}"), progress_bar=False)
                    for s in grid["seeds"]]
            outs = run_grid(train_job, jobs, grid["workers"], grid["ray_address"])
        else:
            outs = [train_job(fields)]
    except TrainingInterrupted as e:
        print(f"sat-attitude train: {e}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("sat-attitude train: interrupted", file=sys.stderr)
        return 130
    except (*USER_ERRORS, ValueError, OSError) as e:
        print(f"sat-attitude train: {e}", file=sys.stderr)
        return 2
    for out in outs:
        # A bare name would read as a shipped agent's: say it as a path.
        ref = out if os.sep in out or "/" in out else os.path.join(".", out)
        print(f"sat-attitude train: model in {os.path.join(ref, 'final')}; load it with "
              f"agents.load_policy({ref!r}) or score it with sat-attitude benchmark --agents {ref}")
    return 0


def register(sub) -> None:
    """Add the agents' subcommands to the ``sat-attitude`` parser."""
    p = sub.add_parser(
        "train", help="train an agent: " + ", ".join(a.summary for a in ALGORITHMS.values()),
        description="Train an agent; hyperparameters from agents/hyperparams/<algo>.yml "
                    "(RL Zoo format). Ctrl-C checkpoints at the next rollout boundary; --resume "
                    "continues. Needs the agents extra: " + _EXTRA_HINT,
    )
    p.add_argument("--algo", choices=tuple(ALGORITHMS), default="ppo", help="algorithm (default %(default)s)")
    p.add_argument("--env", default=ENV_ID, help="environment id (default %(default)s)")
    p.add_argument("--timesteps", type=non_negative_int, default=None,
                   help="total agent decisions over all envs (default: the file's n_timesteps)")
    p.add_argument("--seed", type=non_negative_int, default=0, help="seed of the run (networks, environments, noise)")
    p.add_argument("--n-envs", type=positive_int, default=None, help="parallel satellites (default: the file's)")
    p.add_argument("--out", required=True, help="run directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--trust-pickles", action="store_true",
                   help="let --resume unpickle the checkpoints, which runs any code their author put in them: "
                        "only for a run directory no one else could write to")
    p.add_argument("--overwrite", action="store_true",
                   help="replace the run in --out (only a directory holding a training run is ever deleted)")
    p.add_argument("--hyperparams", default=None,
                   help="RL Zoo YAML file, or a packaged one by name from any directory (ppo_residual, "
                        "agents/hyperparams/ppo_residual.yml); default agents/hyperparams/<algo>.yml")
    p.add_argument("--checkpoint-freq", type=positive_int, default=200_000,
                   help="timesteps between checkpoints")
    p.add_argument("--keep-checkpoints", type=positive_int, default=2,
                   help="newest checkpoints kept (older ones are deleted)")
    p.add_argument("--eval-freq", type=non_negative_int, default=200_000,
                   help="timesteps between evaluations (0: none)")
    p.add_argument("--eval-episodes", type=positive_int, default=4, help="satellites (seeds) per evaluation")
    p.add_argument("--eval-orbits", type=positive_float, default=1.0, help="evaluation episode length, orbits")
    p.add_argument("--eval-transient-orbits", type=non_negative_float, default=None,
                   help="evaluation angles are scored after this many orbits (default: the environment's "
                        "settle_time, 2000 s)")
    p.add_argument("--eval-seed", type=non_negative_int, default=10_000,
                   help="first evaluation seed (kept apart from the training seeds)")
    p.add_argument("--no-progress-bar", dest="progress_bar", action="store_false",
                   help="no progress bar on stderr")
    p.add_argument("--torch-threads", type=positive_int, default=1, help="torch intra-op threads")
    p.add_argument("--device", default="cpu", help="torch device")
    p.add_argument("--verbose", type=int, choices=(0, 1, 2), default=0, help="Stable-Baselines3 verbosity (0, 1, 2)")
    p.add_argument("--seeds", type=non_negative_int, nargs="+", default=None,
                   help="a multi-seed grid: one run per seed in OUT/seed_<S> (replaces --seed), "
                        "in parallel local processes, one torch thread each")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="grid processes (default: one per seed, at most the CPU count)")
    p.add_argument("--ray-address", default=None,
                   help="run the grid's runs as Ray tasks on this cluster ('auto', 'ray://host:port', "
                        "'local'); needs the distributed extra")
    p.add_argument("--eval-scenarios", nargs="+", default=["paper"],
                   help="scenarios each evaluation runs (default: paper); the score is their mean")
    p.add_argument("--warm-start", default=None, choices=EXPERTS,
                   help="behaviour-clone this classical controller before learning (PPO; default: the "
                        "hyperparameter file's warm_start, if any)")
    p.add_argument("--stop-after", type=int, default=None, help=argparse.SUPPRESS)
    p.set_defaults(func=_train)

    c = sub.add_parser(
        "learning-curves", help="plot evaluation worst-axis max angle against environment steps and wall clock",
        description="Learning curves from run directories' eval.jsonl (agents/curves.py): mean and "
                    "min-max over the seeds of each method.  Needs matplotlib only.")
    curves.add_arguments(c)
    c.set_defaults(func=curves.run_from_args)
