"""Active magnetic sensing: the LQG of :mod:`baselines.lqg` with a coil
dither that makes yaw visible (docs/physics.md, active sensing).

With ``B_b ~ B_o - psi x B_o`` the coil torque is ``m x B_o + N psi``,
``N = B_o m^T - (m . B_o) I`` (:func:`bilinear_coil_matrix`).  The yaw
column of ``N`` is ``(-(m2 B2 + m3 B3), m1 B2, m1 B3)``: a known dipole on
the radial coil ``m1`` turns yaw into roll and pitch torques, which the
earth sensor sees.  :class:`LQGDitherBaseline` drives a slow square wave on
``m1`` on top of the paper's momentum removal and estimates yaw from the
response:

* **Model.** The linear model of docs/physics.md §4 rebuilt every step at
  the measured wheel momenta (the ``h(t)`` terms), plus the bilinear coil
  term ``N(t) psi`` of the dipole commanded for the period and the onboard
  field, plus a constant and an orbit-rate torque ``(k, p, q)`` on every
  axis, the yaw modes included (15 states).  Without the dither the three
  yaw modes are unobservable (:mod:`baselines.limits`); with it they are
  not.  Discretised each step by a fourth-order Taylor series of the
  matrix exponential (the fastest mode turns 0.013 rad per 1-s step, so the
  truncation is ~3e-10 of an entry).
* **Filter.** A time-varying Kalman filter (the covariance propagated
  every step, never a steady gain: the model is time-varying), with
  process noise far below the LQG's (the yaw signal is small: see the
  class's arguments).
* **Control.** The LQR of :func:`~baselines.lqg.design_lqg` on the
  estimated plant state, plus the feed-forward of the estimated
  disturbance on all three axes, of the wheels' gyroscopic torque and of
  the coil torque ``m x B_o + N psi_hat``.
* **Coils.** The paper's momentum-removal law
  (:func:`~baselines.paper.removal_dipole`), plus ``+-dither_amplitude`` on
  the ``dither_axis`` coil, a square wave of ``dither_period`` starting
  positive, clipped to ``max_dipole``.

It needs the field: the onboard model is the config's non-tilted dipole.
An error in that model looks like yaw (a field-direction error about the
local vertical is exactly the constant-yaw mode), so this controller is a
demonstration of what exact field knowledge buys, not a flight design.
The per-step work is one compiled kernel (:func:`dither_step`) looping over
the satellites, as for the LQG.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
import scipy.linalg
from numba import njit

from sat_attitude_env import ENV_ID
from sat_attitude_env.dynamics import limit_wheel_torque
from sat_attitude_env.field import dipole_field

from .gains import check_config
from .limits import disturbance_coefficients
from .lqg import design_lqg, predict_state, propagate_covariance
from .paper import observation_batch, observation_columns, removal_dipole, validate_wheel_action

__all__ = ["LQGDitherBaseline", "bilinear_coil_matrix", "dither_dipole", "dither_step", "N_STATES"]

#: Filter state: the plant x (0-5), then (constant, oscillator p, q) torque,
#: N m, on yaw (6-8), roll (9-11) and pitch (12-14).
N_STATES = 15
_D = 6

_NEEDED = ("roll_measured", "pitch_measured", "wheel_momentum_1", "wheel_momentum_2",
           "wheel_momentum_3", "cos_orbit_phase", "sin_orbit_phase")


def bilinear_coil_matrix(m, b_o) -> np.ndarray:
    """``N = B_o m^T - (m . B_o) I`` (``(..., 3, 3)``, N m/rad): the coil
    torque is ``m x B_o + N psi`` to first order in the attitude ``psi``
    (yaw, roll, pitch; rad).  ``m`` dipole (A m^2), ``b_o`` orbit-frame
    field (T), both ``(..., 3)``."""
    m, b_o = np.asarray(m, dtype=float), np.asarray(b_o, dtype=float)
    dot = np.sum(m * b_o, axis=-1)
    return b_o[..., :, None] * m[..., None, :] - dot[..., None, None] * np.eye(3)


def dither_dipole(t, amplitude: float, period: float) -> np.ndarray:
    """The square-wave dither at time ``t`` (s) since the controller
    started: ``+amplitude`` (A m^2) over the first half of each ``period``
    (s), ``-amplitude`` over the second."""
    phase = np.mod(np.asarray(t, dtype=float), period)
    return np.where(phase < 0.5 * period, amplitude, -amplitude)


@njit(cache=True)
def continuous_into(base, coefficients, h1, h2, h3, coil, out):
    """Write into ``out`` (15, 15) the continuous state matrix of the filter
    model: ``base`` (the disturbance states, their oscillators and their
    torque), plus the plant of docs/physics.md §4 at wheel momenta ``h``
    (N m s), plus the bilinear coil matrix ``coil`` (3, 3) over the inertia.
    ``coefficients`` is ``(A, B, C, Omega, gravity gradient 1/0)``.
    Compiled."""
    a, b, c, w, gg = coefficients[0], coefficients[1], coefficients[2], coefficients[3], coefficients[4]
    for r in range(N_STATES):
        for k in range(N_STATES):
            out[r, k] = base[r, k]
    for j in range(3):
        out[j, 3 + j] = 1.0
    out[3, 0] = -((c - b) * w * w + w * h3) / a
    out[3, 4] = -((c - a - b) * w + h3) / a
    out[3, 5] = h2 / a
    out[4, 1] = -((3.0 * gg + 1.0) * (c - a) * w * w + w * h3) / b
    out[4, 3] = -((a + b - c) * w - h3) / b
    out[4, 5] = -h1 / b
    out[5, 2] = -3.0 * gg * w * w * (b - a) / c
    out[5, 3] = -h2 / c
    out[5, 0] = w * h1 / c
    out[5, 1] = w * h2 / c
    out[5, 4] = h1 / c
    inertia = (a, b, c)
    for r in range(3):
        for k in range(3):
            out[3 + r, k] += coil[r, k] / inertia[r]


@njit(cache=True)
def _horner_step(ac, inner, dt, order, out):
    """One Horner step of the exponential series: ``out = I + ac @ inner
    dt / order`` (``order`` 1 leaves ``dt`` exact).  Compiled."""
    n = ac.shape[0]
    for r in range(n):
        for k in range(n):
            acc = 0.0
            for j in range(n):
                acc += ac[r, j] * inner[j, k]
            out[r, k] = acc * dt / order + (1.0 if r == k else 0.0)


@njit(cache=True)
def discretise_into(ac, dt, inertia, f, g, work):
    """``F`` (15, 15) and ``G`` (15, 3) over ``dt`` (s) of the continuous
    ``ac``, the known body torque entering the rate rows over ``inertia``
    (kg m^2): the matrix exponential and its integral by their Taylor
    series to fourth order (Horner); the fastest mode turns ~0.013 rad per
    1-s step, so the fifth-order terms are ~3e-10.  Hand-written rather
    than ``scipy.linalg.expm`` because it runs every step inside the
    compiled kernel.  ``work`` (3, 15, 15) is scratch.  Compiled."""
    n = ac.shape[0]
    t1, t2, psi = work[0], work[1], work[2]
    for r in range(n):
        for k in range(n):
            t1[r, k] = ac[r, k] * dt / 4.0 + (1.0 if r == k else 0.0)
    _horner_step(ac, t1, dt, 3.0, t2)
    _horner_step(ac, t2, dt, 2.0, psi)
    _horner_step(ac, psi, dt, 1.0, f)
    for r in range(n):
        for a in range(3):
            g[r, a] = psi[r, 3 + a] * dt / inertia[a]


@njit(cache=True)
def _clip(x, lo, hi):
    return min(max(x, lo), hi)


@njit(cache=True)
def dither_step(obs, z, cov, f, g, torque_prev, steps, onboard, base, coefficients, feedback, coupling, qd,
                columns, scalars, action):
    """One control period of :class:`LQGDitherBaseline` for every satellite.

    ``obs`` ``(n, obs_dim)`` float64, read at ``columns`` (roll, pitch,
    h1, h2, h3, cos u, sin u); updated in place: the filter state ``z``
    ``(n, 15)`` and covariance ``cov`` ``(n, 15, 15)`` (posterior of the
    last step), the last period's model ``f`` ``(n, 15, 15)``, ``g`` ``(n,
    15, 3)`` and known body torque ``torque_prev`` ``(n, 3)`` (N m), and
    ``steps`` ``(n,)``.  ``onboard`` ``(n, 3)``: each satellite's onboard
    dipole (strength T, sin i, cos i).  ``scalars``: sigma^2 (rad^2),
    bias (N m s), removal time constant (s), max dipole (A m^2), max wheel
    torque (N m), max wheel momentum (N m s), dt (s), cos and sin of half
    a period's orbit turn, dither amplitude (A m^2), period (s), axis.
    ``action`` ``(n, 6)`` float32 is written.  Compiled; plain Python under
    ``NUMBA_DISABLE_JIT=1``."""
    n_z = N_STATES
    r_meas, bias, removal_tc, max_dipole, tau_max, span, dt, c_half, s_half, amp, period, axis = (
        scalars[0], scalars[1], scalars[2], scalars[3], scalars[4], scalars[5], scalars[6], scalars[7],
        scalars[8], scalars[9], scalars[10], int(scalars[11]))
    inertia = (coefficients[0], coefficients[1], coefficients[2])
    prior = np.empty(n_z)
    tmp = np.empty((n_z, n_z))
    gain = np.empty((n_z, 2))
    m = np.empty(3)
    coil = np.empty((3, 3))
    dh = np.empty(3)
    applied = np.empty(3)
    ac = np.empty((n_z, n_z))
    work = np.empty((3, n_z, n_z))
    for i in range(obs.shape[0]):
        zi, p, fi, gi = z[i], cov[i], f[i], g[i]
        # Prediction over the last period with the torque known to have acted.
        if steps[i] > 0:
            predict_state(fi, zi, gi, torque_prev, i, prior)
            propagate_covariance(fi, p, qd, tmp)
            for r in range(n_z):
                zi[r] = prior[r]
        # Measurement update of roll and pitch, Joseph form.
        s11, s12, s22 = p[1, 1] + r_meas, p[1, 2], p[2, 2] + r_meas
        det = s11 * s22 - s12 * s12
        for r in range(n_z):
            gain[r, 0] = (p[r, 1] * s22 - p[r, 2] * s12) / det
            gain[r, 1] = (p[r, 2] * s11 - p[r, 1] * s12) / det
        e_roll = obs[i, columns[0]] - zi[1]
        e_pitch = obs[i, columns[1]] - zi[2]
        for r in range(n_z):
            zi[r] += gain[r, 0] * e_roll + gain[r, 1] * e_pitch
        for r in range(n_z):
            for k in range(n_z):
                tmp[r, k] = p[r, k] - gain[r, 0] * p[1, k] - gain[r, 1] * p[2, k]
        for r in range(n_z):
            for k in range(n_z):
                p[r, k] = (tmp[r, k] - tmp[r, 1] * gain[k, 0] - tmp[r, 2] * gain[k, 1]
                           + r_meas * (gain[r, 0] * gain[k, 0] + gain[r, 1] * gain[k, 1]))
        for r in range(n_z):
            for k in range(r + 1, n_z):
                v = 0.5 * (p[r, k] + p[k, r])
                p[r, k] = v
                p[k, r] = v

        h1, h2, h3 = obs[i, columns[2]], obs[i, columns[3]], obs[i, columns[4]]
        dh[0], dh[1], dh[2] = h1, h2, h3 - bias
        # The field at the middle of the coming period: its mean over the
        # period to second order.  At the period's start the coil torque of
        # a 25 A m^2 dither would be off by ~2e-7 N m (the field turns by
        # Omega dt / 2), the size of the torque of 5e-4 rad of yaw.
        cos_u, sin_u = obs[i, columns[5]], obs[i, columns[6]]
        bo1, bo2, bo3 = dipole_field(onboard[i, 0], onboard[i, 1], onboard[i, 2],
                                     cos_u * c_half - sin_u * s_half, sin_u * c_half + cos_u * s_half)
        m[0], m[1], m[2], _, _, _ = removal_dipole(h1, h2, h3, bias, zi[0], zi[1], zi[2], bo1, bo2, bo3,
                                                   removal_tc, max_dipole)
        t = steps[i] * dt
        phase = t - period * math.floor(t / period)
        m[axis] += amp if phase < 0.5 * period else -amp
        for k in range(3):
            m[k] = _clip(m[k], -max_dipole, max_dipole)
        # Coil torque m x B_o + N psi, N = B_o m^T - (m . B_o) I.
        dot = m[0] * bo1 + m[1] * bo2 + m[2] * bo3
        bo = (bo1, bo2, bo3)
        for r in range(3):
            for k in range(3):
                coil[r, k] = bo[r] * m[k] - (dot if r == k else 0.0)
        tc = (m[1] * bo3 - m[2] * bo2, m[2] * bo1 - m[0] * bo3, m[0] * bo2 - m[1] * bo1)
        for a in range(3):
            gyro = 0.0
            for k in range(3):
                gyro += coupling[a, k] * dh[k]
            acc = zi[_D + 3 * a] + zi[_D + 3 * a + 1] + gyro + tc[a]
            for k in range(6):
                acc -= feedback[a, k] * zi[k]
            for k in range(3):
                acc += coil[a, k] * zi[k]
            nominal = bias if a == 2 else 0.0
            h_a = h1 if a == 0 else (h2 if a == 1 else h3)
            applied[a] = limit_wheel_torque(_clip(acc / tau_max, -1.0, 1.0) * tau_max, h_a, nominal, span, dt)
            # The known torque of the coming period (the N psi part is in the model).
            torque_prev[i, a] = -applied[a] + gyro + tc[a]
        continuous_into(base, coefficients, h1, h2, h3, coil, ac)
        discretise_into(ac, dt, inertia, fi, gi, work)
        steps[i] += 1
        for a in range(3):
            action[i, a] = _clip(applied[a] / tau_max, -1.0, 1.0)
            action[i, 3 + a] = _clip(m[a] / max_dipole, -1.0, 1.0)


class LQGDitherBaseline:
    """The dither controller for ``n`` satellites without a yaw sensor
    (module docstring).

    Args:
        config: the nominal satellite (default: the paper's); its field
            (``earth_magnetic_moment``, ``inclination_deg``) is the onboard
            model.
        observation_names: the environment's ``observation_names``.
        name: label in reports.
        dither_amplitude: A m^2 (> 0, at most ``max_dipole``).
        dither_period: s (> 0).
        dither_axis: coil of the dither, 0 (radial, default), 1 or 2.
        torque_noise, disturbance_noise: the filter's white torque noise per
            axis, (N m)^2 s, and random walk of each disturbance state,
            (N m)^2/s.  Chosen below the signal the filter must resolve: a
            1e-4 rad yaw under 25 A m^2 gives ~1e-8 N m of torque, and
            ``1e-13`` averages to ~1e-8 N m over a 1000-s half period;
            ``1e-18`` lets a disturbance state wander ~1e-7 N m in an orbit
            (the simulated disturbance does not wander at all).  With the
            LQG's ``1e-10`` and ``1e-16`` the white torque noise of a half
            period exceeds the yaw signal (docs/physics.md §8).
        field_error: for fragility studies, an onboard field model that is
            wrong: ``(n, 2)`` per satellite of the batch, the factor on the
            dipole strength and the offset of the inclination (degrees) the
            onboard model uses; the batch must then have ``n`` satellites.
            ``None`` (default): the config's dipole.

    ``act`` returns float32 actions in ``[-1, 1]``.
    """

    name = "LQGDitherBaseline"
    env_id = ENV_ID

    def __init__(self, config=None, *, observation_names: Optional[Sequence[str]] = None,
                 name: Optional[str] = None, dither_amplitude: float = 25.0, dither_period: float = 2000.0,
                 dither_axis: int = 0, torque_noise: float = 1e-13, disturbance_noise: float = 1e-18,
                 field_error=None):
        cfg = check_config(config)
        for label, v in (("dither_amplitude", dither_amplitude), ("dither_period", dither_period),
                         ("torque_noise", torque_noise), ("disturbance_noise", disturbance_noise)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise ValueError(f"{label}={v!r}: must be a finite number > 0")
        if dither_amplitude > cfg.max_dipole:
            raise ValueError(f"dither_amplitude={dither_amplitude!r} A m^2 exceeds max_dipole={cfg.max_dipole}")
        if dither_axis not in (0, 1, 2) or isinstance(dither_axis, bool):
            raise ValueError(f"dither_axis={dither_axis!r}: must be 0, 1 or 2")
        if name is not None:
            self.name = str(name)
        self.config = cfg
        self.dither_amplitude, self.dither_period, self.dither_axis = (
            float(dither_amplitude), float(dither_period), int(dither_axis))
        self.observation_names, self._ix = observation_columns(observation_names, _NEEDED)
        self.obs_dim = len(self.observation_names)
        lqg = design_lqg(cfg, torque_noise=torque_noise, disturbance_noise=disturbance_noise)
        self.feedback = lqg.feedback
        self.coupling = lqg.wheel_coupling
        self.removal_time_constant = lqg.removal_time_constant
        if field_error is not None:
            field_error = np.array(field_error, dtype=float)
            if field_error.ndim != 2 or field_error.shape[1] != 2 or not np.all(np.isfinite(field_error)):
                raise ValueError(f"field_error of shape {field_error.shape}: must be finite (n, 2) "
                                 "(strength factor, inclination offset in degrees)")
            if np.any(field_error[:, 0] <= 0.0):
                raise ValueError(f"field_error strength factors {field_error[:, 0].tolist()} must be > 0")
        self.field_error = field_error
        half = 0.5 * cfg.orbit_rate * cfg.control_period
        n = N_STATES
        inv = 1.0 / np.array(cfg.inertia)
        # The constant part of the continuous model: disturbance states and their oscillators.
        base = np.zeros((n, n))
        for j in range(3):
            start = _D + 3 * j
            base[3 + j, start] = base[3 + j, start + 1] = inv[j]
            base[start + 1, start + 2] = cfg.orbit_rate
            base[start + 2, start + 1] = -cfg.orbit_rate
        self._base = base
        self._coefficients = np.array(list(cfg.inertia) + [cfg.orbit_rate, 1.0 if cfg.gravity_gradient else 0.0])
        if not cfg.earth_sensor_sigma > 0.0:
            raise ValueError("config.earth_sensor_sigma must be > 0 for the Kalman filter")
        # Process noise over one period (Van Loan) on the nominal model.
        a0 = self.continuous_model(np.array([cfg.nominal_wheel_momentum]), np.zeros((1, 3, 3)))[0]
        qc = np.zeros((n, n))
        qc[3:6, 3:6] = torque_noise * np.diag(inv**2)
        qc[_D:, _D:] = disturbance_noise * np.eye(9)
        big = np.zeros((2 * n, 2 * n))
        big[:n, :n], big[:n, n:], big[n:, n:] = -a0, qc, a0.T
        e = scipy.linalg.expm(big * cfg.control_period)
        qd = e[n:, n:].T @ e[:n, n:]
        self._qd = 0.5 * (qd + qd.T)
        largest = float(np.abs(np.array(disturbance_coefficients(cfg))).max())
        dist_sigma = 3.0 * largest if largest > 0.0 else 1e-5
        self._p0 = np.diag([cfg.initial_attitude_range**2 / 3.0] * 3 + [cfg.initial_rate_range**2 / 3.0] * 3
                           + [dist_sigma**2] * 9)
        self._columns = np.array([self._ix[k] for k in _NEEDED], dtype=np.int64)
        self._scalars = np.array([cfg.earth_sensor_sigma**2, cfg.bias_momentum, self.removal_time_constant,
                                  cfg.max_dipole, cfg.max_wheel_torque, cfg.max_wheel_momentum, cfg.control_period,
                                  math.cos(half), math.sin(half), self.dither_amplitude, self.dither_period,
                                  float(self.dither_axis)])
        self._feedback = np.ascontiguousarray(self.feedback, dtype=np.float64)
        self._coupling = np.ascontiguousarray(self.coupling, dtype=np.float64)
        self.reset(num_envs=1 if field_error is None else len(field_error))

    def continuous_model(self, h, coil) -> np.ndarray:
        """``(n, 15, 15)`` continuous state matrix at wheel momenta ``h``
        ``(n, 3)`` (N m s) with the bilinear coil matrices ``coil`` ``(n, 3,
        3)`` (:func:`continuous_into`)."""
        h, coil = np.asarray(h, dtype=float), np.ascontiguousarray(coil, dtype=float)
        out = np.empty((h.shape[0], N_STATES, N_STATES))
        for i in range(h.shape[0]):
            continuous_into(self._base, self._coefficients, h[i, 0], h[i, 1], h[i, 2], coil[i], out[i])
        return out

    def discrete_model(self, a):
        """``(F, G)`` over one control period of the continuous ``a`` ``(n,
        15, 15)`` (:func:`discretise_into`)."""
        n = a.shape[0]
        f, g = np.empty((n, N_STATES, N_STATES)), np.empty((n, N_STATES, 3))
        work = np.empty((3, N_STATES, N_STATES))
        inertia = tuple(float(x) for x in self.config.inertia)
        for i in range(n):
            discretise_into(np.ascontiguousarray(a[i]), self.config.control_period, inertia, f[i], g[i], work)
        return f, g

    # Policy protocol

    def reset(self, seed: Optional[int] = None, num_envs: int = 1) -> None:
        """Clear every internal state for ``num_envs`` satellites (``seed``
        is accepted for the protocol; the controller draws nothing)."""
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be an integer >= 1")
        self._n = n = int(num_envs)
        self._z = np.zeros((n, N_STATES))
        self._p = np.broadcast_to(self._p0, (n, N_STATES, N_STATES)).copy()
        self._f = np.zeros((n, N_STATES, N_STATES))
        self._g = np.zeros((n, N_STATES, 3))
        self._torque = np.zeros((n, 3))
        self._step_counts = np.zeros(n, dtype=np.int64)
        self._wheel_action = np.zeros((n, 3))
        cfg = self.config
        strength = np.full(n, cfg.earth_magnetic_moment / cfg.orbit_radius**3)
        inc = np.full(n, math.radians(cfg.inclination_deg))
        if self.field_error is not None:
            if len(self.field_error) != n:
                raise ValueError(f"field_error has {len(self.field_error)} rows for a batch of {n} satellites")
            strength = strength * self.field_error[:, 0]
            inc = inc + np.radians(self.field_error[:, 1])
        self._onboard = np.ascontiguousarray(np.stack([strength, np.sin(inc), np.cos(inc)], axis=1))

    def diagnostics(self) -> dict:
        """The filter's estimates after the last observation, ``(n,)``:
        ``yaw_estimate``, ``roll_estimate``, ``pitch_estimate`` (rad), their
        ``*_rate_estimate`` (rad/s), ``disturbance_estimate`` ``(n, 3)``
        (N m, body yaw, roll, pitch) and ``yaw_sigma`` (rad, the filter's
        1-sigma of yaw)."""
        z = self._z
        dist = z[:, _D::3] + z[:, _D + 1::3]
        return {
            "yaw_estimate": z[:, 0].copy(), "roll_estimate": z[:, 1].copy(), "pitch_estimate": z[:, 2].copy(),
            "yaw_rate_estimate": z[:, 3].copy(), "roll_rate_estimate": z[:, 4].copy(),
            "pitch_rate_estimate": z[:, 5].copy(), "disturbance_estimate": dist,
            "yaw_sigma": np.sqrt(self._p[:, 0, 0]),
        }

    def yaw_estimate(self) -> np.ndarray:
        return self._z[:, 0]

    def act(self, observation) -> np.ndarray:
        """Normalised actions ``(n, 6)`` for observations ``(n, obs_dim)``
        (or ``(6,)`` for ``(obs_dim,)``)."""
        obs, batched = observation_batch(self, observation, bool(self._step_counts.any()))
        action = np.empty((obs.shape[0], 6), dtype=np.float32)
        dither_step(obs, self._z, self._p, self._f, self._g, self._torque, self._step_counts, self._onboard,
                    self._base, self._coefficients, self._feedback, self._coupling, self._qd, self._columns,
                    self._scalars, action)
        self._wheel_action = action[:, :3].astype(np.float64)
        return action if batched else action[0]

    def set_executed_wheel_action(self, wheel_action) -> None:
        """As :meth:`baselines.lqg.LQGBaseline.set_executed_wheel_action`:
        the filter's next prediction uses the wheel action the satellites
        executed instead of the one ``act`` returned."""
        wheel_action = validate_wheel_action(wheel_action, self._n)
        if not self._step_counts.all():
            raise ValueError("set_executed_wheel_action before act(): no period has been decided")
        executed = np.clip(wheel_action, -1.0, 1.0)
        self._torque -= (executed - self._wheel_action) * self.config.max_wheel_torque
        self._wheel_action = executed
