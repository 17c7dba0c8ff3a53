"""A reference controller at the yaw-blind limit: LQG on the linear model.

:class:`LQGBaseline` is a :class:`~sat_attitude_env.policy.Policy` for
``EarthPointing-v0`` (no yaw sensor), designed by :func:`design_lqg` from a
nominal :class:`~sat_attitude_env.config.SatelliteConfig`:

* **Model.** The linear model of docs/physics.md §4
  (:func:`~sat_attitude_env.linear.linear_model`) at the nominal wheel
  momenta ``(0, 0, bias)``: all three axes with the gyroscopic coupling,
  state ``x = (psi1, psi2, psi3, psi1_dot, psi2_dot, psi3_dot)`` (rad,
  rad/s).  It is augmented with the disturbance states that the sensors
  can see (:mod:`baselines.limits`): on roll and on pitch, a constant
  torque and an orbit-rate oscillator ``(p, q)`` (``p_dot = Omega q``,
  ``q_dot = -Omega p``, torque ``k + p``, N m).  The yaw torque modes are
  unobservable from roll, pitch and the wheel momenta and are left out (a
  filter cannot estimate them; with them the filter Riccati equation has no
  stabilising solution).  Option ``disturbance_model="orthogonal"`` gives
  the roll oscillator a yaw torque in quadrature so that the model spans
  the complement orthogonal to the unobservable directions
  (:func:`disturbance_torque_matrix`).  Twelve states, discretised exactly at the control
  period (zero-order hold on the known torques, :func:`scipy.signal.
  cont2discrete`; process noise by Van Loan's matrix exponential).
* **Known inputs.** The body torque known onboard: minus the applied wheel
  torque (predicted with the simulator's rule
  :func:`~sat_attitude_env.dynamics.limit_wheel_torque`), the coil torque
  of the onboard field model, and the gyroscopic torque of the measured
  transverse wheel momenta (``Omega h2`` on yaw, ``-Omega h1`` on roll: the
  derivative of the linear model's constant term).
* **Kalman filter.** Driven by measured roll and pitch (noise: the earth
  sensor's sigma).  Steady-state gain from
  :func:`scipy.linalg.solve_discrete_are`.  During the first orbits the
  exact time-varying Kalman gain from the prior covariance ``P0 = P_inf +
  D0`` (``D0`` the initial-condition uncertainty) is used, so the initial
  transient does not linger on the filter's slowest poles (~5e-4 rad/s).
  It needs no Riccati iteration: with ``F_bar`` the steady-state predictor
  matrix, ``S`` the steady innovation covariance and
  ``W = sum_j F_bar'^j H' S^-1 H F_bar^j``
  (:func:`scipy.linalg.solve_discrete_lyapunov`), the prior covariance of
  step ``k`` is exactly ``P_inf + F_bar^k D0 (I + (W - F_bar'^k W F_bar^k)
  D0)^-1 F_bar'^k`` (the difference from ``P_inf`` obeys a homogeneous
  Riccati recursion whose inverse is linear).  The gains of those steps are
  computed at design time: the schedule is the same for every satellite.
* **Control.** Wheel torque ``u = -K x_hat + d_hat + T_h + T_C_hat``: an
  LQR (:func:`scipy.linalg.solve_discrete_are` on the discretised plant)
  on the estimated plant state, the feed-forward of the estimated roll and
  pitch disturbance torque ``d_hat``, of the wheels' gyroscopic torque
  ``T_h`` and of the coil torque ``T_C_hat`` (the wheels absorb it as it
  is applied: docs/physics.md §5).
* **Momentum removal.** The paper method's law (:func:`removal_dipole`,
  the same arithmetic as :class:`~baselines.paper.PaperBaseline`):
  ``m = k (dh x B_b) / |B_b|^2``, ``k = 1 / removal_time_constant``, with
  the onboard non-tilted dipole and the estimated attitude, saturated at
  ``max_dipole`` keeping its direction.
* **Faults** (docs/faults.md), from the observation's optional validity
  flags (absent: always valid, the fault-free actions bit for bit); the
  controller is told of a fault, it does not detect one.  During an
  earth-sensor outage the filter skips its measurement update (the
  posterior is the prediction, the gain schedule's step count runs on) and
  the control law acts on that estimate.  After a wheel failure the failed
  wheel gets no command; the coils take the torque the law wants on its
  axis (:func:`~baselines.paper_method.takeover_dipole`, the arithmetic
  :class:`~baselines.paper.PaperBaseline` shares), which they give except
  along the field, where the bias momentum's gyroscopic stiffness holds
  roll and yaw; the healthy wheels absorb the coil torque; the removal
  leaves the failed wheel's momentum to its friction; and the torque the
  failed wheel exerted over a period, read off its tachometer, replaces
  the commanded one in the filter's known torque.  The LQR gain is the
  fault-free one: with the coils on the failed axis it flies the day of
  the ``wheel_failure`` scenario close to its fault-free figure
  (docs/faults.md, from ``sat-attitude benchmark``), so no gain is
  re-designed per failed wheel.  With tachometer noise the torque read
  off a failed wheel's tachometer carries sqrt(2)/dt times that noise.

Default weights (per second of the control period): LQR ``Q = diag(1, 1,
1, 3e4, 3e4, 0)`` on ``x``, ``R = 1e3`` per wheel; process noise ``1e-10
(N m)^2 s`` of torque per axis, random walk ``1e-16 (N m)^2/s`` on each
disturbance state.  The per-step work is one compiled kernel
(:func:`lqg_step`) looping over the satellites; the filter state lives in
numpy arrays on the instance.
"""

