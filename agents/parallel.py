"""Run a grid of independent jobs (seeds, scenarios, training runs) in
parallel: local worker processes by default, or Ray tasks on a cluster.

Ray is optional (the ``distributed`` extra) and imported only when
``ray_address`` is given.  Every worker, local or remote, limits torch to
one thread: the jobs themselves are the parallelism.

Progress: a job calls :func:`report_progress` with the work it has done
(any unit, e.g. satellite-steps) and, once it knows it, the work it will do
in all; the caller of :func:`run_grid` gets both through its ``progress``
callback, in its own process, whichever process or machine ran the job.
"""

from __future__ import annotations

import multiprocessing
import os
import queue
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Callable, Optional, Sequence

__all__ = ["report_progress", "progress_sink", "run_grid"]

#: Seconds between a worker's progress messages: a message per simulated
#: step would cost more than the step.
_INTERVAL = 0.25

#: This process's receiver of :func:`report_progress` (None: nobody listens).
_sink: Optional["_Batched"] = None
#: A local worker's queue to the parent (set when the process starts: a
#: multiprocessing queue cannot travel with a job).
_channel = None


class _Batched:
    """Sums job ``index``'s reported work and hands ``(index, done, total)``
    to ``send`` at most every :data:`_INTERVAL` s, at once for a total,
    and on :meth:`flush`."""

    def __init__(self, index: int, send: Callable[[tuple], None]):
        self.index, self.send, self.done, self.last = index, send, 0.0, time.monotonic()

    def __call__(self, done: float, total: Optional[float] = None) -> None:
        self.done += done
        now = time.monotonic()
        if total is not None or now - self.last >= _INTERVAL:
            self.send((self.index, self.done, total))
            self.done, self.last = 0.0, now

    def flush(self) -> None:
        if self.done:
            self.send((self.index, self.done, None))
            self.done = 0.0


def report_progress(done: float = 0.0, total: Optional[float] = None) -> None:
    """Count ``done`` more units of work by the current grid job and, if
    given, the job's ``total`` (what it will have done at its end); a no-op
    when the grid's caller asked for no progress, or outside a grid."""
    if _sink is not None:
        _sink(done, total)


def progress_sink() -> Optional[Callable[..., None]]:
    """:func:`report_progress` when someone listens in this process, else
    None (so a hot loop can skip the call)."""
    return report_progress if _sink is not None else None


def _worker_start(channel) -> None:
    global _channel
    _channel = channel


def _one_thread(fn, job, index=0, channel=None):
    """``fn(job)`` with one torch/BLAS thread; its progress goes to
    ``channel`` (a queue; default: the one this worker started with)."""
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:
        pass
    channel = _channel if channel is None else channel
    return _reporting(fn, job, index, None if channel is None else channel.put)


def _reporting(fn, job, index, send):
    """``fn(job)`` with :func:`report_progress` sending to ``send``."""
    global _sink
    if send is None:
        return fn(job)
    _sink = _Batched(index, send)
    try:
        return fn(job)
    finally:
        _sink.flush()
        _sink = None


class _Totals:
    """Turns ``(index, done, total)`` messages into ``progress(done,
    change of the grand total)``: a job's announced total replaces the
    caller's estimate of it."""

    def __init__(self, progress, estimates):
        self.progress, self.expected = progress, list(estimates)

    def __call__(self, message: tuple) -> None:
        index, done, total = message
        change = 0.0
        if total is not None:
            change, self.expected[index] = total - self.expected[index], total
        self.progress(done, change)


def run_grid(fn: Callable, jobs: Sequence, workers: Optional[int] = None,
             ray_address: Optional[str] = None, ray_init_kwargs: Optional[dict] = None,
             progress: Optional[Callable[[float, float], None]] = None,
             estimates: Optional[Sequence[float]] = None) -> list:
    """``[fn(job) for job in jobs]``, in order, computed in parallel.

    Args:
        fn: a module-level (picklable) function of one job.
        jobs: picklable job descriptions, submitted in this order (put the
            longest first: a free worker takes the next one).
        workers: local processes (default: ``min(len(jobs), cpu_count)``);
            1 runs in this process.  Ignored with Ray.
        ray_address: run each job as a Ray task (one CPU) on the cluster at
            this address (``"auto"``, ``"ray://host:10001"``, or ``"local"``
            to start a local Ray instance).  A Ray session already
            initialised in this process is reused.
        ray_init_kwargs: extra ``ray.init`` arguments (e.g. ``num_cpus``).
        progress: ``progress(done, change)``, called in this process with
            the work the jobs report (:func:`report_progress`; summed over
            about 0.25 s) and the change of the grand total when a job
            announces its own total in place of its estimate.
        estimates: each job's expected work (default 0), replaced by the
            total it announces.
    """
    jobs = list(jobs)
    relay = None if progress is None else _Totals(progress, estimates or [0.0] * len(jobs))
    if ray_address is not None:
        return _run_ray(fn, jobs, ray_address, ray_init_kwargs, relay)
    workers = min(len(jobs), os.cpu_count() or 1) if workers is None else int(workers)
    if workers <= 1 or len(jobs) <= 1:
        return [_reporting(fn, job, i, relay) for i, job in enumerate(jobs)]
    context = multiprocessing.get_context("spawn")
    channel = context.Queue() if relay is not None else None
    with ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_start,
                             initargs=(channel,)) as pool:
        futures = [pool.submit(_one_thread, fn, job, i) for i, job in enumerate(jobs)]
        pending = set(futures)
        while pending:
            _, pending = wait(pending, timeout=_INTERVAL if channel is not None else None,
                              return_when=FIRST_COMPLETED)
            _drain(channel, relay)
    # A job's last message can follow its result; a worker that has exited
    # (the pool's shutdown waits for that) has flushed its queue.
    _drain(channel, relay)
    return [f.result() for f in futures]


def _drain(channel, relay) -> None:
    if channel is None:
        return
    while True:
        try:
            message = channel.get_nowait()
        except queue.Empty:
            return
        relay(message)


def _run_ray(fn, jobs, ray_address, ray_init_kwargs, relay) -> list:
    try:
        import ray
    except ImportError as e:
        raise ImportError('--ray-address needs Ray: pip install "sat-attitude-env[distributed]"') from e
    if not ray.is_initialized():
        address = None if ray_address == "local" else ray_address
        ray.init(address=address, include_dashboard=False, log_to_driver=False, **(ray_init_kwargs or {}))
    channel = None
    if relay is not None:
        from ray.util.queue import Queue

        channel = Queue()
    task = ray.remote(num_cpus=1)(_one_thread)
    refs = [task.remote(fn, job, i, channel) for i, job in enumerate(jobs)]
    pending = list(refs)
    while pending:
        _, pending = ray.wait(pending, num_returns=1, timeout=_INTERVAL if channel is not None else None)
        _drain_ray(channel, relay)
    results = ray.get(refs)
    if channel is not None:
        _drain_ray(channel, relay)
        channel.shutdown()
    return results


def _drain_ray(channel, relay) -> None:
    if channel is not None and channel.qsize():
        for message in channel.get_nowait_batch(channel.qsize()):
            relay(message)
