"""The paper's controllers as :class:`~sat_attitude_env.policy.Policy` objects.

* :class:`PaperBaseline` (stage 2): one-way decoupling, roll/pitch PID,
  yaw-rate pseudo-measurement from the roll equation, time-varying yaw
  observer, yaw PD on the estimate, magnetic momentum removal
  (docs/physics.md §5).
* :class:`FullStateBaseline` (stage 1): the same controller fed the measured
  yaw (``EarthPointingFullState-v0``).
* :class:`SteadyStateYawBaseline` (stages 3 and 4): the comparison method's
  steady-state yaw-rate estimate (docs/physics.md §6) in place of the
  pseudo-measurement; stage 4 uses :func:`~baselines.gains.raised_gains`.

Each controller sees only the observation and its own nominal
:class:`~sat_attitude_env.config.SatelliteConfig`.  The per-step work is one
compiled kernel (:func:`controller_step`, Numba) that loops over the ``n``
satellites, so one code path serves ``n = 1`` and a batch; the controller's
memory is one ``(n, STATE_SIZE)`` float64 array on the instance and the
gains are designed in Python at construction.  The commanded wheel torque
is ``h_dot = h_dot_d + h_dot_c + T_C_hat``: the decoupling torque
(:func:`decoupling_torque`), the control torques, and the onboard estimate
of the coil torque, so the wheels absorb the removal torque as it is applied
and the attitude loops never see it (docs/physics.md §5).  What the wheels
cannot absorb (saturation), and the whole coil torque when ``coil_feedforward`` is
off, is the "known torque" that enters the roll/pitch rate filters, the
pseudo-measurement and the observer.

Faults (docs/faults.md): the controller reads the observation's optional
validity flags by name (absent: always valid, and the actions are those of
the fault-free code bit for bit).  During an earth-sensor outage
(``earth_sensor_valid`` 0) the rate filters and the yaw observer predict
with the known torques and take no measurement, and the laws act on the
predicted estimates.  After a wheel failure (``wheel_valid_k`` 0) the
failed wheel gets no command, the coils take what the law wanted of it
(:func:`~baselines.paper_method.takeover_dipole`), the healthy wheels
absorb the coil torque, and the torque the failed wheel did exert is read
off its tachometer into the known torque.  With a roll or yaw wheel failed
the decoupling no longer cancels the roll-rate gyroscopic term of the yaw
equation, ``-[(C - A - B) Omega + H] psi2_dot``: it acts, as known torque.
The controller learns of a fault only from the flags: detecting one is a
separate problem.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
from numba import njit

from sat_attitude_env import ENV_ID, FULL_STATE_ENV_ID
from sat_attitude_env.dynamics import limit_wheel_torque
from sat_attitude_env.field import dipole_field
from sat_attitude_env.linear import linear_coefficients
from sat_attitude_env.observation import PHASE_NAMES, SENSOR_NAMES, WHEEL_NAMES

from .controller import (Controller, fault_columns, observation_batch, observation_columns,
                         validate_observation, validate_wheel_action)
from .gains import Gains, check_config, paper_gains, raised_gains
from .paper_method import (decoupling_torque, ROLL, ROLL_RATE, ROLL_ACCELERATION, PITCH, PITCH_RATE,
                           PITCH_ACCELERATION, YAW, YAW_RATE, YAW_ACCELERATION, ROLL_INTEGRAL,
                           PITCH_INTEGRAL, CONTROL, KNOWN, YAW_RATE_MEASUREMENT, STARTED, STATE_SIZE,
                           YAW_MEASURED, YAW_PSEUDO, YAW_SOURCES, P_I_ROLL, P_I_PITCH, P_I_H1, P_I_H2,
                           P_I_H3, P_I_COS_U, P_I_SIN_U, P_I_YAW, P_YAW_SOURCE, P_DERIVATIVE, P_REMOVAL,
                           P_INERTIA_1, P_INERTIA_2, P_INERTIA_3, P_ORBIT_RATE, P_B1_0, P_A2_0, P_C2_0, P_C3,
                           P_K_P1, P_K_D1, P_K_P2, P_K_D2, P_K_I2, P_K_P3, P_K_D3, P_K_I3,
                           P_OBSERVER_FREQUENCY, P_OBSERVER_DAMPING, P_FILTER_BANDWIDTH, P_FILTER_GAIN0,
                           P_FILTER_GAIN1, P_FILTER_GAIN2, P_REMOVAL_TIME_CONSTANT, P_FIELD_STRENGTH,
                           P_SIN_INC, P_COS_INC, P_BIAS_MOMENTUM, P_MAX_WHEEL_TORQUE, P_MAX_WHEEL_MOMENTUM,
                           P_MAX_DIPOLE, P_DT, P_FEEDFORWARD, P_I_EARTH_VALID, P_I_WHEEL_VALID, PARAMS_SIZE,
                           PREDICTED_MOMENTUM, body_field, linear_coefficients_at, clip, removal_dipole,
                           roll_rate_yaw_torque, takeover_dipole, write_action)
from .observers import (RATE_FILTERS, RateFilter, pseudo_yaw_rate, rate_filter_update,
                        steady_state_yaw_rate, yaw_observer_update)

__all__ = ["PaperBaseline", "FullStateBaseline", "SteadyStateYawBaseline", "decoupling_torque",
           "observation_batch", "observation_columns", "validate_observation", "validate_wheel_action",
           "controller_step", "removal_dipole", "PARAMS_SIZE", "STATE_SIZE"]

_NEEDED = SENSOR_NAMES + WHEEL_NAMES + PHASE_NAMES


@njit(cache=True)
def controller_step(obs, state, p, action):
    """One control period of the paper's controller for every satellite.

    ``obs`` ``(n, obs_dim)`` float64 observations (read by the columns in
    ``p``), ``state`` ``(n, STATE_SIZE)`` float64 updated in place,
    ``p`` the ``(PARAMS_SIZE,)`` parameter array, ``action`` ``(n, 6)``
    float32 written with the normalised actions (wheel torques over
    ``max_wheel_torque``, dipoles over ``max_dipole``).  Where ``p`` has
    the columns of the validity flags: an earth-sensor outage turns the
    filters' and observer's updates into pure predictions, a failed wheel
    gets no command and its axis goes to the coils (:class:`PaperBaseline`).
    Compiled; plain Python under ``NUMBA_DISABLE_JIT=1``.
    """
    dt = p[P_DT]
    tau_max = p[P_MAX_WHEEL_TORQUE]
    ff = p[P_FEEDFORWARD]
    yaw_source = p[P_YAW_SOURCE]
    derivative = p[P_DERIVATIVE] != 0.0
    removal = p[P_REMOVAL] != 0.0
    i_roll, i_pitch, i_yaw = int(p[P_I_ROLL]), int(p[P_I_PITCH]), int(p[P_I_YAW])
    i_h1, i_h2, i_h3 = int(p[P_I_H1]), int(p[P_I_H2]), int(p[P_I_H3])
    i_cos_u, i_sin_u = int(p[P_I_COS_U]), int(p[P_I_SIN_U])
    i_valid = int(p[P_I_EARTH_VALID])
    i_w1, i_w2, i_w3 = int(p[P_I_WHEEL_VALID]), int(p[P_I_WHEEL_VALID + 1]), int(p[P_I_WHEEL_VALID + 2])
    tracks_wheels = i_w1 >= 0 or i_w2 >= 0 or i_w3 >= 0
    gain0, gain1, gain2 = p[P_FILTER_GAIN0], p[P_FILTER_GAIN1], p[P_FILTER_GAIN2]
    bandwidth = p[P_FILTER_BANDWIDTH]
    for i in range(obs.shape[0]):
        s = state[i]
        roll_m, pitch_m = obs[i, i_roll], obs[i, i_pitch]
        h1, h2, h3 = obs[i, i_h1], obs[i, i_h2], obs[i, i_h3]
        b1, a2, c2, a3, c3 = linear_coefficients_at(p, h2, h3)
        hc1p, hc2p, hc3p = s[CONTROL], s[CONTROL + 1], s[CONTROL + 2]
        k1p, k2p, k3p = s[KNOWN], s[KNOWN + 1], s[KNOWN + 2]
        started = s[STARTED] != 0.0
        valid = i_valid < 0 or obs[i, i_valid] >= 0.5
        failed1 = i_w1 >= 0 and obs[i, i_w1] < 0.5
        failed2 = i_w2 >= 0 and obs[i, i_w2] < 0.5
        failed3 = i_w3 >= 0 and obs[i, i_w3] < 0.5
        failed = failed1 or failed2 or failed3
        # A failed wheel did not give the torque the last action assumed:
        # its tachometer tells what it did give (friction, or a stuck
        # motor), and the body felt minus that.  Before the filters start
        # there is no last action (and no predicted momentum) to correct.
        if started and failed1:
            k1p += (s[PREDICTED_MOMENTUM] - h1) / dt
        if started and failed2:
            k2p += (s[PREDICTED_MOMENTUM + 1] - h2) / dt
        if started and failed3:
            k3p += (s[PREDICTED_MOMENTUM + 2] - h3) / dt

        # Roll and pitch from the earth sensor: rate filters driven by the
        # torques known to have acted over the last period (eq. 20).  The
        # first valid step starts them from the measurement with zero rate;
        # during an outage they predict with the model and zero gain.
        if started:
            roll, roll_rate, roll_acc = rate_filter_update(
                s[ROLL], s[ROLL_RATE], s[ROLL_ACCELERATION], roll_m,
                (k2p - hc2p - c2 * s[ROLL]) / p[P_INERTIA_2], derivative and valid,
                gain0 if valid else 0.0, gain1 if valid else 0.0, gain2 if valid else 0.0, bandwidth, dt)
            pitch, pitch_rate, pitch_acc = rate_filter_update(
                s[PITCH], s[PITCH_RATE], s[PITCH_ACCELERATION], pitch_m,
                (k3p - hc3p - c3 * s[PITCH]) / p[P_INERTIA_3], derivative and valid,
                gain0 if valid else 0.0, gain1 if valid else 0.0, gain2 if valid else 0.0, bandwidth, dt)
        elif valid:
            roll, roll_rate, roll_acc = roll_m, 0.0, 0.0
            pitch, pitch_rate, pitch_acc = pitch_m, 0.0, 0.0
        else:
            roll, roll_rate, roll_acc = s[ROLL], s[ROLL_RATE], s[ROLL_ACCELERATION]
            pitch, pitch_rate, pitch_acc = s[PITCH], s[PITCH_RATE], s[PITCH_ACCELERATION]

        yaw_acc = s[YAW_ACCELERATION]
        if yaw_source == YAW_MEASURED:
            yaw_m = obs[i, i_yaw]
            if started:
                yaw, yaw_rate, yaw_acc = rate_filter_update(
                    s[YAW], s[YAW_RATE], yaw_acc, yaw_m,
                    (k1p - hc1p - b1 * s[YAW]) / p[P_INERTIA_1], derivative,
                    gain0, gain1, gain2, bandwidth, dt)
            else:
                yaw, yaw_rate, yaw_acc = yaw_m, 0.0, 0.0
            yaw_rate_m = yaw_rate
        else:
            if not valid:
                # No roll reading, no pseudo-measurement: an innovation of
                # zero leaves the observer's prediction.
                yaw_rate_m = s[YAW_RATE]
            elif yaw_source == YAW_PSEUDO:
                # eqs. 27-28 with the roll control torque that acted.
                yaw_rate_m = pseudo_yaw_rate(roll, hc2p, k2p, c2, a2)
            else:
                # eqs. 24-26: angles only.
                yaw_rate_m = steady_state_yaw_rate(roll, pitch, a2, a3, p[P_K_P2], p[P_K_P3])
            yaw, yaw_rate = yaw_observer_update(
                s[YAW], s[YAW_RATE], yaw_rate_m, b1, hc1p, k1p, p[P_INERTIA_1],
                p[P_OBSERVER_FREQUENCY], p[P_OBSERVER_DAMPING], dt)

        # Control torques: yaw PD on the estimate (eq. 31), roll/pitch PID (eq. 21).
        roll_int = s[ROLL_INTEGRAL] + dt * roll
        pitch_int = s[PITCH_INTEGRAL] + dt * pitch
        hc1 = p[P_K_P1] * yaw + p[P_K_D1] * yaw_rate
        hc2 = p[P_K_P2] * roll + p[P_K_D2] * roll_rate + p[P_K_I2] * roll_int
        hc3 = p[P_K_P3] * pitch + p[P_K_D3] * pitch_rate + p[P_K_I3] * pitch_int
        hd1, hd2, hd3 = decoupling_torque(roll, roll_rate, pitch_rate, (h1, h2, h3),
                                          (p[P_INERTIA_1], p[P_INERTIA_2], p[P_INERTIA_3]),
                                          p[P_ORBIT_RATE])
        # With a transverse wheel failed the roll-rate gyroscopic term of the
        # yaw equation is left to act (and known).  Cancelled by the healthy
        # yaw wheel, it turns roll into yaw-wheel momentum whose orbit-rate
        # torque falls back on the wheel-less roll axis; demanded of the
        # coils, it fights the gyroscopic stiffness that holds roll and yaw
        # where the coils have no authority.  Either closes a loop that
        # diverges over orbits (tests/test_baselines_faults.py).
        gyroscopic1 = 0.0
        if failed1 or failed2:
            gyroscopic1 = roll_rate_yaw_torque(roll_rate, h3, (p[P_INERTIA_1], p[P_INERTIA_2], p[P_INERTIA_3]),
                                               p[P_ORBIT_RATE])
            hd1 -= gyroscopic1

        # Magnetic momentum removal with the onboard (non-tilted dipole)
        # field, of the healthy wheels' momentum only (a failed wheel's is
        # the friction's to remove).
        m1 = m2 = m3 = 0.0
        tc1 = tc2 = tc3 = 0.0
        bo1 = bo2 = bo3 = 0.0
        if removal or failed:
            cos_u, sin_u = obs[i, i_cos_u], obs[i, i_sin_u]
            bo1, bo2, bo3 = dipole_field(p[P_FIELD_STRENGTH], p[P_SIN_INC], p[P_COS_INC],
                                         cos_u, sin_u)
        if removal:
            m1, m2, m3, tc1, tc2, tc3 = removal_dipole(
                0.0 if failed1 else h1, 0.0 if failed2 else h2, p[P_BIAS_MOMENTUM] if failed3 else h3,
                p[P_BIAS_MOMENTUM], yaw, roll, pitch, bo1, bo2, bo3, p[P_REMOVAL_TIME_CONSTANT],
                p[P_MAX_DIPOLE])

        wanted1 = hd1 + hc1 + ff * tc1
        wanted2 = hd2 + hc2 + ff * tc2
        wanted3 = hd3 + hc3 + ff * tc3
        if failed:
            # The coils take what the law wanted of the failed wheels; the
            # healthy ones absorb the coil torque as before.
            fb1, fb2, fb3 = body_field(bo1, bo2, bo3, yaw, roll, pitch)
            m1, m2, m3, tc1, tc2, tc3 = takeover_dipole(wanted1, wanted2, wanted3, failed1, failed2, failed3,
                                                        m1, m2, m3, fb1, fb2, fb3, p[P_MAX_DIPOLE])
            wanted1 = hd1 + hc1 + ff * tc1
            wanted2 = hd2 + hc2 + ff * tc2
            wanted3 = hd3 + hc3 + ff * tc3
        # What the simulator will apply, by its own rule: the torque rating
        # of the normalised action, then the momentum limits of the nominal
        # model over the period; nothing on a failed wheel.
        span = p[P_MAX_WHEEL_MOMENTUM]
        applied1 = applied2 = applied3 = 0.0
        if not failed1:
            applied1 = limit_wheel_torque(clip(wanted1 / tau_max, -1.0, 1.0) * tau_max, h1, 0.0, span, dt)
        if not failed2:
            applied2 = limit_wheel_torque(clip(wanted2 / tau_max, -1.0, 1.0) * tau_max, h2, 0.0, span, dt)
        if not failed3:
            applied3 = limit_wheel_torque(clip(wanted3 / tau_max, -1.0, 1.0) * tau_max, h3,
                                          p[P_BIAS_MOMENTUM], span, dt)

        s[ROLL], s[ROLL_RATE], s[ROLL_ACCELERATION] = roll, roll_rate, roll_acc
        s[PITCH], s[PITCH_RATE], s[PITCH_ACCELERATION] = pitch, pitch_rate, pitch_acc
        s[YAW], s[YAW_RATE], s[YAW_ACCELERATION] = yaw, yaw_rate, yaw_acc
        s[ROLL_INTEGRAL], s[PITCH_INTEGRAL] = roll_int, pitch_int
        s[CONTROL], s[CONTROL + 1], s[CONTROL + 2] = hc1, hc2, hc3
        # Torque on the body that is known but not absorbed by the wheels.
        s[KNOWN] = tc1 - ff * tc1 + (wanted1 - applied1) + gyroscopic1
        s[KNOWN + 1] = tc2 - ff * tc2 + (wanted2 - applied2)
        s[KNOWN + 2] = tc3 - ff * tc3 + (wanted3 - applied3)
        s[YAW_RATE_MEASUREMENT] = yaw_rate_m
        if started or valid:
            s[STARTED] = 1.0
        if tracks_wheels:
            s[PREDICTED_MOMENTUM] = h1 + dt * applied1
            s[PREDICTED_MOMENTUM + 1] = h2 + dt * applied2
            s[PREDICTED_MOMENTUM + 2] = h3 + dt * applied3

        write_action(action, i, applied1, applied2, applied3, m1, m2, m3, tau_max, p[P_MAX_DIPOLE])


class PaperBaseline(Controller):
    """The paper's method (stage 2) for ``n`` satellites without a yaw sensor.

    Args:
        config: the controller's nominal satellite (default: the paper's);
            it may differ from the simulated one.  ``ValueError`` if the
            method cannot work on it (:func:`~baselines.gains.check_config`).
        gains: a :class:`~baselines.gains.Gains` (default:
            :func:`~baselines.gains.paper_gains` of ``config``).
        observation_names: the environment's ``observation_names``
            (default: ``EarthPointing-v0``'s); the controller reads its
            inputs by name, so extra entries (``yaw_measured``) are ignored.
        coil_feedforward: command the wheels to absorb the estimated coil
            torque (default).  Off, the coil torque acts on the body and
            enters the pseudo-measurement and observer only, as the paper
            writes it.
        momentum_removal: drive the wheel momenta back to ``(0, 0, bias)``
            with the coils, ``m = k (dh x B) / |B|^2`` with
            ``k = 1 / gains.removal_time_constant``, saturated at
            ``max_dipole`` keeping its direction.
        rate_filter: how roll/pitch (stage 1: and yaw) rates are obtained
            from the earth sensor: ``"kalman_disturbance"`` (default: with a
            slow unknown-torque state at
            ``gains.rate_filter_disturbance_bandwidth``), ``"kalman2"`` (the
            earlier default, biased by constant torque), ``"kalman"`` or
            ``"derivative"`` (:class:`~baselines.observers.RateFilter`).
        name: label in reports.

    ``act`` returns float32 actions in ``[-1, 1]``: wheel torques over
    ``max_wheel_torque`` and dipoles over ``max_dipole`` of the *nominal*
    config.

    Faults, when ``observation_names`` carry the validity flags
    (:data:`~sat_attitude_env.observation.VALIDITY_NAMES`; the controller
    does not detect faults, it is told):

    * ``earth_sensor_valid`` 0 (an outage: the reading is held): the roll
      and pitch rate filters predict with the known torques and zero gain
      (the filtered derivative too, with the model), the yaw observer
      propagates without its pseudo-measurement, and the PID/PD laws and
      integrators keep running on the predicted estimates.  Before the
      first valid reading the filters stay at zero and do not start.
    * ``wheel_valid_k`` 0 (the wheel along ``b_k`` failed): no command to
      it; the wheel torque the law wanted on that axis goes to the coils
      as ``(d x B_b) / |B_b|^2`` on top of the removal dipole, saturated
      keeping direction (:func:`~baselines.paper_method.takeover_dipole`;
      along ``B_b`` there is no authority, and the bias momentum's
      gyroscopic stiffness holds roll/yaw there); the coil torque on the
      healthy axes is fed forward to their wheels as before; the momentum
      removal leaves the failed wheel's momentum to its friction; and the
      failed wheel's tachometer change over the period gives the torque it
      did exert, which replaces its commanded torque in the known torque.
      With the yaw or the roll wheel failed, the yaw wheel command (or the
      coils' demand) leaves out the decoupling's roll-rate gyroscopic term
      ``-[(C - A - B) Omega + H] psi2_dot``, which enters the known yaw
      torque instead: cancelled by the healthy yaw wheel it stores roll as
      yaw-wheel momentum (about ``-H psi2``) whose orbit-rate torque
      ``h1 Omega`` lands on the roll axis only the coils can reach, and
      demanded of the coils it fights the gyroscopic stiffness that holds
      roll and yaw where they have no authority; either way the loop
      diverged over orbits.  The gains are unchanged.
    """

    name = "PaperBaseline"
    #: The environment id this controller is meant for.
    env_id = ENV_ID
    _yaw_source = "pseudo"

    def __init__(self, config=None, gains: Optional[Gains] = None, *,
                 observation_names: Optional[Sequence[str]] = None,
                 coil_feedforward: bool = True, momentum_removal: bool = True,
                 rate_filter: str = "kalman_disturbance", name: Optional[str] = None):
        self.config = cfg = check_config(config)
        if gains is None:
            gains = self._default_gains(cfg)
        if not isinstance(gains, Gains):
            raise ValueError(f"gains must be a baselines.gains.Gains or None, got {type(gains).__name__}")
        self.gains = gains
        for label, flag in (("coil_feedforward", coil_feedforward), ("momentum_removal", momentum_removal)):
            if not isinstance(flag, bool):
                raise ValueError(f"{label}={flag!r}: must be True or False")
        self.coil_feedforward = coil_feedforward
        if rate_filter not in RATE_FILTERS:
            raise ValueError(f"rate_filter={rate_filter!r}: must be one of {RATE_FILTERS}")
        self.rate_filter = rate_filter
        self.momentum_removal = momentum_removal
        if name is not None:
            self.name = str(name)
        measured = self._yaw_source == "measured"
        needed = _NEEDED + (("yaw_measured",) if measured else ())
        self._index = self._read_columns(observation_names, needed, measured)
        self._dt = cfg.control_period
        self._kernel_params = self._make_kernel_params()
        self.reset()

    @staticmethod
    def _default_gains(config):
        return paper_gains(config)

    def _make_kernel_params(self) -> np.ndarray:
        """The numbers :func:`controller_step` needs, from the nominal config
        and the gains (the rate-filter gain by its Riccati design)."""
        cfg, g, ix = self.config, self.gains, self._index
        a, b, c = cfg.inertia
        # The momentum-free parts of the §4 coefficients (see linear_coefficients_at).
        k0 = linear_coefficients(cfg, wheel_momentum=(0.0, 0.0, 0.0))
        gain0, gain1, gain2 = RateFilter(g.rate_filter_bandwidth, self._dt, self.rate_filter,
                                         g.rate_filter_disturbance_bandwidth).kernel_gain()
        inclination = math.radians(cfg.inclination_deg)
        p = np.empty(PARAMS_SIZE)
        p[P_I_ROLL], p[P_I_PITCH] = ix["roll_measured"], ix["pitch_measured"]
        p[P_I_H1], p[P_I_H2] = ix["wheel_momentum_1"], ix["wheel_momentum_2"]
        p[P_I_H3] = ix["wheel_momentum_3"]
        p[P_I_COS_U], p[P_I_SIN_U] = ix["cos_orbit_phase"], ix["sin_orbit_phase"]
        p[P_I_YAW] = ix.get("yaw_measured", -1)
        p[P_YAW_SOURCE] = YAW_SOURCES[self._yaw_source]
        p[P_DERIVATIVE] = 1.0 if self.rate_filter == "derivative" else 0.0
        p[P_REMOVAL] = 1.0 if self.momentum_removal else 0.0
        p[P_INERTIA_1], p[P_INERTIA_2], p[P_INERTIA_3] = a, b, c
        p[P_ORBIT_RATE] = cfg.orbit_rate
        p[P_B1_0], p[P_A2_0], p[P_C2_0], p[P_C3] = k0["b1"], k0["a2"], k0["c2"], k0["c3"]
        p[P_K_P1], p[P_K_D1] = g.k_p1, g.k_d1
        p[P_K_P2], p[P_K_D2], p[P_K_I2] = g.k_p2, g.k_d2, g.k_i2
        p[P_K_P3], p[P_K_D3], p[P_K_I3] = g.k_p3, g.k_d3, g.k_i3
        p[P_OBSERVER_FREQUENCY], p[P_OBSERVER_DAMPING] = g.observer_frequency, g.observer_damping
        p[P_FILTER_BANDWIDTH] = g.rate_filter_bandwidth
        p[P_FILTER_GAIN0], p[P_FILTER_GAIN1], p[P_FILTER_GAIN2] = gain0, gain1, gain2
        p[P_REMOVAL_TIME_CONSTANT] = g.removal_time_constant
        # The onboard field model is the non-tilted dipole: it needs only
        # the orbit phase the observation carries (a tilted dipole would
        # need the absolute time, which the controller does not see).
        p[P_FIELD_STRENGTH] = cfg.earth_magnetic_moment / cfg.orbit_radius**3
        p[P_SIN_INC], p[P_COS_INC] = math.sin(inclination), math.cos(inclination)
        p[P_BIAS_MOMENTUM] = cfg.bias_momentum
        p[P_MAX_WHEEL_TORQUE], p[P_MAX_WHEEL_MOMENTUM] = cfg.max_wheel_torque, cfg.max_wheel_momentum
        p[P_MAX_DIPOLE] = cfg.max_dipole
        p[P_DT] = self._dt
        p[P_FEEDFORWARD] = 1.0 if self.coil_feedforward else 0.0
        # The flags are controller_step's: a subclass with a kernel of its
        # own (the maneuver task's) reads its own columns.
        if self.env_id in (ENV_ID, FULL_STATE_ENV_ID):
            p[P_I_EARTH_VALID], wheel_valid = fault_columns(self.observation_names)
        else:
            p[P_I_EARTH_VALID], wheel_valid = -1, (-1, -1, -1)
        p[P_I_WHEEL_VALID:P_I_WHEEL_VALID + 3] = wheel_valid
        return p

    # Policy protocol

    def _reset(self, n: int) -> None:
        self._state = np.zeros((n, STATE_SIZE))

    def diagnostics(self) -> dict:
        """Internal estimates, ``(n,)`` arrays: ``yaw_estimate`` (rad),
        ``yaw_rate_estimate`` (rad/s), ``yaw_rate_measurement`` (the
        pseudo-measurement, rad/s; stage 1: the filtered yaw rate), roll and
        pitch estimates (rad) and rates (rad/s)."""
        s = self._state
        return {
            "yaw_estimate": s[:, YAW].copy(),
            "yaw_rate_estimate": s[:, YAW_RATE].copy(),
            "yaw_rate_measurement": s[:, YAW_RATE_MEASUREMENT].copy(),
            "roll_estimate": s[:, ROLL].copy(),
            "pitch_estimate": s[:, PITCH].copy(),
            "roll_rate_estimate": s[:, ROLL_RATE].copy(),
            "pitch_rate_estimate": s[:, PITCH_RATE].copy(),
        }

    def yaw_estimate(self) -> np.ndarray:
        """The current yaw estimates, ``(n,)`` rad, without a copy: a
        read-only view of the controller's state, valid until the next
        :meth:`act` or :meth:`reset` (``diagnostics()["yaw_estimate"]`` is
        the copy)."""
        view = self._state[:, YAW]
        view.flags.writeable = False
        return view

    def _act(self, obs: np.ndarray) -> np.ndarray:
        action = np.empty((obs.shape[0], 6), dtype=np.float32)
        controller_step(obs, self._state, self._kernel_params, action)
        return action

    def _absorb_wheel_torque(self, torque: np.ndarray) -> None:
        # The body feels minus the wheel torque: it enters the filters as
        # known torque (the KNOWN columns), in which the kernel's own wheel
        # command is already cancelled.  A failed wheel's torque is read off
        # its tachometer against the predicted momentum, which moves with
        # the command, so the two cancel on it.
        self._state[:, KNOWN:KNOWN + 3] -= torque
        if np.any(self._kernel_params[P_I_WHEEL_VALID:P_I_WHEEL_VALID + 3] >= 0):
            self._state[:, PREDICTED_MOMENTUM:PREDICTED_MOMENTUM + 3] += self._dt * torque


class FullStateBaseline(PaperBaseline):
    """Stage 1: the same controller with the measured yaw (filtered like
    roll and pitch) in place of the observer, for
    ``EarthPointingFullState-v0``.  Same arguments as :class:`PaperBaseline`
    (``observation_names`` default: the full-state layout)."""

    name = "FullStateBaseline"
    env_id = FULL_STATE_ENV_ID
    _yaw_source = "measured"


class SteadyStateYawBaseline(PaperBaseline):
    """Stages 3 and 4: the comparison method's steady-state yaw-rate estimate
    (docs/physics.md §6, from roll and pitch angles only) feeding the same
    observer and controller.

    ``raised=True`` (stage 4) applies :func:`~baselines.gains.raised_gains`
    with ``factor`` to the gains (given or default).  Other arguments as for
    :class:`PaperBaseline`.
    """

    name = "SteadyStateYawBaseline"
    _yaw_source = "steady_state"

    def __init__(self, config=None, gains: Optional[Gains] = None, *, raised: bool = False,
                 factor: float = 1.9, **kwargs):
        if not isinstance(raised, bool):
            raise ValueError(f"raised={raised!r}: must be True or False")
        if raised:
            base = gains if gains is not None else paper_gains(check_config(config))
            if not isinstance(base, Gains):
                raise ValueError(f"gains must be a baselines.gains.Gains or None, got {type(base).__name__}")
            gains = raised_gains(base, factor)
        self.raised = raised
        super().__init__(config, gains, **kwargs)
