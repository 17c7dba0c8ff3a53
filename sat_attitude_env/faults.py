"""Fault descriptions: a failed reaction wheel and earth-sensor outages.

Two frozen records that :class:`~sat_attitude_env.config.SatelliteConfig`
holds (``wheel_failure``, ``earth_sensor_outages``), each validated when it
is built (``ValueError`` naming the field and the value).  What they do to
the physics and the sensors is in docs/faults.md; the compiled parts are
:func:`sat_attitude_env.dynamics.fault_commands` and
:func:`sat_attitude_env.observation.measure`, shared by every task; the
per-episode draws are :func:`sat_attitude_env.task.draw_faults`.

Wheels are indexed 0, 1, 2 along ``b1`` (yaw), ``b2`` (roll) and ``b3``
(pitch, the bias wheel), as the observation's ``wheel_momentum_1..3``.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

__all__ = ["MAX_OUTAGES", "SensorOutages", "WheelFailure", "WHEEL_FAILURE_MODES"]

#: ``WheelFailure.mode`` values: ``"off"`` the wheel gives no torque and
#: coasts down by friction; ``"stuck"`` it gives a constant torque for a
#: time, then is off.
WHEEL_FAILURE_MODES = ("off", "stuck")
#: Most outages one episode holds (fixed and drawn together).
MAX_OUTAGES = 16


def _bad(owner, name, value, why):
    return ValueError(f"SatelliteConfig.{owner}.{name}={value!r}: {why}")


def _number(owner, name, value, lo=None, strict=False):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise _bad(owner, name, value, "must be a finite real number")
    value = float(value)
    if lo is not None and (value <= lo if strict else value < lo):
        raise _bad(owner, name, value, f"must be {'>' if strict else '>='} {lo:g}")
    return value


def _span(owner, name, value):
    """A time (s) or a ``(lo, hi)`` range of times to draw from, as a pair."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        t = _number(owner, name, value, 0.0)
        return (t, t)
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise _bad(owner, name, value, "must be a time in s or a pair (lo, hi) of times") from None
    lo, hi = _number(owner, f"{name}[0]", lo, 0.0), _number(owner, f"{name}[1]", hi, 0.0)
    if hi < lo:
        raise _bad(owner, name, value, "needs lo <= hi")
    return (lo, hi)


@dataclass(frozen=True)
class WheelFailure:
    """One reaction wheel fails during the episode.

    Attributes:
        wheels: the candidate wheels (0 yaw, 1 roll, 2 pitch); each episode
            draws one uniformly.  An int is one wheel.
        time: when it fails, s after the episode's start: a time, or
            ``(lo, hi)`` to draw it uniformly per episode.  It must fall
            within the episode (checked by ``SatelliteConfig``).
        mode: ``"off"``: no motor torque; the wheel coasts down, its
            momentum decaying as ``exp(-t / friction_time_constant)``
            (exactly, at the control instants: the friction torque is held
            over each period like every command).  ``"stuck"``: the motor
            gives ``stuck_torque`` whatever it is commanded (the momentum
            limits still bind) for ``stuck_duration`` s, then the wheel is
            off.
        friction_time_constant: the coast-down time constant, s.
        stuck_torque: N m, within ``+-max_wheel_torque``.
        stuck_duration: s.
    """

    wheels: tuple = (0,)
    time: object = 0.0
    mode: str = "off"
    friction_time_constant: float = 600.0
    stuck_torque: float = 0.0
    stuck_duration: float = 600.0

    def __post_init__(self):
        owner = "wheel_failure"
        wheels = (self.wheels,) if isinstance(self.wheels, numbers.Integral) else self.wheels
        try:
            wheels = tuple(wheels)
        except TypeError:
            raise _bad(owner, "wheels", self.wheels, "must be a wheel index 0-2 or a tuple of them") from None
        if not wheels:
            raise _bad(owner, "wheels", self.wheels, "needs at least one wheel")
        for w in wheels:
            if isinstance(w, bool) or not isinstance(w, numbers.Integral) or not 0 <= w <= 2:
                raise _bad(owner, "wheels", self.wheels,
                           f"wheel index {w!r} out of range: wheels are 0 (yaw, b1), 1 (roll, b2), 2 (pitch, b3)")
        if len(set(wheels)) != len(wheels):
            raise _bad(owner, "wheels", self.wheels, "lists a wheel twice")
        object.__setattr__(self, "wheels", tuple(int(w) for w in wheels))
        object.__setattr__(self, "time", _span(owner, "time", self.time))
        if self.mode not in WHEEL_FAILURE_MODES:
            raise _bad(owner, "mode", self.mode, f"must be one of {WHEEL_FAILURE_MODES}")
        object.__setattr__(self, "friction_time_constant",
                           _number(owner, "friction_time_constant", self.friction_time_constant, 0.0, strict=True))
        object.__setattr__(self, "stuck_torque", _number(owner, "stuck_torque", self.stuck_torque))
        object.__setattr__(self, "stuck_duration", _number(owner, "stuck_duration", self.stuck_duration, 0.0))


@dataclass(frozen=True)
class SensorOutages:
    """Intervals with no valid earth-sensor reading (the Sun or the Moon in
    the field of view, a lost horizon).  During one the observation's
    ``earth_sensor_valid`` is 0 and roll and pitch hold the last valid
    reading.

    Attributes:
        per_day: expected number of drawn outages per day: each episode
            draws a Poisson number for its length, starting uniformly in it.
        duration: ``(lo, hi)`` s, each drawn outage's length, uniform.
        intervals: fixed outages, ``((start, length), ...)`` s after the
            episode's start (``start > 0``: the first reading is valid).

    An episode holds at most :data:`MAX_OUTAGES`: the fixed ones first, then
    the drawn ones in time order (``SatelliteConfig`` refuses a ``per_day``
    that expects more than half as many in its episode).
    """

    per_day: float = 0.0
    duration: tuple = (30.0, 600.0)
    intervals: tuple = ()

    def __post_init__(self):
        owner = "earth_sensor_outages"
        object.__setattr__(self, "per_day", _number(owner, "per_day", self.per_day, 0.0))
        try:
            lo, hi = self.duration
        except (TypeError, ValueError):
            raise _bad(owner, "duration", self.duration, "must be a pair (lo, hi) of seconds") from None
        lo = _number(owner, "duration[0]", lo, 0.0, strict=True)
        hi = _number(owner, "duration[1]", hi, 0.0, strict=True)
        if hi < lo:
            raise _bad(owner, "duration", self.duration, "needs lo <= hi")
        object.__setattr__(self, "duration", (lo, hi))
        try:
            items = tuple(tuple(pair) for pair in self.intervals)
        except TypeError:
            raise _bad(owner, "intervals", self.intervals, "must be a sequence of (start, length) pairs") from None
        if len(items) > MAX_OUTAGES:
            raise _bad(owner, "intervals", self.intervals, f"holds more than {MAX_OUTAGES} outages")
        out = []
        for k, pair in enumerate(items):
            if len(pair) != 2:
                raise _bad(owner, f"intervals[{k}]", pair, "must be a pair (start, length) of seconds")
            start = _number(owner, f"intervals[{k}] start", pair[0], 0.0, strict=True)
            length = _number(owner, f"intervals[{k}] length", pair[1])
            if length <= 0.0:
                raise _bad(owner, f"intervals[{k}] length", length, "must be > 0 s (an outage needs a length)")
            out.append((start, length))
        object.__setattr__(self, "intervals", tuple(out))
