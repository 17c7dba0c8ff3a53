"""Gain design for the paper's controllers (docs/physics.md §5).

Every gain the baselines use lives in one frozen :class:`Gains`: the roll and
pitch PIDs (eq. 21), the yaw PD on the observer's estimate (eq. 31), the yaw
observer's error poles (eqs. 29-30), the earth-sensor rate filter's
bandwidth and unknown-torque pole, and the magnetic momentum-removal time
constant.

* :func:`design_gains` derives them all from a nominal
  :class:`~sat_attitude_env.config.SatelliteConfig` and desired closed-loop
  natural frequencies and dampings, by pole placement on the decoupled
  linear model (paper eq. 20), so the baselines work on other satellites.
* :func:`paper_gains` is the paper's stage-2 preset (``K_P1 = 0.00049``,
  ``K_D1 = 4.22``, ``K_P2 = 0.0101``, ``K_D2 = 2.27``) with the gains the
  OCR loses (pitch, integrals) designed at similar bandwidth and recorded.
* :func:`raised_gains` is the paper's stage 4: the roll (and pitch) loop
  sized for a disturbance 90 % larger.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.linear import linear_coefficients

__all__ = ["Gains", "design_gains", "paper_gains", "raised_gains", "check_config",
           "disturbance_bandwidth"]


@dataclass(frozen=True)
class Gains:
    """All controller gains.  Units: ``k_p*`` N m/rad, ``k_d*`` N m s/rad,
    ``k_i*`` N m/(rad s); frequencies rad/s; times s.

    Attributes:
        k_p1, k_d1: yaw PD on the observer estimate (eq. 31).
        k_p2, k_d2, k_i2: roll PID (eq. 21).
        k_p3, k_d3, k_i3: pitch PID (eq. 21).
        observer_frequency, observer_damping: poles of the yaw observer's
            error dynamics ``s^2 + g2 s + (1 - g1) b1 / A`` (eq. 30); ``g1``
            and ``g2`` are re-placed every step as ``b1`` follows the pitch
            wheel momentum.
        rate_filter_bandwidth: natural frequency of the steady-state Kalman
            filter that gives roll and pitch rates (and yaw rate in stage 1)
            from the earth-sensor angles (:mod:`baselines.observers`).
        rate_filter_disturbance_bandwidth: the real pole of that filter's
            unknown-torque state (``rate_filter="kalman_disturbance"``),
            rad/s, below ``rate_filter_bandwidth``; unused by the other
            filter models.
        removal_time_constant: time constant of the magnetic removal of
            wheel momentum towards ``(0, 0, bias)``, s.
        source: where the numbers came from (shown in reports).
    """

    k_p1: float
    k_d1: float
    k_p2: float
    k_d2: float
    k_i2: float
    k_p3: float
    k_d3: float
    k_i3: float
    observer_frequency: float
    observer_damping: float = 0.7
    rate_filter_bandwidth: float = 0.02
    rate_filter_disturbance_bandwidth: float = 0.002
    removal_time_constant: float = 6959.0
    source: str = "custom"

    def __post_init__(self):
        for f in dataclasses.fields(self):
            if f.name == "source":
                continue
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"Gains.{f.name}={v!r}: must be a finite real number")
            object.__setattr__(self, f.name, float(v))
        for name in ("k_d1", "k_d2", "k_d3", "observer_frequency", "observer_damping",
                     "rate_filter_bandwidth", "rate_filter_disturbance_bandwidth",
                     "removal_time_constant"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"Gains.{name}={getattr(self, name)!r}: must be > 0")
        for name in ("k_i2", "k_i3"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"Gains.{name}={getattr(self, name)!r}: must be >= 0")
        if self.rate_filter_disturbance_bandwidth >= self.rate_filter_bandwidth:
            raise ValueError("Gains.rate_filter_disturbance_bandwidth="
                             f"{self.rate_filter_disturbance_bandwidth!r}: must be below "
                             f"rate_filter_bandwidth={self.rate_filter_bandwidth!r}")

    def replace(self, **changes) -> "Gains":
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def check_config(config) -> SatelliteConfig:
    """``config`` (default: the paper's satellite) if the paper's method can
    run on it, else ``ValueError`` saying why.

    The method needs the yaw stiffness ``b1 = (C - B) Omega^2 + Omega H`` to
    be positive (it is what makes yaw observable through roll: docs/physics.md
    §5.3-5.4) and ``a2 = (A + B - C) Omega - H`` to be non-zero (the
    pseudo-measurement divides by it).
    """
    if config is None:
        config = SatelliteConfig()
    if not isinstance(config, SatelliteConfig):
        raise ValueError(f"config must be a SatelliteConfig or None, got {type(config).__name__}")
    k = linear_coefficients(config)
    if k["b1"] <= 0.0:
        raise ValueError(
            f"config with bias_momentum={config.bias_momentum} N m s, inertia={config.inertia}: "
            f"yaw stiffness b1 = (C-B) Omega^2 + Omega H = {k['b1']:.3g} N m/rad must be > 0 "
            "(raise the bias momentum): without it yaw is not observable through roll")
    if abs(k["a2"]) < 1e-6:
        raise ValueError(f"config gives a2 = (A+B-C) Omega - H = {k['a2']:.3g} N m s ~ 0: "
                         "roll carries no yaw-rate information")
    if config.magnetic_field is None:
        raise ValueError("config.magnetic_field=None: the baselines remove wheel momentum with "
                         "the coils and need an onboard field model")
    if config.magnetic_field != "dipole":
        raise ValueError(
            f"config.magnetic_field={config.magnetic_field!r}: the controllers' onboard field model is "
            "the non-tilted dipole (it needs only the orbit phase they observe; the tilted dipole and "
            "the IGRF need the absolute time and position); build the controller from a nominal config "
            "with magnetic_field='dipole' and simulate any field (the igrf scenario does)")
    return config


def disturbance_bandwidth(config: SatelliteConfig, slowest_loop_frequency: float) -> float:
    """The rate filter's unknown-torque pole, rad/s: the geometric mean of
    ``config``'s orbit rate and the slowest attitude loop's natural
    frequency ``slowest_loop_frequency`` (rad/s).

    Above the orbit rate, the filter's unknown-torque state follows the
    constant and orbit-rate disturbance torques, so the rate estimates are
    not biased by them (docs/physics.md §8, "rate-filter bias"); below the
    loops' frequencies, it leaves the filter's phase there, and so the
    loops' stability margin, close to the filter without that state
    (``docs/baselines.md`` gives the measured sweep).
    """
    return math.sqrt(config.orbit_rate * slowest_loop_frequency)


def _pid(inertia, stiffness, frequency, damping, integral_ratio):
    """Place ``I s^3 + K_D s^2 + (c + K_P) s + K_I`` at
    ``(s^2 + 2 z w s + w^2)(s + r w)``."""
    wi = integral_ratio * frequency
    k_d = inertia * (2.0 * damping * frequency + wi)
    k_p = inertia * (frequency**2 + 2.0 * damping * frequency * wi) - stiffness
    k_i = inertia * frequency**2 * wi
    return k_p, k_d, k_i


def design_gains(
    config=None,
    yaw_frequency: float = 3.5e-3,
    yaw_damping: float = 0.7,
    roll_frequency: float = 4.7e-3,
    roll_damping: float = 0.7,
    pitch_frequency: float = 4.7e-3,
    pitch_damping: float = 0.7,
    integral_ratio: float = 0.1,
    observer_ratio: float = 2.0,
    observer_damping: float = 0.7,
    rate_filter_ratio: float = 4.0,
    removal_orbits: float = 1.0,
) -> Gains:
    """Gains for ``config`` (default: the paper's satellite) by pole placement
    on the decoupled linear model (eq. 20) at the nominal wheel momenta.

    Args:
        yaw_frequency, yaw_damping: yaw loop ``A s^2 + K_D1 s + b1 + K_P1``,
            rad/s and dimensionless.
        roll_frequency, roll_damping, pitch_frequency, pitch_damping: the
            PID loops' dominant pole pair, placed with a third (integral)
            pole at ``-integral_ratio * frequency``.
        integral_ratio: integral pole over the loop frequency (0 turns the
            integrators off).
        observer_ratio: yaw-observer error frequency over ``yaw_frequency``.
        observer_damping: its damping.
        rate_filter_ratio: rate-filter bandwidth over the fastest loop (its
            unknown-torque pole: :func:`disturbance_bandwidth` of the
            slowest loop).
        removal_orbits: momentum-removal time constant in orbit periods
            (slow, as docs/physics.md §5 requires).

    The yaw-rate pseudo-measurement and observer assume the decoupled
    model, so the roll/pitch loops' yaw terms (``a2 psi1_dot``,
    ``a3 psi1_dot + b3 psi1``) are treated as bounded disturbances (eq. 22).
    """
    config = check_config(config)
    for name, v in (("yaw_frequency", yaw_frequency), ("roll_frequency", roll_frequency),
                    ("pitch_frequency", pitch_frequency), ("yaw_damping", yaw_damping),
                    ("roll_damping", roll_damping), ("pitch_damping", pitch_damping),
                    ("observer_ratio", observer_ratio), ("observer_damping", observer_damping),
                    ("rate_filter_ratio", rate_filter_ratio), ("removal_orbits", removal_orbits)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{name}={v!r}: must be a finite number > 0")
    # A bool is an int to Python; True would silently mean a ratio of 1.
    if isinstance(integral_ratio, bool) or not (
            isinstance(integral_ratio, (int, float)) and math.isfinite(integral_ratio)
            and integral_ratio >= 0):
        raise ValueError(f"integral_ratio={integral_ratio!r}: must be a finite number >= 0 "
                         "(0 turns the integrators off), not a bool")
    k = linear_coefficients(config)
    a, b, c = config.inertia
    k_p1 = a * yaw_frequency**2 - k["b1"]
    k_d1 = 2.0 * yaw_damping * yaw_frequency * a
    k_p2, k_d2, k_i2 = _pid(b, k["c2"], roll_frequency, roll_damping, integral_ratio)
    k_p3, k_d3, k_i3 = _pid(c, k["c3"], pitch_frequency, pitch_damping, integral_ratio)
    fastest = max(yaw_frequency, roll_frequency, pitch_frequency)
    return Gains(
        k_p1=k_p1, k_d1=k_d1, k_p2=k_p2, k_d2=k_d2, k_i2=k_i2, k_p3=k_p3, k_d3=k_d3, k_i3=k_i3,
        observer_frequency=observer_ratio * yaw_frequency, observer_damping=observer_damping,
        rate_filter_bandwidth=rate_filter_ratio * fastest,
        rate_filter_disturbance_bandwidth=disturbance_bandwidth(
            config, min(yaw_frequency, roll_frequency, pitch_frequency)),
        removal_time_constant=removal_orbits * config.orbit_period,
        source="design_gains",
    )


#: The paper's stage-2 gains (its section on stage 2); the pitch and
#: integral gains are not legible in the source and are designed below.
PAPER_K_P1, PAPER_K_D1, PAPER_K_P2, PAPER_K_D2 = 0.00049, 4.22, 0.0101, 2.27
#: The one pitch value the OCR keeps.
PAPER_K_P3 = 0.0094


def paper_gains(config=None, pitch_damping: float = 0.7, integral_ratio: float = 0.1,
                observer_ratio: float = 2.0, rate_filter_ratio: float = 4.0,
                removal_orbits: float = 1.0) -> Gains:
    """The paper's stage-2 preset.

    Given by the paper: ``K_P1 = 0.00049``, ``K_D1 = 4.22``,
    ``K_P2 = 0.0101``, ``K_D2 = 2.27``; ``K_P3 = 0.0094`` is the one pitch
    value legible in the OCR.  Designed here (recorded in
    ``docs/baselines.md``): ``K_D3`` for ``pitch_damping`` at the pitch
    loop's natural frequency ``sqrt((c3 + K_P3) / C)``; the integral gains
    ``K_I = (c + K_P) * integral_ratio * w_n``, which adds a slow real pole
    near ``-integral_ratio * w_n`` while leaving the paper's pole pair
    nearly where it was.  Observer, rate filter and removal as in
    :func:`design_gains`.
    """
    config = check_config(config)
    k = linear_coefficients(config)
    a, b, c = config.inertia
    w_yaw = math.sqrt((k["b1"] + PAPER_K_P1) / a)
    s2 = k["c2"] + PAPER_K_P2
    s3 = k["c3"] + PAPER_K_P3
    if s2 <= 0 or s3 <= 0:
        raise ValueError("the paper's gains do not stabilise roll/pitch of this satellite; "
                         "use design_gains(config)")
    w_roll, w_pitch = math.sqrt(s2 / b), math.sqrt(s3 / c)
    slowest, fastest = min(w_yaw, w_roll, w_pitch), max(w_yaw, w_roll, w_pitch)
    if rate_filter_ratio * fastest <= disturbance_bandwidth(config, slowest):
        # What Gains would refuse as a filter-pole ordering, said in terms of the satellite.
        raise ValueError(
            f"the paper's fixed gains (K_P1={PAPER_K_P1}, K_P2={PAPER_K_P2}, K_P3={PAPER_K_P3}) on "
            f"inertia={config.inertia} kg m^2 with bias_momentum={config.bias_momentum} N m s give "
            f"attitude loops of {slowest:.3g} to {fastest:.3g} rad/s, too slow beside the orbit rate "
            f"{config.orbit_rate:.3g} rad/s (orbit_period={config.orbit_period:g} s) for the rate filter "
            "to tell the orbit-rate disturbance from the motion; the paper sized them for its ~850 kg m^2 "
            "satellite: use a satellite near it, or gains from design_gains(config)")
    return Gains(
        k_p1=PAPER_K_P1, k_d1=PAPER_K_D1, k_p2=PAPER_K_P2, k_d2=PAPER_K_D2,
        k_i2=s2 * integral_ratio * w_roll,
        k_p3=PAPER_K_P3, k_d3=2.0 * pitch_damping * w_pitch * c,
        k_i3=s3 * integral_ratio * w_pitch,
        observer_frequency=observer_ratio * w_yaw, observer_damping=0.7,
        rate_filter_bandwidth=rate_filter_ratio * max(w_yaw, w_roll, w_pitch),
        rate_filter_disturbance_bandwidth=disturbance_bandwidth(config, min(w_yaw, w_roll, w_pitch)),
        removal_time_constant=removal_orbits * config.orbit_period,
        source="paper stage 2 (pitch/integral designed)",
    )


def raised_gains(gains: Gains, factor: float = 1.9) -> Gains:
    """The paper's stage 4: roll and pitch PIDs sized for a disturbance
    ``factor`` times larger (the paper: "at least 90 % larger").

    For a given disturbance bound, the PID's steady error scales as
    ``1 / K``; sizing for ``factor`` times the disturbance at the same error
    bound multiplies ``K_P``, ``K_D`` and ``K_I`` of roll and pitch by
    ``factor``.  Yaw gains, observer and filters are unchanged.  This rule
    was fixed before the run, not found by trial as in the paper.
    """
    if not isinstance(factor, (int, float)) or not math.isfinite(factor) or factor <= 0:
        raise ValueError(f"factor={factor!r}: must be a finite number > 0")
    return gains.replace(
        k_p2=gains.k_p2 * factor, k_d2=gains.k_d2 * factor, k_i2=gains.k_i2 * factor,
        k_p3=gains.k_p3 * factor, k_d3=gains.k_d3 * factor, k_i3=gains.k_i3 * factor,
        source=f"{gains.source}, roll/pitch x{factor:g}",
    )
