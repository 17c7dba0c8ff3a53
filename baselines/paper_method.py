"""The paper's method as compiled pieces, shared by its Earth-pointing
controllers (:mod:`baselines.paper`) and its maneuver controller
(:mod:`baselines.maneuver`): the controller state and parameter layouts,
the one-way decoupling, the momentum-free linear coefficients, the
magnetic momentum removal (docs/physics.md §5) and the coils' takeover of a
failed wheel's axis (:func:`takeover_dipole`, which
:class:`~baselines.lqg.LQGBaseline` shares).
"""

from __future__ import annotations

from numba import njit

__all__ = ["decoupling_torque", "linear_coefficients_at", "clip", "write_action", "removal_dipole",
           "roll_rate_yaw_torque", "body_field", "saturate_dipole", "takeover_dipole", "STATE_SIZE", "PARAMS_SIZE",
           "YAW_SOURCES"]


@njit(cache=True)
def roll_rate_yaw_torque(roll_rate, pitch_momentum, inertia, orbit_rate):
    """The roll-rate gyroscopic term of the linearised yaw equation that the
    decoupling cancels, ``-[(C - A - B) Omega + H] psi2_dot`` (N m):
    ``roll_rate`` rad/s, ``pitch_momentum`` ``H`` N m s, ``inertia``
    ``(A, B, C)`` kg m^2, ``orbit_rate`` rad/s.  Scalars; compiled."""
    a, b, c = inertia
    return -((c - a - b) * orbit_rate + pitch_momentum) * roll_rate


@njit(cache=True)
def decoupling_torque(roll, roll_rate, pitch_rate, wheel_momentum, inertia, orbit_rate):
    """One-way decoupling wheel torque ``h_dot_d`` (N m, body axes), the
    linear form of docs/physics.md §5.1 (paper eqs. 17-20)::

        h_dot_d1 = -[(C - A - B) Omega + H] psi2_dot + h2 (Omega + psi3_dot)
        h_dot_d2 = -h1 (Omega + psi3_dot)
        h_dot_d3 = Omega h2 psi2 + h1 psi2_dot

    It cancels every term of the linearised equations built from measured
    quantities only, except each axis's own stiffness: yaw no longer sees
    roll and pitch, while roll and pitch still see yaw.  Angles in rad,
    rates in rad/s, ``wheel_momentum = (h1, h2, H)`` in N m s, ``inertia``
    ``(A, B, C)`` kg m^2 (nominal), ``orbit_rate`` rad/s.  Scalars (the
    momenta and inertia as triples); compiled.
    """
    h1, h2, h3 = wheel_momentum
    w = orbit_rate
    return (roll_rate_yaw_torque(roll_rate, h3, inertia, w) + h2 * (w + pitch_rate),
            -h1 * (w + pitch_rate),
            w * h2 * roll + h1 * roll_rate)


# Columns of the controller state, one row per satellite.  Stage 1 runs the
# yaw rate filter on the YAW columns; stages 2-4 run the yaw observer there.
ROLL, ROLL_RATE, ROLL_ACCELERATION = 0, 1, 2
PITCH, PITCH_RATE, PITCH_ACCELERATION = 3, 4, 5
YAW, YAW_RATE, YAW_ACCELERATION = 6, 7, 8
ROLL_INTEGRAL, PITCH_INTEGRAL = 9, 10
#: h_dot_c (yaw, roll, pitch) of the last period, N m.
CONTROL = 11
#: Known external torque the wheels did not absorb over the last period, N m.
KNOWN = 14
#: The yaw-rate (pseudo-)measurement of the last step, rad/s.
YAW_RATE_MEASUREMENT = 17
#: 1.0 once the rate filters have started from a measurement.
STARTED = 18
#: Each wheel's momentum (N m s, as the tachometer reads it) at the next
#: observation if the wheel executes the torque applied in the last action;
#: written only when the observation has wheel-validity flags.  For a failed
#: wheel the reading's departure from it is the torque the wheel did exert.
PREDICTED_MOMENTUM = 19
STATE_SIZE = 22

