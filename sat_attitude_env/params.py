"""The numbers the compiled physics reads, laid out as float64 arrays.

Two arrays carry them into the kernels:

* ``sat``, one row per satellite (``(N_SAT,)``, or ``(n, N_SAT)`` for a
  batch): the quantities domain randomisation may change (inertia, bias,
  disturbance coefficients, earth-sensor noise, the true field's error
  from the configured dipole), indexed by ``S_*``;
* ``phys``, shared by every satellite of a batch (``(N_PHYS,)``): orbit,
  field model, actuator limits, integration step, indexed by ``P_*``.

Plain arrays with named indices, rather than objects, because that is what
compiled code reads at no cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .config import EARTH_ROTATION_RATE, SatelliteConfig
from .faults import MAX_OUTAGES
from .igrf import earth_rotation_angle, igrf_model

__all__ = ["FIELD_MODEL_CODES", "PhysicsParams", "describe_faults", "describe_satellite", "igrf_array",
           "params_from_config", "satellite_row", "shared_physics", "task_array"]

#: ``SatelliteConfig.magnetic_field`` values in the order of their code ``phys[P_FIELD_MODEL]`` (0: no field).
FIELD_MODEL_CODES = (None, "dipole", "tilted_dipole", "igrf")
FIELD_DIPOLE, FIELD_TILTED_DIPOLE, FIELD_IGRF = 1, 2, 3

# Columns of a satellite's ``sat`` row.
S_INERTIA = 0  # A, B, C, kg m^2
S_INVERSE_INERTIA = 3  # 1/A, 1/B, 1/C
S_GRAVITY_GRADIENT = 6  # 3 Omega^2 (C - B, A - C, B - A), N m
S_BIAS = 9  # pitch-wheel bias, N m s
S_DISTURBANCE = 10  # a0 (3), a1 (3), a2 (3), N m, already scaled
S_SENSOR_SIGMA = 19  # earth-sensor 1-sigma noise, rad
# The true field of this satellite, when it is not the configured dipole
# (DomainRandomization.field_tilt_deg): a tilted dipole turning with the Earth.
S_FIELD_ERROR = 20  # 1.0: the drawn tilted dipole below, 0.0: the configured field
S_FIELD_SCALE = 21  # its strength over M_e / a^3
S_FIELD_SIN_TILT = 22  # sine and cosine of its axis' tilt from the spin axis
S_FIELD_COS_TILT = 23
S_FIELD_RIGHT_ASCENSION = 24  # its axis' right ascension at t = 0, rad
# Faults (SatelliteConfig.wheel_failure, earth_sensor_outages, the biases;
# drawn per episode by task.draw_faults; read only when phys[P_FAULTS]).
S_FAILED_WHEEL = 25  # 0, 1, 2, or -1: no wheel fails
S_FAILURE_TIME = 26  # when it fails, s since the ascending node
S_STUCK_END = 27  # a stuck wheel gives S_STUCK_TORQUE (N m) until then, s
S_STUCK_TORQUE = 28
S_FRICTION_DECAY = 29  # exp(-control_period / friction_time_constant)
S_SENSOR_BIAS = 30  # earth-sensor roll, pitch bias, rad
S_TACHOMETER_BIAS = 32  # N m s (3)
S_TACHOMETER_GAIN = 35  # 1 + scale error (3)
S_RESIDUAL_DIPOLE = 38  # body axes, A m^2 (3)
S_OUTAGE_COUNT = 41
S_OUTAGES = 42  # (start, end) pairs, s since the ascending node, MAX_OUTAGES of them
# The last valid earth-sensor reading (roll, pitch), rad: what an outage
# reports.  Episode state, not a parameter: it lives in the row because one
# more array argument to the compiled measurement costs its per-satellite
# call ~10 % (reference counting).
S_HELD_READING = S_OUTAGES + 2 * MAX_OUTAGES
N_SAT = S_HELD_READING + 2

# Entries of the shared ``phys`` array.
P_ORBIT_RATE = 0  # Omega, rad/s
P_FIELD_MODEL = 1  # index into FIELD_MODEL_CODES
P_FIELD_STRENGTH = 2  # M_e / a^3, T
P_SIN_INC = 3
P_COS_INC = 4
P_SIN_TILT = 5
P_COS_TILT = 6
P_EARTH_RATE = 7  # rad/s
P_MAX_WHEEL_TORQUE = 8  # N m
P_MAX_WHEEL_MOMENTUM = 9  # N m s about nominal
P_MAX_DIPOLE = 10  # A m^2
P_CONTROL_PERIOD = 11  # s
P_SUBSTEPS = 12
P_GRAVITY_GRADIENT = 13  # 1.0 on, 0.0 off
P_DISTURBANCE = 14  # 1.0 on, 0.0 off
P_ORBIT_RADIUS = 15  # m
P_COS_RAAN = 16
P_SIN_RAAN = 17
P_ROTATION_ANGLE = 18  # the Earth's rotation angle at t = 0, rad
P_IGRF_DEGREE = 19
P_FAULTS = 20  # 1.0: some fault is configured (SatelliteConfig.has_faults)
#: Fixed entries of ``phys``; with ``magnetic_field="igrf"`` the IGRF model
#: (:func:`sat_attitude_env.igrf.igrf_model`, truncated to ``igrf_degree``)
#: follows, flattened.
N_PHYS = 21


@dataclass(frozen=True)
class PhysicsParams:
    """The numbers the equations of motion need for one satellite: its
    ``sat`` row (``(N_SAT,)``) and the shared ``phys`` array (``(N_PHYS,)``,
    the IGRF model appended), plus ``igrf``, that model as the kernels take
    it (:func:`igrf_array`)."""

    sat: np.ndarray
    phys: np.ndarray

    @property
    def igrf(self):
        return igrf_array(self.phys)


def igrf_array(phys: np.ndarray):
    """The IGRF model appended to ``phys`` as the ``(4, d, d)`` array the
    kernels' ``igrf`` argument takes (a view), or ``None`` for every other
    field model (:func:`sat_attitude_env.field.field_orbit`)."""
    if phys[P_FIELD_MODEL] != FIELD_IGRF:
        return None
    d = int(phys[P_IGRF_DEGREE]) + 1
    return phys[N_PHYS:].reshape((4, d, d))


def satellite_row(config: SatelliteConfig, inertia=None, bias_momentum=None, disturbance_scale=None,
                  disturbance=None, sensor_sigma=None, field_error=None) -> np.ndarray:
    """A satellite's ``sat`` row.

    ``inertia`` (kg m^2), ``bias_momentum`` (N m s), ``disturbance_scale``,
    ``disturbance`` (the unscaled coefficients ``(a0, a1, a2)``, each three
    N m) and ``sensor_sigma`` (rad) override the config's values, as domain
    randomisation draws them.  ``field_error`` ``(strength factor, tilt,
    right ascension)`` (rad) makes the satellite's true field that tilted
    dipole (:func:`sat_attitude_env.field.true_field`); ``None`` keeps the
    configured field.
    """
    a, b, c = config.inertia if inertia is None else inertia
    bias = config.bias_momentum if bias_momentum is None else bias_momentum
    scale = config.disturbance_scale if disturbance_scale is None else disturbance_scale
    coefficients = ((config.disturbance_a0, config.disturbance_a1, config.disturbance_a2)
                    if disturbance is None else disturbance)
    omega = config.orbit_rate
    row = np.zeros(N_SAT)
    row[S_INERTIA:S_INERTIA + 3] = a, b, c
    row[S_INVERSE_INERTIA:S_INVERSE_INERTIA + 3] = 1.0 / a, 1.0 / b, 1.0 / c
    # 3 mu / a^3 times the inertia differences (mu / a^3 = Omega^2 on a
    # circular orbit), folded once here rather than in every derivative.
    row[S_GRAVITY_GRADIENT:S_GRAVITY_GRADIENT + 3] = (
        3.0 * omega * omega * (c - b), 3.0 * omega * omega * (a - c), 3.0 * omega * omega * (b - a))
    row[S_BIAS] = bias
    row[S_DISTURBANCE:S_DISTURBANCE + 9] = [v * scale for vector in coefficients for v in vector]
    row[S_SENSOR_SIGMA] = config.earth_sensor_sigma if sensor_sigma is None else sensor_sigma
    # No fault until task.draw_faults writes the episode's.
    row[S_FAILED_WHEEL] = -1.0
    row[S_TACHOMETER_GAIN:S_TACHOMETER_GAIN + 3] = 1.0
    if field_error is not None:
        scale, tilt, right_ascension = field_error
        row[S_FIELD_ERROR] = 1.0
        row[S_FIELD_SCALE] = scale
        row[S_FIELD_SIN_TILT], row[S_FIELD_COS_TILT] = math.sin(tilt), math.cos(tilt)
        row[S_FIELD_RIGHT_ASCENSION] = right_ascension
    return row


def describe_satellite(row: np.ndarray) -> dict:
    """A satellite's ``sat`` row as named values: ``inertia`` (kg m^2),
    ``bias_momentum`` (N m s), ``disturbance_a0``, ``disturbance_a1``,
    ``disturbance_a2`` (N m, as applied: scaled, or drawn),
    ``earth_sensor_sigma`` (rad) and, when the true field is a drawn
    tilted dipole, ``field_error``: its ``strength_factor``, ``tilt_deg``
    and ``right_ascension_deg`` (degrees, for reports), and its ``faults``
    when it has any (:func:`describe_faults`)."""
    k = S_DISTURBANCE
    out = {
        "inertia": tuple(row[S_INERTIA:S_INERTIA + 3].tolist()),
        "bias_momentum": float(row[S_BIAS]),
        "disturbance_a0": tuple(row[k:k + 3].tolist()),
        "disturbance_a1": tuple(row[k + 3:k + 6].tolist()),
        "disturbance_a2": tuple(row[k + 6:k + 9].tolist()),
        "earth_sensor_sigma": float(row[S_SENSOR_SIGMA]),
    }
    if row[S_FIELD_ERROR] != 0.0:
        out["field_error"] = {
            "strength_factor": float(row[S_FIELD_SCALE]),
            "tilt_deg": math.degrees(math.atan2(row[S_FIELD_SIN_TILT], row[S_FIELD_COS_TILT])),
            "right_ascension_deg": math.degrees(row[S_FIELD_RIGHT_ASCENSION]),
        }
    faults = describe_faults(row)
    if faults:
        out["faults"] = faults
    return out


def describe_faults(row: np.ndarray) -> dict:
    """The faults in a satellite's ``sat`` row, as named values (empty when
    it has none): ``wheel_failure`` (``wheel`` 0-2, ``time`` s since the
    ascending node, ``stuck_until`` s for a stuck wheel),
    ``earth_sensor_outages`` (``(start, end)`` pairs, s since the ascending
    node), ``earth_sensor_bias`` (rad), ``tachometer_bias`` (N m s),
    ``tachometer_scale_error``, ``residual_dipole`` (A m^2), each only when
    it is not zero."""
    out = {}
    if row[S_FAILED_WHEEL] >= 0:
        failure = {"wheel": int(row[S_FAILED_WHEEL]), "time": float(row[S_FAILURE_TIME])}
        if row[S_STUCK_END] > row[S_FAILURE_TIME]:
            failure["stuck_until"] = float(row[S_STUCK_END])
        out["wheel_failure"] = failure
    count = int(row[S_OUTAGE_COUNT])
    if count:
        out["earth_sensor_outages"] = [(float(row[S_OUTAGES + 2 * k]), float(row[S_OUTAGES + 2 * k + 1]))
                                       for k in range(count)]
    for name, column, width, offset in (("earth_sensor_bias", S_SENSOR_BIAS, 2, 0.0),
                                        ("tachometer_bias", S_TACHOMETER_BIAS, 3, 0.0),
                                        ("tachometer_scale_error", S_TACHOMETER_GAIN, 3, 1.0),
                                        ("residual_dipole", S_RESIDUAL_DIPOLE, 3, 0.0)):
        values = [float(v - offset) for v in row[column:column + width]]
        if any(values):
            out[name] = values
    return out


def shared_physics(config: SatelliteConfig) -> np.ndarray:
    """The ``phys`` array of ``config``."""
    dr = config.randomization
    if dr is not None and dr.field_tilt_deg is not None and config.magnetic_field != "dipole":
        raise ValueError(f"randomization.field_tilt_deg={dr.field_tilt_deg!r} draws a tilted true dipole in "
                         f"place of the configured non-tilted one: it needs magnetic_field='dipole', got "
                         f"{config.magnetic_field!r}")
    inc = math.radians(config.inclination_deg)
    tilt = math.radians(config.dipole_tilt_deg)
    phys = np.zeros(N_PHYS)
    phys[P_ORBIT_RATE] = config.orbit_rate
    phys[P_FIELD_MODEL] = FIELD_MODEL_CODES.index(config.magnetic_field)
    phys[P_FIELD_STRENGTH] = config.earth_magnetic_moment / config.orbit_radius**3
    phys[P_SIN_INC], phys[P_COS_INC] = math.sin(inc), math.cos(inc)
    phys[P_SIN_TILT], phys[P_COS_TILT] = math.sin(tilt), math.cos(tilt)
    phys[P_EARTH_RATE] = EARTH_ROTATION_RATE
    phys[P_MAX_WHEEL_TORQUE] = config.max_wheel_torque
    phys[P_MAX_WHEEL_MOMENTUM] = config.max_wheel_momentum
    phys[P_MAX_DIPOLE] = config.max_dipole
    phys[P_CONTROL_PERIOD] = config.control_period
    phys[P_SUBSTEPS] = config.substeps
    phys[P_GRAVITY_GRADIENT] = 1.0 if config.gravity_gradient else 0.0
    phys[P_DISTURBANCE] = 1.0 if config.disturbance else 0.0
    phys[P_ORBIT_RADIUS] = config.orbit_radius
    raan = math.radians(config.raan_deg)
    phys[P_COS_RAAN], phys[P_SIN_RAAN] = math.cos(raan), math.sin(raan)
    phys[P_FAULTS] = 1.0 if config.has_faults else 0.0
    if config.magnetic_field == "igrf":
        degree = config.igrf_degree
        phys[P_ROTATION_ANGLE] = earth_rotation_angle(config.igrf_epoch)
        phys[P_IGRF_DEGREE] = degree
        model = np.ascontiguousarray(igrf_model(config.igrf_epoch)[:, :degree + 1, :degree + 1])
        phys = np.concatenate([phys, model.ravel()])
    return phys


def params_from_config(config: SatelliteConfig, **overrides) -> PhysicsParams:
    """:class:`PhysicsParams` of ``config``; ``overrides`` as for
    :func:`satellite_row`."""
    return PhysicsParams(satellite_row(config, **overrides), shared_physics(config))



# Entries of the ``task`` array (what the episode step needs beyond the
# physics: sensors, reward, termination, success, observation layout).
T_SENSOR_RANGE = 0  # earth-sensor saturation, rad
T_TACHOMETER_SIGMA = 1  # N m s (0: no tachometer noise)
T_MAGNETOMETER_SIGMA = 2  # T
T_FIELD_RANGE = 3  # magnetometer saturation, T
T_ATTITUDE_LIMIT = 4  # rad
T_INVERSE_SCALE_SQUARED = 5  # 1 / reward_angle_scale^2, rad^-2
T_WHEEL_EFFORT_WEIGHT = 6
T_COIL_EFFORT_WEIGHT = 7
T_SETTLE_TIME = 8  # s
T_SUCCESS_TOLERANCE = 9  # rad
T_EPISODE_STEPS = 10
T_FULL_STATE = 11  # 1.0: the measured yaw is observed
T_LAST_ACTION = 12  # 1.0: the previous action is observed
T_MAGNETOMETER = 13  # 1.0: the body field is observed
T_COMMAND_DELAY = 14  # 1.0: commands act one control period late
T_VALIDITY = 15  # 1.0: the validity flags are observed
N_TASK = 16


def task_array(config: SatelliteConfig, full_state: bool, last_action: bool, magnetometer: bool,
               field_range: float, validity: bool = False) -> np.ndarray:
    """The ``task`` array of ``config`` and an observation layout."""
    task = np.zeros(N_TASK)
    task[T_SENSOR_RANGE] = config.earth_sensor_range
    task[T_TACHOMETER_SIGMA] = config.tachometer_sigma
    task[T_MAGNETOMETER_SIGMA] = config.magnetometer_sigma
    task[T_FIELD_RANGE] = field_range
    task[T_ATTITUDE_LIMIT] = config.attitude_limit
    task[T_INVERSE_SCALE_SQUARED] = 1.0 / config.reward_angle_scale**2
    task[T_WHEEL_EFFORT_WEIGHT] = config.wheel_effort_weight
    task[T_COIL_EFFORT_WEIGHT] = config.coil_effort_weight
    task[T_SETTLE_TIME] = config.settle_time
    task[T_SUCCESS_TOLERANCE] = config.success_tolerance
    task[T_EPISODE_STEPS] = config.episode_steps
    task[T_FULL_STATE] = float(full_state)
    task[T_LAST_ACTION] = float(last_action)
    task[T_MAGNETOMETER] = float(magnetometer)
    task[T_COMMAND_DELAY] = float(config.command_delay)
    task[T_VALIDITY] = float(validity)
    return task
