"""Nonlinear attitude dynamics and the fixed-step RK4 integrator (docs/physics.md §3).

State of one satellite, a float64 row ``x`` of 10, all body axes unless said
otherwise:

* ``x[0:4] = q``: unit quaternion of ``C_bo`` (scalar first,
  :mod:`sat_attitude_env.frames`);
* ``x[4:7] = w``: body rate relative to *inertial* space, rad/s;
* ``x[7:10] = h``: wheel momenta, N m s;

and the time ``t`` since the ascending node, s.

Equations:

* ``w_bo = w - C_bo (0, 0, Omega)`` and ``q_dot = 1/2 Xi(q) w_bo``;
* ``I w_dot = T_G + T_C + T_D - h_dot - w x (I w + h)``, with
  ``h_dot`` the applied wheel torque (the body feels ``-h_dot``).

Commands are held constant over a control period (zero-order hold).  Their
limits are applied once, by :func:`limit_commands`, before the step: wheel
torque and coil dipole saturate per axis, and a wheel torque that would carry
a wheel past its momentum limit within the period is reduced to reach the
limit exactly (``h`` integrates the held torque exactly, so this is exact).

The equations are compiled (Numba) and written once for one satellite; the
environments loop over satellites in compiled code, so one satellite and a
batch run the same instructions and agree bit for bit.  Their numbers come
in the ``sat`` and ``phys`` arrays of :mod:`sat_attitude_env.params`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .field import true_field
from .frames import dcm_components
from .params import (P_CONTROL_PERIOD, P_DISTURBANCE, P_FIELD_MODEL, P_GRAVITY_GRADIENT,
                     P_MAX_DIPOLE, P_MAX_WHEEL_MOMENTUM, P_MAX_WHEEL_TORQUE, P_ORBIT_RATE,
                     P_SUBSTEPS, S_BIAS, S_FAILED_WHEEL, S_FAILURE_TIME, S_FRICTION_DECAY, S_INERTIA,
                     S_INVERSE_INERTIA, S_RESIDUAL_DIPOLE, S_STUCK_END, S_STUCK_TORQUE, T_COMMAND_DELAY,
                     PhysicsParams)
from .torques import disturbance_torque, gravity_gradient_torque, magnetic_torque

__all__ = [
    "derivatives",
    "derivatives_array",
    "fault_commands",
    "limit_commands",
    "limit_wheel_torque",
    "rk4_step",
    "step_array",
]

@njit(cache=True)
def limit_wheel_torque(command, h, nominal, span, dt):
    """Applied torque of one wheel, N m: ``command`` (N m, already within the
    torque rating) cut so that the wheel momentum ``h`` (N m s) stays within
    ``nominal +- span`` over a hold of ``dt`` s (``h`` integrates the held
    torque exactly, so the limit is reached exactly).  Scalars; compiled."""
    inv_dt = 1.0 / dt
    return min(max(command, (nominal - span - h) * inv_dt), (nominal + span - h) * inv_dt)


@njit(cache=True)
def limit_commands(action, h1, h2, h3, bias, phys, torque, dipole):
    """Applied wheel torque (N m) and coil dipole (A m^2) from a normalised
    action, written into ``torque`` and ``dipole`` (3 each).

    ``action`` is six components already clipped to ``[-1, 1]``: three
    wheel-torque commands scaled by ``max_wheel_torque`` and three coil
    dipoles scaled by ``max_dipole``.  ``h`` is the current wheel momentum;
    each wheel stays within ``max_wheel_momentum`` of its nominal momentum
    ``(0, 0, bias)`` over the coming control period.
    """
    dt = phys[P_CONTROL_PERIOD]
    span = phys[P_MAX_WHEEL_MOMENTUM]
    tau_max = phys[P_MAX_WHEEL_TORQUE]
    m = phys[P_MAX_DIPOLE]
    # The rating binds last: a wheel that starts outside its momentum range
    # (a reset option against a randomised bias) is driven back at most at
    # the rated torque.
    torque[0] = min(max(limit_wheel_torque(action[0] * tau_max, h1, 0.0, span, dt), -tau_max), tau_max)
    torque[1] = min(max(limit_wheel_torque(action[1] * tau_max, h2, 0.0, span, dt), -tau_max), tau_max)
    torque[2] = min(max(limit_wheel_torque(action[2] * tau_max, h3, bias, span, dt), -tau_max), tau_max)
    for k in range(3):
        dipole[k] = action[3 + k] * m


@njit(cache=True)
def fault_commands(a, last_action, i, t, x, sat, phys, task, applied, torque, dipole, acting):
    """:func:`limit_commands` for satellite ``i`` with its faults
    (docs/faults.md): the wheel torque (N m) and coil dipole (A m^2) the
    step reports into ``torque`` and ``dipole``, and the dipole that acts
    into ``acting`` (the coils' plus the residual dipole).

    ``a`` is the clipped action of this step and ``last_action[i]`` the
    previous one; with a command delay the previous one acts.  From the
    failure time ``S_FAILURE_TIME`` on, the failed wheel gives the stuck
    torque (within its momentum limits) until ``S_STUCK_END``, then the
    friction torque that makes its momentum decay by ``S_FRICTION_DECAY``
    per period exactly: ``h (decay - 1) / dt``, held like every command.
    ``applied`` is scratch for six.  ``t`` is the step's start time, s.
    """
    if task[T_COMMAND_DELAY] != 0.0:
        for k in range(6):
            applied[k] = last_action[i, k]
    else:
        for k in range(6):
            applied[k] = a[k]
    limit_commands(applied, x[i, 7], x[i, 8], x[i, 9], sat[i, S_BIAS], phys, torque, dipole)
    wheel = int(sat[i, S_FAILED_WHEEL])
    if wheel >= 0 and t >= sat[i, S_FAILURE_TIME]:
        dt = phys[P_CONTROL_PERIOD]
        h = x[i, 7 + wheel]
        if t < sat[i, S_STUCK_END]:
            tau_max = phys[P_MAX_WHEEL_TORQUE]
            nominal = sat[i, S_BIAS] if wheel == 2 else 0.0
            torque[wheel] = min(max(limit_wheel_torque(sat[i, S_STUCK_TORQUE], h, nominal,
                                                       phys[P_MAX_WHEEL_MOMENTUM], dt), -tau_max), tau_max)
        else:
            torque[wheel] = h * (sat[i, S_FRICTION_DECAY] - 1.0) / dt
    for k in range(3):
        acting[k] = dipole[k] + sat[i, S_RESIDUAL_DIPOLE + k]


@njit(cache=True)
def _environment(t, sat, i, phys, igrf):
    """Orbit-frame field (T) and body disturbance torque (N m) at ``t`` (s)."""
    u = phys[P_ORBIT_RATE] * t
    cos_u, sin_u = math.cos(u), math.sin(u)
    bo1, bo2, bo3 = true_field(t, cos_u, sin_u, sat, i, phys, igrf)
    if phys[P_DISTURBANCE] != 0.0:
        d1, d2, d3 = disturbance_torque(sat, i, cos_u, sin_u)
    else:
        d1 = d2 = d3 = 0.0
    return bo1, bo2, bo3, d1, d2, d3


@njit(cache=True)
def derivatives(q0, q1, q2, q3, w1, w2, w3, h1, h2, h3, tau1, tau2, tau3, m1, m2, m3, env, sat, i, phys):
    """``(q_dot (4), w_dot (3))`` of the nonlinear model as seven floats;
    ``h_dot`` is the wheel torque ``tau``.  ``env`` is ``(B_o1, B_o2, B_o3,
    T_D1, T_D2, T_D3)``: the orbit-frame field (T) and the body disturbance
    torque (N m); ``m`` the coil dipole (A m^2); ``sat[i]`` the satellite's
    parameters."""
    c11, c12, c13, c21, c22, c23, c31, c32, c33 = dcm_components(q0, q1, q2, q3)

    omega = phys[P_ORBIT_RATE]
    wr1, wr2, wr3 = w1 - omega * c13, w2 - omega * c23, w3 - omega * c33
    dq0 = -0.5 * (q1 * wr1 + q2 * wr2 + q3 * wr3)
    dq1 = 0.5 * (q0 * wr1 + q2 * wr3 - q3 * wr2)
    dq2 = 0.5 * (q0 * wr2 + q3 * wr1 - q1 * wr3)
    dq3 = 0.5 * (q0 * wr3 + q1 * wr2 - q2 * wr1)

    a, b, c = sat[i, S_INERTIA], sat[i, S_INERTIA + 1], sat[i, S_INERTIA + 2]
    l1, l2, l3 = a * w1 + h1, b * w2 + h2, c * w3 + h3
    t1 = w3 * l2 - w2 * l3 - tau1
    t2 = w1 * l3 - w3 * l1 - tau2
    t3 = w2 * l1 - w1 * l2 - tau3
    if phys[P_GRAVITY_GRADIENT] != 0.0:
        g1, g2, g3 = gravity_gradient_torque(sat, i, c11, c21, c31)
        t1, t2, t3 = t1 + g1, t2 + g2, t3 + g3
    if phys[P_FIELD_MODEL] != 0.0:
        bo1, bo2, bo3 = env[0], env[1], env[2]
        n1, n2, n3 = magnetic_torque(
            m1, m2, m3,
            c11 * bo1 + c12 * bo2 + c13 * bo3,
            c21 * bo1 + c22 * bo2 + c23 * bo3,
            c31 * bo1 + c32 * bo2 + c33 * bo3,
        )
        t1, t2, t3 = t1 + n1, t2 + n2, t3 + n3
    if phys[P_DISTURBANCE] != 0.0:
        t1, t2, t3 = t1 + env[3], t2 + env[4], t3 + env[5]
    return (dq0, dq1, dq2, dq3, t1 * sat[i, S_INVERSE_INERTIA], t2 * sat[i, S_INVERSE_INERTIA + 1],
            t3 * sat[i, S_INVERSE_INERTIA + 2])


@njit(cache=True)
def rk4_step(x, i, torque, dipole, t, sat, phys, igrf):
    """Advance satellite ``i``'s state ``x[i]`` (in place) over one control
    period from time ``t`` (s) with ``substeps`` classical RK4 steps;
    ``sat[i]`` holds its parameters, ``igrf`` the IGRF model or ``None``
    (:func:`sat_attitude_env.params.igrf_array` of ``phys``).  (Whole arrays and an index rather than
    row views: a view costs reference counting in compiled code.)

    Commands are held (zero-order hold) and must already be limited
    (:func:`limit_commands`).  The wheel momentum integrates the held torque
    exactly.  The quaternion is renormalised at the end.
    """
    n_sub = int(phys[P_SUBSTEPS])
    dt = phys[P_CONTROL_PERIOD] / n_sub
    half = 0.5 * dt
    sixth = dt / 6.0
    tau1, tau2, tau3 = torque[0], torque[1], torque[2]
    m1, m2, m3 = dipole[0], dipole[1], dipole[2]
    q0, q1, q2, q3 = x[i, 0], x[i, 1], x[i, 2], x[i, 3]
    w1, w2, w3 = x[i, 4], x[i, 5], x[i, 6]
    h1, h2, h3 = x[i, 7], x[i, 8], x[i, 9]
    env_start = _environment(t, sat, i, phys, igrf)
    for k in range(n_sub):
        t0 = t + k * dt
        env_mid = _environment(t0 + half, sat, i, phys, igrf)
        env_end = _environment(t0 + dt, sat, i, phys, igrf)
        hm1, hm2, hm3 = h1 + half * tau1, h2 + half * tau2, h3 + half * tau3
        he1, he2, he3 = h1 + dt * tau1, h2 + dt * tau2, h3 + dt * tau3
        a0, a1, a2, a3, b1, b2, b3 = derivatives(q0, q1, q2, q3, w1, w2, w3, h1, h2, h3,
                                                 tau1, tau2, tau3, m1, m2, m3, env_start, sat, i, phys)
        c0, c1, c2, c3, d1, d2, d3 = derivatives(
            q0 + half * a0, q1 + half * a1, q2 + half * a2, q3 + half * a3,
            w1 + half * b1, w2 + half * b2, w3 + half * b3,
            hm1, hm2, hm3, tau1, tau2, tau3, m1, m2, m3, env_mid, sat, i, phys)
        e0, e1, e2, e3, f1, f2, f3 = derivatives(
            q0 + half * c0, q1 + half * c1, q2 + half * c2, q3 + half * c3,
            w1 + half * d1, w2 + half * d2, w3 + half * d3,
            hm1, hm2, hm3, tau1, tau2, tau3, m1, m2, m3, env_mid, sat, i, phys)
        g0, g1, g2, g3, k1, k2, k3 = derivatives(
            q0 + dt * e0, q1 + dt * e1, q2 + dt * e2, q3 + dt * e3,
            w1 + dt * f1, w2 + dt * f2, w3 + dt * f3,
            he1, he2, he3, tau1, tau2, tau3, m1, m2, m3, env_end, sat, i, phys)
        q0 = q0 + sixth * (a0 + 2.0 * (c0 + e0) + g0)
        q1 = q1 + sixth * (a1 + 2.0 * (c1 + e1) + g1)
        q2 = q2 + sixth * (a2 + 2.0 * (c2 + e2) + g2)
        q3 = q3 + sixth * (a3 + 2.0 * (c3 + e3) + g3)
        w1 = w1 + sixth * (b1 + 2.0 * (d1 + f1) + k1)
        w2 = w2 + sixth * (b2 + 2.0 * (d2 + f2) + k2)
        w3 = w3 + sixth * (b3 + 2.0 * (d3 + f3) + k3)
        h1, h2, h3 = he1, he2, he3
        env_start = env_end
    norm = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    x[i, 0], x[i, 1], x[i, 2], x[i, 3] = q0 / norm, q1 / norm, q2 / norm, q3 / norm
    x[i, 4], x[i, 5], x[i, 6] = w1, w2, w3
    x[i, 7], x[i, 8], x[i, 9] = h1, h2, h3


@njit(cache=True)
def _derivatives_batch(state, torque, dipole, t, sat, phys, igrf, out):
    for i in range(state.shape[0]):
        x, tau, m = state[i], torque[i], dipole[i]
        d = derivatives(x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9],
                        tau[0], tau[1], tau[2], m[0], m[1], m[2], _environment(t[i], sat, i, phys, igrf),
                        sat, i, phys)
        for k in range(7):
            out[i, k] = d[k]
        for k in range(3):
            out[i, 7 + k] = tau[k]


@njit(cache=True)
def _step_batch(state, action, t, sat, phys, igrf, torque, dipole):
    a = np.empty(6)
    for i in range(state.shape[0]):
        for k in range(6):
            a[k] = min(1.0, max(-1.0, action[i, k]))
        limit_commands(a, state[i, 7], state[i, 8], state[i, 9], sat[i, S_BIAS], phys, torque[i], dipole[i])
        rk4_step(state, i, torque[i], dipole[i], t[i], sat, phys, igrf)


def _batch(state, t):
    x = np.array(state, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != 10:
        raise ValueError(f"state must have shape (n, 10), got {x.shape}")
    n = x.shape[0]
    return x, n, np.ascontiguousarray(np.broadcast_to(np.asarray(t, dtype=np.float64), (n,)))


def derivatives_array(state, wheel_torque, dipole, t, p: PhysicsParams) -> np.ndarray:
    """Time derivative of ``state`` ``(n, 10)`` under applied (already limited)
    wheel torque and dipole ``(n, 3)`` at times ``t`` (s, scalar or ``(n,)``),
    every satellite with the parameters ``p``."""
    x, n, t = _batch(state, t)
    tau = np.ascontiguousarray(np.broadcast_to(np.asarray(wheel_torque, dtype=np.float64), (n, 3)))
    m = np.ascontiguousarray(np.broadcast_to(np.asarray(dipole, dtype=np.float64), (n, 3)))
    out = np.empty((n, 10))
    _derivatives_batch(x, tau, m, t, np.tile(p.sat, (n, 1)), p.phys, p.igrf, out)
    return out


def step_array(state, action, t, p: PhysicsParams):
    """One control period for a batch: ``state`` ``(n, 10)``, normalised
    ``action`` ``(n, 6)`` (clipped to [-1, 1] here), times ``t`` (s), every
    satellite with the parameters ``p``.  Returns ``(new_state,
    wheel_torque, dipole)``, the last two as applied, ``(n, 3)`` each.
    The fault-free physics: faults (docs/faults.md) act in the
    environments' episode step (:func:`fault_commands`)."""
    x, n, t = _batch(state, t)
    a = np.ascontiguousarray(np.broadcast_to(np.asarray(action, dtype=np.float64), (n, 6)))
    torque, dipole = np.empty((n, 3)), np.empty((n, 3))
    _step_batch(x, a, t, np.tile(p.sat, (n, 1)), p.phys, p.igrf, torque, dipole)
    return x, torque, dipole
