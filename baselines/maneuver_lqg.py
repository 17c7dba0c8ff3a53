"""The LQG reference on the maneuver task, in deviation coordinates.

Two controllers fly ``Maneuver-v0`` with the Earth-pointing LQG design of
:func:`~baselines.lqg.design_lqg` (its LQR, disturbance model and noise):

* :class:`ManeuverLQG`: the Earth-pointing :class:`~baselines.lqg.LQGBaseline`
  unchanged (steady-state filter of the nadir model), fed the deviation
  from the desired frame;
* :class:`PlanLQG` (registered ``lqg-maneuver``): its filter re-linearised
  along the plan, a time-varying Kalman filter on the plan's deviation
  dynamics and on the off-nadir measurement geometry, plus the rate-step
  bookkeeping of :class:`~baselines.maneuver.ManeuverBaseline`.

Both share the inputs and feed-forwards:

* the roll/pitch measurement is the tracking roll and pitch solved from the
  earth sensor's nadir with zero yaw deviation
  (:func:`sat_attitude_env.maneuver.tracking_from_nadir`, as
  :class:`~baselines.maneuver.ManeuverBaseline` does);
* the wheels add the feed-forward of the desired motion at the measured
  wheel momenta, ``h_dot_ff = T_G(r_d) - I w_d_dot - w_d x (I w_d + h)``
  (:func:`~baselines.maneuver.one_way_decoupling` at zero deviation),
  evaluated at the middle of the coming period: it carries the gyroscopic
  torque of the wheel momenta about the desired frame's rate, so the LQG's
  own (nadir) gyroscopic feed-forward stays out (at a roll ``b`` the nadir
  one misses the ``Omega sin b`` part: 2e-5 N m on pitch from 0.14 N m s on
  ``h2`` at 10 deg);
* the coils remove momentum towards what the desired attitude needs,
  ``h_t = (H + C Omega) C_do o3 - I w_d`` (the paper method's law with the
  desired frame's field), and the wheels absorb their torque;
* the filter is told the wheel torque that was the LQG's own share of what
  the wheels applied, so a saturated wheel is not mistaken for a
  disturbance.

:class:`ManeuverLQG` does not deliver the impulses of a constant-rate
plan's rate steps, and neither re-designs the regulator (the nadir LQR acts
on the estimate) nor handles the earth sensor's dropouts beyond a
prediction (``ManeuverLQG`` feeds its filter its own estimate).  SI units
and radians.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
import scipy.linalg
from numba import njit

from sat_attitude_env.dynamics import limit_wheel_torque
from sat_attitude_env.field import dipole_field
from sat_attitude_env.maneuver import (MANEUVER_ENV_ID, desired_dcm_components, desired_rate,
                                       tracking_from_nadir)
from sat_attitude_env.observation import (DESIRED_NAMES, PHASE_NAMES, SENSOR_NAMES, VALID_NAME, WHEEL_NAMES,
                                          ObservationLayout)
from sat_attitude_env.params import S_GRAVITY_GRADIENT, satellite_row

from .controller import Controller
from .lqg import LQGBaseline, LQGDesign, _discretise, predict_state, propagate_covariance
from .maneuver import MANEUVER_OBSERVATION_NAMES, _with_impulse, deviation_column, one_way_decoupling
from .paper_method import removal_dipole

__all__ = ["ManeuverLQG", "maneuver_lqg_inputs", "maneuver_lqg_wheels"]

#: The Earth-pointing layout the inner LQG reads.
_INNER_NAMES = ObservationLayout().names()
_NEEDED = SENSOR_NAMES + (VALID_NAME,) + WHEEL_NAMES + PHASE_NAMES + DESIRED_NAMES
# Positions in _NEEDED (and so in the kernels' ``columns``) of what they read.
_ROLL, _PITCH, _VALID, _H1, _COS, _SIN, _B1, _R1, _A1 = (_NEEDED.index(name) for name in (
    SENSOR_NAMES[0], SENSOR_NAMES[1], VALID_NAME, WHEEL_NAMES[0], PHASE_NAMES[0], PHASE_NAMES[1],
    DESIRED_NAMES[0], DESIRED_NAMES[3], DESIRED_NAMES[6]))

# Entries of the parameter array.
(Q_DT, Q_OMEGA, Q_A, Q_B, Q_C, Q_BIAS, Q_FIELD, Q_SIN_INC, Q_COS_INC, Q_REMOVAL_TC, Q_MAX_DIPOLE,
 Q_MAX_TORQUE, Q_SPAN, Q_REMOVAL) = range(14)
Q_SIZE = 14


@njit(cache=True)
def maneuver_lqg_inputs(obs, columns, estimate, q, sat, inner, feedforward, dipole, coil_torque):
    """What the inner LQG reads and what the wheels and coils add, for every
    satellite: ``inner`` ``(n, 7)`` (tracking roll, pitch, the nominal
    wheel momenta ``(0, 0, H)``, cos/sin of the orbit phase),
    ``feedforward`` ``(n, 3)`` wheel torque of the desired motion (N m),
    ``dipole`` ``(n, 3)`` (A m^2) and ``coil_torque`` ``(n, 3)`` (N m) of the
    removal.  ``obs`` ``(n, obs_dim)`` read at ``columns`` (the
    :data:`_NEEDED` order), ``estimate`` ``(n, 3)`` the LQG's attitude
    estimate of the last step (rad), ``q`` the parameters, ``sat`` the
    nominal ``(1, N_SAT)`` row.  Compiled."""
    dt, omega = q[Q_DT], q[Q_OMEGA]
    half = 0.5 * dt
    inertia = (q[Q_A], q[Q_B], q[Q_C])
    big_l = q[Q_BIAS] + q[Q_C] * omega
    for i in range(obs.shape[0]):
        b1, b2, b3 = obs[i, columns[_B1]], obs[i, columns[_B1 + 1]], obs[i, columns[_B1 + 2]]
        r1, r2, r3 = obs[i, columns[_R1]], obs[i, columns[_R1 + 1]], obs[i, columns[_R1 + 2]]
        a1, a2, a3 = obs[i, columns[_A1]], obs[i, columns[_A1 + 1]], obs[i, columns[_A1 + 2]]
        bm = (b1 + half * (r1 + 0.5 * half * a1), b2 + half * (r2 + 0.5 * half * a2),
              b3 + half * (r3 + 0.5 * half * a3))
        w_d, w_d_dot = desired_rate(bm, (r1 + half * a1, r2 + half * a2, r3 + half * a3), (a1, a2, a3), omega)
        cm = desired_dcm_components(bm[0], bm[1], bm[2])
        t1 = big_l * cm[2] - inertia[0] * w_d[0]
        t2 = big_l * cm[5] - inertia[1] * w_d[1]
        t3 = big_l * cm[8] - inertia[2] * w_d[2]
        h1, h2, h3 = obs[i, columns[_H1]], obs[i, columns[_H1 + 1]], obs[i, columns[_H1 + 2]]
        f1, f2, f3 = one_way_decoupling(0.0, 0.0, 0.0, 0.0, w_d, w_d_dot, (cm[0], cm[3], cm[6]),
                                        (h1, h2, h3), inertia, sat)
        feedforward[i, 0], feedforward[i, 1], feedforward[i, 2] = f1, f2, f3
        if obs[i, columns[_VALID]] != 0.0:
            roll, pitch = tracking_from_nadir(obs[i, columns[_ROLL]], obs[i, columns[_PITCH]], b1, b2, b3, 0.0)
        else:
            roll, pitch = estimate[i, 1], estimate[i, 2]
        inner[i, 0], inner[i, 1] = roll, pitch
        inner[i, 2], inner[i, 3], inner[i, 4] = 0.0, 0.0, q[Q_BIAS]
        inner[i, 5], inner[i, 6] = obs[i, columns[_COS]], obs[i, columns[_SIN]]
        m1 = m2 = m3 = c1 = c2 = c3 = 0.0
        if q[Q_REMOVAL] != 0.0:
            bo1, bo2, bo3 = dipole_field(q[Q_FIELD], q[Q_SIN_INC], q[Q_COS_INC], obs[i, columns[_COS]],
                                         obs[i, columns[_SIN]])
            bd1 = cm[0] * bo1 + cm[1] * bo2 + cm[2] * bo3
            bd2 = cm[3] * bo1 + cm[4] * bo2 + cm[5] * bo3
            bd3 = cm[6] * bo1 + cm[7] * bo2 + cm[8] * bo3
            m1, m2, m3, c1, c2, c3 = removal_dipole(h1 - t1, h2 - t2, h3 - t3, 0.0, estimate[i, 0],
                                                    estimate[i, 1], estimate[i, 2], bd1, bd2, bd3,
                                                    q[Q_REMOVAL_TC], q[Q_MAX_DIPOLE])
        dipole[i, 0], dipole[i, 1], dipole[i, 2] = m1, m2, m3
        coil_torque[i, 0], coil_torque[i, 1], coil_torque[i, 2] = c1, c2, c3


@njit(cache=True)
def maneuver_lqg_wheels(obs, columns, lqg_action, feedforward, coil_torque, q, action, own):
    """The wheel command: the LQG's torque plus the feed-forward and the coil
    torque, limited by the simulator's rule; ``action`` ``(n, 6)`` float32
    receives the normalised wheel torques (its dipole columns are left to the
    caller), ``own`` ``(n, 3)`` the LQG's normalised share of what was
    applied.  Compiled."""
    tau, span, dt, bias = q[Q_MAX_TORQUE], q[Q_SPAN], q[Q_DT], q[Q_BIAS]
    for i in range(obs.shape[0]):
        for a in range(3):
            wanted = lqg_action[i, a] * tau + feedforward[i, a] + coil_torque[i, a]
            h = obs[i, columns[_H1 + a]]
            applied = limit_wheel_torque(min(max(wanted / tau, -1.0), 1.0) * tau, h,
                                         bias if a == 2 else 0.0, span, dt)
            action[i, a] = min(max(applied / tau, -1.0), 1.0)
            own[i, a] = (applied - feedforward[i, a] - coil_torque[i, a]) / tau


class ManeuverLQG(Controller):
    """The Earth-pointing LQG reference flying the desired frame of
    ``Maneuver-v0`` (module docstring), for ``n`` satellites.

    Args:
        config: the nominal satellite (default: the paper's).
        design: an :class:`~baselines.lqg.LQGDesign` (default:
            :func:`~baselines.lqg.design_lqg` of ``config``).
        observation_names: the environment's (default
            :data:`~baselines.maneuver.MANEUVER_OBSERVATION_NAMES`).
        momentum_removal: remove wheel momentum towards ``h_t`` with the coils.
        name: label in reports.
    """

    name = "ManeuverLQG"
    env_id = MANEUVER_ENV_ID

    def __init__(self, config=None, design: Optional[LQGDesign] = None, *,
                 observation_names: Optional[Sequence[str]] = None, momentum_removal: bool = True,
                 name: Optional[str] = None):
        if not isinstance(momentum_removal, bool):
            raise ValueError(f"momentum_removal={momentum_removal!r}: must be True or False")
        self._lqg = LQGBaseline(config, design, observation_names=_INNER_NAMES, momentum_removal=False)
        self.config = cfg = self._lqg.config
        self.design = self._lqg.design
        self.momentum_removal = momentum_removal
        if name is not None:
            self.name = str(name)
        names = MANEUVER_OBSERVATION_NAMES if observation_names is None else observation_names
        ix = self._read_columns(names, _NEEDED)
        self._columns = np.array([ix[k] for k in _NEEDED], dtype=np.int64)
        inclination = math.radians(cfg.inclination_deg)
        q = np.empty(Q_SIZE)
        q[Q_DT], q[Q_OMEGA] = cfg.control_period, cfg.orbit_rate
        q[Q_A], q[Q_B], q[Q_C] = cfg.inertia
        q[Q_BIAS] = cfg.bias_momentum
        q[Q_FIELD] = cfg.earth_magnetic_moment / cfg.orbit_radius**3
        q[Q_SIN_INC], q[Q_COS_INC] = math.sin(inclination), math.cos(inclination)
        q[Q_REMOVAL_TC] = self.design.removal_time_constant
        q[Q_MAX_DIPOLE], q[Q_MAX_TORQUE], q[Q_SPAN] = cfg.max_dipole, cfg.max_wheel_torque, cfg.max_wheel_momentum
        q[Q_REMOVAL] = 1.0 if momentum_removal else 0.0
        self._q = q
        row = satellite_row(cfg)
        if not cfg.gravity_gradient:
            row[S_GRAVITY_GRADIENT:S_GRAVITY_GRADIENT + 3] = 0.0
        self._sat = row[None, :]
        self.reset()

    def _reset(self, n: int) -> None:
        self._lqg.reset(num_envs=n)

    def diagnostics(self) -> dict:
        """The inner LQG's estimates of the *deviation* from the desired frame."""
        return self._lqg.diagnostics()

    def yaw_estimate(self) -> np.ndarray:
        """The yaw-deviation estimates, ``(n,)`` rad (a copy)."""
        return self._lqg.diagnostics()["yaw_estimate"]

    def _act(self, obs: np.ndarray) -> np.ndarray:
        n = obs.shape[0]
        d = self._lqg.diagnostics()
        estimate = np.stack([d["yaw_estimate"], d["roll_estimate"], d["pitch_estimate"]], axis=1)
        inner, ff, dipole, coil = (np.empty((n, k)) for k in (7, 3, 3, 3))
        maneuver_lqg_inputs(obs, self._columns, estimate, self._q, self._sat, inner, ff, dipole, coil)
        lqg_action = self._lqg.act(inner).astype(np.float64)
        action = np.empty((n, 6), dtype=np.float32)
        own = np.empty((n, 3))
        maneuver_lqg_wheels(obs, self._columns, lqg_action, ff, coil, self._q, action, own)
        action[:, 3:] = np.clip(dipole / self.config.max_dipole, -1.0, 1.0)
        self._lqg.set_executed_wheel_action(own)
        return action


