"""Argument checks shared by the evaluator, the benchmark and every command
line layer: argparse ``type=`` functions (argparse names the flag on error)
and plain checks that raise ``ValueError`` naming the parameter and the bad
value."""

from __future__ import annotations

import argparse
import math
from typing import Iterable

__all__ = ["positive_int", "positive_float", "non_negative_float", "comma_list",
           "check_finite_positive", "check_finite_non_negative", "check_choice", "check_window"]


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 1")
    return value


def _finite_float(text: str, low: float, strict: bool) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value < math.inf and (value > low if strict else value >= low)):
        raise argparse.ArgumentTypeError(f"{text!r} must be finite and {'>' if strict else '>='} {low:g}")
    return value


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _finite_float(text, 0.0, strict=True)


def non_negative_float(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _finite_float(text, 0.0, strict=False)


def comma_list(text: str) -> list:
    """argparse type: ``"a,b"`` -> ``["a", "b"]``; ``""`` -> ``[]``."""
    return [item for item in (part.strip() for part in text.split(",")) if item]


def check_finite_positive(name: str, value) -> float:
    """``value`` as a float if it is a finite real number > 0, else
    ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
        raise ValueError(f"{name}={value!r}: must be a finite number > 0")
    return float(value)


def check_finite_non_negative(name: str, value) -> float:
    """``value`` as a float if it is a finite real number >= 0, else
    ``ValueError`` naming ``name``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise ValueError(f"{name}={value!r}: must be a finite number >= 0")
    return float(value)


def check_choice(name: str, value, known: Iterable) -> None:
    """``ValueError`` naming ``name`` unless ``value`` is one of ``known``."""
    known = sorted(known)
    if value not in known:
        raise ValueError(f"unknown {name} {value!r}; known: {known}")


def check_window(episode_s: float, transient_s: float) -> None:
    """An episode must outlast the transient window the angle metrics skip:
    otherwise every angle would score 0.  Both in seconds."""
    if not episode_s > transient_s:
        raise ValueError(f"an episode of {episode_s:g} s is not longer than the transient window of "
                         f"{transient_s:g} s (transient_orbits): nothing would be scored")