from __future__ import annotations

import math
from collections import namedtuple
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np
import scipy.linalg
import scipy.signal
from numba import njit

from sat_attitude_env import ENV_ID
from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.dynamics import limit_wheel_torque
from sat_attitude_env.field import dipole_field
from sat_attitude_env.linear import linear_model
from sat_attitude_env.observation import PHASE_NAMES, SENSOR_NAMES, WHEEL_NAMES

from .controller import Controller, fault_columns
from .gains import check_config
from .limits import disturbance_coefficients
from .paper_method import body_field, removal_dipole, takeover_dipole

__all__ = ["LQGDesign", "LQGBaseline", "design_lqg", "disturbance_torque_matrix", "lqg_step",
           "KernelParams", "DISTURBANCE_MODELS", "N_STATES"]

#: Filter state: the plant x (0-5), then two disturbance blocks (constant,
#: oscillator p, oscillator q), N m: on roll (6-8) and on pitch (9-11).
N_STATES = 12
_ROLL_D, _PITCH_D = 6, 9
#: Disturbance models: which body torque each disturbance state exerts.
DISTURBANCE_MODELS = ("roll_pitch", "orthogonal")


def disturbance_torque_matrix(model: str = "roll_pitch") -> np.ndarray:
    """``(3, 6)``: body torque (yaw, roll, pitch) of the disturbance states
    ``(k2, p2, q2, k3, p3, q3)``, N m per N m.

    ``"roll_pitch"``: the roll block's constant and oscillator act on roll,
    the pitch block's on pitch.  ``"orthogonal"``: the roll oscillator
    also exerts ``-q2`` on yaw, the phase that makes its yaw/roll pattern
    orthogonal to the unobservable orbit-rate pair (in which yaw and roll
    torques are equal in size, a quarter period apart: :mod:`baselines.limits`);
    the model then spans the orthogonal complement of the unobservable
    directions and reaches the orthogonal yaw-blind floor on any
    disturbance."""
    if model not in DISTURBANCE_MODELS:
        raise ValueError(f"disturbance_model={model!r}: must be one of {DISTURBANCE_MODELS}")
    d = np.zeros((3, 6))
    d[1, 0] = d[1, 1] = 1.0
    d[2, 3] = d[2, 4] = 1.0
    if model == "orthogonal":
        d[0, 2] = -1.0
    return d


_NEEDED = SENSOR_NAMES + WHEEL_NAMES + PHASE_NAMES

#: The scalars :func:`lqg_step` needs: observation columns (``i_h`` the
#: three momenta's, ``i_valid`` and ``i_wheel_valid`` (3) the optional
#: validity flags', -1 when absent), limits, the removal law and the onboard
#: field model (SI units).
KernelParams = namedtuple("KernelParams", [
    "i_roll", "i_pitch", "i_h", "i_cos_u", "i_sin_u", "i_valid", "i_wheel_valid",
    "removal", "removal_time_constant", "field_strength", "sin_inc", "cos_inc",
    "bias_momentum", "max_wheel_torque", "max_wheel_momentum", "max_dipole", "dt",
])


