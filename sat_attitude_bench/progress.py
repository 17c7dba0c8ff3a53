"""Progress bars on stderr, through tqdm when it is installed.

tqdm is optional (it comes with the ``agents`` extra, or ``pip install
tqdm``), so that the environment and the controllers install with numpy,
scipy, gymnasium and numba alone; without it long commands run without a
bar.
"""

from __future__ import annotations

import sys
from typing import Optional

try:
    from tqdm import tqdm
except ImportError:  # optional: no bars
    tqdm = None

__all__ = ["grid_progress", "progress_bar"]


class _NoBar:
    """What :func:`progress_bar` returns without tqdm: accepts the calls, shows nothing."""

    total = 0.0

    def refresh(self) -> None:
        pass

    def update(self, n: float = 1) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> "_NoBar":
        return self

    def __exit__(self, *exc) -> None:
        pass


def progress_bar(total: float, desc: str = "", unit: str = "it", progress: Optional[bool] = None, file=None):
    """A tqdm bar with an ETA on ``file`` (default stderr): ``progress=None``
    shows it only when ``file`` is a terminal, ``True`` always, ``False``
    never; without tqdm a silent stand-in.  Use it as a context manager, or
    close it."""
    if tqdm is None:
        return _NoBar()
    return tqdm(total=total, desc=desc, unit=unit, unit_scale=True, file=sys.stderr if file is None else file,
                leave=False, disable=None if progress is None else not progress, dynamic_ncols=True)


def grid_progress(bar):
    """The ``progress(done, change)`` callback of
    :func:`agents.parallel.run_grid` for ``bar``: counts the work done and
    moves the bar's total when a job announces its own."""
    def advance(done: float, change: float) -> None:
        if change:
            bar.total += change
            bar.refresh()
        if done:
            bar.update(done)

    return advance
