"""Nonlinear attitude dynamics and the fixed-step RK4 integrator (PHYSICS.md §3).

State of one satellite, all body axes unless said otherwise:

* ``q = (q0, q1, q2, q3)``: unit quaternion of ``C_bo`` (scalar first,
  :mod:`sat_attitude_env.frames`);
* ``w = (w1, w2, w3)``: body rate relative to *inertial* space, rad/s;
* ``h = (h1, h2, h3)``: wheel momenta, N m s;
* ``t``: time since the ascending node, s.

Equations:

* ``w_bo = w - C_bo (0, 0, Omega)`` and ``q_dot = 1/2 Xi(q) w_bo``;
* ``I w_dot = T_G + T_C + T_D - h_dot - w x (I w + h)``, with
  ``h_dot`` the applied wheel torque (the body feels ``-h_dot``).

Commands are held constant over a control period (zero-order hold).  Their
limits are applied once, by :func:`limit_commands`, before the step: wheel
torque and coil dipole saturate per axis, and a wheel torque that would carry
a wheel past its momentum limit within the period is reduced to reach the
limit exactly (``h`` integrates the held torque exactly, so this is exact).

The ``*_array`` functions take state arrays shaped ``(n, 10)`` laid out as
``(q0, q1, q2, q3, w1, w2, w3, h1, h2, h3)``; the others take components
(Python floats or ``(n,)`` arrays), which is what the environments use.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np
from numba import njit

from ._elementwise import clip, sqrt
from .config import EARTH_ROTATION_RATE, SatelliteConfig
from .field import field_orbit
from .frames import dcm_components
from .torques import disturbance_torque, gravity_gradient_torque, magnetic_torque, orbit_phase

__all__ = [
    "PhysicsParams",
    "derivatives",
    "derivatives_array",
    "environment_inputs",
    "limit_commands",
    "limit_wheel_torque",
    "params_from_config",
    "rk4_step",
    "step_array",
]

Number = Any  # a Python float or an (n,) float64 array


@dataclass(frozen=True, slots=True)
class PhysicsParams:
    """The numbers the equations of motion need, derived from a config.

    Per-satellite quantities (inertia, bias, disturbance coefficients) may be
    ``(n,)`` arrays, one value per satellite of a batch; see
    :func:`params_from_config`.
    """

    inertia1: Number
    inertia2: Number
    inertia3: Number
    orbit_rate: float
    gravity_gradient: bool
    gravity_gradient_coefficients: tuple
    inverse_inertia: tuple
    field_model: Optional[str]
    field_strength: float
    sin_inc: float
    cos_inc: float
    sin_tilt: float
    cos_tilt: float
    earth_rotation_rate: float
    disturbance: bool
    disturbance_a0: tuple
    disturbance_a1: tuple
    disturbance_a2: tuple
    bias_momentum: Number
    max_wheel_torque: float
    max_wheel_momentum: float
    max_dipole: float
    control_period: float
    substeps: int


def params_from_config(
    config: SatelliteConfig,
    inertia=None,
    bias_momentum=None,
    disturbance_scale=None,
) -> PhysicsParams:
    """:class:`PhysicsParams` of ``config``.

    ``inertia`` (a triple, kg m^2), ``bias_momentum`` (N m s) and
    ``disturbance_scale`` override the config's values; each may hold
    ``(n,)`` arrays for a batch of differently randomised satellites.
    """
    a, b, c = config.inertia if inertia is None else inertia
    bias = config.bias_momentum if bias_momentum is None else bias_momentum
    scale = config.disturbance_scale if disturbance_scale is None else disturbance_scale
    omega = config.orbit_rate
    inc = math.radians(config.inclination_deg)
    tilt = math.radians(config.dipole_tilt_deg)

    def coefficients(vector):
        return tuple(v * scale for v in vector)

    return PhysicsParams(
        inertia1=a,
        inertia2=b,
        inertia3=c,
        orbit_rate=omega,
        gravity_gradient=config.gravity_gradient,
        # 3 mu / a^3 times the inertia differences (mu / a^3 = Omega^2 on a
        # circular orbit), folded once here rather than in every derivative.
        gravity_gradient_coefficients=(
            3.0 * omega * omega * (c - b), 3.0 * omega * omega * (a - c), 3.0 * omega * omega * (b - a)
        ),
        inverse_inertia=(1.0 / a, 1.0 / b, 1.0 / c),
        field_model=config.magnetic_field,
        field_strength=config.earth_magnetic_moment / config.orbit_radius**3,
        sin_inc=math.sin(inc),
        cos_inc=math.cos(inc),
        sin_tilt=math.sin(tilt),
        cos_tilt=math.cos(tilt),
        earth_rotation_rate=EARTH_ROTATION_RATE,
        disturbance=config.disturbance,
        disturbance_a0=coefficients(config.disturbance_a0),
        disturbance_a1=coefficients(config.disturbance_a1),
        disturbance_a2=coefficients(config.disturbance_a2),
        bias_momentum=bias,
        max_wheel_torque=config.max_wheel_torque,
        max_wheel_momentum=config.max_wheel_momentum,
        max_dipole=config.max_dipole,
        control_period=config.control_period,
        substeps=config.substeps,
    )


def environment_inputs(t, p: PhysicsParams):
    """What the environment imposes at time ``t`` (s): the orbit-frame field
    ``(B_o1, B_o2, B_o3)`` in T, or ``None`` without a field model, and the
    body-frame disturbance torque in N m, or ``None`` when it is off."""
    cos_u, sin_u = orbit_phase(t, p)
    field = field_orbit(t, cos_u, sin_u, p) if p.field_model is not None else None
    dist = disturbance_torque(cos_u, sin_u, p) if p.disturbance else None
    return field, dist


def limit_commands(action, h, p: PhysicsParams):
    """Applied wheel torque (N m) and coil dipole (A m^2) from a normalised action.

    ``action`` is six components already clipped to ``[-1, 1]``: three
    wheel-torque commands scaled by ``max_wheel_torque`` and three coil
    dipoles scaled by ``max_dipole``.  ``h`` is the current wheel momentum;
    each wheel stays within ``max_wheel_momentum`` of its nominal momentum
    ``(0, 0, bias)`` over the coming control period.
    """
    inv_dt = 1.0 / p.control_period
    span = p.max_wheel_momentum
    tau_max = p.max_wheel_torque
    bias = p.bias_momentum
    torque = (
        clip(action[0] * tau_max, (-span - h[0]) * inv_dt, (span - h[0]) * inv_dt),
        clip(action[1] * tau_max, (-span - h[1]) * inv_dt, (span - h[1]) * inv_dt),
        clip(action[2] * tau_max, (bias - span - h[2]) * inv_dt, (bias + span - h[2]) * inv_dt),
    )
    m = p.max_dipole
    return torque, (action[3] * m, action[4] * m, action[5] * m)


@njit(cache=True)
def limit_wheel_torque(command, h, nominal, span, dt):
    """Applied torque of one wheel, N m: ``command`` (N m, already within the
    torque rating) cut so that the wheel momentum ``h`` (N m s) stays within
    ``nominal +- span`` over a hold of ``dt`` s (``h`` integrates the held
    torque exactly, so the limit is reached exactly).  Scalars; compiled."""
    inv_dt = 1.0 / dt
    return min(max(command, (nominal - span - h) * inv_dt), (nominal + span - h) * inv_dt)


def derivatives(q, w, h, wheel_torque, dipole, field, dist, p: PhysicsParams):
    """``(q_dot, w_dot)`` of the nonlinear model; ``h_dot`` is ``wheel_torque``.

    ``field`` is the orbit-frame geomagnetic field (T) or ``None``; ``dist``
    the body-frame disturbance torque (N m) or ``None``.
    """
    q0, q1, q2, q3 = q
    w1, w2, w3 = w
    c11, c12, c13, c21, c22, c23, c31, c32, c33 = dcm_components(q0, q1, q2, q3)

    omega = p.orbit_rate
    wr1, wr2, wr3 = w1 - omega * c13, w2 - omega * c23, w3 - omega * c33
    dq = (
        -0.5 * (q1 * wr1 + q2 * wr2 + q3 * wr3),
        0.5 * (q0 * wr1 + q2 * wr3 - q3 * wr2),
        0.5 * (q0 * wr2 + q3 * wr1 - q1 * wr3),
        0.5 * (q0 * wr3 + q1 * wr2 - q2 * wr1),
    )

    a, b, c = p.inertia1, p.inertia2, p.inertia3
    l1, l2, l3 = a * w1 + h[0], b * w2 + h[1], c * w3 + h[2]
    t1 = w3 * l2 - w2 * l3 - wheel_torque[0]
    t2 = w1 * l3 - w3 * l1 - wheel_torque[1]
    t3 = w2 * l1 - w1 * l2 - wheel_torque[2]
    if p.gravity_gradient:
        g1, g2, g3 = gravity_gradient_torque(c11, c21, c31, p)
        t1, t2, t3 = t1 + g1, t2 + g2, t3 + g3
    if field is not None:
        bo1, bo2, bo3 = field
        m1, m2, m3 = magnetic_torque(
            dipole[0], dipole[1], dipole[2],
            c11 * bo1 + c12 * bo2 + c13 * bo3,
            c21 * bo1 + c22 * bo2 + c23 * bo3,
            c31 * bo1 + c32 * bo2 + c33 * bo3,
        )
        t1, t2, t3 = t1 + m1, t2 + m2, t3 + m3
    if dist is not None:
        t1, t2, t3 = t1 + dist[0], t2 + dist[1], t3 + dist[2]
    ia, ib, ic = p.inverse_inertia
    return dq, (t1 * ia, t2 * ib, t3 * ic)


def rk4_step(q, w, h, wheel_torque, dipole, t, p: PhysicsParams):
    """Advance one control period with ``p.substeps`` classical RK4 steps.

    Commands are held (zero-order hold) and must already be limited
    (:func:`limit_commands`).  The wheel momentum integrates the held torque
    exactly.  The quaternion is renormalised at the end.  Returns the new
    ``(q, w, h)``; the new time is ``t + p.control_period``.
    """
    dt = p.control_period / p.substeps
    half = 0.5 * dt
    sixth = dt / 6.0
    tau1, tau2, tau3 = wheel_torque
    env_start = environment_inputs(t, p)
    for k in range(p.substeps):
        t0 = t + k * dt
        env_mid = environment_inputs(t0 + half, p)
        env_end = environment_inputs(t0 + dt, p)
        q0, q1, q2, q3 = q
        w1, w2, w3 = w
        h1, h2, h3 = h
        h_mid = (h1 + half * tau1, h2 + half * tau2, h3 + half * tau3)
        h_end = (h1 + dt * tau1, h2 + dt * tau2, h3 + dt * tau3)
        (a0, a1, a2, a3), (b1, b2, b3) = derivatives(q, w, h, wheel_torque, dipole, *env_start, p)
        (c0, c1, c2, c3), (d1, d2, d3) = derivatives(
            (q0 + half * a0, q1 + half * a1, q2 + half * a2, q3 + half * a3),
            (w1 + half * b1, w2 + half * b2, w3 + half * b3),
            h_mid, wheel_torque, dipole, *env_mid, p)
        (e0, e1, e2, e3), (f1, f2, f3) = derivatives(
            (q0 + half * c0, q1 + half * c1, q2 + half * c2, q3 + half * c3),
            (w1 + half * d1, w2 + half * d2, w3 + half * d3),
            h_mid, wheel_torque, dipole, *env_mid, p)
        (g0, g1, g2, g3), (k1, k2, k3) = derivatives(
            (q0 + dt * e0, q1 + dt * e1, q2 + dt * e2, q3 + dt * e3),
            (w1 + dt * f1, w2 + dt * f2, w3 + dt * f3),
            h_end, wheel_torque, dipole, *env_end, p)
        q = (q0 + sixth * (a0 + 2.0 * (c0 + e0) + g0),
             q1 + sixth * (a1 + 2.0 * (c1 + e1) + g1),
             q2 + sixth * (a2 + 2.0 * (c2 + e2) + g2),
             q3 + sixth * (a3 + 2.0 * (c3 + e3) + g3))
        w = (w1 + sixth * (b1 + 2.0 * (d1 + f1) + k1),
             w2 + sixth * (b2 + 2.0 * (d2 + f2) + k2),
             w3 + sixth * (b3 + 2.0 * (d3 + f3) + k3))
        h = h_end
        env_start = env_end
    q0, q1, q2, q3 = q
    norm = sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    return (q0 / norm, q1 / norm, q2 / norm, q3 / norm), w, h


def _split(state):
    x = np.asarray(state, dtype=float)
    if x.ndim != 2 or x.shape[1] != 10:
        raise ValueError(f"state must have shape (n, 10), got {x.shape}")
    cols = [np.ascontiguousarray(x[:, i]) for i in range(10)]
    return tuple(cols[0:4]), tuple(cols[4:7]), tuple(cols[7:10])


def derivatives_array(state, wheel_torque, dipole, t, p: PhysicsParams) -> np.ndarray:
    """Time derivative of ``state`` ``(n, 10)`` under applied (already limited)
    wheel torque and dipole ``(n, 3)`` at times ``t`` (s, scalar or ``(n,)``)."""
    q, w, h = _split(state)
    n = q[0].shape[0]
    t = np.broadcast_to(np.asarray(t, dtype=float), (n,))
    tau = tuple(np.broadcast_to(np.asarray(wheel_torque, dtype=float), (n, 3))[:, i] for i in range(3))
    m = tuple(np.broadcast_to(np.asarray(dipole, dtype=float), (n, 3))[:, i] for i in range(3))
    dq, dw = derivatives(q, w, h, tau, m, *environment_inputs(t, p), p)
    return np.stack(list(dq) + list(dw) + list(tau), axis=1)


def step_array(state, action, t, p: PhysicsParams):
    """One control period for a batch: ``state`` ``(n, 10)``, normalised
    ``action`` ``(n, 6)`` (clipped to [-1, 1] here), times ``t`` (s).  Returns ``(new_state, wheel_torque,
    dipole)``, the last two as applied, ``(n, 3)`` each."""
    q, w, h = _split(state)
    n = q[0].shape[0]
    a = np.broadcast_to(np.asarray(action, dtype=float), (n, 6))
    t = np.broadcast_to(np.asarray(t, dtype=float), (n,)).copy()
    a = np.clip(a, -1.0, 1.0)
    tau, m = limit_commands(tuple(a[:, i] for i in range(6)), h, p)
    q, w, h = rk4_step(q, w, h, tau, m, t, p)
    return np.stack(q + w + h, axis=1), np.stack(tau, axis=1), np.stack(m, axis=1)
