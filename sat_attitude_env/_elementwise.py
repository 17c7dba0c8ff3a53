"""Elementwise helpers that take a Python float or a numpy array.

The physics is written once, as component arithmetic.  A single satellite
runs it on Python floats (numpy's per-call overhead would dominate a scalar
step); a batch runs it on ``(n,)`` arrays.  Arithmetic operators already
work on both; these few functions pick ``math`` or ``numpy`` for the rest.
"""

from __future__ import annotations

import math

import numpy as np


def cos_sin(x):
    """``(cos x, sin x)``."""
    if type(x) is float:
        return math.cos(x), math.sin(x)
    return np.cos(x), np.sin(x)


def atan2(y, x):
    return math.atan2(y, x) if type(y) is float else np.arctan2(y, x)


def asin_clipped(x):
    """``asin`` of ``x`` clipped to [-1, 1]: rounding can push a direction
    cosine a hair past 1, and that must not become NaN."""
    if type(x) is float:
        return math.asin(min(1.0, max(-1.0, x)))
    return np.arcsin(np.clip(x, -1.0, 1.0))


def sqrt(x):
    return math.sqrt(x) if type(x) is float else np.sqrt(x)


def clip(x, lo, hi):
    """``min(max(x, lo), hi)``; with an array ``x``, ``lo`` and ``hi`` may be arrays too."""
    if type(x) is float:
        return min(max(x, lo), hi)
    return np.minimum(np.maximum(x, lo), hi)
