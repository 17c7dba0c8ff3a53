"""What the policy sees: the observation layout and the measurement step.

Shared by the single and the vectorised environments.  :func:`measure` is
compiled (Numba) and measures one satellite; the episode step calls it for
each satellite of a batch.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from .config import SatelliteConfig
from .field import true_field
from .frames import attitude_and_nadir_angles, dcm_components
from .maneuver import MAX_DESIRED_ACCELERATION, MAX_DESIRED_RATE
from .params import (P_DISTURBANCE, P_FAULTS, P_MAX_WHEEL_MOMENTUM, P_ORBIT_RATE, S_BIAS, S_FAILED_WHEEL,
                     S_FAILURE_TIME, S_HELD_READING, S_OUTAGE_COUNT, S_OUTAGES, S_SENSOR_BIAS, S_SENSOR_SIGMA,
                     S_TACHOMETER_BIAS, S_TACHOMETER_GAIN, T_FIELD_RANGE, T_FULL_STATE, T_LAST_ACTION, T_MAGNETOMETER,
                     T_MAGNETOMETER_SIGMA, T_SENSOR_RANGE, T_TACHOMETER_SIGMA, T_VALIDITY, task_array)
from .sensors import earth_sensor
from .torques import disturbance_torque

__all__ = ["ObservationLayout", "TRUTH", "measure", "SENSOR_NAMES", "VALID_NAME", "WHEEL_NAMES", "PHASE_NAMES",
           "DESIRED_NAMES", "YAW_NAME", "LAST_ACTION_NAMES", "FIELD_NAMES", "VALIDITY_NAMES", "WHEEL_VALID_NAMES",
           "in_outage", "wheel_failed"]

#: Columns of a satellite's row of truth (what ``info`` reports): name ->
#: (first column, width).  ``reward_terms`` are (attitude, wheel effort,
#: coil effort); ``state_finite`` is 1.0 or 0.0.
TRUTH = {
    "attitude": (0, 3),  # yaw, roll, pitch, rad
    "body_rate": (3, 3),  # relative to the orbit frame, body axes, rad/s
    "wheel_momentum": (6, 3),  # N m s
    "wheel_torque": (9, 3),  # as applied during the step, N m
    "dipole": (12, 3),  # as applied during the step, A m^2
    "magnetic_field": (15, 3),  # body axes, T
    "disturbance_torque": (18, 3),  # body axes, N m
    "time": (21, 1),  # s
    "reward_terms": (22, 3),
    "state_finite": (25, 1),
}
N_TRUTH = 26
_RATE, _H, _FIELD, _DIST, _TIME = (TRUTH[key][0] for key in (
    "body_rate", "wheel_momentum", "magnetic_field", "disturbance_torque", "time"))


#: The observation's names by part, in the order they are laid out.
SENSOR_NAMES = ("roll_measured", "pitch_measured")  # earth sensor, rad
VALID_NAME = "earth_sensor_valid"  # maneuver task: 1 in range, 0 no reading
WHEEL_NAMES = ("wheel_momentum_1", "wheel_momentum_2", "wheel_momentum_3")  # tachometers, N m s
PHASE_NAMES = ("cos_orbit_phase", "sin_orbit_phase")  # of Omega t
#: Maneuver task: the desired frame's angles (rad), rates (rad/s) and
#: accelerations (rad/s^2), yaw, roll, pitch each.
DESIRED_NAMES = ("desired_yaw", "desired_roll", "desired_pitch",
                 "desired_yaw_rate", "desired_roll_rate", "desired_pitch_rate",
                 "desired_yaw_acceleration", "desired_roll_acceleration", "desired_pitch_acceleration")
YAW_NAME = "yaw_measured"  # full_state, rad
LAST_ACTION_NAMES = tuple(f"last_action_{i}" for i in range(6))
FIELD_NAMES = ("field_body_1", "field_body_2", "field_body_3")  # magnetometer, T
#: With outages or a wheel failure configured: 1 healthy, 0 not (an
#: earth-sensor outage: the reading is the last valid one; a failed wheel).
WHEEL_VALID_NAMES = ("wheel_valid_1", "wheel_valid_2", "wheel_valid_3")
VALIDITY_NAMES = (VALID_NAME,) + WHEEL_VALID_NAMES


@dataclass(frozen=True)
class ObservationLayout:
    """An environment's observation: its columns' names and bounds.

    In this order: measured roll and pitch (rad), [maneuver: the earth
    sensor's validity flag], the three measured wheel momenta (N m s), cos
    and sin of the orbit phase ``Omega t``, [maneuver: the desired motion,
    :data:`DESIRED_NAMES`]; then ``full_state`` appends the measured yaw
    (rad), ``last_action`` the previous normalised action (6),
    ``magnetometer`` the measured body-frame field (T, 3), ``validity`` the
    validity flags (:data:`VALIDITY_NAMES`; the maneuver's
    ``earth_sensor_valid`` keeps its place).  Everything else reads columns
    by name (:meth:`index`, :meth:`columns`).
    """

    full_state: bool = False
    last_action: bool = False
    magnetometer: bool = False
    maneuver: bool = False
    validity: bool = False

    def for_config(self, config: SatelliteConfig) -> "ObservationLayout":
        """This layout with the validity flags when ``config`` has outages or
        a wheel failure (:attr:`SatelliteConfig.has_validity_flags`)."""
        return dataclasses.replace(self, validity=config.has_validity_flags)

    @classmethod
    def from_flags(cls, full_state, observe_last_action, observe_magnetometer,
                   maneuver: bool = False) -> "ObservationLayout":
        """The layout from the environments' keyword arguments, checked."""
        for name, flag in (("full_state", full_state), ("observe_last_action", observe_last_action),
                           ("observe_magnetometer", observe_magnetometer)):
            if not isinstance(flag, bool):
                raise ValueError(f"{name}={flag!r}: must be True or False")
        return cls(full_state, observe_last_action, observe_magnetometer, maneuver)

    def names(self) -> tuple:
        names = SENSOR_NAMES + ((VALID_NAME,) if self.maneuver else ()) + WHEEL_NAMES + PHASE_NAMES
        if self.maneuver:
            names += DESIRED_NAMES
        if self.full_state:
            names += (YAW_NAME,)
        if self.last_action:
            names += LAST_ACTION_NAMES
        if self.magnetometer:
            names += FIELD_NAMES
        if self.validity:
            names += WHEEL_VALID_NAMES if self.maneuver else VALIDITY_NAMES
        return names

    def index(self, name: str) -> int:
        """The column of ``name``; ``ValueError`` naming it if absent."""
        names = self.names()
        if name not in names:
            raise ValueError(f"observation has no column {name!r}; it has {list(names)}")
        return names.index(name)

    def columns(self, names) -> tuple:
        """The columns of ``names``, in their order."""
        return tuple(self.index(name) for name in names)

    def measured(self) -> "ObservationLayout":
        """The layout :func:`measure` writes: this one without the task's columns."""
        return dataclasses.replace(self, maneuver=False)

    def placement(self) -> np.ndarray:
        """Where each column of :meth:`measured` lands in this layout (int64)."""
        return np.array(self.columns(self.measured().names()), dtype=np.int64)

    def bounds(self, config: SatelliteConfig):
        """``(low, high)`` float32 arrays.  Wheel momenta are bounded by the
        momentum limits about the largest bias randomisation can draw; the
        field by three times the dipole's strength at this orbit; the
        desired motion by the plans' limits (:mod:`sat_attitude_env.maneuver`)."""
        r = config.earth_sensor_range
        span = config.max_wheel_momentum
        bias_hi = config.bias_momentum * (1.0 + (config.randomization.bias_momentum
                                                 if config.randomization else 0.0))
        bias_lo = config.bias_momentum * (1.0 - (config.randomization.bias_momentum
                                                 if config.randomization else 0.0))
        low, high = [-r, -r], [r, r]
        if self.maneuver:
            low.append(0.0)
            high.append(1.0)
        low += [-span, -span, bias_lo - span, -1.0, -1.0]
        high += [span, span, bias_hi + span, 1.0, 1.0]
        if self.maneuver:
            angle = [math.pi, 0.5 * math.pi, math.pi]
            low += [-a for a in angle] + [-MAX_DESIRED_RATE] * 3 + [-MAX_DESIRED_ACCELERATION] * 3
            high += angle + [MAX_DESIRED_RATE] * 3 + [MAX_DESIRED_ACCELERATION] * 3
        if self.full_state:
            low.append(-r)
            high.append(r)
        if self.last_action:
            low += [-1.0] * 6
            high += [1.0] * 6
        if self.magnetometer:
            b = self.field_range(config)
            low += [-b] * 3
            high += [b] * 3
        if self.validity:
            flags = len(WHEEL_VALID_NAMES if self.maneuver else VALIDITY_NAMES)
            low += [0.0] * flags
            high += [1.0] * flags
        return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)

    @staticmethod
    def field_range(config: SatelliteConfig) -> float:
        return 3.0 * config.earth_magnetic_moment / config.orbit_radius**3

    def noise_groups(self, config: SatelliteConfig) -> tuple:
        """The sensors that draw noise each step, ``(sensor, channels)`` in
        channel order (:class:`~sat_attitude_env.sensors.NoiseBlocks`):
        earth sensor (0: roll, pitch), [measured yaw (1)], [tachometers (2,
        three)], [magnetometer (3, three)]."""
        groups = [(0, 2)]
        if self.full_state:
            groups.append((1, 1))
        if config.tachometer_sigma > 0.0:
            groups.append((2, 3))
        if self.magnetometer:
            groups.append((3, 3))
        return tuple(groups)

    def task(self, config: SatelliteConfig) -> np.ndarray:
        """The episode step's ``task`` array (:func:`sat_attitude_env.params.task_array`)."""
        return task_array(config, self.full_state, self.last_action, self.magnetometer,
                          self.field_range(config), self.validity)


