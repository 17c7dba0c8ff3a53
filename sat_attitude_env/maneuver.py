"""Large-angle maneuvers of a desired frame: plans, profiles, kinematics and
the rule that sizes them (docs/physics.md, "Maneuvers").

Frames and angles
-----------------
The *desired frame* ``d`` turns relative to the orbit frame ``o`` by the
angles ``beta = (b1 yaw, b2 roll, b3 pitch)`` of the same 3-2-1 sequence and
passive rotations as the body angles (:mod:`sat_attitude_env.frames`):
``C_do = R1(b1) R2(b2) R3(b3)``.  The tracking error ``psi`` is the angles of
``C_bd = C_bo C_do^T`` (body relative to desired), extracted as
:func:`sat_attitude_env.frames.angles_from_dcm` does.

A plan
------
A :class:`ManeuverPlan` starts at nadir (``beta = 0``), holds it until
``start`` (s from the episode start), then flies its :class:`Slew` records
one after the other: each moves ``beta`` from the previous target to its own
``target`` in ``duration`` s and holds it for ``dwell`` s.  After the last
slew the desired frame holds.  Profiles: minimum-jerk ``s(tau) = 10 tau^3 -
15 tau^4 + 6 tau^5`` (rate and acceleration continuous, zero at both ends;
peak rate ``1.875 delta / T``, peak acceleration ``5.77 delta / T^2``), or
with ``smooth=False`` a constant-rate ramp ``s = tau`` whose rate jumps at
both ends (acceleration reported 0: the steps are impulses).

Sizing
------
Tracking ``d`` costs wheel momentum (:func:`wheel_need`): the satellite's
total angular momentum ``L`` is fixed in inertial space unless an external
torque changes it, and starts at ``(H + C Omega) o3`` (the bias wheel plus the
body's orbit-rate spin), where ``o3``, the orbit normal, is inertially fixed.
With the body on ``d`` the wheels hold ``h = L - I w_d``: a roll ``b2``
moves ``-H sin b2`` into the ``b1`` wheel and a yaw ``b1`` moves
``+H sin b1 cos b2`` into the ``b2`` wheel (the components of ``H C_do o3``),
and a slew at rate ``w`` adds ``-I w`` for its duration.  Gravity gradient
at the desired attitude (about ``b2`` for a roll: ``3 Omega^2 (A - C) sin b2
cos b2``, 2.8e-4 N m at 10 deg) adds momentum to the wheels while it acts;
since the body turns with the orbit, the part of that torque in the orbit
plane turns in inertial space and its momentum is cyclic (at most
``2 |T_G| / Omega``, 0.61 N m s at 10 deg of roll); only the part along the
orbit normal builds up.  :func:`draw_plan` scales each drawn target down
until the whole plan, with the gravity-gradient momentum integrated from
the plan's start as a vector in inertial axes (no credit for momentum
removal), needs at most ``momentum_fraction`` of ``max_wheel_momentum`` on
every wheel, at most ``torque_fraction`` of ``max_wheel_torque`` (smooth
plans), and keeps the desired nadir angles within ``fov_fraction`` of the
earth sensor's range.
:meth:`ManeuverPlan.validate` (a plan given at reset) refuses only what no
controller could fly: desired nadir angles beyond the sensor's range, a
static need beyond ``max_wheel_momentum``, or peak desired rates and
accelerations beyond :data:`MAX_DESIRED_RATE` and
:data:`MAX_DESIRED_ACCELERATION`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Optional

import numpy as np
from numba import njit

from .config import SatelliteConfig
from .frames import nadir_angles
from .params import S_BIAS, S_INERTIA, satellite_row
from .torques import gravity_gradient_torque

__all__ = [
    "MANEUVER_ENV_ID",
    "MAX_SLEWS",
    "MAX_DESIRED_RATE",
    "MAX_DESIRED_ACCELERATION",
    "MIN_SLEW_DURATION",
    "PLAN_COLUMNS",
    "Slew",
    "ManeuverPlan",
    "ManeuverConfig",
    "desired_motion",
    "desired_rate",
    "desired_dcm_components",
    "draw_plan",
    "plan_motion",
    "plan_motion_of",
    "tracking_from_nadir",
    "wheel_need",
]

MANEUVER_ENV_ID = "sat_attitude_env/Maneuver-v0"

#: Largest number of slews of a plan (rows of :meth:`ManeuverPlan.to_array`).
MAX_SLEWS = 32

# Columns of a plan row (:meth:`ManeuverPlan.to_array`).
C_T0 = 0  # slew start, s from the episode start
C_T1 = 1  # slew end, s
C_T2 = 2  # end of the dwell after it (the next slew's start), s
C_FROM = 3  # beta at the slew's start (3), rad
C_TO = 6  # beta at its end (3), rad
C_SMOOTH = 9  # 1.0 minimum-jerk, 0.0 constant rate
C_USED = 10  # 1.0 for a slew, 0.0 for an unused row
PLAN_COLUMNS = 11

#: Bounds of the desired rates (rad/s) and accelerations (rad/s^2) a plan may
#: ask for (the observation's bounds): ten times what the default wheels can
#: give the body at all (4 N m s / 200 kg m^2 = 0.02 rad/s; 0.1 N m / 200
#: kg m^2 = 5e-4 rad/s^2), so no trackable plan comes near them.
MAX_DESIRED_RATE = 0.2
MAX_DESIRED_ACCELERATION = 5e-3

#: Shortest slew, s: the profile's acceleration goes as 1 / duration^2,
#: which leaves floating point below ~1e-154 s; no satellite slews in less.
MIN_SLEW_DURATION = 1e-3

#: Phases reported by :func:`plan_motion` (and ``info["phase"]``).
HOLD, SLEW = 0, 1

# Samples per slew where draw_plan and ManeuverPlan.validate check the
# profile (the constraints are smooth in time: 32 samples resolve them to
# well under a percent).
_SAMPLES = 33


def _bad(owner, name, value, why):
    return ValueError(f"{owner}.{name}={value!r}: {why}")


def _real(owner, name, value):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise _bad(owner, name, value, "must be a finite real number")
    return float(value)


def _range(owner, name, value, low=0.0, strict=False):
    """A pair ``(lo, hi)`` with ``low <= lo <= hi`` (``low < lo`` if strict)."""
    try:
        lo, hi = value
    except (TypeError, ValueError):
        raise _bad(owner, name, value, "must be a pair (lo, hi)") from None
    lo, hi = _real(owner, f"{name}[0]", lo), _real(owner, f"{name}[1]", hi)
    if (lo <= low) if strict else (lo < low):
        raise _bad(owner, name, value, f"needs lo {'>' if strict else '>='} {low:g}")
    if hi < lo:
        raise _bad(owner, name, value, "needs lo <= hi")
    return lo, hi


@dataclass(frozen=True)
class Slew:
    """One slew of the desired frame and the hold after it.

    Attributes:
        target: ``(b1 yaw, b2 roll, b3 pitch)`` of the desired frame relative
            to the orbit frame at the end of the slew, rad (absolute angles).
        duration: length of the slew, s (>= :data:`MIN_SLEW_DURATION`).
        dwell: hold at ``target`` after the slew, s (>= 0).
    """

    target: tuple
    duration: float
    dwell: float = 0.0

    def __post_init__(self):
        try:
            items = tuple(self.target)
        except TypeError:
            raise _bad("Slew", "target", self.target, "must be three angles (rad)") from None
        if len(items) != 3:
            raise _bad("Slew", "target", self.target, f"must be three angles (rad), got {len(items)}")
        target = tuple(_real("Slew", f"target[{k}]", v) for k, v in enumerate(items))
        if abs(target[1]) >= 0.5 * math.pi:
            raise _bad("Slew", "target", self.target, "roll b2 must be within (-pi/2, pi/2)")
        if abs(target[0]) > math.pi or abs(target[2]) > math.pi:
            raise _bad("Slew", "target", self.target, "yaw b1 and pitch b3 must be within [-pi, pi]")
        object.__setattr__(self, "target", target)
        duration = _real("Slew", "duration", self.duration)
        if not duration >= MIN_SLEW_DURATION:
            raise _bad("Slew", "duration", self.duration,
                       f"must be >= MIN_SLEW_DURATION = {MIN_SLEW_DURATION:g} s")
        object.__setattr__(self, "duration", duration)
        dwell = _real("Slew", "dwell", self.dwell)
        if dwell < 0.0:
            raise _bad("Slew", "dwell", self.dwell, "must be >= 0 s")
        object.__setattr__(self, "dwell", dwell)


@dataclass(frozen=True)
class ManeuverPlan:
    """A sequence of slews of the desired frame (see the module docstring).

    Attributes:
        start: time of the first slew, s from the episode start (>= 0); the
            desired frame is the orbit frame before it.
        slews: the :class:`Slew` records, flown one after the other (at most
            :data:`MAX_SLEWS`; none: Earth pointing).
        smooth: ``True``: minimum-jerk profiles; ``False``: constant-rate
            ramps (rate-discontinuous, acceleration reported 0).
    """

    start: float = 0.0
    slews: tuple = ()
    smooth: bool = True

    def __post_init__(self):
        start = _real("ManeuverPlan", "start", self.start)
        if start < 0.0:
            raise _bad("ManeuverPlan", "start", self.start, "must be >= 0 s")
        object.__setattr__(self, "start", start)
        if isinstance(self.slews, (str, bytes)) or not hasattr(self.slews, "__iter__"):
            raise _bad("ManeuverPlan", "slews", self.slews, "must be a sequence of Slew")
        slews = tuple(self.slews)
        for k, s in enumerate(slews):
            if not isinstance(s, Slew):
                raise _bad("ManeuverPlan", f"slews[{k}]", s, "must be a Slew")
        if len(slews) > MAX_SLEWS:
            raise _bad("ManeuverPlan", "slews", f"<{len(slews)} slews>", f"at most {MAX_SLEWS} slews")
        object.__setattr__(self, "slews", slews)
        if not isinstance(self.smooth, bool):
            raise _bad("ManeuverPlan", "smooth", self.smooth, "must be True or False")

    @property
    def end(self) -> float:
        """End of the last dwell, s from the episode start."""
        return self.start + sum(s.duration + s.dwell for s in self.slews)

    def windows(self) -> list:
        """``[(kind, t0, t1), ...]``: the ``"slew"`` and ``"dwell"`` windows,
        s from the episode start (a dwell of 0 s has no window; the hold
        before ``start`` and after :attr:`end` are not listed)."""
        out, t = [], self.start
        for s in self.slews:
            out.append(("slew", t, t + s.duration))
            t += s.duration
            if s.dwell > 0.0:
                out.append(("dwell", t, t + s.dwell))
                t += s.dwell
        return out

    def to_array(self) -> np.ndarray:
        """The plan as the kernels read it: float64 ``(MAX_SLEWS,
        PLAN_COLUMNS)``, one row per slew (start, end, end of dwell, beta
        from (3), beta to (3), smooth, used), unused rows all zero."""
        rows = np.zeros((MAX_SLEWS, PLAN_COLUMNS))
        t, prev = self.start, (0.0, 0.0, 0.0)
        for k, s in enumerate(self.slews):
            rows[k, C_T0], rows[k, C_T1], rows[k, C_T2] = t, t + s.duration, t + s.duration + s.dwell
            rows[k, C_FROM:C_FROM + 3] = prev
            rows[k, C_TO:C_TO + 3] = s.target
            rows[k, C_SMOOTH] = 1.0 if self.smooth else 0.0
            rows[k, C_USED] = 1.0
            t, prev = t + s.duration + s.dwell, s.target
        return rows

    def validate(self, config: SatelliteConfig) -> "ManeuverPlan":
        """Check that ``config``'s satellite can fly this plan; returns it.

        Refused (``ValueError`` naming the slew and the number): a plan
        whose slews start at or after the end of the episode, a peak
        desired rate or acceleration beyond :data:`MAX_DESIRED_RATE` or
        :data:`MAX_DESIRED_ACCELERATION` (the observation's bounds), a
        desired attitude whose nadir direction leaves the earth sensor's
        field of view (``earth_sensor_range``) anywhere along the plan, and a
        plan whose wheel need (:func:`wheel_need`, without gravity gradient,
        which momentum removal may offset) exceeds ``max_wheel_momentum`` on
        a wheel: no controller could track any of them.
        """
        if not isinstance(config, SatelliteConfig):
            raise TypeError(f"config must be a SatelliteConfig, got {type(config).__name__}")
        episode = config.episode_steps * config.control_period
        if self.slews and self.start >= episode:
            raise ValueError(
                f"ManeuverPlan.start={self.start!r} s: at or after the end of the episode ({episode:g} s, "
                f"episode_orbits={config.episode_orbits}): none of its slews would be flown")
        plan = self.to_array()
        previous = np.zeros(3)
        for k, slew in enumerate(self.slews):
            delta = float(np.max(np.abs(np.array(slew.target) - previous)))
            rate, accel = ((1.875 * delta / slew.duration, (10.0 / math.sqrt(3.0)) * delta / slew.duration**2)
                           if self.smooth else (delta / slew.duration, 0.0))
            if rate > MAX_DESIRED_RATE or accel > MAX_DESIRED_ACCELERATION:
                raise ValueError(
                    f"ManeuverPlan.slews[{k}] (target {slew.target} rad, duration {slew.duration} s): peak "
                    f"desired rate {rate:.3g} rad/s and acceleration {accel:.3g} rad/s^2; at most "
                    f"{MAX_DESIRED_RATE} and {MAX_DESIRED_ACCELERATION}")
            previous = np.array(slew.target)
            t = np.linspace(plan[k, C_T0], plan[k, C_T1], _SAMPLES)
            motion = np.array([desired_motion(plan, float(tk)) for tk in t])
            fov = max(np.max(np.abs(_desired_nadir_angles(m[:3]))) for m in motion)
            if fov > config.earth_sensor_range:
                raise ValueError(
                    f"ManeuverPlan.slews[{k}] (target {self.slews[k].target} rad): the desired nadir "
                    f"direction reaches {fov:.4g} rad, beyond earth_sensor_range={config.earth_sensor_range} rad")
            need = max(np.max(np.abs(wheel_need(config, m[:3], m[3:6], m[6:9])[0])) for m in motion)
            if need > config.max_wheel_momentum:
                raise ValueError(
                    f"ManeuverPlan.slews[{k}] (target {self.slews[k].target} rad, duration "
                    f"{self.slews[k].duration} s): needs {need:.4g} N m s on a wheel, beyond "
                    f"max_wheel_momentum={config.max_wheel_momentum} N m s")
        return self


@dataclass(frozen=True)
class ManeuverConfig:
    """How :func:`draw_plan` draws a plan each episode, and how success is judged.

    Attributes:
        slews: ``(lo, hi)``: the number of slews is uniform in ``lo..hi``
            (integers, ``1 <= lo <= hi <= MAX_SLEWS``); slews that do not fit
            in the episode (with their dwell) are dropped.
        max_yaw, max_roll, max_pitch: bounds of the absolute desired angles
            ``|b1|, |b2|, |b3|``, rad (defaults 5, 10 and 15 deg); each
            target is drawn uniform within them, then scaled down to fit the
            budgets below.
        slew_duration: ``(lo, hi)`` of each slew's duration, s.
        dwell: ``(lo, hi)`` of each dwell, s.
        start: time of the first slew, s from the episode start; ``None``:
            the satellite config's ``settle_time``.
        smooth: minimum-jerk (``True``) or constant-rate (``False``) profiles.
        return_to_nadir: the last slew of a plan of two or more goes back to
            ``beta = 0``, so that the episode ends Earth pointing.
        momentum_fraction: share of ``max_wheel_momentum`` a drawn plan may
            need on any wheel (bias transfer, slew rate and gravity gradient
            counted from the plan's start; the rest is margin for the
            disturbance, the initial wheel offsets and the controller).
        torque_fraction: share of ``max_wheel_torque`` a smooth plan's
            profile may need on any wheel.
        fov_fraction: share of ``earth_sensor_range`` the desired nadir
            angles may reach.
        tracking_tolerance: success needs every tracking-error angle within
            this during every hold, rad (default 4e-3: twice Earth pointing's
            ``success_tolerance``).
        dwell_settle: time excluded from the success test at the start of
            each hold, s (the hold before the first slew counts from the
            episode start, where ``settle_time`` applies as well).
    """

    slews: tuple = (2, 4)
    max_yaw: float = math.radians(5.0)
    max_roll: float = math.radians(10.0)
    max_pitch: float = math.radians(15.0)
    slew_duration: tuple = (300.0, 900.0)
    dwell: tuple = (600.0, 1500.0)
    start: Optional[float] = None
    smooth: bool = True
    return_to_nadir: bool = True
    momentum_fraction: float = 0.75
    torque_fraction: float = 0.5
    fov_fraction: float = 0.8
    tracking_tolerance: float = 4e-3
    dwell_settle: float = 0.0

    def __post_init__(self):
        own = "ManeuverConfig"
        try:
            lo, hi = self.slews
        except (TypeError, ValueError):
            raise _bad(own, "slews", self.slews, "must be a pair of integers (lo, hi)") from None
        for v in (lo, hi):
            if isinstance(v, bool) or not isinstance(v, numbers.Integral):
                raise _bad(own, "slews", self.slews, "must be a pair of integers (lo, hi)")
        if not 1 <= lo <= hi <= MAX_SLEWS:
            raise _bad(own, "slews", self.slews, f"needs 1 <= lo <= hi <= {MAX_SLEWS}")
        object.__setattr__(self, "slews", (int(lo), int(hi)))
        for name in ("max_yaw", "max_roll", "max_pitch"):
            v = _real(own, name, getattr(self, name))
            if not 0.0 <= v < 0.5 * math.pi:
                raise _bad(own, name, v, "must be in [0, pi/2) rad")
            object.__setattr__(self, name, v)
        object.__setattr__(self, "slew_duration", _range(own, "slew_duration", self.slew_duration,
                                                                 low=MIN_SLEW_DURATION))
        object.__setattr__(self, "dwell", _range(own, "dwell", self.dwell))
        if self.start is not None:
            start = _real(own, "start", self.start)
            if start < 0.0:
                raise _bad(own, "start", start, "must be >= 0 s or None")
            object.__setattr__(self, "start", start)
        for name in ("smooth", "return_to_nadir"):
            if not isinstance(getattr(self, name), bool):
                raise _bad(own, name, getattr(self, name), "must be True or False")
        for name in ("momentum_fraction", "torque_fraction", "fov_fraction"):
            v = _real(own, name, getattr(self, name))
            if not 0.0 < v <= 1.0:
                raise _bad(own, name, v, "must be in (0, 1]")
            object.__setattr__(self, name, v)
        v = _real(own, "tracking_tolerance", self.tracking_tolerance)
        if v <= 0.0:
            raise _bad(own, "tracking_tolerance", v, "must be > 0 rad")
        object.__setattr__(self, "tracking_tolerance", v)
        v = _real(own, "dwell_settle", self.dwell_settle)
        if v < 0.0:
            raise _bad(own, "dwell_settle", v, "must be >= 0 s")
        object.__setattr__(self, "dwell_settle", v)

    def plan_start(self, config: SatelliteConfig) -> float:
        """Time of the first slew, s from the episode start."""
        return config.settle_time if self.start is None else self.start

    def check(self, config: SatelliteConfig) -> None:
        """``ValueError`` unless an episode of ``config`` holds the plan's
        start plus one slew and its dwell at their shortest."""
        episode = config.episode_steps * config.control_period
        shortest = self.plan_start(config) + self.slew_duration[0] + self.dwell[0]
        if shortest > episode:
            raise ValueError(
                f"ManeuverConfig: an episode of {episode:g} s (episode_orbits={config.episode_orbits}) "
                f"cannot hold the plan start {self.plan_start(config):g} s plus one slew and dwell "
                f"({self.slew_duration[0]:g} + {self.dwell[0]:g} s at their shortest)")

    def describe(self) -> str:
        """One line for tables (degrees labelled)."""
        return (f"{self.slews[0]}-{self.slews[1]} {'smooth' if self.smooth else 'constant-rate'} slews of "
                f"{self.slew_duration[0]:g}-{self.slew_duration[1]:g} s, dwells {self.dwell[0]:g}-"
                f"{self.dwell[1]:g} s, |yaw, roll, pitch| <= {math.degrees(self.max_yaw):.3g}, "
                f"{math.degrees(self.max_roll):.3g}, {math.degrees(self.max_pitch):.3g} deg"
                f"{', back to nadir' if self.return_to_nadir else ''}")


# Kinematics (compiled: the episode step and the controllers call them).

@njit(cache=True)
def _profile(tau, smooth):
    """``(s, ds/dtau, d2s/dtau2)`` of the slew profile at ``tau`` in [0, 1]."""
    if smooth:
        t2 = tau * tau
        t3 = t2 * tau
        return (t3 * (10.0 - 15.0 * tau + 6.0 * t2), 30.0 * t2 * (1.0 - 2.0 * tau + t2),
                60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2))
    return tau, 1.0, 0.0


@njit(cache=True)
def plan_motion_of(plans, i, t):
    """:func:`plan_motion` of satellite ``i``'s plan ``plans[i]`` (``plans``
    ``(n, MAX_SLEWS, PLAN_COLUMNS)``; the whole array and an index, as the
    episode step takes them: a row view costs reference counting in
    compiled code)."""
    h1 = h2 = h3 = 0.0
    since = t
    for k in range(plans.shape[1]):
        if plans[i, k, C_USED] == 0.0 or t < plans[i, k, C_T0]:
            break
        t1 = plans[i, k, C_T1]
        if t < t1:
            start = plans[i, k, C_T0]
            duration = t1 - start
            s, ds, dds = _profile((t - start) / duration, plans[i, k, C_SMOOTH] != 0.0)
            f1, f2, f3 = plans[i, k, C_FROM], plans[i, k, C_FROM + 1], plans[i, k, C_FROM + 2]
            d1, d2, d3 = plans[i, k, C_TO] - f1, plans[i, k, C_TO + 1] - f2, plans[i, k, C_TO + 2] - f3
            r, a = ds / duration, dds / (duration * duration)
            return (f1 + d1 * s, f2 + d2 * s, f3 + d3 * s, d1 * r, d2 * r, d3 * r, d1 * a, d2 * a, d3 * a,
                    float(SLEW), 0.0)
        h1, h2, h3 = plans[i, k, C_TO], plans[i, k, C_TO + 1], plans[i, k, C_TO + 2]
        since = t - t1
    return h1, h2, h3, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, float(HOLD), since


@njit(cache=True)
def plan_motion(plan, t):
    """The desired motion at ``t`` (s from the episode start) and the phase:
    ``(b1, b2, b3, b1_dot, b2_dot, b3_dot, b1_ddot, b2_ddot, b3_ddot, phase,
    since)``, rad, rad/s, rad/s^2; ``phase`` :data:`SLEW` (1.0) or
    :data:`HOLD` (0.0); ``since`` the time since the current hold began, s
    (since the episode start for the hold before the first slew; 0 during a
    slew).  ``plan`` is :meth:`ManeuverPlan.to_array`."""
    return plan_motion_of(plan.reshape((1,) + plan.shape), 0, t)


@njit(cache=True)
def desired_motion(plan, t):
    """``(b1, b2, b3, b1_dot, b2_dot, b3_dot, b1_ddot, b2_ddot, b3_ddot)``
    of the desired frame at ``t`` (s from the episode start): angles (rad),
    rates (rad/s) and accelerations (rad/s^2) relative to the orbit frame.
    Before the first slew beta is 0; after the last one it holds.  ``plan``
    is :meth:`ManeuverPlan.to_array`."""
    m = plan_motion(plan, t)
    return m[0], m[1], m[2], m[3], m[4], m[5], m[6], m[7], m[8]


@njit(cache=True)
def desired_dcm_components(b1, b2, b3):
    """The nine entries of ``C_do = R1(b1) R2(b2) R3(b3)``, row by row
    (rad in; :func:`sat_attitude_env.frames.dcm_from_angles`, scalar and
    compiled)."""
    c1, s1 = math.cos(b1), math.sin(b1)
    c2, s2 = math.cos(b2), math.sin(b2)
    c3, s3 = math.cos(b3), math.sin(b3)
    return (c2 * c3, c2 * s3, -s2,
            s1 * s2 * c3 - c1 * s3, s1 * s2 * s3 + c1 * c3, s1 * c2,
            c1 * s2 * c3 + s1 * s3, c1 * s2 * s3 - s1 * c3, c1 * c2)


@njit(cache=True)
def desired_rate(b, b_dot, b_ddot, orbit_rate):
    """``(w_d, w_d_dot)``: the inertial angular velocity of the desired frame
    in desired axes (rad/s) and its time derivative (the derivative of those
    components, rad/s^2), from ``beta`` (rad), its rate and acceleration and
    the orbit rate ``Omega`` (rad/s).

    3-2-1 kinematics: ``w_do = (b1_dot, 0, 0) + R1(b1) (0, b2_dot, 0) + R1(b1)
    R2(b2) (0, 0, b3_dot)`` and ``w_d = w_do + C_do (0, 0, Omega)``; the orbit
    rate is about ``o3``, the pitch axis, so it adds to ``b3_dot``.
    """
    c1, s1 = math.cos(b[0]), math.sin(b[0])
    c2, s2 = math.cos(b[1]), math.sin(b[1])
    d1, d2 = b_dot[0], b_dot[1]
    p = b_dot[2] + orbit_rate
    w = (d1 - p * s2, d2 * c1 + p * s1 * c2, -d2 * s1 + p * c1 * c2)
    a1, a2, a3 = b_ddot[0], b_ddot[1], b_ddot[2]
    w_dot = (a1 - a3 * s2 - p * c2 * d2,
             a2 * c1 - d2 * s1 * d1 + a3 * s1 * c2 + p * (c1 * c2 * d1 - s1 * s2 * d2),
             -a2 * s1 - d2 * c1 * d1 + a3 * c1 * c2 - p * (s1 * c2 * d1 + c1 * s2 * d2))
    return w, w_dot


@njit(cache=True)
def tracking_from_nadir(roll_measured, pitch_measured, b1, b2, b3, yaw_deviation):
    """``(psi2, psi3)``: the tracking roll and pitch (body relative to the
    desired frame, rad) that put the nadir where the earth sensor measured
    it, given the desired angles ``(b1, b2, b3)`` (rad) and an estimate of
    the yaw deviation ``psi1`` (rad) the sensor cannot see.

    The measurement fixes the nadir direction in body axes,
    ``r_b ~ (1, -tan pitch_m, tan roll_m)``; the plan gives it in desired
    axes, ``r_d = C_do (1, 0, 0)``; ``C_bd = R1(psi1) R2(psi2) R3(psi3)``
    maps one to the other, and with ``psi1`` known this solves exactly for
    ``psi2`` and ``psi3`` (the branch near zero).  At ``beta = 0`` and small
    angles it returns the measured roll and pitch.  Valid readings only
    (``earth_sensor_valid``).
    """
    tr, tp = math.tan(roll_measured), math.tan(pitch_measured)
    norm = math.sqrt(1.0 + tr * tr + tp * tp)
    rb1, rb2, rb3 = 1.0 / norm, -tp / norm, tr / norm
    # v = R1(psi1)^T r_b = R2(psi2) R3(psi3) r_d.
    c, s = math.cos(yaw_deviation), math.sin(yaw_deviation)
    v1, v2, v3 = rb1, c * rb2 - s * rb3, s * rb2 + c * rb3
    d = desired_dcm_components(b1, b2, b3)
    x, y, z = d[0], d[3], d[6]
    # R3(psi3) r_d = (c3 x + s3 y, -s3 x + c3 y, z); its second component is v2.
    rho = math.sqrt(x * x + y * y)
    psi3 = math.atan2(y, x) + math.asin(min(1.0, max(-1.0, -v2 / rho)))
    u1 = math.cos(psi3) * x + math.sin(psi3) * y
    # R2(psi2) turns (u1, z) to (v1, v3) in the 1-3 plane.
    psi2 = math.atan2(v3, v1) - math.atan2(z, u1)
    return psi2, psi3


# Sizing (plain numpy: used when a plan is drawn or validated).

def _desired_nadir_angles(beta) -> tuple:
    """The nadir angles an earth sensor on the desired frame would read, rad."""
    d = desired_dcm_components(float(beta[0]), float(beta[1]), float(beta[2]))
    return nadir_angles(d[0], d[3], d[6])


@njit(cache=True)
def _wheel_need(b1, b2, b3, r1, r2, r3, a1, a2, a3, sat, omega):
    """:func:`wheel_need` for the satellite ``sat[0]`` (its ``sat`` row,
    :mod:`sat_attitude_env.params`), as nine floats: ``dh``, ``h_dot``, ``T_G``."""
    (w1, w2, w3), (e1, e2, e3) = desired_rate((b1, b2, b3), (r1, r2, r3), (a1, a2, a3), omega)
    d = desired_dcm_components(b1, b2, b3)
    ia, ib, ic = sat[0, S_INERTIA], sat[0, S_INERTIA + 1], sat[0, S_INERTIA + 2]
    bias = sat[0, S_BIAS]
    big_l = bias + ic * omega
    h1, h2, h3 = big_l * d[2] - ia * w1, big_l * d[5] - ib * w2, big_l * d[8] - ic * w3
    g1, g2, g3 = gravity_gradient_torque(sat, 0, d[0], d[3], d[6])
    # The total momentum I w + h is big_l C_do o3 by construction.
    l1, l2, l3 = big_l * d[2], big_l * d[5], big_l * d[8]
    return (h1, h2, h3 - bias,
            g1 - ia * e1 - (w2 * l3 - w3 * l2), g2 - ib * e2 - (w3 * l1 - w1 * l3), g3 - ic * e3 - (w1 * l2 - w2 * l1),
            g1, g2, g3)


def wheel_need(config: SatelliteConfig, beta, beta_dot, beta_ddot):
    """``(dh, h_dot, T_G)``: what tracking the desired frame exactly asks of
    the wheels of ``config``'s satellite, body (= desired) axes, arrays of 3.

    * ``dh``: wheel momentum relative to the nominal ``(0, 0, H)``, N m s,
      ``h = L - I w_d`` with the total momentum ``L = (H + C Omega) C_do o3``
      it starts with at nadir (external torques change ``L``: gravity
      gradient is returned apart);
    * ``h_dot``: wheel torque, N m, from Euler's equation with the body on
      ``d``: ``h_dot = T_G - I w_d_dot - w_d x (I w_d + h)``;
    * ``T_G``: the gravity-gradient torque at the desired attitude, N m,
      which the wheels absorb for as long as it acts.

    ``beta``, ``beta_dot``, ``beta_ddot``: desired angles (rad), rates
    (rad/s), accelerations (rad/s^2).
    """
    if not isinstance(config, SatelliteConfig):
        raise TypeError(f"config must be a SatelliteConfig, got {type(config).__name__}")
    args = []
    for name, value in (("beta", beta), ("beta_dot", beta_dot), ("beta_ddot", beta_ddot)):
        try:
            items = [float(v) for v in value]
        except (TypeError, ValueError):
            raise ValueError(f"wheel_need: {name}={value!r} must be three finite real numbers") from None
        if len(items) != 3 or not all(math.isfinite(v) for v in items):
            raise ValueError(f"wheel_need: {name}={value!r} must be three finite real numbers")
        args += items
    out = np.array(_wheel_need(*args, satellite_row(config)[None], config.orbit_rate))
    return out[0:3], out[3:6], out[6:9]


@njit(cache=True)
def _inertial(c, t1, t2, t3, u):
    """A desired-axes vector ``t`` in the frame that coincides with the orbit
    frame at ``t = 0`` and stays fixed in inertial space (it turns by ``-u``,
    ``u = Omega t``, about the inertially fixed orbit normal); ``c`` the
    components of ``C_do``."""
    o1 = c[0] * t1 + c[3] * t2 + c[6] * t3
    o2 = c[1] * t1 + c[4] * t2 + c[7] * t3
    o3 = c[2] * t1 + c[5] * t2 + c[8] * t3
    cu, su = math.cos(u), math.sin(u)
    return cu * o1 - su * o2, su * o1 + cu * o2, o3


@njit(cache=True)
def _slew_budget(start, end, t0, duration, dwell, smooth, gg_so_far, sat, omega, limits):
    """``(ok, gg_after)``: whether a slew from ``start`` to ``end`` (rad, 3
    each) starting at ``t0`` (s) and lasting ``duration`` s, then ``dwell``
    s at ``end``, keeps within the budgets ``limits`` (wheel momentum N m s,
    wheel torque N m, nadir angle rad) with ``gg_so_far`` (3, N m s) of
    gravity-gradient momentum already taken by the wheels; and that
    momentum after it.

    The gravity-gradient momentum is integrated as a vector in inertial
    axes (no credit for momentum removal): the torque's part in the orbit
    plane turns with the orbit, so over a dwell its momentum is cyclic
    (at most ``2 |T| / Omega``) and only the part along the orbit normal
    builds up; counting magnitudes instead overstated the need tenfold over
    a day of slews.  Checked at :data:`_SAMPLES` evenly spaced times of the
    slew and of the dwell."""
    h_limit, tau_limit, fov_limit = limits[0], limits[1], limits[2]
    step = duration / (_SAMPLES - 1)
    x, y, z = gg_so_far[0], gg_so_far[1], gg_so_far[2]
    d1, d2, d3 = end[0] - start[0], end[1] - start[1], end[2] - start[2]
    # Every check runs to the end, so that the momentum returned is the whole
    # slew's and dwell's even when a budget is exceeded.
    ok = True
    for j in range(_SAMPLES):
        s, ds, dds = _profile(j / (_SAMPLES - 1), smooth)
        r, a = ds / duration, dds / (duration * duration)
        # The observation's bounds hold whatever the budgets allow.
        if max(abs(d1), max(abs(d2), abs(d3))) * max(abs(r), abs(a) * MAX_DESIRED_RATE / MAX_DESIRED_ACCELERATION) \
                > MAX_DESIRED_RATE:
            ok = False
        b1, b2, b3 = start[0] + d1 * s, start[1] + d2 * s, start[2] + d3 * s
        c = desired_dcm_components(b1, b2, b3)
        nadir_roll, nadir_pitch = nadir_angles(c[0], c[3], c[6])
        if max(abs(nadir_roll), abs(nadir_pitch)) > fov_limit:
            ok = False
        n = _wheel_need(b1, b2, b3, d1 * r, d2 * r, d3 * r, d1 * a, d2 * a, d3 * a, sat, omega)
        if j > 0:
            g1, g2, g3 = _inertial(c, n[6], n[7], n[8], omega * (t0 + j * step))
            x, y, z = x + g1 * step, y + g2 * step, z + g3 * step
        if max(abs(n[0]), max(abs(n[1]), abs(n[2]))) + math.sqrt(x * x + y * y + z * z) > h_limit:
            ok = False
        if smooth and max(abs(n[3]), max(abs(n[4]), abs(n[5]))) > tau_limit:
            ok = False
    # The dwell at ``end``: a constant torque in desired axes, integrated exactly.
    c = desired_dcm_components(end[0], end[1], end[2])
    n = _wheel_need(end[0], end[1], end[2], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, sat, omega)
    need = max(abs(n[0]), max(abs(n[1]), abs(n[2])))
    o1 = c[0] * n[6] + c[3] * n[7] + c[6] * n[8]
    o2 = c[1] * n[6] + c[4] * n[7] + c[7] * n[8]
    o3 = c[2] * n[6] + c[5] * n[7] + c[8] * n[8]
    ua = omega * (t0 + duration)
    sa, ca = math.sin(ua), math.cos(ua)
    gg = np.array([x, y, z])
    for j in range(1, _SAMPLES if dwell > 0.0 else 1):
        tau = dwell * j / (_SAMPLES - 1)
        sb, cb = math.sin(ua + omega * tau), math.cos(ua + omega * tau)
        gg[0] = x + (o1 * (sb - sa) + o2 * (cb - ca)) / omega
        gg[1] = y + (o1 * (ca - cb) + o2 * (sb - sa)) / omega
        gg[2] = z + o3 * tau
        if need + math.sqrt(gg[0] * gg[0] + gg[1] * gg[1] + gg[2] * gg[2]) > h_limit:
            ok = False
    return ok, gg


def draw_plan(rng: np.random.Generator, config: SatelliteConfig, maneuver: ManeuverConfig) -> ManeuverPlan:
    """A plan drawn from ``rng`` as ``maneuver`` says, sized for ``config``.

    Draws, in this fixed order: the number of slews ``n``; then per slew its
    duration, dwell and a target direction (uniform within the angle
    bounds), all ``n`` drawn even when some are dropped or replaced, so the
    generator always advances by the same amount for the same ``n``.  Slews
    that do not fit in the episode with their dwell are dropped; with
    ``return_to_nadir`` the last kept slew (of two or more) goes to nadir.
    Each other target is then scaled down, in steps of 2.5 % of the draw,
    until its slew, its dwell and a return to nadir in the next slew's
    duration keep within the budgets of :class:`ManeuverConfig` (the
    gravity-gradient momentum integrated from the plan's start, in inertial
    axes).
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    if not isinstance(config, SatelliteConfig):
        raise TypeError(f"config must be a SatelliteConfig, got {type(config).__name__}")
    if not isinstance(maneuver, ManeuverConfig):
        raise TypeError(f"maneuver must be a ManeuverConfig, got {type(maneuver).__name__}")
    lo, hi = maneuver.slews
    n = int(rng.integers(lo, hi + 1))
    durations = rng.uniform(*maneuver.slew_duration, size=n)
    dwells = rng.uniform(*maneuver.dwell, size=n)
    bounds = np.array([maneuver.max_yaw, maneuver.max_roll, maneuver.max_pitch])
    directions = rng.uniform(-1.0, 1.0, size=(n, 3)) * bounds
    start = maneuver.plan_start(config)
    available = config.episode_steps * config.control_period - start
    kept, used = 0, 0.0
    while kept < n and used + durations[kept] + dwells[kept] <= available:
        used += durations[kept] + dwells[kept]
        kept += 1
    targets = [tuple(float(v) for v in d) for d in directions[:kept]]
    if maneuver.return_to_nadir and kept >= 2:
        targets[-1] = (0.0, 0.0, 0.0)
    nadir = np.zeros(3)
    sat = satellite_row(config)[None]
    omega = config.orbit_rate
    limits = np.array([maneuver.momentum_fraction * config.max_wheel_momentum,
                       maneuver.torque_fraction * config.max_wheel_torque,
                       maneuver.fov_fraction * config.earth_sensor_range])
    previous, gg, t = nadir, np.zeros(3), start
    slews = []
    factors = np.linspace(1.0, 0.0, 41)
    for k in range(kept):
        is_return = maneuver.return_to_nadir and kept >= 2 and k == kept - 1
        for f in (factors[-1:] if is_return else factors):
            target = nadir if is_return else f * np.array(targets[k])
            ok, gg_after = _slew_budget(previous, target, t, durations[k], dwells[k], maneuver.smooth, gg,
                                        sat, omega, limits)
            if ok and k + 1 < kept and not is_return:
                ok, _ = _slew_budget(target, nadir, t + durations[k] + dwells[k], durations[k + 1], 0.0,
                                     maneuver.smooth, gg_after, sat, omega, limits)
            if ok or f == 0.0:
                break
        slews.append(Slew(tuple(float(v) for v in target), float(durations[k]), float(dwells[k])))
        previous, gg, t = target, gg_after, t + durations[k] + dwells[k]
    return ManeuverPlan(start, tuple(slews), maneuver.smooth)
