"""The control task on top of the physics: what is drawn at reset, the
reward, termination and success.  Shared by the single and the vectorised
environments, so both draw and score identically.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .config import ONE_DAY, SatelliteConfig
from .frames import dcm_components, quaternion_from_angles
from .faults import MAX_OUTAGES
from .params import (S_FAILED_WHEEL, S_FAILURE_TIME, S_FRICTION_DECAY, S_OUTAGE_COUNT, S_OUTAGES,
                     S_RESIDUAL_DIPOLE, S_SENSOR_BIAS, S_STUCK_END, S_STUCK_TORQUE, S_TACHOMETER_BIAS,
                     S_TACHOMETER_GAIN, T_COIL_EFFORT_WEIGHT, T_INVERSE_SCALE_SQUARED, T_WHEEL_EFFORT_WEIGHT,
                     satellite_row)

__all__ = [
    "Episode",
    "RESET_OPTIONS",
    "draw_episode",
    "draw_faults",
    "fault_streams",
    "reward_terms",
    "out_of_bounds",
]

#: Keys ``reset(options=...)`` accepts.  ``attitude``: (yaw, roll, pitch),
#: rad; ``body_rate``: body rate relative to the orbit frame, body axes,
#: rad/s; ``wheel_momentum``: N m s, body axes; ``time``: s since the
#: ascending node.
RESET_OPTIONS = ("attitude", "body_rate", "wheel_momentum", "time")


@dataclass(frozen=True)
class Episode:
    """Everything drawn at reset for one satellite.

    Attributes:
        sat: its row of physics parameters (:mod:`sat_attitude_env.params`),
            randomised ones included.
        quaternion, body_rate, wheel_momentum: initial state (body rate
            relative to *inertial* space, as the dynamics use it).
        time: initial time, s.
    """

    sat: np.ndarray
    quaternion: tuple
    body_rate: tuple
    wheel_momentum: tuple
    time: float


def _vector_option(options, name):
    raw = options[name]
    value = None if isinstance(raw, str) else np.asarray(raw)
    has_bool = isinstance(raw, (list, tuple)) and any(isinstance(v, (bool, np.bool_)) for v in raw)
    if value is None or value.shape != (3,) or value.dtype.kind not in "fiu" or has_bool:
        raise ValueError(f"reset option {name!r} must be three real numbers, got {raw!r}")
    value = value.astype(float)
    if not np.all(np.isfinite(value)):
        raise ValueError(f"reset option {name!r} must be finite, got {options[name]!r}")
    return tuple(float(v) for v in value)


#: The clock must resolve this fraction of a control period all episode.
CLOCK_RESOLUTION = 1e-6


def max_start_time(config: SatelliteConfig) -> float:
    """Bound of ``|time|`` that reset accepts (exclusive), s: the float spacing of the clock
    stays within :data:`CLOCK_RESOLUTION` of a control period until the
    episode ends (at 1e20 s a step would not move the clock at all)."""
    dt = config.control_period
    ceiling = 2.0 ** (math.floor(52 + math.log2(CLOCK_RESOLUTION * dt)) + 1)
    return ceiling - config.episode_steps * dt


def validate_options(options, config: SatelliteConfig) -> dict:
    """Check ``reset`` options; returns them as floats.  Unknown keys and bad
    values raise ``ValueError`` naming the option."""
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise ValueError(f"reset options must be a dict or None, got {type(options).__name__}")
    unknown = sorted(set(options) - set(RESET_OPTIONS))
    if unknown:
        raise ValueError(f"unknown reset option(s) {unknown}; valid options: {list(RESET_OPTIONS)}")
    out = {}
    for name in ("attitude", "body_rate", "wheel_momentum"):
        if name in options:
            out[name] = _vector_option(options, name)
    if "attitude" in out and max(abs(a) for a in out["attitude"]) >= config.attitude_limit:
        raise ValueError(
            f"reset option 'attitude'={options['attitude']!r} exceeds attitude_limit="
            f"{config.attitude_limit} rad: the episode would end at once"
        )
    if "wheel_momentum" in options:
        excess = [abs(h - n) for h, n in zip(out["wheel_momentum"], config.nominal_wheel_momentum)]
        if max(excess) > config.max_wheel_momentum:
            raise ValueError(
                f"reset option 'wheel_momentum'={options['wheel_momentum']!r} is more than "
                f"max_wheel_momentum={config.max_wheel_momentum} N m s from the nominal "
                f"{config.nominal_wheel_momentum}"
            )
    if "time" in options:
        t = options["time"]
        if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) or not math.isfinite(t):
            raise ValueError(f"reset option 'time' must be a finite number of seconds, got {t!r}")
        limit = max_start_time(config)
        if not abs(t) < limit:
            raise ValueError(f"reset option 'time'={t!r}: |time| must be below {limit:.6g} s, where the clock "
                             f"still resolves {CLOCK_RESOLUTION:g} of control_period={config.control_period:g} s "
                             "until the episode ends")
        out["time"] = float(t)
    return out


def _uniform(rng, half_range, size=3):
    return tuple(float(v) for v in rng.uniform(-half_range, half_range, size=size))


def _draw_disturbance(rng, config: SatelliteConfig, factor: float) -> tuple:
    """Disturbance coefficients ``(a0, a1, a2)`` drawn as
    :class:`~sat_attitude_env.config.DomainRandomization` documents."""
    a0, a1, a2 = (np.array(v) for v in (config.disturbance_a0, config.disturbance_a1,
                                        config.disturbance_a2))
    constant = rng.uniform(-factor, factor, size=3) * np.abs(a0)
    amplitude = rng.uniform(0.0, factor, size=3) * np.hypot(a1, a2)
    phase = rng.uniform(0.0, 2.0 * math.pi, size=3)
    return (tuple(constant.tolist()), tuple((amplitude * np.cos(phase)).tolist()),
            tuple((amplitude * np.sin(phase)).tolist()))


def _draw_field_error(rng, dr) -> tuple:
    """``(strength factor, tilt, right ascension)`` (rad) of the true dipole,
    as :class:`~sat_attitude_env.config.DomainRandomization` documents."""
    scale = float(rng.uniform(1.0 - dr.field_strength, 1.0 + dr.field_strength))
    lo, hi = dr.field_tilt_deg
    tilt = math.radians(float(rng.uniform(lo, hi)))
    right_ascension = float(rng.uniform(0.0, 2.0 * math.pi))
    return scale, tilt, right_ascension


def draw_episode(rng: np.random.Generator, config: SatelliteConfig, options: dict) -> Episode:
    """Draw one episode's parameters and initial state from ``rng``.

    Order of draws (fixed, so seeds reproduce): domain randomisation (when
    it draws any of these, ``DomainRandomization.draws_physics``: inertia,
    bias, disturbance scale, sensor noise, then the
    disturbance coefficients when ``disturbance_coefficients > 0``, then
    the true field's strength factor, tilt and right ascension when
    ``field_tilt_deg`` is given), then
    attitude, body rate and wheel momentum, each drawn even when an option
    overrides it, so an option never shifts the other draws.  ``options``
    must come from :func:`validate_options`.
    """
    inertia, bias, dist_scale, sigma = (
        config.inertia, config.bias_momentum, config.disturbance_scale, config.earth_sensor_sigma
    )
    disturbance = field_error = None
    dr = config.randomization
    # A randomization of the fault ranges only draws from the fault stream,
    # so it shifts none of these draws.
    if dr is not None and dr.draws_physics:
        while True:
            factors = rng.uniform(1.0 - dr.inertia, 1.0 + dr.inertia, size=3)
            a, b, c = (float(x * f) for x, f in zip(config.inertia, factors))
            if a + b >= c and b + c >= a and c + a >= b:
                break
        inertia = (a, b, c)
        bias = float(bias * rng.uniform(1.0 - dr.bias_momentum, 1.0 + dr.bias_momentum))
        dist_scale = float(dist_scale * rng.uniform(*dr.disturbance_scale))
        sigma = float(sigma * rng.uniform(*dr.sensor_noise_scale))
        if dr.disturbance_coefficients > 0.0:
            disturbance = _draw_disturbance(rng, config, dr.disturbance_coefficients)
        if dr.field_tilt_deg is not None:
            field_error = _draw_field_error(rng, dr)

    attitude = _uniform(rng, config.initial_attitude_range)
    rate_orbit = _uniform(rng, config.initial_rate_range)
    wheel = _uniform(rng, config.initial_wheel_range)
    attitude = options.get("attitude", attitude)
    rate_orbit = options.get("body_rate", rate_orbit)
    if "wheel_momentum" in options:
        wheel = options["wheel_momentum"]
    else:
        wheel = (wheel[0], wheel[1], bias + wheel[2])

    q = tuple(float(v) for v in quaternion_from_angles(np.array(attitude)))
    c = dcm_components(*q)
    omega = config.orbit_rate
    # Inertial body rate = rate relative to the orbit frame + orbit rate seen in body axes.
    rate = (rate_orbit[0] + omega * c[2], rate_orbit[1] + omega * c[5], rate_orbit[2] + omega * c[8])
    sat = satellite_row(config, inertia=inertia, bias_momentum=bias, disturbance_scale=dist_scale,
                        disturbance=disturbance, sensor_sigma=sigma, field_error=field_error)
    return Episode(sat=sat, quaternion=q, body_rate=rate, wheel_momentum=tuple(wheel),
                   time=options.get("time", 0.0))


#: The key of the faults' generators beside the noise streams' seed
#: (:func:`fault_streams`).
FAULT_STREAM = 1000


def fault_streams(seed: int) -> tuple:
    """The generators of an episode's fault draws, from its noise seed
    (:meth:`~sat_attitude_env.sensors.NoiseBlocks.restart`): one for the
    sensor biases and the residual dipole, one for the wheel failure, one
    for the outages.  Streams of their own, so a fault shifts none of the
    episode's other draws (a faulty scenario flies the same initial state,
    disturbance and noise as its fault-free twin) and none of the other
    faults' draws."""
    return tuple(np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, FAULT_STREAM, k])))
                 for k in range(3))


