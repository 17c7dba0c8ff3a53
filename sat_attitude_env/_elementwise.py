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


def atan2(ys, xs):
    """``atan2`` of several ``(y, x)`` pairs: ``ys`` and ``xs`` are sequences.

    numpy's SIMD ``arctan2`` can differ from libm's in the last bit, so the
    scalar path calls numpy too (one call for all pairs, to keep it cheap):
    a single satellite and a batch then agree bit for bit.
    """
    if type(ys[0]) is float:
        return np.arctan2(ys, xs).tolist()
    return [np.arctan2(y, x) for y, x in zip(ys, xs)]


def sqrt(x):
    return math.sqrt(x) if type(x) is float else np.sqrt(x)


def clip(x, lo, hi):
    """``min(max(x, lo), hi)``; with an array ``x``, ``lo`` and ``hi`` may be arrays too."""
    if type(x) is float:
        return min(max(x, lo), hi)
    return np.minimum(np.maximum(x, lo), hi)