@dataclass(frozen=True, eq=False)
class LQGDesign:
    """The designed controller (:func:`design_lqg`); arrays in SI units.

    Attributes:
        config: the nominal satellite it was designed for.
        transition, torque_input: ``z_{k+1} = F z_k + G T_k`` over one
            control period, ``T`` the known body torque (N m); (12, 12), (12, 3).
        measurement: ``H`` (2, 12): roll and pitch.
        kalman_gain: steady-state filter gain (12, 2).
        gain_schedule: the time-varying gains of the first steps
            ``(N, 12, 2)``; step ``k >= N`` uses ``kalman_gain``.
        feedback: LQR gain ``K`` (3, 6), wheel torque ``-K x``.
        disturbance_torque: body torque of the disturbance states (3, 6)
            (:func:`disturbance_torque_matrix`); it is also their feed-forward.
        wheel_coupling: body torque per N m s of wheel-momentum deviation
            from nominal (3, 3).
        removal_time_constant: s.
        sigma: earth-sensor noise the filter assumes, rad.
        weights: the design's weights and noise intensities (a record).
    """

    config: SatelliteConfig
    transition: np.ndarray
    torque_input: np.ndarray
    measurement: np.ndarray
    kalman_gain: np.ndarray
    gain_schedule: np.ndarray
    feedback: np.ndarray
    disturbance_torque: np.ndarray
    wheel_coupling: np.ndarray
    removal_time_constant: float
    sigma: float
    weights: dict

    def regulator_poles(self) -> np.ndarray:
        """Discrete closed-loop poles of the LQR on the plant (6)."""
        f, g = self.transition[:6, :6], -self.torque_input[:6]
        return np.linalg.eigvals(f - g @ self.feedback)

    def estimator_poles(self) -> np.ndarray:
        """Discrete poles of the steady-state filter's error dynamics (12)."""
        return np.linalg.eigvals(self.transition @ (np.eye(N_STATES) - self.kalman_gain @ self.measurement))

    def closed_loop_matrix(self) -> np.ndarray:
        """The nominal linear closed loop over one period, state ``(x,
        z_hat)`` (18), no disturbance, as the kernel wires it: filter update,
        ``u = -K x_hat + d_hat``, plant step, filter prediction."""
        f, g, h, l_gain, k = (self.transition, self.torque_input, self.measurement,
                              self.kalman_gain, self.feedback)
        n = N_STATES
        # Posterior z_post = (I - L H) z_prior + L H_plant x.
        post_prior = np.eye(n) - l_gain @ h
        post_x = l_gain @ h[:, :6]
        # Body torque -u = K x_post - d_hat(z_post).
        u_of_post = np.zeros((3, n))
        u_of_post[:, :6] = k
        u_of_post[:, _ROLL_D:] = -self.disturbance_torque
        torque_x = u_of_post @ post_x
        torque_z = u_of_post @ post_prior
        m = np.zeros((6 + n, 6 + n))
        m[:6, :6] = f[:6, :6] + g[:6] @ torque_x
        m[:6, 6:] = g[:6] @ torque_z
        m[6:, :6] = f @ post_x + g @ torque_x
        m[6:, 6:] = f @ post_prior + g @ torque_z
        return m


def _discretise(config: SatelliteConfig, torque_noise: float, disturbance_noise: float,
                disturbance_torque: np.ndarray):
    """``(F, G, H, Qd)`` of the 12-state model (module docstring) with the
    disturbance states acting through ``disturbance_torque`` (3, 6)."""
    lm = linear_model(config)
    w = config.orbit_rate
    n = N_STATES
    a = np.zeros((n, n))
    a[:6, :6] = lm.a
    b = np.zeros((n, 3))
    b[:6] = lm.b_torque
    a[:6, _ROLL_D:] = lm.b_torque @ disturbance_torque
    for start in (_ROLL_D, _PITCH_D):
        a[start + 1, start + 2] = w
        a[start + 2, start + 1] = -w
    h = np.zeros((2, n))
    h[0, 1] = h[1, 2] = 1.0
    dt = config.control_period
    f, g, *_ = scipy.signal.cont2discrete((a, b, h, np.zeros((2, 3))), dt, method="zoh")
    # Van Loan: the exact covariance the continuous white noises leave over one period.
    qc = np.zeros((n, n))
    qc[:6, :6] = torque_noise * lm.b_torque @ lm.b_torque.T
    qc[6:, 6:] = disturbance_noise * np.eye(6)
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n] = -a
    big[:n, n:] = qc
    big[n:, n:] = a.T
    e = scipy.linalg.expm(big * dt)
    qd = e[n:, n:].T @ e[:n, n:]
    return f, g, h, 0.5 * (qd + qd.T)