def _about(rng, centre, half_range):
    """``centre`` (a tuple) plus a uniform draw in ``+-half_range`` per
    component, drawn even when the range is 0 so that the order is fixed."""
    return tuple(float(c + d) for c, d in zip(centre, rng.uniform(-half_range, half_range, size=len(centre))))


def draw_faults(streams: tuple, config: SatelliteConfig, t0: float, row: np.ndarray) -> None:
    """Draw one episode's faults (``config.has_faults``) from ``streams``
    (its :func:`fault_streams`) into the satellite's ``sat`` ``row`` (in
    place); the episode starts at ``t0`` s.

    Order of draws, each stream its own: the earth-sensor biases,
    tachometer biases, tachometer scale errors and residual dipole (each
    about the configured value, by the randomisation's half-range); the
    failed wheel and its time; the number of drawn outages, their starts
    and lengths.
    """
    biases, failures, outage_draws = streams
    dr = config.randomization
    half = (lambda name: getattr(dr, name)) if dr is not None else (lambda name: 0.0)
    row[S_SENSOR_BIAS:S_SENSOR_BIAS + 2] = _about(biases, config.earth_sensor_bias, half("earth_sensor_bias"))
    row[S_TACHOMETER_BIAS:S_TACHOMETER_BIAS + 3] = _about(biases, config.tachometer_bias, half("tachometer_bias"))
    row[S_TACHOMETER_GAIN:S_TACHOMETER_GAIN + 3] = [
        1.0 + v for v in _about(biases, config.tachometer_scale_error, half("tachometer_scale_error"))]
    row[S_RESIDUAL_DIPOLE:S_RESIDUAL_DIPOLE + 3] = _about(biases, config.residual_dipole, half("residual_dipole"))

    failure = config.wheel_failure
    if failure is not None:
        wheel = failure.wheels[int(failures.integers(len(failure.wheels)))]
        when = float(failures.uniform(*failure.time))
        stuck = failure.stuck_duration if failure.mode == "stuck" else 0.0
        row[S_FAILED_WHEEL] = wheel
        row[S_FAILURE_TIME] = t0 + when
        row[S_STUCK_END] = t0 + when + stuck
        row[S_STUCK_TORQUE] = failure.stuck_torque
        row[S_FRICTION_DECAY] = math.exp(-config.control_period / failure.friction_time_constant)

    outages = config.earth_sensor_outages
    if outages is not None:
        duration = config.episode_steps * config.control_period
        count = int(outage_draws.poisson(outages.per_day * duration / ONE_DAY))
        starts = np.sort(outage_draws.uniform(0.0, duration, size=count))
        lengths = outage_draws.uniform(*outages.duration, size=count)
        # A drawn outage never covers the episode's first reading.
        intervals = list(outages.intervals) + [(max(float(a), config.control_period), float(b))
                                               for a, b in zip(starts, lengths)]
        intervals = intervals[:MAX_OUTAGES]
        row[S_OUTAGE_COUNT] = len(intervals)
        for k, (start, length) in enumerate(intervals):
            row[S_OUTAGES + 2 * k] = t0 + start
            row[S_OUTAGES + 2 * k + 1] = t0 + start + length


