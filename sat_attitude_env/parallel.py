"""Run a grid of independent jobs (seeds, scenarios, training runs) in
parallel: local worker processes by default, or Ray tasks on a cluster.

Ray is optional (the ``distributed`` extra) and imported only when
``ray_address`` is given.  Every worker, local or remote, limits torch to
one thread: the jobs themselves are the parallelism.
"""

from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Callable, Optional, Sequence

from .progress import progress_bar

__all__ = ["run_grid"]


def _one_thread(fn, job):
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    return fn(job)


def run_grid(fn: Callable, jobs: Sequence, workers: Optional[int] = None,
             ray_address: Optional[str] = None, ray_init_kwargs: Optional[dict] = None,
             progress: Optional[bool] = False, desc: str = "jobs") -> list:
    """``[fn(job) for job in jobs]``, in order, computed in parallel.

    Args:
        fn: a module-level (picklable) function of one job.
        jobs: picklable job descriptions.
        workers: local processes (default: ``min(len(jobs), cpu_count)``);
            1 runs in this process.  Ignored with Ray.
        ray_address: run each job as a Ray task (one CPU) on the cluster at
            this address (``"auto"``, ``"ray://host:10001"``, or ``"local"``
            to start a local Ray instance).  A Ray session already
            initialised in this process is reused.
        ray_init_kwargs: extra ``ray.init`` arguments (e.g. ``num_cpus``).
        progress: a bar of finished jobs on stderr (``None``: only when
            stderr is a terminal).
        desc: the bar's label.
    """
    jobs = list(jobs)
    bar = progress_bar(len(jobs), desc, "job", disable=None if progress is None else not progress)
    try:
        return _run(fn, jobs, workers, ray_address, ray_init_kwargs, bar)
    finally:
        bar.close()


def _run(fn, jobs, workers, ray_address, ray_init_kwargs, bar) -> list:
    if ray_address is not None:
        try:
            import ray
        except ImportError as e:
            raise ImportError('--ray-address needs Ray: pip install "sat-attitude-env[distributed]"') from e
        if not ray.is_initialized():
            address = None if ray_address == "local" else ray_address
            ray.init(address=address, include_dashboard=False, log_to_driver=False,
                     **(ray_init_kwargs or {}))
        task = ray.remote(num_cpus=1)(_one_thread)
        refs = [task.remote(fn, job) for job in jobs]
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            bar.update(len(done))
        return ray.get(refs)
    workers = min(len(jobs), os.cpu_count() or 1) if workers is None else int(workers)
    if workers <= 1 or len(jobs) <= 1:
        results = []
        for job in jobs:
            results.append(fn(job))
            bar.update()
        return results
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        futures = [pool.submit(_one_thread, fn, job) for job in jobs]
        for _ in as_completed(futures):
            bar.update()
        return [f.result() for f in futures]