def _gain_schedule(f, h, p_inf, r, d0, max_steps: int, tolerance: float) -> np.ndarray:
    """Time-varying Kalman gains from the prior covariance ``P_inf + d0``,
    by the closed form of the module docstring, until they are within
    ``tolerance`` (relative, max norm) of the steady-state gain or
    ``max_steps``."""
    n = f.shape[0]
    s_inf = h @ p_inf @ h.T + r
    l_inf = p_inf @ h.T @ np.linalg.inv(s_inf)
    f_bar = f @ (np.eye(n) - l_inf @ h)
    w = scipy.linalg.solve_discrete_lyapunov(f_bar.T, h.T @ np.linalg.solve(s_inf, h))
    gains = []
    power = np.eye(n)
    scale = np.abs(l_inf).max()
    for _ in range(max_steps):
        partial = w - power.T @ w @ power
        p = p_inf + power @ d0 @ np.linalg.solve(np.eye(n) + partial @ d0, power.T)
        p = 0.5 * (p + p.T)
        gain = p @ h.T @ np.linalg.inv(h @ p @ h.T + r)
        if np.abs(gain - l_inf).max() <= tolerance * scale:
            break
        gains.append(gain)
        power = f_bar @ power
    return np.array(gains).reshape(len(gains), n, h.shape[0]), l_inf


