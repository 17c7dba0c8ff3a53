"""Estimators of the paper's method, vectorised over ``n`` satellites.

* :class:`RateFilter`: angle and rate of one axis from the noisy earth
  sensor (PHYSICS.md §9 leaves this open).  The baselines use
  ``"kalman2"``: a steady-state Kalman filter on the axis' double
  integrator ``I psi_ddot = u + w`` driven by the *known* torque ``u``
  (control, stiffness, known coil torque), with white acceleration noise
  ``w``; a constant unknown torque biases its rate estimate by
  ``sqrt(2) (T/I) / bandwidth``.  ``"kalman"`` adds the unknown torque as a
  random-walk state (no bias, but a smaller stability margin in the closed
  loop); ``"derivative"`` is a filtered derivative.  Unlike the latter the
  Kalman filters have no phase lag on the commanded motion, which matters
  because the roll loop's damping is small (``zeta ~ 0.3``).
  ``docs/baselines.md`` gives the measurement behind the choice.
* :func:`pseudo_yaw_rate`: the yaw-rate pseudo-measurement of eqs. 27-28
  (PHYSICS.md §5.3).
* :func:`steady_state_yaw_rate`: the comparison method's estimate from
  roll and pitch angles only (eqs. 24-26, PHYSICS.md §6).
* :class:`YawObserver`: the time-varying yaw observer of eqs. 29-30, with
  gains re-placed each step as ``b1`` follows the pitch-wheel momentum.

Arrays are ``(n,)`` float64, one entry per satellite; SI units, radians.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import solve_discrete_are

__all__ = ["RATE_FILTERS", "RateFilter", "YawObserver", "pseudo_yaw_rate",
           "steady_state_yaw_rate", "rate_filter_gain", "observer_gains"]


def rate_filter_gain(bandwidth: float, dt: float, model: str = "kalman") -> tuple:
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
    Only ``q / r`` matters, so the gain does not depend on the noise level.
    Returns the gain as a tuple, one entry per state.
    """
    if not (math.isfinite(bandwidth) and bandwidth > 0 and math.isfinite(dt) and dt > 0):
        raise ValueError(f"bandwidth={bandwidth!r} rad/s and dt={dt!r} s must be finite and > 0")
    r = 1.0
    if model == "kalman2":
        q = bandwidth**4 * r * dt
        f = np.array([[1.0, dt], [0.0, 1.0]])
        qd = q * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
    elif model == "kalman":
        q = bandwidth**6 * r * dt
        f = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
        qd = q * np.array([[dt**5 / 20.0, dt**4 / 8.0, dt**3 / 6.0],
                           [dt**4 / 8.0, dt**3 / 3.0, dt**2 / 2.0],
                           [dt**3 / 6.0, dt**2 / 2.0, dt]])
    else:
        raise ValueError(f"model={model!r}: must be 'kalman' or 'kalman2'")
    h = np.zeros((1, f.shape[0]))
    h[0, 0] = 1.0
    p = solve_discrete_are(f.T, h.T, qd, np.array([[r]]))
    k = p @ h.T / (h @ p @ h.T + r)
    return tuple(float(x) for x in k[:, 0])


#: Rate-filter models :class:`RateFilter` accepts.
RATE_FILTERS = ("kalman", "kalman2", "derivative")