@njit(cache=True)
def reward_terms(yaw, roll, pitch, action, task):
    """``(attitude, wheel_effort, coil_effort)`` reward terms of one step.

    ``attitude = 1 / (1 + |psi|^2 / s^2)`` with ``psi`` the true (yaw, roll,
    pitch) after the step and ``s = reward_angle_scale``: 1 on target, 0.5 at
    ``|psi| = s``, still sloped far away.  ``wheel_effort`` and
    ``coil_effort`` are ``-weight * mean(a_i^2)`` of the clipped normalised
    commands.  The reward is their sum, within ``[-(w_wheel + w_coil), 1]``.
    """
    e2 = (yaw * yaw + roll * roll + pitch * pitch) * task[T_INVERSE_SCALE_SQUARED]
    attitude = 1.0 / (1.0 + e2)
    a = action
    wheel = -task[T_WHEEL_EFFORT_WEIGHT] * (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) / 3.0
    coil = -task[T_COIL_EFFORT_WEIGHT] * (a[3] * a[3] + a[4] * a[4] + a[5] * a[5]) / 3.0
    return attitude, wheel, coil


@njit(cache=True)
def out_of_bounds(yaw, roll, pitch, limit):
    """True when any true angle exceeds ``limit`` (rad) or is not finite."""
    # Written so that NaN compares as out of bounds.
    return not (abs(yaw) <= limit and abs(roll) <= limit and abs(pitch) <= limit)