def design_lqg(config=None, *, state_weights: Sequence[float] = (1.0, 1.0, 1.0, 3e4, 3e4, 0.0),
               control_weight: float = 1e3, torque_noise: float = 1e-10,
               disturbance_noise: float = 1e-16, measurement_sigma: Optional[float] = None,
               initial_disturbance_sigma: Optional[float] = None, transient_orbits: float = 3.0,
               schedule_tolerance: float = 1e-4, removal_orbits: float = 1.0,
               disturbance_model: str = "roll_pitch") -> LQGDesign:
    """Design the LQG for the nominal ``config`` (default: the paper's satellite).

    Args:
        state_weights: LQR weights on ``(psi1, psi2, psi3, psi1_dot,
            psi2_dot, psi3_dot)`` per second (1/rad^2 s, s/rad^2); the
            per-step weights are these times the control period.
        control_weight: LQR weight per wheel per second, 1/(N m)^2 s.
        torque_noise: intensity of the white torque noise on each axis the
            filter assumes, (N m)^2 s.
        disturbance_noise: random-walk intensity on each disturbance state,
            (N m)^2/s.
        measurement_sigma: earth-sensor 1-sigma noise, rad (default the
            config's); must be > 0.
        initial_disturbance_sigma: prior 1-sigma of each disturbance state,
            N m (default three times the largest configured coefficient,
            or 1e-5 N m without a disturbance).
        transient_orbits: longest span of the time-varying filter, orbits.
        schedule_tolerance: the time-varying gain hands over to the steady
            one once within this relative distance of it.
        removal_orbits: momentum-removal time constant, orbit periods.
        disturbance_model: ``"roll_pitch"`` (default: constant and
            orbit-rate torque on roll and on pitch) or ``"orthogonal"``
            (:func:`disturbance_torque_matrix`).  Both reach the yaw-blind
            floor on the paper's disturbance; on others the first leaves
            ``yaw_blind_floor(split="roll_pitch")``, the second the
            orthogonal floor (:func:`baselines.limits.yaw_blind_floor`).

    The prior of the attitude and rates is the config's initial ranges
    (uniform: sigma = range / sqrt 3).  ``ValueError`` names a bad argument
    or a satellite the method cannot control (:func:`~baselines.gains.check_config`).
    """
    config = check_config(config)
    weights = np.array(state_weights, dtype=float)
    if weights.shape != (6,) or not np.all(np.isfinite(weights)) or np.any(weights < 0):
        raise ValueError(f"state_weights={state_weights!r}: must be six finite numbers >= 0")
    for label, v in (("control_weight", control_weight), ("torque_noise", torque_noise),
                     ("disturbance_noise", disturbance_noise), ("transient_orbits", transient_orbits),
                     ("schedule_tolerance", schedule_tolerance), ("removal_orbits", removal_orbits)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
            raise ValueError(f"{label}={v!r}: must be a finite number > 0")
    sigma = config.earth_sensor_sigma if measurement_sigma is None else measurement_sigma
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float)) or not math.isfinite(sigma) or sigma <= 0:
        raise ValueError(f"measurement_sigma={sigma!r} (default: config.earth_sensor_sigma): a Kalman filter "
                         "needs a finite noise sigma > 0, rad")
    if initial_disturbance_sigma is None:
        largest = float(np.abs(np.array(disturbance_coefficients(config))).max())
        initial_disturbance_sigma = 3.0 * largest if largest > 0.0 else 1e-5
    v = initial_disturbance_sigma
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
        raise ValueError(f"initial_disturbance_sigma={v!r}: must be a finite number > 0, N m")

    dist_torque = disturbance_torque_matrix(disturbance_model)
    dt = config.control_period
    f, g, h, qd = _discretise(config, torque_noise, disturbance_noise, dist_torque)
    r = sigma**2 * np.eye(2)
    try:
        p_inf = scipy.linalg.solve_discrete_are(f.T, h.T, qd, r)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise ValueError(f"no steady-state Kalman filter for this satellite: {e}") from None
    d0 = np.diag([(config.initial_attitude_range**2) / 3.0] * 3 + [(config.initial_rate_range**2) / 3.0] * 3
                 + [float(initial_disturbance_sigma) ** 2] * 6)
    steps = max(1, int(math.ceil(transient_orbits * config.orbit_period / dt)))
    schedule, l_inf = _gain_schedule(f, h, p_inf, r, d0, steps, schedule_tolerance)

    # LQR on the plant: the wheel torque u acts as -u on the body.
    fp, gw = f[:6, :6], -g[:6]
    q = np.diag(weights) * dt
    rw = control_weight * dt * np.eye(3)
    x = scipy.linalg.solve_discrete_are(fp, gw, q, rw)
    k = np.linalg.solve(rw + gw.T @ x @ gw, gw.T @ x @ fp)

    # Body torque of the wheel-momentum deviation: the linear model's
    # constant term is linear in (h1, h2); its derivative, times the inertia.
    lm0 = linear_model(config)
    nominal = np.array(config.nominal_wheel_momentum)
    coupling = np.zeros((3, 3))
    for j in range(3):
        dh = np.zeros(3)
        dh[j] = 1.0
        accel = linear_model(config, wheel_momentum=tuple(nominal + dh)).offset - lm0.offset
        coupling[:, j] = np.array(config.inertia) * accel[3:6]

    design = LQGDesign(
        config=config, transition=f, torque_input=g, measurement=h, kalman_gain=l_inf,
        gain_schedule=np.ascontiguousarray(schedule), feedback=np.ascontiguousarray(k),
        disturbance_torque=dist_torque,
        wheel_coupling=coupling, removal_time_constant=removal_orbits * config.orbit_period,
        sigma=float(sigma),
        weights=dict(state_weights=tuple(float(w) for w in weights), control_weight=float(control_weight),
                     torque_noise=float(torque_noise), disturbance_noise=float(disturbance_noise),
                     initial_disturbance_sigma=float(initial_disturbance_sigma),
                     transient_orbits=float(transient_orbits), schedule_tolerance=float(schedule_tolerance),
                     disturbance_model=disturbance_model),
    )
    for label, poles in (("regulator", design.regulator_poles()), ("estimator", design.estimator_poles())):
        if np.abs(poles).max() >= 1.0:
            raise ValueError(f"the {label} design is not stable for this satellite "
                             f"(largest pole modulus {np.abs(poles).max():.6f})")
    return design


@njit(cache=True)
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@njit(cache=True)
def predict_state(transition, zi, torque_input, torque_prev, i, prior):
    """The filter's prediction over the last period into ``prior``:
    ``transition @ zi + torque_input @ torque_prev[i]`` (the known body
    torque of satellite ``i``, N m).  Explicit loops; compiled."""
    for r in range(transition.shape[0]):
        acc = 0.0
        for c in range(transition.shape[1]):
            acc += transition[r, c] * zi[c]
        for c in range(3):
            acc += torque_input[r, c] * torque_prev[i, c]
        prior[r] = acc