# The LQG re-linearised along the plan.

@njit(cache=True)
def _plan_model(obs, i, columns, q, sat, a0, scratch_g, scratch_k):
    """Desired motion and the plan's deviation model for satellite ``i``:
    fills ``scratch_g``, ``scratch_k`` (3, 3) with ``G``, ``K`` at the
    observed desired motion and wheel momenta and returns ``(r_d (3),
    w_d (3), w_d_dot (3), cm (9))`` at the middle of the coming period, and
    ``w_d`` at the observation (3)."""
    dt, omega = q[Q_DT], q[Q_OMEGA]
    half = 0.5 * dt
    b1, b2, b3 = obs[i, columns[_B1]], obs[i, columns[_B1 + 1]], obs[i, columns[_B1 + 2]]
    r1, r2, r3 = obs[i, columns[_R1]], obs[i, columns[_R1 + 1]], obs[i, columns[_R1 + 2]]
    a1, a2, a3 = obs[i, columns[_A1]], obs[i, columns[_A1 + 1]], obs[i, columns[_A1 + 2]]
    h = (obs[i, columns[_H1]], obs[i, columns[_H1 + 1]], obs[i, columns[_H1 + 2]])
    inertia = (q[Q_A], q[Q_B], q[Q_C])
    w_now, w_dot_now = desired_rate((b1, b2, b3), (r1, r2, r3), (a1, a2, a3), omega)
    c_now = desired_dcm_components(b1, b2, b3)
    for j in range(3):
        col = deviation_column(j, w_now, w_dot_now, (c_now[0], c_now[3], c_now[6]), h, inertia, sat)
        for r in range(3):
            scratch_g[r, j] = col[r]
            scratch_k[r, j] = col[3 + r]
    bm = (b1 + half * (r1 + 0.5 * half * a1), b2 + half * (r2 + 0.5 * half * a2),
          b3 + half * (r3 + 0.5 * half * a3))
    w_d, w_d_dot = desired_rate(bm, (r1 + half * a1, r2 + half * a2, r3 + half * a3), (a1, a2, a3), omega)
    cm = desired_dcm_components(bm[0], bm[1], bm[2])
    return (c_now[0], c_now[3], c_now[6]), w_d, w_d_dot, cm, w_now


