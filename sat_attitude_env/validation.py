"""Argument checks shared by the evaluator, the benchmark and every command
line layer: argparse ``type=`` functions (argparse names the flag on error)
and plain checks that raise ``ValueError`` naming the parameter and the bad
value."""

from __future__ import annotations

import argparse
import math
import os
from typing import Iterable

__all__ = ["positive_int", "non_negative_int", "positive_float", "non_negative_float", "comma_list",
           "output_file", "output_dir",
           "check_finite_positive", "check_finite_non_negative", "check_choice", "check_window"]


def _int_at_least(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= {low}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _int_at_least(text, 1)


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0 (a seed)."""
    return _int_at_least(text, 0)


def _writable_parent(path: str) -> str:
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise argparse.ArgumentTypeError(f"{path!r}: directory {parent!r} does not exist")
    if not os.access(parent, os.W_OK):
        raise argparse.ArgumentTypeError(f"{path!r}: directory {parent!r} is not writable")
    return path


def output_file(text: str) -> str:
    """argparse type: a file to write at the end of a run; its directory must
    exist and be writable now, so a long run does not fail at its end."""
    if os.path.isdir(text):
        raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a file")
    return _writable_parent(text)


def output_dir(text: str) -> str:
    """argparse type: a directory to write into (created if missing); it or
    its parent must be writable now."""
    if os.path.isdir(text):
        if not os.access(text, os.W_OK):
            raise argparse.ArgumentTypeError(f"{text!r} is not writable")
        return text
    if os.path.exists(text):
        raise argparse.ArgumentTypeError(f"{text!r} exists and is not a directory")
    return _writable_parent(text)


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