@njit(cache=True)
def propagate_covariance(transition, p, process_noise, tmp):
    """The filter's covariance over one period, in place:
    ``p = transition @ p @ transition.T + process_noise``; ``tmp`` is
    scratch of ``p``'s shape.  Explicit loops; compiled."""
    n = p.shape[0]
    for r in range(n):
        for c in range(n):
            acc = 0.0
            for m in range(n):
                acc += transition[r, m] * p[m, c]
            tmp[r, c] = acc
    for r in range(n):
        for c in range(n):
            acc = process_noise[r, c]
            for m in range(n):
                acc += tmp[r, m] * transition[c, m]
            p[r, c] = acc


@njit(cache=True)
def lqg_step(obs, z, torque_prev, steps, predicted_momentum, transition, torque_input, schedule, kalman_gain,
             feedback, disturbance_torque, coupling, p, action):
    """One control period of the LQG for every satellite.

    ``obs`` ``(n, obs_dim)`` float64 observations (columns in ``p``, a
    :data:`KernelParams`); ``z`` ``(n, 12)`` the filter state (posterior of
    the last step), ``torque_prev`` ``(n, 3)`` the known body torque of the
    last period (N m), ``steps`` ``(n,)`` int64 steps taken and
    ``predicted_momentum`` ``(n, 3)`` each wheel's momentum (N m s) at this
    observation had it executed the last action (kept only with
    wheel-validity flags), all updated in place; the design arrays of
    :class:`LQGDesign`; ``action`` ``(n, 6)`` float32 written with the
    normalised actions.  An earth-sensor outage (flag 0) skips the
    measurement update: the posterior is the prediction.  A failed wheel
    (flag 0) gets no command, its axis goes to the coils
    (:func:`~baselines.paper_method.takeover_dipole`) and the torque it did
    exert is read off its tachometer.  Compiled; plain Python under
    ``NUMBA_DISABLE_JIT=1`` (explicit loops, so both give the same bits).
    """
    n_z = transition.shape[0]
    n_sched = schedule.shape[0]
    dt = p.dt
    tau_max = p.max_wheel_torque
    span = p.max_wheel_momentum
    tracks_wheels = p.i_wheel_valid[0] >= 0 or p.i_wheel_valid[1] >= 0 or p.i_wheel_valid[2] >= 0
    prior = np.empty(n_z)
    wanted = np.empty(3)
    applied = np.empty(3)
    dh = np.empty(3)
    failed = np.zeros(3, dtype=np.bool_)
    for i in range(obs.shape[0]):
        zi = z[i]
        h1, h2, h3 = obs[i, p.i_h[0]], obs[i, p.i_h[1]], obs[i, p.i_h[2]]
        dh[0], dh[1], dh[2] = h1, h2, h3 - p.bias_momentum
        any_failed = False
        for a in range(3):
            failed[a] = p.i_wheel_valid[a] >= 0 and obs[i, p.i_wheel_valid[a]] < 0.5
            if failed[a]:
                any_failed = True
                # The torque a failed wheel did not give (its tachometer
                # against the last action's prediction) the body did not feel.
                torque_prev[i, a] += (predicted_momentum[i, a] - obs[i, p.i_h[a]]) / dt
        # Prediction over the last period with the torque known to have acted.
        if steps[i] > 0:
            predict_state(transition, zi, torque_input, torque_prev, i, prior)
        else:
            for r in range(n_z):
                prior[r] = zi[r]
        # Measurement update (time-varying gain over the first steps); none
        # during an earth-sensor outage.
        k = steps[i]
        if p.i_valid < 0 or obs[i, p.i_valid] >= 0.5:
            e_roll = obs[i, p.i_roll] - prior[1]
            e_pitch = obs[i, p.i_pitch] - prior[2]
            for r in range(n_z):
                if k < n_sched:
                    zi[r] = prior[r] + schedule[k, r, 0] * e_roll + schedule[k, r, 1] * e_pitch
                else:
                    zi[r] = prior[r] + kalman_gain[r, 0] * e_roll + kalman_gain[r, 1] * e_pitch
        else:
            for r in range(n_z):
                zi[r] = prior[r]

        # Coil dipole and its torque, from the onboard field and the
        # estimate; the removal acts on the healthy wheels' momentum only.
        m1 = m2 = m3 = 0.0
        tc1 = tc2 = tc3 = 0.0
        bo1 = bo2 = bo3 = 0.0
        if p.removal or any_failed:
            bo1, bo2, bo3 = dipole_field(p.field_strength, p.sin_inc, p.cos_inc,
                                         obs[i, p.i_cos_u], obs[i, p.i_sin_u])
        if p.removal:
            m1, m2, m3, tc1, tc2, tc3 = removal_dipole(
                0.0 if failed[0] else h1, 0.0 if failed[1] else h2, p.bias_momentum if failed[2] else h3,
                p.bias_momentum, zi[0], zi[1], zi[2], bo1, bo2, bo3, p.removal_time_constant, p.max_dipole)
        # Wheel torque: LQR on the plant estimate plus the feed-forward of
        # the estimated disturbance, the wheels' gyroscopic torque and the
        # coil torque.
        for a in range(3):
            acc = 0.0
            for c in range(6):
                acc -= feedback[a, c] * zi[c]
            for c in range(6):
                acc += disturbance_torque[a, c] * zi[_ROLL_D + c]
            for c in range(3):
                acc += coupling[a, c] * dh[c]
            wanted[a] = acc
        if any_failed:
            # The coils take what the law wants of the failed wheels; the
            # healthy ones absorb the whole coil torque.
            fb1, fb2, fb3 = body_field(bo1, bo2, bo3, zi[0], zi[1], zi[2])
            m1, m2, m3, tc1, tc2, tc3 = takeover_dipole(
                wanted[0] + tc1, wanted[1] + tc2, wanted[2] + tc3, failed[0], failed[1], failed[2],
                m1, m2, m3, fb1, fb2, fb3, p.max_dipole)
        wanted[0] += tc1
        wanted[1] += tc2
        wanted[2] += tc3
        # What the simulator will apply: the torque rating of the normalised
        # action, then the momentum limits over the period; nothing on a
        # failed wheel.
        applied[0] = limit_wheel_torque(_clip(wanted[0] / tau_max, -1.0, 1.0) * tau_max, h1, 0.0, span, dt)
        applied[1] = limit_wheel_torque(_clip(wanted[1] / tau_max, -1.0, 1.0) * tau_max, h2, 0.0, span, dt)
        applied[2] = limit_wheel_torque(_clip(wanted[2] / tau_max, -1.0, 1.0) * tau_max, h3,
                                        p.bias_momentum, span, dt)
        for a in range(3):
            if failed[a]:
                applied[a] = 0.0
        # The body torque known onboard for the next prediction.
        for a in range(3):
            acc = -applied[a]
            for c in range(3):
                acc += coupling[a, c] * dh[c]
            torque_prev[i, a] = acc
        torque_prev[i, 0] += tc1
        torque_prev[i, 1] += tc2
        torque_prev[i, 2] += tc3
        if tracks_wheels:
            for a in range(3):
                predicted_momentum[i, a] = obs[i, p.i_h[a]] + dt * applied[a]
        steps[i] = k + 1

        for a in range(3):
            action[i, a] = _clip(applied[a] / tau_max, -1.0, 1.0)
        action[i, 3] = _clip(m1 / p.max_dipole, -1.0, 1.0)
        action[i, 4] = _clip(m2 / p.max_dipole, -1.0, 1.0)
        action[i, 5] = _clip(m3 / p.max_dipole, -1.0, 1.0)