class RateFilter:
    """Angle and rate of one axis for ``n`` satellites.

    ``update(measured, acceleration)`` predicts over one period with the
    known acceleration (rad/s^2) that acted during it, then corrects with
    the new measured angle (rad).  The first update after :meth:`reset`
    starts from the measurement with zero rate.

    Models (see :func:`rate_filter_gain`): ``"kalman"`` (default, with an
    unknown-acceleration state), ``"kalman2"`` (without), ``"derivative"``
    (no model: the angle low-passed and differentiated by the second-order
    filter ``bandwidth^2 / (s^2 + sqrt(2) bandwidth s + bandwidth^2)``,
    discretised by forward Euler; ignores ``acceleration``).
    """

    def __init__(self, bandwidth: float, dt: float, model: str = "kalman2"):
        if model not in RATE_FILTERS:
            raise ValueError(f"rate filter model={model!r}: must be one of {RATE_FILTERS}")
        self.dt = float(dt)
        self.bandwidth = float(bandwidth)
        self.model = model
        if model == "derivative":
            rate_filter_gain(bandwidth, dt, "kalman2")  # validates the arguments
            self.gain = None
        else:
            self.gain = rate_filter_gain(bandwidth, dt, model)
        self.angle = self.rate = self.acceleration = None
        self._started = None

    def reset(self, n: int) -> None:
        self.angle = np.zeros(n)
        self.rate = np.zeros(n)
        self.acceleration = np.zeros(n)
        self._started = False

    def update(self, measured: np.ndarray, acceleration: np.ndarray) -> None:
        if not self._started:
            self.angle = np.array(measured, dtype=float)
            self.rate = np.zeros_like(self.angle)
            self.acceleration = np.zeros_like(self.angle)
            self._started = True
            return
        dt = self.dt
        if self.model == "derivative":
            w = self.bandwidth
            accel = w * w * (measured - self.angle) - math.sqrt(2.0) * w * self.rate
            self.angle = self.angle + dt * self.rate
            self.rate = self.rate + dt * accel
            return
        total = acceleration + self.acceleration
        angle = self.angle + dt * self.rate + (0.5 * dt * dt) * total
        rate = self.rate + dt * total
        innovation = measured - angle
        self.angle = angle + self.gain[0] * innovation
        self.rate = rate + self.gain[1] * innovation
        if self.model == "kalman":
            self.acceleration = self.acceleration + self.gain[2] * innovation


def pseudo_yaw_rate(roll, roll_control_torque, roll_known_torque, c2, a2):
    """Yaw-rate pseudo-measurement, rad/s (eqs. 27-28, PHYSICS.md §5.3).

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


def steady_state_yaw_rate(roll, pitch, a2, a3, k_p2, k_p3):
    """The comparison method's yaw-rate estimate, rad/s (eqs. 24-26,
    PHYSICS.md §6): at the steady state of the roll and pitch PD loops,
    ``psi2 = -y1 psi1_dot`` and ``psi3 = -y2 psi1_dot`` with ``y1 = a2/K_P2``,
    ``y2 = a3/K_P3``; least squares gives
    ``psi1_dot_m = -(y1 psi2 + y2 psi3) / (y1^2 + y2^2)``."""
    y1 = a2 / k_p2
    y2 = a3 / k_p3
    return -(y1 * roll + y2 * pitch) / (y1 * y1 + y2 * y2)


def observer_gains(b1, inertia_yaw: float, frequency: float, damping: float):
    """``(g1, g2)`` placing the yaw observer's error dynamics
    ``s^2 + g2 s + (1 - g1) b1 / A`` at ``s^2 + 2 zeta w s + w^2`` (eq. 30);
    ``b1`` may be an ``(n,)`` array (it follows the pitch-wheel momentum)."""
    g2 = 2.0 * damping * frequency
    g1 = 1.0 - frequency * frequency * inertia_yaw / b1
    return g1, g2


class YawObserver:
    """The time-varying yaw observer of eqs. 29-30 for ``n`` satellites.

    States ``x1 ~ psi1`` (rad), ``x2 ~ psi1_dot`` (rad/s)::

        x1_dot = x2 + g1 (psi1_dot_m - x2)
        x2_dot = (-b1 x1 - h_dot_c1 + T_C1) / A + g2 (psi1_dot_m - x2)

    integrated with one explicit Euler step per control period (the error
    poles are ~1e-2 rad/s, the period 1 s).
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
        external yaw torque that acted over it (N m)."""
        g1, g2 = observer_gains(b1, self.inertia_yaw, self.frequency, self.damping)
        innovation = yaw_rate_measured - self.yaw_rate
        x1_dot = self.yaw_rate + g1 * innovation
        x2_dot = ((yaw_known_torque - yaw_control_torque - b1 * self.yaw) / self.inertia_yaw
                  + g2 * innovation)
        self.yaw = self.yaw + self.dt * x1_dot
        self.yaw_rate = self.yaw_rate + self.dt * x2_dot
