"""Progress bars on stderr, through tqdm when it is installed.

tqdm is optional (it comes with the ``agents`` extra, or ``pip install
tqdm``), so that the environment and the controllers install with numpy,
scipy, gymnasium and numba alone; without it long commands run without a
bar.
"""

from __future__ import annotations

import sys

__all__ = ["progress_bar"]


class _NoBar:
    """What :func:`progress_bar` returns without tqdm: accepts the calls, shows nothing."""

    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> "_NoBar":
        return self

    def __exit__(self, *exc) -> None:
        pass


def progress_bar(total: int, desc: str = "", unit: str = "it", disable=None):
    """A tqdm bar on stderr (``disable=None``: only when stderr is a
    terminal; ``True``: none), or a silent stand-in without tqdm."""
    try:
        from tqdm import tqdm
    except ImportError:
        return _NoBar()
    return tqdm(total=total, desc=desc, unit=unit, unit_scale=True, file=sys.stderr, leave=False,
                disable=disable)