class LQGBaseline(Controller):
    """LQG reference controller for ``n`` satellites without a yaw sensor
    (module docstring).

    Args:
        config: the controller's nominal satellite (default: the paper's);
            it may differ from the simulated one.
        design: an :class:`LQGDesign` (default: :func:`design_lqg` of
            ``config``); its config wins over ``config``.
        observation_names: the environment's ``observation_names``
            (default: ``EarthPointing-v0``'s); inputs are read by name.
        momentum_removal: remove wheel momentum with the coils (default).
        name: label in reports.

    ``act`` returns float32 actions in ``[-1, 1]``: wheel torques over
    ``max_wheel_torque`` and dipoles over ``max_dipole`` of the nominal config.
    With the validity flags in ``observation_names``
    (:data:`~sat_attitude_env.observation.VALIDITY_NAMES`) it predicts
    through earth-sensor outages and flies a failed wheel's axis on the
    coils (module docstring, "Faults").
    """

    name = "LQGBaseline"
    #: The environment id this controller is meant for.
    env_id = ENV_ID

    def __init__(self, config=None, design: Optional[LQGDesign] = None, *,
                 observation_names: Optional[Sequence[str]] = None, momentum_removal: bool = True,
                 name: Optional[str] = None):
        if design is None:
            design = design_lqg(config)
        if not isinstance(design, LQGDesign):
            raise ValueError(f"design must be an LQGDesign or None, got {type(design).__name__}")
        if not isinstance(momentum_removal, bool):
            raise ValueError(f"momentum_removal={momentum_removal!r}: must be True or False")
        self.design = design
        self.config = cfg = design.config
        self.momentum_removal = momentum_removal
        if name is not None:
            self.name = str(name)
        ix = self._read_columns(observation_names, _NEEDED)
        i_valid, i_wheel_valid = fault_columns(self.observation_names)
        self._tracks_wheels = max(i_wheel_valid) >= 0
        inclination = math.radians(cfg.inclination_deg)
        self._params = KernelParams(
            i_roll=ix["roll_measured"], i_pitch=ix["pitch_measured"],
            i_h=(ix["wheel_momentum_1"], ix["wheel_momentum_2"], ix["wheel_momentum_3"]),
            i_cos_u=ix["cos_orbit_phase"], i_sin_u=ix["sin_orbit_phase"], i_valid=i_valid,
            i_wheel_valid=i_wheel_valid, removal=momentum_removal,
            removal_time_constant=float(design.removal_time_constant),
            # The onboard field model is the non-tilted dipole: it needs only
            # the orbit phase the observation carries.
            field_strength=cfg.earth_magnetic_moment / cfg.orbit_radius**3,
            sin_inc=math.sin(inclination), cos_inc=math.cos(inclination),
            bias_momentum=float(cfg.bias_momentum), max_wheel_torque=float(cfg.max_wheel_torque),
            max_wheel_momentum=float(cfg.max_wheel_momentum), max_dipole=float(cfg.max_dipole),
            dt=float(cfg.control_period))
        self._arrays = tuple(np.ascontiguousarray(x, dtype=np.float64) for x in (
            design.transition, design.torque_input, design.gain_schedule, design.kalman_gain,
            design.feedback, design.disturbance_torque, design.wheel_coupling))
        self.reset()

    # Policy protocol

    def _reset(self, n: int) -> None:
        self._z = np.zeros((n, N_STATES))
        self._torque = np.zeros((n, 3))
        self._step_counts = np.zeros(n, dtype=np.int64)
        self._predicted_momentum = np.zeros((n, 3))

    def diagnostics(self) -> dict:
        """The filter's estimates after the last observation, ``(n,)``
        arrays: ``yaw_estimate``, ``roll_estimate``, ``pitch_estimate``
        (rad), their ``*_rate_estimate`` (rad/s), and
        ``disturbance_estimate`` ``(n, 3)``, the body-frame disturbance
        torque (N m) on yaw, roll and pitch as the disturbance model
        explains it (its yaw part is 0 in the ``roll_pitch`` model; the
        unobservable part of the disturbance is never in it)."""
        z = self._z
        dist = z[:, _ROLL_D:] @ self.design.disturbance_torque.T
        return {
            "yaw_estimate": z[:, 0].copy(), "roll_estimate": z[:, 1].copy(), "pitch_estimate": z[:, 2].copy(),
            "yaw_rate_estimate": z[:, 3].copy(), "roll_rate_estimate": z[:, 4].copy(),
            "pitch_rate_estimate": z[:, 5].copy(), "disturbance_estimate": dist,
        }

    def yaw_estimate(self) -> np.ndarray:
        """The current yaw estimates, ``(n,)`` rad, without a copy: a
        read-only view of the filter state, valid until the next
        :meth:`act` or :meth:`reset` (``diagnostics()["yaw_estimate"]`` is
        the copy)."""
        view = self._z[:, 0]
        view.flags.writeable = False
        return view

    def _act(self, obs: np.ndarray) -> np.ndarray:
        action = np.empty((obs.shape[0], 6), dtype=np.float32)
        lqg_step(obs, self._z, self._torque, self._step_counts, self._predicted_momentum, *self._arrays,
                 self._params, action)
        return action

    def _absorb_wheel_torque(self, torque: np.ndarray) -> None:
        # The known body torque is -(applied wheel torque) + gyroscopic and
        # coil terms (lqg_step): the filter's next prediction uses it.  A
        # failed wheel's torque is read off its tachometer against the
        # predicted momentum, which moves with the command, so the two
        # cancel on it.
        self._torque -= torque
        if self._tracks_wheels:
            self._predicted_momentum += self.config.control_period * torque
