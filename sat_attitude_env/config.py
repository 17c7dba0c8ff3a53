"""Configuration of the simulated satellite, its orbit, sensors and episode.

:class:`SatelliteConfig` holds the paper's satellite (docs/physics.md §2) as
defaults.  It is validated when it is built: every bad value raises
``ValueError`` naming the field and the value.  Field names are public:
``gymnasium.make(env_id, **fields)`` passes them straight through.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field, fields
from typing import Optional

from .faults import MAX_OUTAGES, SensorOutages, WheelFailure

__all__ = [
    "DomainRandomization",
    "SatelliteConfig",
    "EARTH_MU",
    "EARTH_RADIUS",
    "EARTH_ROTATION_RATE",
    "ONE_DAY",
]

#: Earth's gravitational parameter, m^3/s^2.
EARTH_MU = 3.986004418e14
#: Earth's equatorial radius, m (an orbit must clear it).
EARTH_RADIUS = 6.378137e6
#: Earth's sidereal rotation rate, rad/s (tilted-dipole field model).
EARTH_ROTATION_RATE = 7.2921159e-5
#: One day, s: the paper plots one day of its 100-orbit runs.
ONE_DAY = 86400.0

FIELD_MODELS = ("dipole", "tilted_dipole", "igrf", None)
#: The ``DomainRandomization`` ranges drawn from the episode's fault stream.
FAULT_RANGES = ("earth_sensor_bias", "tachometer_bias", "tachometer_scale_error", "residual_dipole")
#: Largest orbit radius accepted, m (beyond it the Earth-pointing model has no meaning).
MAX_ORBIT_RADIUS = 1.0e9
#: Largest number of RK4 steps per control period.
MAX_SUBSTEPS = 10_000
#: Largest RK4 step, as the angle the fastest motion turns through in it,
#: rad: 0.2 rad keeps RK4's local error ~ 0.2^5 / 120 ~ 3e-6 of the motion.
MAX_STEP_ANGLE = 0.2
#: Smallest reward angle scale, rad.
MIN_REWARD_ANGLE_SCALE = 1e-9


def _bad(name, value, why):
    return ValueError(f"SatelliteConfig.{name}={value!r}: {why}")


def _real(name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise _bad(name, value, "must be a real number")
    value = float(value)
    if not math.isfinite(value):
        raise _bad(name, value, "must be finite")
    return value


def _positive(name, value):
    value = _real(name, value)
    if value <= 0.0:
        raise _bad(name, value, "must be > 0")
    return value


def _non_negative(name, value):
    value = _real(name, value)
    if value < 0.0:
        raise _bad(name, value, "must be >= 0")
    return value


def _vector3(name, value):
    try:
        items = tuple(value)
    except TypeError:
        raise _bad(name, value, "must be a sequence of three real numbers") from None
    if len(items) != 3:
        raise _bad(name, value, f"must have three components, got {len(items)}")
    out = []
    for i, v in enumerate(items):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise _bad(name, value, f"component {i} must be a finite real number")
        out.append(float(v))
    return tuple(out)


def _pair(name, value):
    try:
        items = tuple(value)
    except TypeError:
        items = None
    if items is None or len(items) != 2 or isinstance(value, str):
        raise _bad(name, value, "must be a pair (roll, pitch) of real numbers")
    for i, v in enumerate(items):
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
            raise _bad(name, value, f"component {i} must be a finite real number")
    return tuple(float(v) for v in items)


def _flag(name, value):
    if not isinstance(value, bool):
        raise _bad(name, value, "must be True or False")
    return value


@dataclass(frozen=True)
class DomainRandomization:
    """Per-episode parameter ranges drawn at ``reset`` (off unless given).

    Each factor is drawn uniformly in ``[1 - r, 1 + r]`` (or ``[lo, hi]``
    where a pair is given) and multiplies the nominal value.  The policy's
    own nominal model is not changed: that is the point of the exercise.

    Attributes:
        inertia: relative half-range of each principal moment, drawn
            independently per axis; draws that break the triangle inequality
            are redrawn.  ``0.1`` means +-10 %.
        bias_momentum: relative half-range of the pitch-wheel bias.
        disturbance_scale: ``(lo, hi)`` multiplier of the disturbance torque.
        sensor_noise_scale: ``(lo, hi)`` multiplier of the earth-sensor sigma.
        disturbance_coefficients: ``f >= 0``; when positive, each episode
            draws new disturbance coefficients instead of the configured
            ones: per axis ``k`` a constant ``a0_k`` of random sign and
            magnitude uniform in ``[0, f |a0_k|]``, and an orbit-rate term
            of amplitude uniform in ``[0, f sqrt(a1_k^2 + a2_k^2)]`` and
            phase uniform in ``[0, 2 pi)`` (so ``a1_k``, ``a2_k`` follow),
            the configured coefficients giving the scale.  A disturbance
            that differs every episode cannot be memorised against the
            orbit phase.  ``disturbance_scale`` still multiplies the draw.
        field_tilt_deg: ``(lo, hi)`` degrees, or ``None`` (off).  When given,
            each episode's true field is a tilted dipole turning with the
            Earth instead of the configured non-tilted one: its axis tilted
            from the spin axis by an angle uniform in ``[lo, hi]``, at a
            right ascension at ``t = 0`` uniform in ``[0, 360)`` degrees.
            The controllers keep their onboard non-tilted dipole, so this is
            an onboard field-model error (needs ``magnetic_field="dipole"``).
        field_strength: relative half-range ``r`` of the true dipole's
            strength with ``field_tilt_deg``: a factor uniform in
            ``[1 - r, 1 + r]`` of ``earth_magnetic_moment``.
        earth_sensor_bias: half-range, rad, of each earth-sensor axis' bias,
            drawn uniformly about the configured ``earth_sensor_bias``.
        tachometer_bias: half-range, N m s, of each tachometer's bias,
            about the configured one.
        tachometer_scale_error: half-range of each tachometer's relative
            scale error, about the configured one.
        residual_dipole: half-range, A m^2, of each axis of the coils'
            residual dipole, about the configured one.

    The sensor biases and the residual dipole are drawn from the episode's
    fault stream (:func:`sat_attitude_env.task.draw_faults`), so turning
    them on shifts no other draw.
    """

    inertia: float = 0.0
    bias_momentum: float = 0.0
    disturbance_scale: tuple = (1.0, 1.0)
    sensor_noise_scale: tuple = (1.0, 1.0)
    disturbance_coefficients: float = 0.0
    field_tilt_deg: Optional[tuple] = None
    field_strength: float = 0.0
    earth_sensor_bias: float = 0.0
    tachometer_bias: float = 0.0
    tachometer_scale_error: float = 0.0
    residual_dipole: float = 0.0

    def __post_init__(self):
        for name in FAULT_RANGES:
            object.__setattr__(self, name, _non_negative(f"randomization.{name}", getattr(self, name)))
        if self.tachometer_scale_error >= 1.0:
            raise _bad("randomization.tachometer_scale_error", self.tachometer_scale_error, "must be < 1")
        factor = _non_negative("randomization.disturbance_coefficients", self.disturbance_coefficients)
        if factor > 1000.0:
            raise _bad("randomization.disturbance_coefficients", factor,
                       "must be <= 1000 (times the configured disturbance)")
        object.__setattr__(self, "disturbance_coefficients", factor)
        for name in ("inertia", "bias_momentum"):
            v = _non_negative(f"randomization.{name}", getattr(self, name))
            if v >= 1.0:
                raise _bad(f"randomization.{name}", v, "must be < 1")
            object.__setattr__(self, name, v)
        for name in ("disturbance_scale", "sensor_noise_scale"):
            value = getattr(self, name)
            try:
                lo, hi = value
            except (TypeError, ValueError):
                raise _bad(f"randomization.{name}", value, "must be a pair (lo, hi)") from None
            lo = _non_negative(f"randomization.{name}[0]", lo)
            hi = _non_negative(f"randomization.{name}[1]", hi)
            if hi < lo:
                raise _bad(f"randomization.{name}", value, "needs lo <= hi")
            object.__setattr__(self, name, (lo, hi))
        strength = _non_negative("randomization.field_strength", self.field_strength)
        if strength >= 1.0:
            raise _bad("randomization.field_strength", strength, "must be < 1")
        object.__setattr__(self, "field_strength", strength)
        if self.field_tilt_deg is None:
            if strength > 0.0:
                raise _bad("randomization.field_strength", strength,
                           "draws the true dipole's strength only with field_tilt_deg (lo, hi) given")
            return
        try:
            lo, hi = self.field_tilt_deg
        except (TypeError, ValueError):
            raise _bad("randomization.field_tilt_deg", self.field_tilt_deg,
                       "must be a pair (lo, hi) of degrees or None") from None
        lo = _non_negative("randomization.field_tilt_deg[0]", lo)
        hi = _non_negative("randomization.field_tilt_deg[1]", hi)
        if not lo <= hi <= 90.0:
            raise _bad("randomization.field_tilt_deg", self.field_tilt_deg, "needs 0 <= lo <= hi <= 90 degrees")
        object.__setattr__(self, "field_tilt_deg", (lo, hi))

    @property
    def draws_physics(self) -> bool:
        """Whether any range of the satellite, its disturbance, its field or
        its sensor noise is drawn (then ``draw_episode`` draws them, in its
        fixed order, from the episode's main stream)."""
        return (self.inertia > 0.0 or self.bias_momentum > 0.0 or self.disturbance_scale != (1.0, 1.0)
                or self.sensor_noise_scale != (1.0, 1.0) or self.disturbance_coefficients > 0.0
                or self.field_tilt_deg is not None)

    @property
    def draws_faults(self) -> bool:
        """Whether any sensor bias or residual dipole range is drawn."""
        return any(getattr(self, name) > 0.0 for name in FAULT_RANGES)

    @classmethod
    def robustness_scenario(cls) -> "DomainRandomization":
        """The benchmark's robustness scenario: inertia +-10 %, disturbances x3,
        earth-sensor noise x2 (fixed factors, so every episode is that hard)."""
        return cls(inertia=0.1, disturbance_scale=(3.0, 3.0), sensor_noise_scale=(2.0, 2.0))

    @classmethod
    def generalization_scenario(cls, field_error: bool = True) -> "DomainRandomization":
        """The benchmark's generalisation scenario: every episode's disturbance
        coefficients drawn with amplitudes up to 3x the paper's, random
        phases and signs (``disturbance_coefficients=3``), and, with
        ``field_error``, a true field that is not the onboard model: a
        dipole tilted by 10-15 degrees at a random right ascension, its
        strength within +-10 % (the onboard non-tilted dipole is then off by
        a flight-like amount, as IGRF is: docs/physics.md)."""
        if not field_error:
            return cls(disturbance_coefficients=3.0)
        return cls(disturbance_coefficients=3.0, field_tilt_deg=(10.0, 15.0), field_strength=0.1)


@dataclass(frozen=True)
class SatelliteConfig:
    """The satellite, its orbit, sensors, actuators, reward and episode.

    SI units and radians throughout, except ``inclination_deg`` and
    ``dipole_tilt_deg`` which say so in their names.

    Satellite and orbit (docs/physics.md §2):
        inertia: principal moments ``(A, B, C)`` about ``b1, b2, b3``, kg m^2.
        bias_momentum: pitch-wheel bias ``h3`` along ``+b3``, N m s.
        orbit_period: circular-orbit period, s (sets ``Omega`` and the radius).
        inclination_deg: orbit inclination, degrees.

    Environment torques (docs/physics.md §3):
        gravity_gradient: include the gravity-gradient torque.
        magnetic_field: ``"dipole"`` (non-tilted, orbit-periodic),
            ``"igrf"`` (the IGRF-14 main field at ``igrf_epoch``, the Earth
            turning under the orbit: :mod:`sat_attitude_env.igrf`),
            ``"tilted_dipole"`` (tilted, rotating with the Earth) or ``None``
            (no field: the coils do nothing).
        disturbance: include the paper's orbit-periodic disturbance
            ``a0 + a1 cos(Omega t) + a2 sin(Omega t)`` (body frame, N m).
        disturbance_a0, disturbance_a1, disturbance_a2: its coefficients, N m.
        disturbance_scale: multiplier of that torque (robustness studies).
        igrf_epoch: with ``magnetic_field="igrf"``, the decimal year of
            ``t = 0`` (IGRF-14 covers 1900.0-2030.0): it sets the Gauss
            coefficients and the Earth's rotation angle at ``t = 0``.
        igrf_degree: highest degree of the IGRF expansion evaluated (1-13;
            13 is the full main field, fewer degrees cost less).
        raan_deg: right ascension of the ascending node, degrees (used by
            ``"igrf"``; the dipole models put the node at right ascension 0).
        earth_magnetic_moment: dipole strength ``M_e``, T m^3.
        dipole_tilt_deg: tilt of the dipole from the spin axis, degrees
            (``"tilted_dipole"`` only).

    Sensors:
        earth_sensor_sigma: 1-sigma white noise on measured roll and pitch,
            rad (paper: 3 sigma = 0.1 deg).
        earth_sensor_range: measured roll/pitch saturate at +-this, rad (the
            sensor's field of view; also the observation bound).
        tachometer_sigma: 1-sigma white noise on each measured wheel
            momentum, N m s.
        magnetometer_sigma: 1-sigma noise on each measured field component,
            T (only with ``observe_magnetometer``).

    Actuators (limits chosen for a ~850 kg m^2 satellite with a 12 N m s
    wheel; the paper does not give them):
        max_wheel_torque: per wheel, N m.  0.1 N m is a common rating for
            wheels of this size, and ~100x the largest torque the paper's
            loops ask for in steady state.
        max_wheel_momentum: per wheel, N m s about the nominal (0, 0, bias);
            a wheel at its limit can only be driven back.  4 N m s holds two
            days of the paper's secular disturbance (~2e-5 N m) with no
            momentum removal at all.
        max_dipole: per coil, A m^2.  30 A m^2 gives ~5e-4 N m at 1.6e-5 T,
            tens of times the disturbance, as for typical torque rods.

    Integration:
        control_period: zero-order-hold period of the commands, s.  The
            fastest mode is the ~470 s nutation, so 1 s resolves it well.
        substeps: RK4 steps per control period.

    Episode and reward:
        episode_orbits: episode length in orbits (truncation).
        attitude_limit: termination when any true angle exceeds this, rad.
        reward_angle_scale: attitude-error scale of the reward, rad.
        wheel_effort_weight, coil_effort_weight: weights of the effort
            penalties (mean squared normalised command).
        success_tolerance: ``info["is_success"]`` says every true angle stayed
            within this, rad, after ``settle_time`` s.
        settle_time: initial transient excluded from the success test, s.

    Starting state (uniform in +-range per component):
        initial_attitude_range: rad; initial_rate_range: rad/s (body rate
            relative to the orbit frame); initial_wheel_range: N m s about the
            nominal wheel momenta.

    Faults and sensor realism (all off by default; docs/faults.md):
        wheel_failure: a :class:`~sat_attitude_env.faults.WheelFailure` or
            ``None``.
        earth_sensor_outages: a :class:`~sat_attitude_env.faults.SensorOutages`
            or ``None``.  With either of these the observation ends with the
            validity flags (:data:`~sat_attitude_env.observation.VALIDITY_NAMES`).
        earth_sensor_bias: ``(roll, pitch)`` constant bias of the earth
            sensor's readings, rad.
        tachometer_bias: per wheel, N m s; tachometer_scale_error: per
            wheel: each tachometer reads ``(1 + scale_error) h + bias``.
        residual_dipole: the coils' constant residual dipole, body axes,
            A m^2: it acts with the commanded one and is not cancelled.
        command_delay: the commands act one control period late (the
            first period of an episode acts a zero command).

    Randomization:
        randomization: a :class:`DomainRandomization` or ``None`` (off).
    """

    inertia: tuple = (860.0, 850.0, 200.0)
    bias_momentum: float = 12.0
    orbit_period: float = 6959.0
    inclination_deg: float = 60.0
    gravity_gradient: bool = True
    magnetic_field: Optional[str] = "dipole"
    disturbance: bool = True
    disturbance_a0: tuple = (-5e-6, 4e-6, -20e-6)
    disturbance_a1: tuple = (0.0, 7.07e-6, 5e-6)
    disturbance_a2: tuple = (-7.07e-6, 0.0, -5e-6)
    disturbance_scale: float = 1.0
    igrf_epoch: float = 2025.0
    igrf_degree: int = 13
    raan_deg: float = 0.0
    earth_magnetic_moment: float = 7.96e15
    dipole_tilt_deg: float = 9.4
    earth_sensor_sigma: float = math.radians(0.1) / 3.0
    earth_sensor_range: float = 0.5
    tachometer_sigma: float = 0.0
    magnetometer_sigma: float = 1e-7
    max_wheel_torque: float = 0.1
    max_wheel_momentum: float = 4.0
    max_dipole: float = 30.0
    control_period: float = 1.0
    substeps: int = 1
    episode_orbits: float = 1.0
    attitude_limit: float = 0.35
    reward_angle_scale: float = 1e-3
    wheel_effort_weight: float = 0.01
    coil_effort_weight: float = 0.01
    success_tolerance: float = 2e-3
    settle_time: float = 2000.0
    initial_attitude_range: float = 5e-3
    initial_rate_range: float = 1e-5
    initial_wheel_range: float = 0.1
    wheel_failure: Optional[WheelFailure] = None
    earth_sensor_outages: Optional[SensorOutages] = None
    earth_sensor_bias: tuple = (0.0, 0.0)
    tachometer_bias: tuple = (0.0, 0.0, 0.0)
    tachometer_scale_error: tuple = (0.0, 0.0, 0.0)
    residual_dipole: tuple = (0.0, 0.0, 0.0)
    command_delay: bool = False
    randomization: Optional[DomainRandomization] = field(default=None)

    def __post_init__(self):
        s = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        inertia = _vector3("inertia", self.inertia)
        for i, moment in enumerate(inertia):
            if moment <= 0.0:
                raise _bad("inertia", self.inertia, f"component {i} must be > 0")
        a, b, c = inertia
        if a + b < c or b + c < a or c + a < b:
            raise _bad("inertia", self.inertia, "principal moments break the triangle inequality")
        s("inertia", inertia)
        s("bias_momentum", _non_negative("bias_momentum", self.bias_momentum))
        period = _positive("orbit_period", self.orbit_period)
        radius = (EARTH_MU * (period / (2 * math.pi)) ** 2) ** (1 / 3) if period < 1e12 else math.inf
        if radius > MAX_ORBIT_RADIUS:
            raise _bad("orbit_period", self.orbit_period,
                       f"gives an orbit radius above {MAX_ORBIT_RADIUS / 1e3:.0f} km: no Earth orbit "
                       "this model describes")
        if radius <= EARTH_RADIUS:
            raise _bad("orbit_period", self.orbit_period,
                       f"gives an orbit radius of {radius / 1e3:.0f} km, inside the Earth")
        s("orbit_period", period)
        inc = _real("inclination_deg", self.inclination_deg)
        if not 0.0 <= inc <= 180.0:
            raise _bad("inclination_deg", self.inclination_deg, "must be in [0, 180]")
        s("inclination_deg", inc)
        for name in ("gravity_gradient", "disturbance"):
            _flag(name, getattr(self, name))
        if self.magnetic_field not in FIELD_MODELS:
            raise _bad("magnetic_field", self.magnetic_field,
                       "must be 'dipole', 'tilted_dipole', 'igrf' or None")
        epoch = _real("igrf_epoch", self.igrf_epoch)
        if not 1900.0 <= epoch <= 2030.0:
            raise _bad("igrf_epoch", self.igrf_epoch, "IGRF-14 covers 1900.0 to 2030.0 (decimal years)")
        s("igrf_epoch", epoch)
        if (isinstance(self.igrf_degree, bool) or not isinstance(self.igrf_degree, numbers.Integral)
                or not 1 <= self.igrf_degree <= 13):
            raise _bad("igrf_degree", self.igrf_degree, "must be an integer in [1, 13]")
        s("igrf_degree", int(self.igrf_degree))
        raan = _real("raan_deg", self.raan_deg)
        if not 0.0 <= raan < 360.0:
            raise _bad("raan_deg", self.raan_deg, "must be in [0, 360)")
        s("raan_deg", raan)
        for name in ("disturbance_a0", "disturbance_a1", "disturbance_a2"):
            s(name, _vector3(name, getattr(self, name)))
        for name in ("disturbance_scale", "earth_sensor_sigma",
                     "tachometer_sigma", "magnetometer_sigma", "max_dipole",
                     "wheel_effort_weight", "coil_effort_weight", "settle_time",
                     "initial_attitude_range", "initial_rate_range", "initial_wheel_range"):
            s(name, _non_negative(name, getattr(self, name)))
        tilt = _real("dipole_tilt_deg", self.dipole_tilt_deg)
        if not 0.0 <= tilt <= 180.0:
            raise _bad("dipole_tilt_deg", self.dipole_tilt_deg, "must be in [0, 180]")
        s("dipole_tilt_deg", tilt)
        for name in ("max_wheel_torque", "max_wheel_momentum", "control_period", "earth_magnetic_moment",
                     "episode_orbits", "reward_angle_scale", "success_tolerance"):
            s(name, _positive(name, getattr(self, name)))
        for name in ("attitude_limit", "earth_sensor_range"):
            v = _positive(name, getattr(self, name))
            if v >= math.pi / 2:
                raise _bad(name, getattr(self, name), "must be < pi/2 rad")
            s(name, v)
        if self.initial_attitude_range >= self.attitude_limit:
            raise _bad("initial_attitude_range", self.initial_attitude_range,
                       f"must be below attitude_limit={self.attitude_limit}")
        if (isinstance(self.substeps, bool) or not isinstance(self.substeps, numbers.Integral)
                or not 1 <= self.substeps <= MAX_SUBSTEPS):
            raise _bad("substeps", self.substeps, f"must be an integer in [1, {MAX_SUBSTEPS}]")
        s("substeps", int(self.substeps))
        if self.reward_angle_scale < MIN_REWARD_ANGLE_SCALE:
            raise _bad("reward_angle_scale", self.reward_angle_scale,
                       f"must be >= {MIN_REWARD_ANGLE_SCALE:g} rad (below the simulator's resolution)")
        if self.initial_wheel_range >= self.max_wheel_momentum:
            raise _bad("initial_wheel_range", self.initial_wheel_range,
                       f"must be below max_wheel_momentum={self.max_wheel_momentum}")
        if self.randomization is not None and not isinstance(self.randomization, DomainRandomization):
            if isinstance(self.randomization, dict):
                s("randomization", DomainRandomization(**self.randomization))
            else:
                raise _bad("randomization", self.randomization,
                           "must be a DomainRandomization, a dict of its fields, or None")
        self._check_faults()
        step = self.control_period / self.substeps
        rate = self.fastest_rate
        if step * rate > MAX_STEP_ANGLE:
            need = math.ceil(self.control_period * rate / MAX_STEP_ANGLE)
            raise _bad("control_period", self.control_period,
                       f"with substeps={self.substeps} gives RK4 steps of {step:g} s, too long for the "
                       f"fastest motion ({rate:.3g} rad/s: the nutation of bias_momentum={self.bias_momentum:g} "
                       f"on inertia={self.inertia}, the orbit rate and initial_rate_range="
                       f"{self.initial_rate_range:g}); keep "
                       f"control_period / substeps <= {MAX_STEP_ANGLE / rate:.3g} s "
                       f"(substeps >= {need})")
        self._check_torques(step)

    def _check_faults(self) -> None:
        """Validate the fault fields (``ValueError`` naming a bad one)."""
        s = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        for name, kind in (("wheel_failure", WheelFailure), ("earth_sensor_outages", SensorOutages)):
            value = getattr(self, name)
            if isinstance(value, dict):
                value = kind(**value)
                s(name, value)
            if value is not None and not isinstance(value, kind):
                raise _bad(name, value, f"must be a {kind.__name__}, a dict of its fields, or None")
        pair = _pair("earth_sensor_bias", self.earth_sensor_bias)
        for k, bias in enumerate(pair):
            if abs(bias) >= self.earth_sensor_range:
                raise _bad("earth_sensor_bias", self.earth_sensor_bias,
                           f"component {k} must be within +-earth_sensor_range={self.earth_sensor_range} rad")
        s("earth_sensor_bias", pair)
        for name in ("tachometer_bias", "tachometer_scale_error", "residual_dipole"):
            s(name, _vector3(name, getattr(self, name)))
        if any(abs(v) >= 1.0 for v in self.tachometer_scale_error):
            raise _bad("tachometer_scale_error", self.tachometer_scale_error, "each must be within (-1, 1)")
        dr = self.randomization
        if dr is not None:
            # What the randomisation can draw must stay a working sensor.
            for name, centre, limit in (("earth_sensor_bias", self.earth_sensor_bias, self.earth_sensor_range),
                                        ("tachometer_scale_error", self.tachometer_scale_error, 1.0)):
                reach = max(abs(c) for c in centre) + getattr(dr, name)
                if reach >= limit:
                    raise _bad(f"randomization.{name}", getattr(dr, name),
                               f"draws up to {reach:g} about {name}={centre}: must stay below {limit:g}")
        _flag("command_delay", self.command_delay)
        duration = self.episode_steps * self.control_period
        failure = self.wheel_failure
        if failure is not None:
            if failure.time[1] >= duration:
                raise _bad("wheel_failure", failure,
                           f"time={failure.time[1]:g} s is after the episode ends ({duration:g} s: "
                           f"episode_orbits={self.episode_orbits:g})")
            if abs(failure.stuck_torque) > self.max_wheel_torque:
                raise _bad("wheel_failure", failure, f"stuck_torque={failure.stuck_torque:g} N m exceeds "
                           f"max_wheel_torque={self.max_wheel_torque:g} N m")
            if failure.friction_time_constant < self.control_period:
                raise _bad("wheel_failure", failure, f"friction_time_constant={failure.friction_time_constant:g} "
                           f"s is shorter than control_period={self.control_period:g} s")
        outages = self.earth_sensor_outages
        if outages is not None:
            for k, (start, _) in enumerate(outages.intervals):
                if start >= duration:
                    raise _bad("earth_sensor_outages", outages,
                               f"intervals[{k}] starts at {start:g} s, after the episode ends ({duration:g} s)")
            expected = outages.per_day * duration / ONE_DAY
            room = (MAX_OUTAGES - len(outages.intervals)) / 2
            if expected > room:
                raise _bad("earth_sensor_outages", outages,
                           f"per_day={outages.per_day:g} expects {expected:.3g} drawn outages in this "
                           f"{duration:g} s episode beside {len(outages.intervals)} fixed ones; an episode "
                           f"holds at most {MAX_OUTAGES}: keep the expectation <= {room:g} (half the room "
                           "left, so that the drawn ones are rarely cut)")

    @property
    def has_faults(self) -> bool:
        """Whether any fault or sensor imperfection is on (else the kernels
        skip every fault branch)."""
        dr = self.randomization
        return (self.wheel_failure is not None or self.earth_sensor_outages is not None or self.command_delay
                or any(v != 0.0 for v in self.earth_sensor_bias + self.tachometer_bias
                       + self.tachometer_scale_error + self.residual_dipole)
                or (dr is not None and dr.draws_faults))

    @property
    def has_validity_flags(self) -> bool:
        """Whether the observation carries validity flags (outages or a
        wheel failure configured)."""
        return self.wheel_failure is not None or self.earth_sensor_outages is not None

    def _check_torques(self, step: float) -> None:
        """Refuse a torque that RK4 steps of ``step`` s cannot integrate: from
        rest, each source alone at its largest (three axes together, the
        smallest moment that randomisation can draw) must turn the satellite
        by at most ``MAX_STEP_ANGLE`` rad in one step."""
        dr = self.randomization
        moment = min(self.inertia) * (1.0 - (dr.inertia if dr is not None else 0.0))
        # (field named, its value, the size the bound scales, torque N m, what)
        sources = [("max_wheel_torque", self.max_wheel_torque, self.max_wheel_torque,
                    math.sqrt(3.0) * self.max_wheel_torque, "N m of wheel torque")]
        if self.magnetic_field is not None:
            # The magnetometer's bound of the field at this orbit, T.
            field_max = 3.0 * self.earth_magnetic_moment / self.orbit_radius**3
            sources.append(("max_dipole", self.max_dipole, self.max_dipole,
                            math.sqrt(3.0) * self.max_dipole * field_max,
                            f"N m of coil torque in a field of up to {field_max:.3g} T"))
            # The residual dipole: its largest component plus what the randomisation may add.
            drawn = dr.residual_dipole if dr is not None else 0.0
            residual = max(abs(m) for m in self.residual_dipole) + drawn
            if residual > 0.0:
                named = (("randomization.residual_dipole", drawn) if drawn > max(map(abs, self.residual_dipole))
                         else ("residual_dipole", self.residual_dipole))
                sources.append(named + (residual, math.sqrt(3.0) * residual * field_max,
                                        f"N m of residual-dipole torque in a field of up to {field_max:.3g} T"))
        if self.disturbance:
            scale = self.disturbance_scale
            if dr is not None:
                scale *= dr.disturbance_scale[1] * max(1.0, dr.disturbance_coefficients)
            peak = math.sqrt(sum((abs(a0) + math.hypot(a1, a2)) ** 2 for a0, a1, a2 in zip(
                self.disturbance_a0, self.disturbance_a1, self.disturbance_a2)))
            sources.append(("disturbance_scale", self.disturbance_scale, self.disturbance_scale, scale * peak,
                            "N m of disturbance torque"))
        for name, value, size, torque, what in sources:
            turn = 0.5 * torque / moment * step**2
            if not turn <= MAX_STEP_ANGLE:
                raise _bad(name, value,
                           f"gives up to {torque:.3g} {what}, which turns the smallest moment of inertia "
                           f"({moment:.3g} kg m^2) by {turn:.3g} rad in one RK4 step of {step:g} s; the "
                           f"simulation needs <= {MAX_STEP_ANGLE} rad: keep {name} <= "
                           f"{size * MAX_STEP_ANGLE / turn:.3g} or shorten control_period / substeps")

    # Derived quantities (properties, so they cannot disagree with the fields).

    @property
    def orbit_rate(self) -> float:
        """``Omega = 2 pi / orbit_period``, rad/s."""
        return 2.0 * math.pi / self.orbit_period

    @property
    def fastest_rate(self) -> float:
        """An upper bound of the fastest rigid-body motion, rad/s: the
        nutation frequency ``H / sqrt(A B)`` (with the largest bias and
        smallest inertia randomisation can draw) plus twice the orbit rate
        (the kinematic coupling) plus the largest initial body rate.  It
        bounds the RK4 step."""
        a, b, _ = self.inertia
        dr = self.randomization
        spread = (1.0 - dr.inertia, 1.0 + dr.bias_momentum) if dr is not None else (1.0, 1.0)
        return (self.bias_momentum * spread[1] / (math.sqrt(a * b) * spread[0]) + 2.0 * self.orbit_rate
                + math.sqrt(3.0) * self.initial_rate_range)

    @property
    def orbit_radius(self) -> float:
        """Circular-orbit radius ``(mu / Omega^2)^(1/3)``, m."""
        return (EARTH_MU / self.orbit_rate**2) ** (1.0 / 3.0)

    @property
    def nominal_wheel_momentum(self) -> tuple:
        """``(0, 0, bias_momentum)``, N m s, body axes."""
        return (0.0, 0.0, self.bias_momentum)

    @property
    def episode_steps(self) -> int:
        """Control steps in one episode (the truncation step)."""
        return max(1, math.ceil(round(self.episode_orbits * self.orbit_period / self.control_period, 9)))

    def replace(self, **changes) -> "SatelliteConfig":
        """A copy with ``changes`` applied (and validated)."""
        return dataclasses.replace(self, **changes)

    @classmethod
    def check_field_names(cls, names) -> None:
        """Raise ``TypeError`` naming any of ``names`` that is not a field."""
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(names) - known)
        if unknown:
            raise TypeError(
                f"unknown SatelliteConfig field(s) {unknown}; valid fields: {sorted(known)}"
            )

    @classmethod
    def from_kwargs(cls, **kwargs) -> "SatelliteConfig":
        """Build from keyword arguments, naming any unknown one."""
        cls.check_field_names(kwargs)
        return cls(**kwargs)
