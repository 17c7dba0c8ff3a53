"""The paper's method in the desired frame, for ``Maneuver-v0``.

:class:`ManeuverBaseline` regulates the deviation ``psi`` of the body from
the plan's desired frame ``d`` (``C_bd = C_bo C_do^T``, the angles of
:mod:`sat_attitude_env.frames`) with the paper's method re-derived for the
deviation dynamics along the plan (``docs/baselines.md``, "Maneuvers"):

* **Measurement.** The earth sensor gives the nadir in body axes; the plan
  gives it in desired axes, ``r_d = C_do (1, 0, 0)``.  With a yaw deviation
  (the sensor cannot see a rotation about the nadir) that fixes the
  tracking roll and pitch (:func:`sat_attitude_env.maneuver.tracking_from_nadir`);
  by default the yaw deviation is taken as zero (``measurement_yaw``).
* **Deviation dynamics.** Linearised about the desired motion (body on
  ``d``, inertial rate ``w_d``, wheel momenta ``h``)::

      I psi_ddot + G psi_dot + K psi = T_C + T_D - (h_dot - h_dot_ff)
      G v = I (w_d x v) + v x (I w_d + h) + w_d x I v
      K v = I (w_d_dot x v) + (w_d x v) x (I w_d + h) + w_d x I (w_d x v) - dT_G(r_d x v)

  with ``h_dot_ff = T_G(r_d) - I w_d_dot - w_d x (I w_d + h)``, the wheel
  torque that keeps the body on ``d``.  At nadir (``w_d = Omega o3``) these
  are exactly the coefficients of docs/physics.md §4.  The method needs
  only their yaw column (:func:`deviation_yaw_coefficients`): ``G11 = 0``
  always; ``K11`` is the yaw stiffness ``b1`` along the plan, ``G21`` the
  ``a2`` that carries the yaw rate into roll, ``K21`` a yaw-to-roll
  stiffness that is zero at nadir.
* **Decoupling.** ``decoupling="nonlinear"`` (paper eqs. 17-18,
  :func:`one_way_decoupling`): ``-h_dot_d = I w_dot_0m + w_m x (I w_m + h)
  - T_G(r_m)``, the body rate ``w_m``, its orbit/plan part's derivative and
  the nadir ``r_m`` built from the estimated roll and pitch deviations and
  rates, the measured wheel momenta and the known desired motion, with the
  unmeasured yaw deviation left out; plus each axis's design stiffness
  ``c2 psi2``, ``c3 psi3`` put back so that the roll/pitch loops are the
  Earth-pointing ones at every desired attitude.  ``decoupling="linear"``:
  the paper's linear one-way decoupling of docs/physics.md §5.1 in the
  deviation coordinates plus the feed-forward ``h_dot_ff`` of the desired
  motion (at nadir the sum is exactly §5.1's torque).
* **Yaw.** The yaw-rate pseudo-measurement from the decoupled roll equation
  ``B psi2_ddot + c2 psi2 + G21 psi1_dot + K21 psi1 = T_C2 - h_dot_c2``, and
  the time-varying observer of eqs. 29-30 with ``b1 = K11`` along the plan
  (its gains re-placed every step).
* **PID/PD** on the deviation (the Earth-pointing gains), **magnetic momentum
  removal** towards the wheel momentum the desired attitude needs,
  ``h_t = (H + C Omega) n - I w_d`` with ``n = C_do o3`` the orbit normal in desired axes
  (the satellite's total momentum stays on the inertially fixed orbit
  normal: :func:`sat_attitude_env.maneuver.wheel_need`).

Every term that depends on the plan is evaluated at the middle of the
coming control period (the desired motion extrapolated from the observed
rate and acceleration), because the command is held over the period.  The
per-step work is one compiled kernel (:func:`maneuver_controller_step`)
that loops over the satellites, so ``n = 1`` and a batch run the same
instructions.  SI units and radians throughout.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
from numba import njit

from sat_attitude_env.dynamics import limit_wheel_torque
from sat_attitude_env.field import dipole_field
from sat_attitude_env.maneuver import (MANEUVER_ENV_ID, desired_dcm_components, desired_rate,
                                       tracking_from_nadir)
from sat_attitude_env.observation import DESIRED_NAMES, VALID_NAME, ObservationLayout
from sat_attitude_env.params import S_GRAVITY_GRADIENT, satellite_row
from sat_attitude_env.torques import gravity_gradient_torque

from .gains import Gains
from .observers import pseudo_yaw_rate, rate_filter_update, yaw_observer_update
from .paper_method import (CONTROL, KNOWN, P_BIAS_MOMENTUM, P_DT, P_FEEDFORWARD, P_FIELD_STRENGTH,
                           P_FILTER_BANDWIDTH, P_FILTER_GAIN0, P_FILTER_GAIN1, P_FILTER_GAIN2, P_I_COS_U,
                           P_I_H1, P_I_H2, P_I_H3, P_I_PITCH, P_I_ROLL, P_I_SIN_U, P_INERTIA_1, P_INERTIA_2,
                           P_INERTIA_3, P_K_D1, P_K_D2, P_K_D3, P_K_I2, P_K_I3, P_K_P1, P_K_P2, P_K_P3,
                           P_MAX_DIPOLE, P_MAX_WHEEL_MOMENTUM, P_MAX_WHEEL_TORQUE, P_OBSERVER_DAMPING,
                           P_OBSERVER_FREQUENCY, P_ORBIT_RATE, P_DERIVATIVE, P_REMOVAL,
                           P_REMOVAL_TIME_CONSTANT, P_SIN_INC, P_COS_INC, PARAMS_SIZE, PITCH,
                           PITCH_ACCELERATION, PITCH_INTEGRAL, PITCH_RATE, ROLL, ROLL_ACCELERATION,
                           ROLL_INTEGRAL, ROLL_RATE, STARTED, STATE_SIZE, YAW, YAW_RATE, YAW_RATE_MEASUREMENT, clip,
                           decoupling_torque, linear_coefficients_at, removal_dipole,
                           write_action)
from .paper import PaperBaseline

__all__ = ["ManeuverBaseline", "DECOUPLINGS", "MEASUREMENT_YAW", "MANEUVER_OBSERVATION_NAMES", "deviation_column",
           "deviation_yaw_coefficients",
           "one_way_decoupling", "maneuver_controller_step", "MANEUVER_STATE_SIZE", "MANEUVER_PARAMS_SIZE"]

#: The ``Maneuver-v0`` observation, in order (the controller reads it by name).
MANEUVER_OBSERVATION_NAMES = ObservationLayout(maneuver=True).names()

#: The yaw observer's gains are placed with ``max(K11, floor * b1)``, ``b1``
#: the Earth-pointing yaw stiffness at the measured momentum (see the kernel).
OBSERVER_STIFFNESS_FLOOR = 0.5

#: Where the tracking roll/pitch measurement takes its yaw deviation from.
MEASUREMENT_YAW = ("zero", "estimate")

#: Decoupling torques :class:`ManeuverBaseline` offers.
DECOUPLINGS = ("nonlinear", "linear")

# Controller state: the paper kernel's columns (baselines.paper_method; its
# fault columns from PREDICTED_MOMENTUM on are not used here) with the YAW
# columns holding the yaw-deviation observer, then the plan-dependent
# coefficients of the last step (diagnostics).
#: ``K11`` (yaw stiffness along the plan, N m/rad) and ``G21`` (N m s) of the last step.
YAW_STIFFNESS, ROLL_YAW_RATE_COEFFICIENT = STATE_SIZE, STATE_SIZE + 1
#: The desired frame's inertial rate at the last observation (3, rad/s,
#: desired axes) and its change the last command's feed-forward assumed
#: over the period (3, rad/s).
DESIRED_RATE, DESIRED_RATE_CHANGE = STATE_SIZE + 2, STATE_SIZE + 5
#: The rate-step impulse still to deliver (3, wheel momentum, N m s) and the
#: part of it the wheels delivered over the last period (3, wheel torque, N m).
PENDING_IMPULSE, DELIVERED_IMPULSE = STATE_SIZE + 8, STATE_SIZE + 11
MANEUVER_STATE_SIZE = STATE_SIZE + 14

# Parameters: the paper kernel's array, then the observation columns of the
# sensor's validity flag and of the nine desired-motion entries, and the
# decoupling switch (1 nonlinear, 0 linear).
P_I_VALID = PARAMS_SIZE
P_I_DESIRED = PARAMS_SIZE + 1
P_NONLINEAR = PARAMS_SIZE + 10
#: Floor of the yaw stiffness the observer's gains are placed with, as a
#: share of the Earth-pointing ``b1``.
P_STIFFNESS_FLOOR = PARAMS_SIZE + 11
#: 1.0: deliver the impulse of a rate step late (``rate_step_feedforward``).
P_IMPULSES = PARAMS_SIZE + 12
#: 1.0: the tracking roll/pitch are solved with the yaw-deviation estimate
#: (``measurement_yaw="estimate"``), 0.0: with zero yaw deviation.
P_MEASUREMENT_YAW = PARAMS_SIZE + 13
MANEUVER_PARAMS_SIZE = PARAMS_SIZE + 14


@njit(cache=True)
def _cross(a1, a2, a3, b1, b2, b3):
    return a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1


@njit(cache=True)
def deviation_column(j, w_d, w_d_dot, r_d, h, inertia, sat):
    """Column ``j`` (0 yaw, 1 roll, 2 pitch) of ``G`` and of ``K`` of the
    deviation dynamics along the plan (module docstring): ``(G1j, G2j, G3j,
    K1j, K2j, K3j)``, N m s and N m/rad.  Arguments as for
    :func:`deviation_yaw_coefficients`.  Compiled."""
    a, b, c = inertia
    w1, w2, w3 = w_d
    l1, l2, l3 = a * w1 + h[0], b * w2 + h[1], c * w3 + h[2]
    v1, v2, v3 = (1.0 if j == 0 else 0.0), (1.0 if j == 1 else 0.0), (1.0 if j == 2 else 0.0)
    x1, x2, x3 = _cross(w1, w2, w3, v1, v2, v3)
    # G v = I (w x v) + v x L + w x I v.
    p1, p2, p3 = _cross(v1, v2, v3, l1, l2, l3)
    q1, q2, q3 = _cross(w1, w2, w3, a * v1, b * v2, c * v3)
    # K v = I (w_dot x v) + (w x v) x L + w x I (w x v) - dT_G.
    e1, e2, e3 = _cross(w_d_dot[0], w_d_dot[1], w_d_dot[2], v1, v2, v3)
    y1, y2, y3 = _cross(x1, x2, x3, l1, l2, l3)
    z1, z2, z3 = _cross(w1, w2, w3, a * x1, b * x2, c * x3)
    # dT_G: the derivative of T_G = k_i r_j r_k (torques.gravity_gradient_torque)
    # along dr = r_d x v.
    r1, r2, r3 = r_d
    d1, d2, d3 = _cross(r1, r2, r3, v1, v2, v3)
    k = S_GRAVITY_GRADIENT
    t1 = sat[0, k] * (d2 * r3 + r2 * d3)
    t2 = sat[0, k + 1] * (d1 * r3 + r1 * d3)
    t3 = sat[0, k + 2] * (d1 * r2 + r1 * d2)
    return (a * x1 + p1 + q1, b * x2 + p2 + q2, c * x3 + p3 + q3,
            a * e1 + y1 + z1 - t1, b * e2 + y2 + z2 - t2, c * e3 + y3 + z3 - t3)


@njit(cache=True)
def deviation_yaw_coefficients(w_d, w_d_dot, r_d, h, inertia, sat):
    """The yaw-deviation column of the deviation dynamics along the plan
    (module docstring): ``(G21, G31, K11, K21, K31)``, the coefficients of
    ``psi1_dot`` (N m s) and ``psi1`` (N m/rad) in the roll and pitch
    equations and of ``psi1`` in the yaw equation (``G11`` is identically
    zero: no yaw-rate damping).

    ``w_d``, ``w_d_dot``: the desired frame's inertial rate in desired axes
    (rad/s) and its derivative (rad/s^2); ``r_d`` the nadir in desired axes;
    ``h`` the wheel momenta (N m s); ``inertia`` ``(A, B, C)`` kg m^2;
    ``sat`` a ``(1, N_SAT)`` satellite row (its gravity-gradient
    coefficients).  At nadir they are ``(a2, a3, b1, 0, b3)`` of
    docs/physics.md §4.  Compiled.
    """
    col = deviation_column(0, w_d, w_d_dot, r_d, h, inertia, sat)
    return col[1], col[2], col[3], col[4], col[5]


@njit(cache=True)
def one_way_decoupling(roll, pitch, roll_rate, pitch_rate, w_d, w_d_dot, r_d, h, inertia, sat):
    """``h_dot`` (N m, body axes) of the paper's nonlinear one-way decoupling
    (eqs. 17-18, docs/physics.md §5.1) in the desired frame::

        -h_dot = I w_dot_0m + w_m x (I w_m + h) - T_G(r_m)

    ``C_m = R2(psi2) R3(psi3)`` is the body relative to the desired frame
    with the unmeasured yaw deviation left out, ``w_bd,m = (-sin psi2
    psi3_dot, psi2_dot, cos psi2 psi3_dot)`` its rate (3-2-1 kinematics at
    ``psi1 = 0``), ``w_m = w_bd,m + C_m w_d`` the body rate,
    ``w_dot_0m = -w_bd,m x C_m w_d + C_m w_d_dot`` the derivative of its
    desired-frame part, and ``r_m = C_m r_d`` the nadir.  ``roll``, ``pitch``
    (rad) and their rates (rad/s) are the estimated deviations; ``w_d``,
    ``w_d_dot``, ``r_d``, ``h``, ``inertia``, ``sat`` as for
    :func:`deviation_yaw_coefficients`.  With zero deviations it is the
    feed-forward ``h_dot_ff`` of the desired motion.  Compiled.
    """
    a, b, c = inertia
    c2, s2 = math.cos(roll), math.sin(roll)
    c3, s3 = math.cos(pitch), math.sin(pitch)
    # Rows of C_m = R2(psi2) R3(psi3).
    m11, m12, m13 = c2 * c3, c2 * s3, -s2
    m21, m22 = -s3, c3
    m31, m32, m33 = s2 * c3, s2 * s3, c2
    w1, w2, w3 = w_d
    v1 = m11 * w1 + m12 * w2 + m13 * w3
    v2 = m21 * w1 + m22 * w2
    v3 = m31 * w1 + m32 * w2 + m33 * w3
    e1, e2, e3 = w_d_dot
    r1, r2, r3 = r_d
    q1, q2, q3 = -s2 * pitch_rate, roll_rate, c2 * pitch_rate
    o1, o2, o3 = q1 + v1, q2 + v2, q3 + v3
    j1, j2, j3 = _cross(q1, q2, q3, v1, v2, v3)
    d1 = -j1 + m11 * e1 + m12 * e2 + m13 * e3
    d2 = -j2 + m21 * e1 + m22 * e2
    d3 = -j3 + m31 * e1 + m32 * e2 + m33 * e3
    n1, n2, n3 = _cross(o1, o2, o3, a * o1 + h[0], b * o2 + h[1], c * o3 + h[2])
    g1, g2, g3 = gravity_gradient_torque(sat, 0, m11 * r1 + m12 * r2 + m13 * r3, m21 * r1 + m22 * r2,
                                         m31 * r1 + m32 * r2 + m33 * r3)
    return -(a * d1 + n1 - g1), -(b * d2 + n2 - g2), -(c * d3 + n3 - g3)


@njit(cache=True)
def _with_impulse(wanted, pending, h, nominal, span, tau_max, dt):
    """One wheel's command with a pending impulse (N m s of wheel momentum)
    added as ``pending / dt``, limited by the simulator's rule (torque
    rating, then momentum span about ``nominal``).  Returns ``(applied,
    shortfall, pending_left, delivered)``: the applied torque (N m), the
    shortfall of the rest of the command (N m: known torque the body felt),
    the impulse left for later (N m s) and the impulse torque delivered
    (N m); the shortfall is charged to the impulse first."""
    extra = pending / dt
    total = wanted + extra
    applied = limit_wheel_torque(clip(total / tau_max, -1.0, 1.0) * tau_max, h, nominal, span, dt)
    short = total - applied
    if short * extra > 0.0:
        undelivered = short if abs(short) < abs(extra) else extra
    else:
        undelivered = 0.0
    return applied, short - undelivered, dt * undelivered, extra - undelivered


@njit(cache=True)
def maneuver_controller_step(obs, state, p, sat, action):
    """One control period of :class:`ManeuverBaseline` for every satellite.

    ``obs`` ``(n, obs_dim)`` float64 (read by the columns in ``p``),
    ``state`` ``(n, MANEUVER_STATE_SIZE)`` updated in place, ``p`` the
    ``(MANEUVER_PARAMS_SIZE,)`` parameters, ``sat`` the nominal ``(1,
    N_SAT)`` satellite row, ``action`` ``(n, 6)`` float32 written with the
    normalised actions.  Compiled; plain Python under ``NUMBA_DISABLE_JIT=1``.
    """
    dt = p[P_DT]
    half = 0.5 * dt
    tau_max = p[P_MAX_WHEEL_TORQUE]
    ff = p[P_FEEDFORWARD]
    nonlinear = p[P_NONLINEAR] != 0.0
    impulses = p[P_IMPULSES] != 0.0
    yaw_in_measurement = p[P_MEASUREMENT_YAW] != 0.0
    derivative = p[P_DERIVATIVE] != 0.0
    removal = p[P_REMOVAL] != 0.0
    omega = p[P_ORBIT_RATE]
    inertia = (p[P_INERTIA_1], p[P_INERTIA_2], p[P_INERTIA_3])
    i_roll, i_pitch, i_valid = int(p[P_I_ROLL]), int(p[P_I_PITCH]), int(p[P_I_VALID])
    i_h1, i_h2, i_h3 = int(p[P_I_H1]), int(p[P_I_H2]), int(p[P_I_H3])
    i_cos_u, i_sin_u = int(p[P_I_COS_U]), int(p[P_I_SIN_U])
    i_d = np.empty(9, dtype=np.int64)
    for k in range(9):
        i_d[k] = int(p[P_I_DESIRED + k])
    gain0, gain1, gain2 = p[P_FILTER_GAIN0], p[P_FILTER_GAIN1], p[P_FILTER_GAIN2]
    bandwidth = p[P_FILTER_BANDWIDTH]
    for i in range(obs.shape[0]):
        s = state[i]
        h1, h2, h3 = obs[i, i_h1], obs[i, i_h2], obs[i, i_h3]
        h = (h1, h2, h3)
        b1, b2, b3 = obs[i, i_d[0]], obs[i, i_d[1]], obs[i, i_d[2]]
        r1, r2, r3 = obs[i, i_d[3]], obs[i, i_d[4]], obs[i, i_d[5]]
        a1, a2, a3 = obs[i, i_d[6]], obs[i, i_d[7]], obs[i, i_d[8]]
        # The desired motion at the middle of the coming period (the command
        # is held over it).
        bm = (b1 + half * (r1 + 0.5 * half * a1), b2 + half * (r2 + 0.5 * half * a2),
              b3 + half * (r3 + 0.5 * half * a3))
        w_d, w_d_dot = desired_rate(bm, (r1 + half * a1, r2 + half * a2, r3 + half * a3), (a1, a2, a3), omega)
        # The change of the desired rate over the last period that its
        # feed-forward did not supply (a rate step of a constant-rate ramp,
        # whose acceleration, an impulse, is reported as 0): the body rate is
        # continuous, so the deviation rate jumps by minus that change (body
        # axes = desired axes to first order).  It enters the rate filters
        # and the observer as a known acceleration, and the wheels deliver
        # the missed impulse late, as fast as their rating allows.
        w_now, _ = desired_rate((b1, b2, b3), (r1, r2, r3), (a1, a2, a3), omega)
        if impulses and s[STARTED] != 0.0:
            j1 = (w_now[0] - s[DESIRED_RATE] - s[DESIRED_RATE_CHANGE]) / dt
            j2 = (w_now[1] - s[DESIRED_RATE + 1] - s[DESIRED_RATE_CHANGE + 1]) / dt
            j3 = (w_now[2] - s[DESIRED_RATE + 2] - s[DESIRED_RATE_CHANGE + 2]) / dt
        else:
            j1 = j2 = j3 = 0.0
        cm = desired_dcm_components(bm[0], bm[1], bm[2])
        r_d = (cm[0], cm[3], cm[6])
        g21, g31, k11, k21, k31 = deviation_yaw_coefficients(w_d, w_d_dot, r_d, h, inertia, sat)
        # Earth-pointing design stiffness at the measured pitch-wheel momentum.
        _, _, c2, _, c3 = linear_coefficients_at(p, h2, h3)
        hc1p, hc2p, hc3p = s[CONTROL], s[CONTROL + 1], s[CONTROL + 2]
        k1p, k2p, k3p = s[KNOWN], s[KNOWN + 1], s[KNOWN + 2]
        started = s[STARTED] != 0.0
        valid = obs[i, i_valid] != 0.0
        yaw_prev = s[YAW]

        # Tracking roll and pitch from the nadir, with the yaw-deviation
        # estimate where it enters; rate filters driven by the known torques
        # of the last period (decoupled eq. 20), predicting only while the
        # sensor has no reading.
        if valid:
            roll_m, pitch_m = tracking_from_nadir(obs[i, i_roll], obs[i, i_pitch], b1, b2, b3,
                                                  yaw_prev if yaw_in_measurement else 0.0)
        else:
            roll_m = pitch_m = 0.0
        g0, g1, g2 = (gain0, gain1, gain2) if valid else (0.0, 0.0, 0.0)
        if started:
            roll, roll_rate, roll_acc = rate_filter_update(
                s[ROLL], s[ROLL_RATE], s[ROLL_ACCELERATION], roll_m,
                (k2p - hc2p - c2 * s[ROLL] - s[DELIVERED_IMPULSE + 1]) / inertia[1] - j2, derivative and valid, g0, g1, g2, bandwidth, dt)
            pitch, pitch_rate, pitch_acc = rate_filter_update(
                s[PITCH], s[PITCH_RATE], s[PITCH_ACCELERATION], pitch_m,
                (k3p - hc3p - c3 * s[PITCH] - s[DELIVERED_IMPULSE + 2]) / inertia[2] - j3, derivative and valid, g0, g1, g2, bandwidth, dt)
        elif valid:
            roll, roll_rate, roll_acc = roll_m, 0.0, 0.0
            pitch, pitch_rate, pitch_acc = pitch_m, 0.0, 0.0
        else:
            roll = roll_rate = roll_acc = pitch = pitch_rate = pitch_acc = 0.0

        # Yaw-rate pseudo-measurement from the decoupled roll equation along
        # the plan (eqs. 27-28 with G21 for a2 and the K21 psi1 term known
        # from the estimate), and the observer of eqs. 29-30 with b1 = K11.
        if valid and started:
            yaw_rate_m = pseudo_yaw_rate(roll, hc2p, k2p - k21 * yaw_prev, c2, g21)
        else:
            yaw_rate_m = s[YAW_RATE]
        # The observer's gains are placed with the stiffness floored at a
        # share of the Earth-pointing b1: a fast pitch slew against the orbit
        # rate takes K11 through zero (the desired frame is then inertially
        # still about the orbit normal, and yaw has no gyroscopic stiffness),
        # where placing the poles would need an unbounded gain on the noisy
        # pseudo-measurement.  Below the floor the error poles slow down
        # (or, for K11 < 0, one grows) for as long as the slew lasts.
        b1_design = linear_coefficients_at(p, h2, h3)[0]
        k11_gain = max(k11, p[P_STIFFNESS_FLOOR] * b1_design)
        # The observer kernel places its gains with the b1 it is given and
        # models -b1 x1; the known-torque argument carries the difference so
        # that the model term stays -K11 x1.
        yaw, yaw_rate = yaw_observer_update(
            yaw_prev, s[YAW_RATE], yaw_rate_m, k11_gain, hc1p,
            k1p + (k11_gain - k11) * yaw_prev - s[DELIVERED_IMPULSE] - inertia[0] * j1,
            inertia[0], p[P_OBSERVER_FREQUENCY], p[P_OBSERVER_DAMPING], dt)

        # Control torques: yaw PD on the estimate (eq. 31), roll/pitch PID (eq. 21).
        roll_int = s[ROLL_INTEGRAL] + dt * roll
        pitch_int = s[PITCH_INTEGRAL] + dt * pitch
        hc1 = p[P_K_P1] * yaw + p[P_K_D1] * yaw_rate
        hc2 = p[P_K_P2] * roll + p[P_K_D2] * roll_rate + p[P_K_I2] * roll_int
        hc3 = p[P_K_P3] * pitch + p[P_K_D3] * pitch_rate + p[P_K_I3] * pitch_int

        if nonlinear:
            hd1, hd2, hd3 = one_way_decoupling(roll, pitch, roll_rate, pitch_rate, w_d, w_d_dot, r_d,
                                               h, inertia, sat)
            hd2 += c2 * roll
            hd3 += c3 * pitch
        else:
            f1, f2, f3 = one_way_decoupling(0.0, 0.0, 0.0, 0.0, w_d, w_d_dot, r_d, h, inertia, sat)
            l1, l2, l3 = decoupling_torque(roll, roll_rate, pitch_rate, h, inertia, omega)
            z1, z2, z3 = decoupling_torque(0.0, 0.0, 0.0, h, inertia, omega)
            hd1, hd2, hd3 = f1 + (l1 - z1), f2 + (l2 - z2), f3 + (l3 - z3)

        # Magnetic removal towards the momentum the desired attitude needs:
        # h_t = (H + C Omega) n - I w_d, n = C_do o3 the orbit normal.
        m1 = m2 = m3 = 0.0
        tc1 = tc2 = tc3 = 0.0
        if removal:
            bo1, bo2, bo3 = dipole_field(p[P_FIELD_STRENGTH], p[P_SIN_INC], p[P_COS_INC],
                                         obs[i, i_cos_u], obs[i, i_sin_u])
            bd1 = cm[0] * bo1 + cm[1] * bo2 + cm[2] * bo3
            bd2 = cm[3] * bo1 + cm[4] * bo2 + cm[5] * bo3
            bd3 = cm[6] * bo1 + cm[7] * bo2 + cm[8] * bo3
            # The target is what the desired attitude needs, in desired axes:
            # a deviation is the attitude loops' to remove (rotating the target
            # with it would make the coils chase the loops' errors).
            big_l = p[P_BIAS_MOMENTUM] + inertia[2] * omega
            t1 = big_l * cm[2] - inertia[0] * w_d[0]
            t2 = big_l * cm[5] - inertia[1] * w_d[1]
            t3 = big_l * cm[8] - inertia[2] * w_d[2]
            m1, m2, m3, tc1, tc2, tc3 = removal_dipole(h1 - t1, h2 - t2, h3 - t3, 0.0, yaw, roll, pitch,
                                                       bd1, bd2, bd3, p[P_REMOVAL_TIME_CONSTANT],
                                                       p[P_MAX_DIPOLE])

        wanted1 = hd1 + hc1 + ff * tc1
        wanted2 = hd2 + hc2 + ff * tc2
        wanted3 = hd3 + hc3 + ff * tc3
        span = p[P_MAX_WHEEL_MOMENTUM]
        applied1, short1, pend1, dlv1 = _with_impulse(wanted1, s[PENDING_IMPULSE] - dt * inertia[0] * j1,
                                                      h1, 0.0, span, tau_max, dt)
        applied2, short2, pend2, dlv2 = _with_impulse(wanted2, s[PENDING_IMPULSE + 1] - dt * inertia[1] * j2,
                                                      h2, 0.0, span, tau_max, dt)
        applied3, short3, pend3, dlv3 = _with_impulse(wanted3, s[PENDING_IMPULSE + 2] - dt * inertia[2] * j3,
                                                      h3, p[P_BIAS_MOMENTUM], span, tau_max, dt)

        s[ROLL], s[ROLL_RATE], s[ROLL_ACCELERATION] = roll, roll_rate, roll_acc
        s[PITCH], s[PITCH_RATE], s[PITCH_ACCELERATION] = pitch, pitch_rate, pitch_acc
        s[YAW], s[YAW_RATE] = yaw, yaw_rate
        s[ROLL_INTEGRAL], s[PITCH_INTEGRAL] = roll_int, pitch_int
        s[CONTROL], s[CONTROL + 1], s[CONTROL + 2] = hc1, hc2, hc3
        s[KNOWN] = tc1 - ff * tc1 + short1
        s[KNOWN + 1] = tc2 - ff * tc2 + short2
        s[KNOWN + 2] = tc3 - ff * tc3 + short3
        s[PENDING_IMPULSE], s[PENDING_IMPULSE + 1], s[PENDING_IMPULSE + 2] = pend1, pend2, pend3
        s[DELIVERED_IMPULSE], s[DELIVERED_IMPULSE + 1], s[DELIVERED_IMPULSE + 2] = dlv1, dlv2, dlv3
        s[YAW_RATE_MEASUREMENT] = yaw_rate_m
        s[STARTED] = 1.0 if (started or valid) else 0.0
        s[YAW_STIFFNESS], s[ROLL_YAW_RATE_COEFFICIENT] = k11, g21
        s[DESIRED_RATE], s[DESIRED_RATE + 1], s[DESIRED_RATE + 2] = w_now
        s[DESIRED_RATE_CHANGE] = dt * w_d_dot[0]
        s[DESIRED_RATE_CHANGE + 1] = dt * w_d_dot[1]
        s[DESIRED_RATE_CHANGE + 2] = dt * w_d_dot[2]

        write_action(action, i, applied1, applied2, applied3, m1, m2, m3, tau_max, p[P_MAX_DIPOLE])


class ManeuverBaseline(PaperBaseline):
    """The paper's method tracking the desired frame of ``Maneuver-v0``
    (module docstring), for ``n`` satellites without a yaw sensor.

    Args:
        config, gains: as for :class:`~baselines.paper.PaperBaseline` (the
            Earth-pointing gains: the decoupling keeps the roll and pitch
            loops as designed at every desired attitude).
        observation_names: the environment's ``observation_names`` (default:
            :data:`MANEUVER_OBSERVATION_NAMES`); read by name.
        decoupling: ``"nonlinear"`` (paper eqs. 17-18, for any plan) or
            ``"linear"`` (the Earth-pointing linear decoupling in the
            deviation coordinates plus the desired motion's feed-forward,
            for smooth plans).
        rate_step_feedforward: where the desired rate changes by more than
            its reported acceleration supplies (the rate steps of a
            constant-rate plan), tell the rate filters and the observer
            that the deviation rate jumped, and deliver the missed impulse
            ``-I dw_d`` with the wheels over the next periods (at their
            rating).  On smooth plans the same bookkeeping supplies, one
            period late, the change of the desired acceleration over a
            period that the feed-forward's extrapolation (which holds the
            observed acceleration) misses.
        measurement_yaw: the yaw deviation the tracking roll and pitch are
            solved with from the nadir: ``"zero"`` (default) or
            ``"estimate"`` (the observer's).  With the estimate, its error
            becomes a rotation of the whole estimated deviation about the
            nadir, which the roll/pitch loops then fly, and the roll error
            feeds the yaw observer back through the pseudo-measurement;
            measured on drawn plans this loop raised the dwell errors to
            ~3e-2 rad where ``"zero"`` keeps them under ~2e-3
            (docs/baselines.md, "Maneuvers").
        coil_feedforward, momentum_removal, rate_filter, name: as for
            :class:`~baselines.paper.PaperBaseline`; the removal drives the
            wheels towards the momentum the desired attitude needs.

    ``yaw_estimate()`` and ``diagnostics()`` report the *deviation* from the
    desired frame (yaw, roll, pitch about the body axes), plus
    ``yaw_stiffness`` (``K11``, N m/rad) and ``roll_yaw_rate_coefficient``
    (``G21``, N m s) of the last step.
    """

    name = "ManeuverBaseline"
    env_id = MANEUVER_ENV_ID

    def __init__(self, config=None, gains: Optional[Gains] = None, *,
                 observation_names: Optional[Sequence[str]] = None, decoupling: str = "nonlinear",
                 rate_step_feedforward: bool = True, measurement_yaw: str = "zero", coil_feedforward: bool = True, momentum_removal: bool = True,
                 rate_filter: str = "kalman_disturbance", name: Optional[str] = None):
        if decoupling not in DECOUPLINGS:
            raise ValueError(f"decoupling={decoupling!r}: must be one of {DECOUPLINGS}")
        self.decoupling = decoupling
        if not isinstance(rate_step_feedforward, bool):
            raise ValueError(f"rate_step_feedforward={rate_step_feedforward!r}: must be True or False")
        self.rate_step_feedforward = rate_step_feedforward
        if measurement_yaw not in MEASUREMENT_YAW:
            raise ValueError(f"measurement_yaw={measurement_yaw!r}: must be one of {MEASUREMENT_YAW}")
        self.measurement_yaw = measurement_yaw
        names = MANEUVER_OBSERVATION_NAMES if observation_names is None else tuple(observation_names)
        missing = [k for k in (VALID_NAME,) + DESIRED_NAMES if k not in names]
        if missing:
            raise ValueError(f"observation_names lack {missing} (got {names})")
        super().__init__(config, gains, observation_names=names, coil_feedforward=coil_feedforward,
                         momentum_removal=momentum_removal, rate_filter=rate_filter, name=name)
        row = satellite_row(self.config)
        if not self.config.gravity_gradient:
            row[S_GRAVITY_GRADIENT:S_GRAVITY_GRADIENT + 3] = 0.0
        self._sat = row[None, :]

    def _make_kernel_params(self) -> np.ndarray:
        p = np.empty(MANEUVER_PARAMS_SIZE)
        p[:PARAMS_SIZE] = super()._make_kernel_params()
        names = self.observation_names
        p[P_I_VALID] = names.index(VALID_NAME)
        for k, key in enumerate(DESIRED_NAMES):
            p[P_I_DESIRED + k] = names.index(key)
        p[P_NONLINEAR] = 1.0 if self.decoupling == "nonlinear" else 0.0
        p[P_STIFFNESS_FLOOR] = OBSERVER_STIFFNESS_FLOOR
        p[P_IMPULSES] = 1.0 if self.rate_step_feedforward else 0.0
        p[P_MEASUREMENT_YAW] = 1.0 if self.measurement_yaw == "estimate" else 0.0
        return p

    def _reset(self, n: int) -> None:
        self._state = np.zeros((n, MANEUVER_STATE_SIZE))

    def diagnostics(self) -> dict:
        out = super().diagnostics()
        out["yaw_stiffness"] = self._state[:, YAW_STIFFNESS].copy()
        out["roll_yaw_rate_coefficient"] = self._state[:, ROLL_YAW_RATE_COEFFICIENT].copy()
        return out

    def _act(self, obs: np.ndarray) -> np.ndarray:
        action = np.empty((obs.shape[0], 6), dtype=np.float32)
        maneuver_controller_step(obs, self._state, self._kernel_params, self._sat, action)
        return action