@njit(cache=True)
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@njit(cache=True)
def in_outage(sat, i, t):
    """True when satellite ``i``'s earth sensor has no valid reading at
    ``t`` (s): ``t`` in one of its outages ``[start, end)``."""
    for k in range(int(sat[i, S_OUTAGE_COUNT])):
        if sat[i, S_OUTAGES + 2 * k] <= t < sat[i, S_OUTAGES + 2 * k + 1]:
            return True
    return False


@njit(cache=True)
def wheel_failed(sat, i, wheel, t):
    """True when satellite ``i``'s wheel ``wheel`` has failed by ``t`` (s)."""
    return int(sat[i, S_FAILED_WHEEL]) == wheel and t >= sat[i, S_FAILURE_TIME]


@njit(cache=True)
def measure(i, x, t, sat, phys, igrf, task, noise, p, last_action, obs, truth):
    """Measure satellite ``i`` of a batch at time ``t`` (s): its observation
    into ``obs[i]`` and its truth into ``truth[i]`` (the :data:`TRUTH`
    columns ``attitude``, ``body_rate``, ``wheel_momentum``,
    ``magnetic_field``, ``disturbance_torque``, ``time``).

    ``x`` holds the states (:mod:`sat_attitude_env.dynamics`), ``sat`` the
    satellites' parameter rows, ``igrf`` the IGRF model or ``None``; ``noise[p, i]`` is the satellite's row of
    standard-normal draws in the order of
    :meth:`ObservationLayout.noise_groups`; ``last_action[i]`` its previous
    clipped action.  ``sat[i, S_HELD_READING:]`` keeps its last valid
    earth-sensor reading (updated here).  With faults (``phys[P_FAULTS]``)
    the readings carry their biases and scale errors, an outage reports the
    held reading, and the validity flags are written (docs/faults.md).
    Every observed component saturates at its sensor's range, so it lies in
    the observation space.  (Whole arrays and an index
    rather than row views: a view costs reference counting in compiled
    code, as much as the measurement itself.)
    """
    c11, c12, c13, c21, c22, c23, c31, c32, c33 = dcm_components(x[i, 0], x[i, 1], x[i, 2], x[i, 3])
    yaw, roll, pitch, nadir_roll, nadir_pitch = attitude_and_nadir_angles(c11, c12, c13, c21, c23, c31, c33)
    omega = phys[P_ORBIT_RATE]
    u = omega * t
    cos_u, sin_u = math.cos(u), math.sin(u)
    bo1, bo2, bo3 = true_field(t, cos_u, sin_u, sat, i, phys, igrf)
    fb1 = c11 * bo1 + c12 * bo2 + c13 * bo3
    fb2 = c21 * bo1 + c22 * bo2 + c23 * bo3
    fb3 = c31 * bo1 + c32 * bo2 + c33 * bo3
    truth[i, 0], truth[i, 1], truth[i, 2] = yaw, roll, pitch
    truth[i, _RATE] = x[i, 4] - omega * c13
    truth[i, _RATE + 1] = x[i, 5] - omega * c23
    truth[i, _RATE + 2] = x[i, 6] - omega * c33
    truth[i, _H], truth[i, _H + 1], truth[i, _H + 2] = x[i, 7], x[i, 8], x[i, 9]
    truth[i, _FIELD], truth[i, _FIELD + 1], truth[i, _FIELD + 2] = fb1, fb2, fb3
    if phys[P_DISTURBANCE] != 0.0:
        truth[i, _DIST], truth[i, _DIST + 1], truth[i, _DIST + 2] = disturbance_torque(sat, i, cos_u, sin_u)
    else:
        truth[i, _DIST], truth[i, _DIST + 1], truth[i, _DIST + 2] = 0.0, 0.0, 0.0
    truth[i, _TIME] = t

    r = task[T_SENSOR_RANGE]
    sigma = sat[i, S_SENSOR_SIGMA]
    faults = phys[P_FAULTS] != 0.0
    sensor_valid = True
    if faults:
        nadir_roll += sat[i, S_SENSOR_BIAS]
        nadir_pitch += sat[i, S_SENSOR_BIAS + 1]
        sensor_valid = not in_outage(sat, i, t)
    if sensor_valid:
        obs[i, 0], obs[i, 1] = earth_sensor(nadir_roll, nadir_pitch, noise[p, i, 0], noise[p, i, 1], sigma, r)
        sat[i, S_HELD_READING], sat[i, S_HELD_READING + 1] = obs[i, 0], obs[i, 1]
    else:
        obs[i, 0], obs[i, 1] = sat[i, S_HELD_READING], sat[i, S_HELD_READING + 1]
    k = 2
    yaw_m = 0.0
    if task[T_FULL_STATE] != 0.0:
        yaw_m = _clip(yaw + sigma * noise[p, i, 2], -r, r)
        k = 3
    span = phys[P_MAX_WHEEL_MOMENTUM]
    bias = sat[i, S_BIAS]
    h1, h2, h3 = x[i, 7], x[i, 8], x[i, 9]
    if faults:
        g, b = S_TACHOMETER_GAIN, S_TACHOMETER_BIAS
        h1 = sat[i, g] * h1 + sat[i, b]
        h2 = sat[i, g + 1] * h2 + sat[i, b + 1]
        h3 = sat[i, g + 2] * h3 + sat[i, b + 2]
    s = task[T_TACHOMETER_SIGMA]
    if s > 0.0:
        h1, h2, h3 = h1 + s * noise[p, i, k], h2 + s * noise[p, i, k + 1], h3 + s * noise[p, i, k + 2]
        k += 3
    obs[i, 2] = _clip(h1, -span, span)
    obs[i, 3] = _clip(h2, -span, span)
    obs[i, 4] = _clip(h3, bias - span, bias + span)
    obs[i, 5], obs[i, 6] = cos_u, sin_u
    j = 7
    if task[T_FULL_STATE] != 0.0:
        obs[i, j] = yaw_m
        j += 1
    if task[T_LAST_ACTION] != 0.0:
        for k6 in range(6):
            obs[i, j + k6] = last_action[i, k6]
        j += 6
    if task[T_MAGNETOMETER] != 0.0:
        s, b = task[T_MAGNETOMETER_SIGMA], task[T_FIELD_RANGE]
        obs[i, j] = _clip(fb1 + s * noise[p, i, k], -b, b)
        obs[i, j + 1] = _clip(fb2 + s * noise[p, i, k + 1], -b, b)
        obs[i, j + 2] = _clip(fb3 + s * noise[p, i, k + 2], -b, b)
        j += 3
    if task[T_VALIDITY] != 0.0:
        obs[i, j] = 1.0 if sensor_valid else 0.0
        for w in range(3):
            obs[i, j + 1 + w] = 0.0 if wheel_failed(sat, i, w, t) else 1.0