@njit(cache=True)
def plan_lqg_step(obs, columns, z, cov, torque_prev, steps, rates, impulses, q, sat, f0, a0_plant, torque_input,
                  qd, sigma2, feedback, disturbance_torque, action):
    """One control period of :class:`PlanLQG` for every satellite.

    ``z`` ``(n, 12)`` filter states, ``cov`` ``(n, 12, 12)`` their
    covariances, ``torque_prev`` ``(n, 3)`` the known body torque of the last
    period, ``steps`` ``(n,)``, ``rates`` ``(n, 9)`` the desired rate at
    the last observation, the change its feed-forward supplied over the
    period and the rate-step impulse still to deliver (as
    :class:`~baselines.maneuver.ManeuverBaseline`; only with ``impulses``),
    all updated in place.  ``f0`` the nadir
    design's transition, ``a0_plant`` ``(6, 6)`` its continuous plant
    matrix, ``torque_input``, ``qd`` its input and process noise,
    ``sigma2`` the sensor's variance (rad^2), ``feedback``,
    ``disturbance_torque`` the nadir LQR and disturbance feed-forward
    (:class:`~baselines.lqg.LQGDesign`).  Explicit loops (same bits
    compiled or not).  Compiled."""
    n_z = f0.shape[0]
    dt = q[Q_DT]
    tau, span, bias = q[Q_MAX_TORQUE], q[Q_SPAN], q[Q_BIAS]
    inertia = (q[Q_A], q[Q_B], q[Q_C])
    big_l = q[Q_BIAS] + q[Q_C] * q[Q_OMEGA]
    f = np.empty((n_z, n_z))
    tmp = np.empty((n_z, n_z))
    prior = np.empty(n_z)
    ph = np.empty((n_z, 2))
    gain = np.empty((n_z, 2))
    hm = np.zeros((2, n_z))
    g_m = np.empty((3, 3))
    k_m = np.empty((3, 3))
    dh = np.empty(3)
    for i in range(obs.shape[0]):
        r_d, w_d, w_d_dot, cm, w_now = _plan_model(obs, i, columns, q, sat, a0_plant, g_m, k_m)
        # The desired rate's change the last feed-forward did not supply (a
        # rate step): the deviation rate jumped by minus it.
        jump = np.zeros(3)
        if impulses and steps[i] > 0:
            for a in range(3):
                jump[a] = w_now[a] - rates[i, a] - rates[i, 3 + a]
        # F = F0 + dt (A(t) - A0) on the plant block: the deviation dynamics
        # of the plan differ from nadir's by slowly varying terms.
        for r in range(n_z):
            for c in range(n_z):
                f[r, c] = f0[r, c]
        for r in range(3):
            inv = 1.0 / inertia[r]
            for c in range(3):
                f[3 + r, c] += dt * (-k_m[r, c] * inv - a0_plant[3 + r, c])
                f[3 + r, 3 + c] += dt * (-g_m[r, c] * inv - a0_plant[3 + r, 3 + c])
        zi, p = z[i], cov[i]
        if steps[i] > 0:
            predict_state(f, zi, torque_input, torque_prev, i, prior)
            for a in range(3):
                prior[3 + a] -= jump[a]
            propagate_covariance(f, p, qd, tmp)
        else:
            for r in range(n_z):
                prior[r] = zi[r]
        for r in range(n_z):
            zi[r] = prior[r]
        if obs[i, columns[_VALID]] != 0.0:
            # The tracking roll/pitch solved with zero yaw deviation see the
            # yaw deviation off nadir: psi2_m = psi2 - (r2/r1) psi1,
            # psi3_m = psi3 - (r3/r1) psi1 (to first order).
            y2, y3 = tracking_from_nadir(obs[i, columns[_ROLL]], obs[i, columns[_PITCH]], obs[i, columns[_B1]],
                                         obs[i, columns[_B1 + 1]], obs[i, columns[_B1 + 2]], 0.0)
            hm[0, 0], hm[0, 1] = -r_d[1] / r_d[0], 1.0
            hm[1, 0], hm[1, 2] = -r_d[2] / r_d[0], 1.0
            for r in range(n_z):
                for c in range(2):
                    acc = 0.0
                    for m in range(3):
                        acc += p[r, m] * hm[c, m]
                    ph[r, c] = acc
            s00 = hm[0, 0] * ph[0, 0] + ph[1, 0] + sigma2
            s01 = hm[0, 0] * ph[0, 1] + ph[1, 1]
            s11 = hm[1, 0] * ph[0, 1] + ph[2, 1] + sigma2
            det = s00 * s11 - s01 * s01
            for r in range(n_z):
                gain[r, 0] = (ph[r, 0] * s11 - ph[r, 1] * s01) / det
                gain[r, 1] = (ph[r, 1] * s00 - ph[r, 0] * s01) / det
            e2 = y2 - (hm[0, 0] * prior[0] + prior[1])
            e3 = y3 - (hm[1, 0] * prior[0] + prior[2])
            for r in range(n_z):
                zi[r] = prior[r] + gain[r, 0] * e2 + gain[r, 1] * e3
            # Joseph form: P = (I - L H) P (I - L H)' + L R L'.
            for r in range(n_z):
                for c in range(n_z):
                    acc = p[r, c]
                    for m in range(3):
                        acc -= (gain[r, 0] * hm[0, m] + gain[r, 1] * hm[1, m]) * p[m, c]
                    tmp[r, c] = acc
            for r in range(n_z):
                for c in range(n_z):
                    acc = tmp[r, c]
                    for m in range(3):
                        acc -= tmp[r, m] * (gain[c, 0] * hm[0, m] + gain[c, 1] * hm[1, m])
                    p[r, c] = acc + sigma2 * (gain[r, 0] * gain[c, 0] + gain[r, 1] * gain[c, 1])
        # The momentum the desired attitude needs and the feed-forward of the
        # desired motion at it (as ManeuverLQG).
        t1 = big_l * cm[2] - inertia[0] * w_d[0]
        t2 = big_l * cm[5] - inertia[1] * w_d[1]
        t3 = big_l * cm[8] - inertia[2] * w_d[2]
        h1, h2, h3 = obs[i, columns[_H1]], obs[i, columns[_H1 + 1]], obs[i, columns[_H1 + 2]]
        ff = one_way_decoupling(0.0, 0.0, 0.0, 0.0, w_d, w_d_dot, (cm[0], cm[3], cm[6]), (h1, h2, h3),
                                inertia, sat)
        dh[0], dh[1], dh[2] = h1 - t1, h2 - t2, h3 - t3
        m1 = m2 = m3 = c1 = c2 = c3 = 0.0
        if q[Q_REMOVAL] != 0.0:
            bo1, bo2, bo3 = dipole_field(q[Q_FIELD], q[Q_SIN_INC], q[Q_COS_INC], obs[i, columns[_COS]],
                                         obs[i, columns[_SIN]])
            m1, m2, m3, c1, c2, c3 = removal_dipole(
                dh[0], dh[1], dh[2], 0.0, zi[0], zi[1], zi[2], cm[0] * bo1 + cm[1] * bo2 + cm[2] * bo3,
                cm[3] * bo1 + cm[4] * bo2 + cm[5] * bo3, cm[6] * bo1 + cm[7] * bo2 + cm[8] * bo3,
                q[Q_REMOVAL_TC], q[Q_MAX_DIPOLE])
        coil = (c1, c2, c3)
        for a in range(3):
            u = 0.0
            for c in range(6):
                u -= feedback[a, c] * zi[c]
                u += disturbance_torque[a, c] * zi[6 + c]
            # The missed impulse -I dw_d, delivered late at the wheels' rating.
            applied, _, left, _ = _with_impulse(u + ff[a] + coil[a], rates[i, 6 + a] - inertia[a] * jump[a],
                                                obs[i, columns[_H1 + a]], bias if a == 2 else 0.0, span, tau, dt)
            rates[i, 6 + a] = left
            # The body torque known onboard for the next prediction: the
            # LQG's share of the wheel torque (the feed-forward and the
            # absorbed coil torque cancel the plan's own dynamics, the wheels'
            # gyroscopic torque and the coils').
            torque_prev[i, a] = -(applied - ff[a] - coil[a])
            action[i, a] = min(max(applied / tau, -1.0), 1.0)
        action[i, 3] = min(max(m1 / q[Q_MAX_DIPOLE], -1.0), 1.0)
        action[i, 4] = min(max(m2 / q[Q_MAX_DIPOLE], -1.0), 1.0)
        action[i, 5] = min(max(m3 / q[Q_MAX_DIPOLE], -1.0), 1.0)
        for a in range(3):
            rates[i, a] = w_now[a]
            rates[i, 3 + a] = dt * w_d_dot[a]
        steps[i] += 1