#: Where the yaw estimate comes from.
YAW_MEASURED, YAW_PSEUDO, YAW_STEADY_STATE = 0, 1, 2
YAW_SOURCES = {"measured": YAW_MEASURED, "pseudo": YAW_PSEUDO, "steady_state": YAW_STEADY_STATE}

#: Everything :func:`~baselines.paper.controller_step` needs besides the observation and the
#: state, as one float64 array indexed by the ``P_*`` constants (a flat array
#: is the cheapest argument to pass to a compiled function): observation
#: columns, the yaw source and filter/removal switches (as floats), nominal
#: model, gains, limits (SI units).
(P_I_ROLL, P_I_PITCH, P_I_H1, P_I_H2, P_I_H3, P_I_COS_U, P_I_SIN_U, P_I_YAW, P_YAW_SOURCE,
 P_DERIVATIVE, P_REMOVAL, P_INERTIA_1, P_INERTIA_2, P_INERTIA_3, P_ORBIT_RATE, P_B1_0, P_A2_0,
 P_C2_0, P_C3, P_K_P1, P_K_D1, P_K_P2, P_K_D2, P_K_I2, P_K_P3, P_K_D3, P_K_I3,
 P_OBSERVER_FREQUENCY, P_OBSERVER_DAMPING, P_FILTER_BANDWIDTH, P_FILTER_GAIN0, P_FILTER_GAIN1,
 P_FILTER_GAIN2, P_REMOVAL_TIME_CONSTANT, P_FIELD_STRENGTH, P_SIN_INC, P_COS_INC,
 P_BIAS_MOMENTUM, P_MAX_WHEEL_TORQUE, P_MAX_WHEEL_MOMENTUM, P_MAX_DIPOLE, P_DT,
 P_FEEDFORWARD, P_I_EARTH_VALID, P_I_WHEEL_VALID) = range(45)
#: ``P_I_EARTH_VALID`` and ``P_I_WHEEL_VALID`` (the first of three) hold the
#: columns of the optional validity flags, -1 when the observation has none.
PARAMS_SIZE = 47


@njit(cache=True)
def linear_coefficients_at(p, h2, h3):
    """``(b1, a2, c2, a3, c3)`` of docs/physics.md §4 at the measured wheel
    momenta.  The coefficients are affine in the momenta: ``p`` carries
    their momentum-free parts from
    :func:`~sat_attitude_env.linear.linear_coefficients` at zero momentum,
    and the momentum terms are ``Omega H`` (``b1``, ``c2``), ``-H``
    (``a2``) and ``h2`` (``a3``); ``tests`` check the sum against
    ``linear_coefficients`` bit for bit."""
    w = p[P_ORBIT_RATE]
    return p[P_B1_0] + w * h3, p[P_A2_0] - h3, p[P_C2_0] + w * h3, h2, p[P_C3]


@njit(cache=True)
def clip(x, lo, hi):
    """``x`` within ``[lo, hi]``; compiled."""
    return min(max(x, lo), hi)


@njit(cache=True)
def write_action(action, i, wheel_torque1, wheel_torque2, wheel_torque3, m1, m2, m3, max_wheel_torque, max_dipole):
    """Row ``i`` of ``action``: the wheel torques (N m) and dipoles (A m^2)
    over their nominal limits, clipped to ``[-1, 1]``; compiled."""
    action[i, 0] = clip(wheel_torque1 / max_wheel_torque, -1.0, 1.0)
    action[i, 1] = clip(wheel_torque2 / max_wheel_torque, -1.0, 1.0)
    action[i, 2] = clip(wheel_torque3 / max_wheel_torque, -1.0, 1.0)
    action[i, 3] = clip(m1 / max_dipole, -1.0, 1.0)
    action[i, 4] = clip(m2 / max_dipole, -1.0, 1.0)
    action[i, 5] = clip(m3 / max_dipole, -1.0, 1.0)


@njit(cache=True)
def body_field(bo1, bo2, bo3, yaw, roll, pitch):
    """The orbit-frame field ``B_o`` (T) in body axes to first order in the
    attitude (rad): ``B_b = B_o - psi x B_o``.  Scalars; compiled."""
    return (bo1 - (roll * bo3 - pitch * bo2), bo2 - (pitch * bo1 - yaw * bo3),
            bo3 - (yaw * bo2 - roll * bo1))


