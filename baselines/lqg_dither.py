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
  truncation is ~1e-10).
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
Plain numpy, batched over the satellites (not compiled: ~0.2 ms a step).
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np
import scipy.linalg

from sat_attitude_env import ENV_ID
from sat_attitude_env.dynamics import limit_wheel_torque
from sat_attitude_env.field import dipole_field
from sat_attitude_env.linear import linear_coefficients

from .gains import check_config
from .limits import disturbance_coefficients
from .lqg import design_lqg
from .paper import observation_batch, observation_columns, removal_dipole, validate_wheel_action

__all__ = ["LQGDitherBaseline", "bilinear_coil_matrix", "dither_dipole", "plant_matrices", "N_STATES"]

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


def plant_matrices(config, wheel_momentum) -> np.ndarray:
    """``(n, 6, 6)``: the state matrix ``a`` of
    :func:`sat_attitude_env.linear.linear_model` at each of the ``(n, 3)``
    measured wheel momenta (N m s), for the config's inertia, vectorised."""
    h = np.asarray(wheel_momentum, dtype=float)
    k = linear_coefficients(config)
    a, b, c, w = k["A"], k["B"], k["C"], k["Omega"]
    gg = 1.0 if config.gravity_gradient else 0.0
    h1, h2, hp = h[:, 0], h[:, 1], h[:, 2]
    m = np.zeros((h.shape[0], 6, 6))
    m[:, 0:3, 3:6] = np.eye(3)
    m[:, 3, 0] = -((c - b) * w * w + w * hp) / a
    m[:, 3, 4] = -((c - a - b) * w + hp) / a
    m[:, 3, 5] = h2 / a
    m[:, 4, 1] = -((3.0 * gg + 1.0) * (c - a) * w * w + w * hp) / b
    m[:, 4, 3] = -((a + b - c) * w - hp) / b
    m[:, 4, 5] = -h1 / b
    m[:, 5, 2] = -3.0 * gg * w * w * (b - a) / c
    m[:, 5, 3] = -h2 / c
    m[:, 5, 0] = w * h1 / c
    m[:, 5, 1] = w * h2 / c
    m[:, 5, 4] = h1 / c
    return m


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
        self._half_step = (math.cos(half), math.sin(half))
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
        self._torque_input = np.zeros((n, 3))
        self._torque_input[3:6] = np.diag(inv)
        self._inv_inertia = inv
        self._h = np.zeros((2, n))
        self._h[0, 1] = self._h[1, 2] = 1.0
        self._r = cfg.earth_sensor_sigma**2 * np.eye(2)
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
        self.reset(num_envs=1 if field_error is None else len(field_error))

    def continuous_model(self, h, coil) -> np.ndarray:
        """``(n, 15, 15)`` continuous state matrix at wheel momenta ``h``
        ``(n, 3)`` with the bilinear coil matrices ``coil`` ``(n, 3, 3)``."""
        a = np.broadcast_to(self._base, (h.shape[0],) + self._base.shape).copy()
        a[:, :6, :6] += plant_matrices(self.config, h)
        a[:, 3:6, 0:3] += self._inv_inertia[None, :, None] * coil
        return a

    def discrete_model(self, a):
        """``(F, G)`` over one control period of the continuous ``a`` (Taylor, fourth order)."""
        m = a * self.config.control_period
        eye = np.eye(N_STATES)
        m2 = m @ m
        m3 = m2 @ m
        f = eye + m + m2 / 2.0 + m3 / 6.0 + (m3 @ m) / 24.0
        g = ((eye + m / 2.0 + m2 / 6.0 + m3 / 24.0) @ self._torque_input) * self.config.control_period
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
        self._onboard = (strength, np.sin(inc), np.cos(inc))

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
        cfg, ix = self.config, self._ix
        n = obs.shape[0]
        z, p = self._z, self._p
        started = self._step_counts > 0
        if started.any():
            z[started] = (np.einsum("nij,nj->ni", self._f[started], z[started])
                          + np.einsum("nij,nj->ni", self._g[started], self._torque[started]))
            f = self._f[started]
            p[started] = f @ p[started] @ f.transpose(0, 2, 1) + self._qd
        # Measurement update (Joseph form: the covariance stays symmetric and positive).
        e = np.stack([obs[:, ix["roll_measured"]] - z[:, 1], obs[:, ix["pitch_measured"]] - z[:, 2]], axis=1)
        ph = p[:, :, 1:3]
        s = p[:, 1:3, 1:3] + self._r
        gain = np.linalg.solve(s, ph.transpose(0, 2, 1)).transpose(0, 2, 1)
        z += np.einsum("nij,nj->ni", gain, e)
        ikh = np.eye(N_STATES) - gain @ self._h
        p[:] = ikh @ p @ ikh.transpose(0, 2, 1) + gain @ self._r @ gain.transpose(0, 2, 1)
        p[:] = 0.5 * (p + p.transpose(0, 2, 1))

        h = obs[:, [ix["wheel_momentum_1"], ix["wheel_momentum_2"], ix["wheel_momentum_3"]]]
        dh = h - np.array(cfg.nominal_wheel_momentum)
        # The field at the middle of the coming period: its mean over the
        # period to second order.  At the period's start the coil torque of
        # a 25 A m^2 dither would be off by ~2e-7 N m (the field turns by
        # Omega dt / 2), the size of the torque of 5e-4 rad of yaw.
        cos_u, sin_u = obs[:, ix["cos_orbit_phase"]], obs[:, ix["sin_orbit_phase"]]
        c, s = self._half_step
        cos_u, sin_u = cos_u * c - sin_u * s, sin_u * c + cos_u * s
        b_o = np.stack(dipole_field(*self._onboard, cos_u, sin_u), axis=1)
        m = np.empty((n, 3))
        for i in range(n):
            m[i] = removal_dipole(h[i, 0], h[i, 1], h[i, 2], cfg.bias_momentum, z[i, 0], z[i, 1], z[i, 2],
                                  b_o[i, 0], b_o[i, 1], b_o[i, 2], self.removal_time_constant,
                                  cfg.max_dipole)[:3]
        t = self._step_counts * cfg.control_period
        k = self.dither_axis
        m[:, k] += dither_dipole(t, self.dither_amplitude, self.dither_period)
        m = np.clip(m, -cfg.max_dipole, cfg.max_dipole)
        coil = bilinear_coil_matrix(m, b_o)
        coil_torque = np.cross(m, b_o)
        gyro = dh @ self.coupling.T
        dist = z[:, _D::3] + z[:, _D + 1::3]
        wanted = (-z[:, :6] @ self.feedback.T + dist + gyro + coil_torque
                  + np.einsum("nij,nj->ni", coil, z[:, :3]))
        tau_max, span, dt = cfg.max_wheel_torque, cfg.max_wheel_momentum, cfg.control_period
        nominal = cfg.nominal_wheel_momentum
        applied = np.empty((n, 3))
        for i in range(n):
            for a in range(3):
                applied[i, a] = limit_wheel_torque(min(max(wanted[i, a] / tau_max, -1.0), 1.0) * tau_max,
                                                   h[i, a], nominal[a], span, dt)
        # The known torque of the coming period (the N psi part is in the model).
        self._torque = -applied + gyro + coil_torque
        self._f, self._g = self.discrete_model(self.continuous_model(h, coil))
        self._step_counts += 1

        action = np.empty((n, 6), dtype=np.float32)
        action[:, :3] = np.clip(applied / tau_max, -1.0, 1.0)
        action[:, 3:] = np.clip(m / cfg.max_dipole, -1.0, 1.0)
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