class PlanLQG(ManeuverLQG):
    """The LQG reference re-linearised along the plan: the filter of the
    nadir design (its disturbance model, process and sensor noise) turned
    into a time-varying Kalman filter on the deviation dynamics of the plan
    (``F = F0 + dt (A(t) - A0)``, ``A(t)`` from
    :func:`~baselines.maneuver.deviation_column` at the observed desired
    motion and wheel momenta) and on the measurement the tracking roll and
    pitch really are off nadir (``psi2 - (r_d2 / r_d1) psi1``,
    ``psi3 - (r_d3 / r_d1) psi1``: the yaw deviation is partly seen), its
    covariance propagated every step (Joseph update) from the steady-state
    nadir covariance plus the initial uncertainty.  The regulator is the
    nadir LQR on the estimate, with the feed-forwards of
    :class:`ManeuverLQG` and, with ``rate_step_feedforward`` (default), the
    rate-step bookkeeping of :class:`~baselines.maneuver.ManeuverBaseline`
    (the filter told the deviation-rate jump, the wheels the missed
    impulse).  Other arguments as :class:`ManeuverLQG`."""

    name = "PlanLQG"

    def __init__(self, config=None, design: Optional[LQGDesign] = None, *, rate_step_feedforward: bool = True,
                 **kwargs):
        if not isinstance(rate_step_feedforward, bool):
            raise ValueError(f"rate_step_feedforward={rate_step_feedforward!r}: must be True or False")
        self.rate_step_feedforward = rate_step_feedforward
        super().__init__(config, design, **kwargs)
        cfg, d = self.config, self.design
        # The nadir design's own discretisation (lqg's helper): the filter
        # starts from its model, noise and steady-state covariance.
        f0, g0, h0, qd = _discretise(cfg, d.weights["torque_noise"], d.weights["disturbance_noise"],
                                     d.disturbance_torque)
        r = d.sigma**2 * np.eye(2)
        p_inf = scipy.linalg.solve_discrete_are(f0.T, h0.T, qd, r)
        d0 = np.diag([(cfg.initial_attitude_range**2) / 3.0] * 3 + [(cfg.initial_rate_range**2) / 3.0] * 3
                     + [d.weights["initial_disturbance_sigma"] ** 2] * 6)
        self._prior = p_inf + d0
        a0 = np.zeros((6, 6))
        g_m, k_m = np.empty((3, 3)), np.empty((3, 3))
        nadir = np.zeros((1, len(_NEEDED)))
        nadir[0, _H1 + 2] = cfg.bias_momentum
        _plan_model(nadir, 0, np.arange(len(_NEEDED), dtype=np.int64), self._q, self._sat, a0, g_m, k_m)
        inv = 1.0 / np.array(cfg.inertia)
        a0[3:, :3] = -k_m * inv[:, None]
        a0[3:, 3:] = -g_m * inv[:, None]
        self._arrays = (np.ascontiguousarray(f0), a0, np.ascontiguousarray(g0), np.ascontiguousarray(qd),
                        float(d.sigma**2), np.ascontiguousarray(d.feedback),
                        np.ascontiguousarray(d.disturbance_torque))
        self.reset()

    def _reset(self, n: int) -> None:
        self._z = np.zeros((n, 12))
        self._cov = np.repeat(getattr(self, "_prior", np.eye(12))[None], n, axis=0)
        self._torque = np.zeros((n, 3))
        self._step_counts = np.zeros(n, dtype=np.int64)
        self._rates = np.zeros((n, 9))

    def diagnostics(self) -> dict:
        z = self._z
        return {"yaw_estimate": z[:, 0].copy(), "roll_estimate": z[:, 1].copy(), "pitch_estimate": z[:, 2].copy(),
                "yaw_rate_estimate": z[:, 3].copy(), "roll_rate_estimate": z[:, 4].copy(),
                "pitch_rate_estimate": z[:, 5].copy()}

    def yaw_estimate(self) -> np.ndarray:
        view = self._z[:, 0]
        view.flags.writeable = False
        return view

    def _act(self, obs: np.ndarray) -> np.ndarray:
        action = np.empty((obs.shape[0], 6), dtype=np.float32)
        plan_lqg_step(obs, self._columns, self._z, self._cov, self._torque, self._step_counts, self._rates,
                      self.rate_step_feedforward, self._q,
                      self._sat, *self._arrays, action)
        return action
