"""Estimators of the paper's method, vectorised over ``n`` satellites.

* :class:`RateFilter`: angle and rate of one axis from the noisy earth
  sensor (the paper leaves this open).  The baselines use
  ``"kalman_disturbance"``: a steady-state Kalman filter on the axis'
  double integrator ``I psi_ddot = u + d + w`` driven by the *known* torque
  ``u`` (control, stiffness, known coil torque), with white acceleration
  noise ``w`` and an unknown torque ``d`` estimated as a slow random walk,
  so that constant and orbit-rate disturbance torques do not bias the rate
  estimate.  ``"kalman2"`` (no ``d``: a constant unknown torque biases its
  rate by ``sqrt(2) (T/I) / bandwidth``), ``"kalman"`` (``d`` as fast as
  the bandwidth: unbiased, but a smaller stability margin in the closed
  loop) and ``"derivative"`` (a filtered derivative) are the alternatives.
  Unlike the latter the Kalman filters have no phase lag on the commanded
  motion, which matters because the roll loop's damping is small
  (``zeta ~ 0.3``).  ``docs/baselines.md`` gives the measurement behind the
  choice.
* :func:`pseudo_yaw_rate`: the yaw-rate pseudo-measurement of eqs. 27-28
  (docs/physics.md §5.3).
* :func:`steady_state_yaw_rate`: the comparison method's estimate from
  roll and pitch angles only (eqs. 24-26, docs/physics.md §6).
* :class:`YawObserver`: the time-varying yaw observer of eqs. 29-30, with
  gains re-placed each step as ``b1`` follows the pitch-wheel momentum.

The per-step arithmetic is compiled (Numba) scalar kernels,
:func:`rate_filter_update` and :func:`yaw_observer_update`, which the
controllers of :mod:`baselines.paper` call for each satellite; the classes
run the same kernels over ``(n,)`` float64 arrays, one entry per
satellite.  SI units, radians.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
from numba import njit
from scipy.linalg import solve_discrete_are

__all__ = ["RATE_FILTERS", "RateFilter", "YawObserver", "pseudo_yaw_rate",
           "steady_state_yaw_rate", "rate_filter_gain", "observer_gains", "rate_filter_update",
           "yaw_observer_update"]


def rate_filter_gain(bandwidth: float, dt: float, model: str = "kalman",
                     disturbance_bandwidth: Optional[float] = None) -> tuple:
    """Steady-state Kalman gain of one axis sampled every ``dt`` s.

    ``model="kalman"`` (default): states (angle, rate, unknown
    acceleration), the unknown acceleration a random walk (white jerk of
    density ``q``); ``q dt / r = bandwidth^6`` puts the continuous filter's
    poles at ``bandwidth`` rad/s (third-order Butterworth).  The unknown
    acceleration state absorbs constant disturbance torques, so the rate
    estimate is unbiased under them.
    ``model="kalman2"``: (angle, rate) with white acceleration noise,
    ``q dt / r = bandwidth^4``; a constant unmodelled torque biases its rate
    by ``sqrt(2) * (T / I) / bandwidth``.
    ``model="kalman_disturbance"``: the states of ``"kalman"`` with two
    noise sources: white acceleration noise ``q_a dt / r = bandwidth^4`` (as
    ``"kalman2"``) and a slow random walk of the unknown acceleration,
    ``q_d = q_a disturbance_bandwidth^2``.  The continuous filter then has
    the second-order Butterworth pair at ``bandwidth`` and a real pole at
    ``disturbance_bandwidth`` (rad/s, required, below ``bandwidth``): the
    rate is unbiased under constant torque, while the slow pole keeps the
    filter's phase near the loops' frequencies close to ``"kalman2"``'s.
    Only ``q / r`` matters, so the gain does not depend on the noise level.
    Returns the gain as a tuple, one entry per state.
    """
    if not (math.isfinite(bandwidth) and bandwidth > 0 and math.isfinite(dt) and dt > 0):
        raise ValueError(f"bandwidth={bandwidth!r} rad/s and dt={dt!r} s must be finite and > 0")
    r = 1.0
    f3 = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    # Discrete process noise of white jerk (density 1) through f3.
    jerk = np.array([[dt**5 / 20.0, dt**4 / 8.0, dt**3 / 6.0],
                     [dt**4 / 8.0, dt**3 / 3.0, dt**2 / 2.0],
                     [dt**3 / 6.0, dt**2 / 2.0, dt]])
    # ... and of white acceleration (density 1) on (angle, rate).
    accel = np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
    if model == "kalman2":
        q = bandwidth**4 * r * dt
        f = f3[:2, :2]
        qd = q * accel
    elif model == "kalman":
        q = bandwidth**6 * r * dt
        f = f3
        qd = q * jerk
    elif model == "kalman_disturbance":
        if disturbance_bandwidth is None or not (
                math.isfinite(disturbance_bandwidth) and 0 < disturbance_bandwidth < bandwidth):
            raise ValueError(f"disturbance_bandwidth={disturbance_bandwidth!r} rad/s: must be finite, "
                             f"> 0 and below bandwidth={bandwidth!r}")
        q = bandwidth**4 * r * dt
        f = f3
        qd = q * disturbance_bandwidth**2 * jerk
        qd[:2, :2] += q * accel
    else:
        raise ValueError(f"model={model!r}: must be 'kalman', 'kalman2' or 'kalman_disturbance'")
    h = np.zeros((1, f.shape[0]))
    h[0, 0] = 1.0
    p = solve_discrete_are(f.T, h.T, qd, np.array([[r]]))
    k = p @ h.T / (h @ p @ h.T + r)
    return tuple(float(x) for x in k[:, 0])


#: Rate-filter models :class:`RateFilter` accepts.
RATE_FILTERS = ("kalman_disturbance", "kalman", "kalman2", "derivative")


@njit(cache=True)
def rate_filter_update(angle, rate, acceleration, measured, known_acceleration, derivative,
                       gain0, gain1, gain2, bandwidth, dt):
    """One period of the rate filter of one axis of one satellite; returns
    the new ``(angle, rate, acceleration)``.

    ``angle`` (rad), ``rate`` (rad/s) and ``acceleration`` (the unknown
    acceleration state, rad/s^2; stays 0 when ``gain2 = 0``) are the filter
    state; ``measured`` the new earth-sensor angle (rad);
    ``known_acceleration`` (rad/s^2) the known torque over the inertia
    that acted over the period.  ``derivative`` selects the filtered
    derivative (which ignores ``known_acceleration`` and the gains); else
    the Kalman predict-correct with gain ``(gain0, gain1, gain2)``
    (:func:`rate_filter_gain`).  Scalars; compiled.
    """
    if derivative:
        accel = bandwidth * bandwidth * (measured - angle) - math.sqrt(2.0) * bandwidth * rate
        return angle + dt * rate, rate + dt * accel, acceleration
    total = known_acceleration + acceleration
    predicted_angle = angle + dt * rate + (0.5 * dt * dt) * total
    predicted_rate = rate + dt * total
    innovation = measured - predicted_angle
    return (predicted_angle + gain0 * innovation, predicted_rate + gain1 * innovation,
            acceleration + gain2 * innovation)


@njit(cache=True)
def _rate_filter_batch(angle, rate, acceleration, measured, known_acceleration, derivative,
                       gain0, gain1, gain2, bandwidth, dt):
    for i in range(angle.shape[0]):
        angle[i], rate[i], acceleration[i] = rate_filter_update(
            angle[i], rate[i], acceleration[i], measured[i], known_acceleration[i], derivative,
            gain0, gain1, gain2, bandwidth, dt)


class RateFilter:
    """Angle and rate of one axis for ``n`` satellites.

    ``update(measured, acceleration)`` predicts over one period with the
    known acceleration (rad/s^2) that acted during it, then corrects with
    the new measured angle (rad).  The first update after :meth:`reset`
    starts from the measurement with zero rate.

    Models (see :func:`rate_filter_gain`): ``"kalman_disturbance"`` (with a
    slow unknown-acceleration state at ``disturbance_bandwidth``),
    ``"kalman"`` (with an unknown-acceleration state at ``bandwidth``),
    ``"kalman2"`` (without), ``"derivative"``
    (no model: the angle low-passed and differentiated by the second-order
    filter ``bandwidth^2 / (s^2 + sqrt(2) bandwidth s + bandwidth^2)``,
    discretised by forward Euler; ignores ``acceleration``).  The
    arithmetic is :func:`rate_filter_update`, the kernel the controllers
    run.
    """

    def __init__(self, bandwidth: float, dt: float, model: str = "kalman2",
                 disturbance_bandwidth: Optional[float] = None):
        if model not in RATE_FILTERS:
            raise ValueError(f"rate filter model={model!r}: must be one of {RATE_FILTERS}")
        self.dt = float(dt)
        self.bandwidth = float(bandwidth)
        self.model = model
        if model == "derivative":
            rate_filter_gain(bandwidth, dt, "kalman2")  # validates the arguments
            self.gain = None
        else:
            self.gain = rate_filter_gain(bandwidth, dt, model, disturbance_bandwidth)
        self.angle = self.rate = self.acceleration = None
        self._started = None

    def kernel_gain(self) -> tuple:
        """``(gain0, gain1, gain2)`` for :func:`rate_filter_update` (zeros
        for the filtered derivative, a zero ``gain2`` without an
        unknown-acceleration state)."""
        if self.gain is None:
            return 0.0, 0.0, 0.0
        return tuple(self.gain) + (0.0,) * (3 - len(self.gain))

    def reset(self, n: int) -> None:
        self.angle = np.zeros(n)
        self.rate = np.zeros(n)
        self.acceleration = np.zeros(n)
        self._started = False

    def update(self, measured: np.ndarray, acceleration: np.ndarray) -> None:
        measured = np.asarray(measured, dtype=np.float64)
        if not self._started:
            self.angle = measured.copy()
            self.rate = np.zeros_like(self.angle)
            self.acceleration = np.zeros_like(self.angle)
            self._started = True
            return
        g0, g1, g2 = self.kernel_gain()
        known = np.broadcast_to(np.asarray(acceleration, dtype=np.float64), self.angle.shape)
        _rate_filter_batch(self.angle, self.rate, self.acceleration, measured, known,
                           self.model == "derivative", g0, g1, g2, self.bandwidth, self.dt)


@njit(cache=True)
def pseudo_yaw_rate(roll, roll_control_torque, roll_known_torque, c2, a2):
    """Yaw-rate pseudo-measurement, rad/s (eqs. 27-28, docs/physics.md §5.3).

    The decoupled roll equation ``B psi2_ddot + a2 psi1_dot + c2 psi2 =
    -h_dot_c2 + T2`` solved for ``psi1_dot`` with the unknown disturbance
    and the noisy ``B psi2_ddot`` dropped:
    ``psi1_dot_m = (T_C2 - h_dot_c2 - c2 psi2) / a2``.

    Args: roll angle (rad), the roll control torque ``h_dot_c2`` that acted
    (N m), the known external roll torque (coil torque not cancelled by the
    decoupling, N m), and ``c2`` (N m/rad), ``a2`` (N m s) at the current
    wheel momenta.
    """
    return (roll_known_torque - roll_control_torque - c2 * roll) / a2


@njit(cache=True)
def steady_state_yaw_rate(roll, pitch, a2, a3, k_p2, k_p3):
    """The comparison method's yaw-rate estimate, rad/s (eqs. 24-26,
    docs/physics.md §6): at the steady state of the roll and pitch PD loops,
    ``psi2 = -y1 psi1_dot`` and ``psi3 = -y2 psi1_dot`` with ``y1 = a2/K_P2``,
    ``y2 = a3/K_P3``; least squares gives
    ``psi1_dot_m = -(y1 psi2 + y2 psi3) / (y1^2 + y2^2)``."""
    y1 = a2 / k_p2
    y2 = a3 / k_p3
    return -(y1 * roll + y2 * pitch) / (y1 * y1 + y2 * y2)


@njit(cache=True)
def observer_gains(b1, inertia_yaw: float, frequency: float, damping: float):
    """``(g1, g2)`` placing the yaw observer's error dynamics
    ``s^2 + g2 s + (1 - g1) b1 / A`` at ``s^2 + 2 zeta w s + w^2`` (eq. 30);
    ``b1`` may be an ``(n,)`` array (it follows the pitch-wheel momentum)."""
    g2 = 2.0 * damping * frequency
    g1 = 1.0 - frequency * frequency * inertia_yaw / b1
    return g1, g2


@njit(cache=True)
def yaw_observer_update(yaw, yaw_rate, yaw_rate_measured, b1, yaw_control_torque, yaw_known_torque,
                        inertia_yaw, frequency, damping, dt):
    """One explicit-Euler period of the yaw observer (eqs. 29-30) for one
    satellite; returns the new ``(yaw, yaw_rate)`` estimate (rad, rad/s).

    ``yaw_rate_measured`` is the pseudo-measurement (rad/s), ``b1``
    (N m/rad) at the current pitch-wheel momentum, ``yaw_control_torque``
    ``h_dot_c1`` and ``yaw_known_torque`` the torques (N m) that acted over
    the period; ``inertia_yaw`` ``A`` (kg m^2), the error poles'
    ``frequency`` (rad/s) and ``damping``, ``dt`` (s).  Scalars; compiled.
    """
    g1, g2 = observer_gains(b1, inertia_yaw, frequency, damping)
    innovation = yaw_rate_measured - yaw_rate
    x1_dot = yaw_rate + g1 * innovation
    x2_dot = (yaw_known_torque - yaw_control_torque - b1 * yaw) / inertia_yaw + g2 * innovation
    return yaw + dt * x1_dot, yaw_rate + dt * x2_dot


@njit(cache=True)
def _yaw_observer_batch(yaw, yaw_rate, yaw_rate_measured, b1, yaw_control_torque, yaw_known_torque,
                        inertia_yaw, frequency, damping, dt):
    for i in range(yaw.shape[0]):
        yaw[i], yaw_rate[i] = yaw_observer_update(
            yaw[i], yaw_rate[i], yaw_rate_measured[i], b1[i], yaw_control_torque[i],
            yaw_known_torque[i], inertia_yaw, frequency, damping, dt)


class YawObserver:
    """The time-varying yaw observer of eqs. 29-30 for ``n`` satellites.

    States ``x1 ~ psi1`` (rad), ``x2 ~ psi1_dot`` (rad/s)::

        x1_dot = x2 + g1 (psi1_dot_m - x2)
        x2_dot = (-b1 x1 - h_dot_c1 + T_C1) / A + g2 (psi1_dot_m - x2)

    integrated with one explicit Euler step per control period (the error
    poles are ~1e-2 rad/s, the period 1 s); the arithmetic is
    :func:`yaw_observer_update`, the kernel the controllers run.
    """

    def __init__(self, inertia_yaw: float, frequency: float, damping: float, dt: float):
        self.inertia_yaw = float(inertia_yaw)
        self.frequency = float(frequency)
        self.damping = float(damping)
        self.dt = float(dt)
        self.yaw = self.yaw_rate = None

    def reset(self, n: int, yaw=0.0, yaw_rate=0.0) -> None:
        self.yaw = np.full(n, float(yaw)) if np.ndim(yaw) == 0 else np.array(yaw, dtype=float)
        self.yaw_rate = (np.full(n, float(yaw_rate)) if np.ndim(yaw_rate) == 0
                         else np.array(yaw_rate, dtype=float))

    def update(self, yaw_rate_measured, b1, yaw_control_torque, yaw_known_torque) -> None:
        """One period: ``yaw_rate_measured`` the pseudo-measurement (rad/s),
        ``b1`` (N m/rad), and the yaw control torque ``h_dot_c1`` and known
        external yaw torque that acted over it (N m); each a scalar or an
        ``(n,)`` array."""
        shape = self.yaw.shape
        args = [np.broadcast_to(np.asarray(x, dtype=np.float64), shape)
                for x in (yaw_rate_measured, b1, yaw_control_torque, yaw_known_torque)]
        _yaw_observer_batch(self.yaw, self.yaw_rate, *args, self.inertia_yaw, self.frequency,
                            self.damping, self.dt)