@njit(cache=True)
def saturate_dipole(m1, m2, m3, max_dipole):
    """``m`` (A m^2) scaled down so that no coil exceeds ``max_dipole``,
    keeping its direction.  Scalars; compiled."""
    peak = max(max(abs(m1), abs(m2)), abs(m3))
    scale = min(1.0, max_dipole / max(peak, 1e-300))
    return m1 * scale, m2 * scale, m3 * scale


@njit(cache=True)
def removal_dipole(h1, h2, h3, bias, yaw, roll, pitch, bo1, bo2, bo3, time_constant, max_dipole):
    """Magnetic momentum removal (docs/physics.md §5, item 6), the law of
    the paper method (:class:`~baselines.paper.PaperBaseline`;
    :class:`~baselines.lqg.LQGBaseline` uses it too): dipole
    ``m = k (dh x B_b) / |B_b|^2`` (A m^2), ``dh = h - (0, 0, bias)`` (N m s),
    ``k = 1 / time_constant`` (1/s), saturated at ``max_dipole`` per coil
    keeping its direction; ``B_b`` is the orbit-frame field ``B_o`` (T) in
    body axes at the estimated attitude (rad, :func:`body_field`).  Returns
    ``(m1, m2, m3, T_C1, T_C2, T_C3)``, ``T_C = m x B_b`` (N m).  Scalars;
    compiled."""
    fb1, fb2, fb3 = body_field(bo1, bo2, bo3, yaw, roll, pitch)
    dh1, dh2, dh3 = h1, h2, h3 - bias
    k = 1.0 / (time_constant * (fb1 * fb1 + fb2 * fb2 + fb3 * fb3))
    m1, m2, m3 = k * (dh2 * fb3 - dh3 * fb2), k * (dh3 * fb1 - dh1 * fb3), k * (dh1 * fb2 - dh2 * fb1)
    m1, m2, m3 = saturate_dipole(m1, m2, m3, max_dipole)
    return m1, m2, m3, m2 * fb3 - m3 * fb2, m3 * fb1 - m1 * fb3, m1 * fb2 - m2 * fb1


@njit(cache=True)
def takeover_dipole(wanted1, wanted2, wanted3, failed1, failed2, failed3, m1, m2, m3, fb1, fb2, fb3,
                    max_dipole):
    """The coils taking the axes of failed wheels, for both classical
    controllers (:class:`~baselines.paper.PaperBaseline`,
    :class:`~baselines.lqg.LQGBaseline`).

    ``wanted`` is the wheel torque (N m, body axes) the controller's law
    wants; ``failed`` flags the wheels that cannot give it; ``m`` the dipole
    (A m^2) already commanded (momentum removal, 0 without) and ``B_b`` the
    onboard field model in body axes at the estimated attitude (T,
    :func:`body_field`).  The failed axes' part ``d = sum_k wanted_k e_k``
    is added as ``(d x B_b) / |B_b|^2``, whose torque ``-d + B_b (B_b . d) /
    |B_b|^2`` is what the wheel torque ``d`` would exert on the body less
    its part along ``B_b``, which no coil can give; the sum is saturated at
    ``max_dipole`` keeping its direction (the same form as
    :func:`removal_dipole`, whose ``k dh`` is a wheel torque too).  Returns
    ``(m1, m2, m3, T_C1, T_C2, T_C3)`` with ``T_C = m x B_b`` (N m): its
    components on the healthy axes are the caller's to feed forward to those
    wheels.  Scalars; compiled.
    """
    d1 = wanted1 if failed1 else 0.0
    d2 = wanted2 if failed2 else 0.0
    d3 = wanted3 if failed3 else 0.0
    k = 1.0 / (fb1 * fb1 + fb2 * fb2 + fb3 * fb3)
    m1, m2, m3 = saturate_dipole(m1 + k * (d2 * fb3 - d3 * fb2), m2 + k * (d3 * fb1 - d1 * fb3),
                                 m3 + k * (d1 * fb2 - d2 * fb1), max_dipole)
    return m1, m2, m3, m2 * fb3 - m3 * fb2, m3 * fb1 - m1 * fb3, m1 * fb2 - m2 * fb1
