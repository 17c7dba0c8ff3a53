"""The paper's controllers as :class:`~baselines.policy.Policy` objects.

* :class:`PaperBaseline` (stage 2): one-way decoupling, roll/pitch PID,
  yaw-rate pseudo-measurement from the roll equation, time-varying yaw
  observer, yaw PD on the estimate, magnetic momentum removal (PHYSICS.md §5).
* :class:`FullStateBaseline` (stage 1): the same controller fed the measured
  yaw (``EarthPointingFullState-v0``).
* :class:`SteadyStateYawBaseline` (stages 3 and 4): the comparison method's
  steady-state yaw-rate estimate (PHYSICS.md §6) in place of the
  pseudo-measurement; stage 4 uses :func:`~baselines.gains.raised_gains`.

Each controller sees only the observation and its own nominal
:class:`~sat_attitude_env.config.SatelliteConfig`; everything is batched
over ``n`` satellites with one numpy code path.  The commanded wheel torque
is ``h_dot = h_dot_d + h_dot_c + T_C_hat``: the decoupling torque
(:func:`decoupling_torque`), the control torques, and the onboard estimate
of the coil torque, so the wheels absorb the removal torque as it is applied
and the attitude loops never see it (PHYSICS.md §8).  What the wheels cannot
absorb (saturation), and the whole coil torque when ``coil_feedforward`` is
off, is the "known torque" that enters the roll/pitch rate filters, the
pseudo-measurement and the observer.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

from sat_attitude_env import ENV_ID, FULL_STATE_ENV_ID
from sat_attitude_env.dynamics import limit_commands, params_from_config
from sat_attitude_env.linear import linear_coefficients
from sat_attitude_env.field import field_orbit
from sat_attitude_env.observation import ObservationLayout

from .gains import Gains, check_config, paper_gains, raised_gains
from .observers import RATE_FILTERS, RateFilter, YawObserver, pseudo_yaw_rate, steady_state_yaw_rate

__all__ = ["PaperBaseline", "FullStateBaseline", "SteadyStateYawBaseline", "decoupling_torque",
           "validate_observation"]

_NEEDED = ("roll_measured", "pitch_measured", "wheel_momentum_1", "wheel_momentum_2",
           "wheel_momentum_3", "cos_orbit_phase", "sin_orbit_phase")


def decoupling_torque(roll, roll_rate, pitch_rate, wheel_momentum, inertia, orbit_rate):
    """One-way decoupling wheel torque ``h_dot_d`` (N m, body axes), the
    linear form of PHYSICS.md §5.1 (paper eqs. 17-20)::

        h_dot_d1 = -[(C - A - B) Omega + H] psi2_dot + h2 (Omega + psi3_dot)
        h_dot_d2 = -h1 (Omega + psi3_dot)
        h_dot_d3 = Omega h2 psi2 + h1 psi2_dot

    It cancels every term of the linearised equations built from measured
    quantities only, except each axis's own stiffness: yaw no longer sees
    roll and pitch, while roll and pitch still see yaw.  Angles in rad,
    rates in rad/s, ``wheel_momentum = (h1, h2, H)`` in N m s, ``inertia``
    ``(A, B, C)`` kg m^2 (nominal), ``orbit_rate`` rad/s.
    """
    a, b, c = inertia
    h1, h2, h3 = wheel_momentum
    w = orbit_rate
    return (-((c - a - b) * w + h3) * roll_rate + h2 * (w + pitch_rate),
            -h1 * (w + pitch_rate),
            w * h2 * roll + h1 * roll_rate)


def validate_observation(observation, obs_dim: int) -> tuple:
    """``(array (n, obs_dim) float64, batched)``; ``ValueError`` on a wrong
    shape or a non-finite entry."""
    try:
        obs = np.asarray(observation, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"observation must be a real array of shape (n, {obs_dim}) or "
                         f"({obs_dim},), got {type(observation).__name__}") from None
    batched = obs.ndim == 2
    if obs.ndim == 1:
        obs = obs[None, :]
    if obs.ndim != 2 or obs.shape[1] != obs_dim or obs.shape[0] < 1:
        raise ValueError(f"observation must have shape (n, {obs_dim}) or ({obs_dim},), "
                         f"got {np.shape(observation)}")
    if not np.isfinite(obs).all():
        bad = tuple(int(i) for i in np.argwhere(~np.isfinite(obs))[0])
        raise ValueError(f"observation must be finite, got {obs[bad]!r} at index "
                         f"{bad if batched else bad[1:]}")
    return obs, batched


class PaperBaseline:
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
            from the earth sensor: ``"kalman2"`` (default), ``"kalman"`` or
            ``"derivative"`` (:class:`~baselines.observers.RateFilter`).
        name: label in reports.

    ``act`` returns float32 actions in ``[-1, 1]``: wheel torques over
    ``max_wheel_torque`` and dipoles over ``max_dipole`` of the *nominal*
    config.
    """

    name = "PaperBaseline"
    #: The environment id this controller is meant for.
    env_id = ENV_ID
    _yaw_source = "pseudo"

    def __init__(self, config=None, gains: Optional[Gains] = None, *,
                 observation_names: Optional[Sequence[str]] = None,
                 coil_feedforward: bool = True, momentum_removal: bool = True,
                 rate_filter: str = "kalman2", name: Optional[str] = None):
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
        # Without an onboard field model there is no field to push against.
        self.momentum_removal = bool(momentum_removal) and self.config.magnetic_field is not None
        if name is not None:
            self.name = str(name)
        needed = _NEEDED + (("yaw_measured",) if self._yaw_source == "measured" else ())
        if observation_names is None:
            observation_names = ObservationLayout(full_state=self._yaw_source == "measured").names()
        names = tuple(observation_names)
        missing = [k for k in needed if k not in names]
        if missing:
            raise ValueError(f"observation_names lack {missing} (got {names})")
        self.observation_names = names
        self.obs_dim = len(names)
        self._index = {k: names.index(k) for k in needed}
        # The onboard field model is the non-tilted dipole: it needs only the
        # orbit phase the observation carries (a tilted dipole would need the
        # absolute time, which the controller does not see).
        self._params = params_from_config(
            cfg if cfg.magnetic_field is None else cfg.replace(magnetic_field="dipole"))
        self._dt = cfg.control_period
        self.reset()

    @staticmethod
    def _default_gains(config):
        return paper_gains(config)

    # Policy protocol

    def reset(self, seed: Optional[int] = None, num_envs: int = 1) -> None:
        """Clear every internal state for ``num_envs`` satellites (``seed`` is
        accepted for the protocol; the controller draws nothing)."""
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be an integer >= 1")
        n = self._n = int(num_envs)
        g, dt = self.gains, self._dt
        self._roll = RateFilter(g.rate_filter_bandwidth, dt, self.rate_filter)
        self._pitch = RateFilter(g.rate_filter_bandwidth, dt, self.rate_filter)
        self._yaw_filter = RateFilter(g.rate_filter_bandwidth, dt, self.rate_filter)
        for f in (self._roll, self._pitch, self._yaw_filter):
            f.reset(n)
        self._observer = YawObserver(self.config.inertia[0], g.observer_frequency,
                                     g.observer_damping, dt)
        self._observer.reset(n)
        z = np.zeros(n)
        self._int_roll, self._int_pitch = z.copy(), z.copy()
        self._control_prev = (z.copy(), z.copy(), z.copy())
        self._known_prev = (z.copy(), z.copy(), z.copy())
        self._yaw_rate_m = z.copy()
        self._time = None
        self._steps = 0

    def diagnostics(self) -> dict:
        """Internal estimates, ``(n,)`` arrays: ``yaw_estimate`` (rad),
        ``yaw_rate_estimate`` (rad/s), ``yaw_rate_measurement`` (the
        pseudo-measurement, rad/s; stage 1: the filtered yaw rate), roll and
        pitch estimates (rad) and rates (rad/s)."""
        yaw, yaw_rate = self._yaw_states()
        return {
            "yaw_estimate": yaw.copy(),
            "yaw_rate_estimate": yaw_rate.copy(),
            "yaw_rate_measurement": np.broadcast_to(self._yaw_rate_m, yaw.shape).copy(),
            "roll_estimate": self._roll.angle.copy(),
            "pitch_estimate": self._pitch.angle.copy(),
            "roll_rate_estimate": self._roll.rate.copy(),
            "pitch_rate_estimate": self._pitch.rate.copy(),
        }

    def act(self, observation) -> np.ndarray:
        """Normalised actions ``(n, 6)`` for observations ``(n, obs_dim)``
        (or ``(6,)`` for ``(obs_dim,)``)."""
        obs, batched = validate_observation(observation, self.obs_dim)
        n = obs.shape[0]
        if n != self._n:
            if self._steps:
                raise ValueError(f"observation batch of {n} satellites, but the policy is running "
                                 f"{self._n}; call reset(num_envs={n}) first")
            self.reset(num_envs=n)
        action = self._step(obs)
        return action if batched else action[0]

    # The controller

    def _yaw_states(self):
        if self._yaw_source == "measured":
            return self._yaw_filter.angle, self._yaw_filter.rate
        return self._observer.yaw, self._observer.yaw_rate

    def _step(self, obs):
        cfg, g, p, dt = self.config, self.gains, self._params, self._dt
        ix = self._index
        roll_m, pitch_m = obs[:, ix["roll_measured"]], obs[:, ix["pitch_measured"]]
        h1, h2, h3 = (obs[:, ix["wheel_momentum_1"]], obs[:, ix["wheel_momentum_2"]],
                      obs[:, ix["wheel_momentum_3"]])
        cos_u, sin_u = obs[:, ix["cos_orbit_phase"]], obs[:, ix["sin_orbit_phase"]]
        a, b, c = cfg.inertia
        w = p.orbit_rate
        # PHYSICS.md §4 coefficients at the measured wheel momenta.
        coeff = linear_coefficients(cfg, wheel_momentum=(h1, h2, h3))
        b1, a2, c2, a3, c3 = coeff["b1"], coeff["a2"], coeff["c2"], coeff["a3"], coeff["c3"]
        hc1p, hc2p, hc3p = self._control_prev
        k1p, k2p, k3p = self._known_prev

        # Roll and pitch from the earth sensor: Kalman filters driven by the
        # torques known to have acted over the last period (eq. 20).
        roll_prev, pitch_prev = self._roll.angle, self._pitch.angle
        self._roll.update(roll_m, (k2p - hc2p - c2 * roll_prev) / b)
        self._pitch.update(pitch_m, (k3p - hc3p - c3 * pitch_prev) / c)
        roll, roll_rate = self._roll.angle, self._roll.rate
        pitch, pitch_rate = self._pitch.angle, self._pitch.rate

        if self._yaw_source == "measured":
            yaw_prev = self._yaw_filter.angle
            self._yaw_filter.update(obs[:, ix["yaw_measured"]], (k1p - hc1p - b1 * yaw_prev) / a)
            self._yaw_rate_m = self._yaw_filter.rate
        else:
            if self._yaw_source == "pseudo":
                # eqs. 27-28 with the roll control torque that acted.
                self._yaw_rate_m = pseudo_yaw_rate(roll, hc2p, k2p, c2, a2)
            else:
                # eqs. 24-26: angles only.
                self._yaw_rate_m = steady_state_yaw_rate(roll, pitch, a2, a3, g.k_p2, g.k_p3)
            self._observer.update(self._yaw_rate_m, b1, hc1p, k1p)
        yaw, yaw_rate = self._yaw_states()

        # Control torques: yaw PD on the estimate (eq. 31), roll/pitch PID (eq. 21).
        self._int_roll = self._int_roll + dt * roll
        self._int_pitch = self._int_pitch + dt * pitch
        hc1 = g.k_p1 * yaw + g.k_d1 * yaw_rate
        hc2 = g.k_p2 * roll + g.k_d2 * roll_rate + g.k_i2 * self._int_roll
        hc3 = g.k_p3 * pitch + g.k_d3 * pitch_rate + g.k_i3 * self._int_pitch
        hd1, hd2, hd3 = decoupling_torque(roll, roll_rate, pitch_rate, (h1, h2, h3), cfg.inertia, w)

        # Magnetic momentum removal with the onboard field model.
        zero = np.zeros_like(h1)
        if self.momentum_removal:
            if self._time is None:
                self._time = np.arctan2(sin_u, cos_u) % (2.0 * np.pi) / w
            bo1, bo2, bo3 = field_orbit(self._time, cos_u, sin_u, p)
            # Body field to first order in the estimated attitude, B_b = B_o - psi x B_o.
            fb1 = bo1 - (roll * bo3 - pitch * bo2)
            fb2 = bo2 - (pitch * bo1 - yaw * bo3)
            fb3 = bo3 - (yaw * bo2 - roll * bo1)
            dh1, dh2, dh3 = h1, h2, h3 - cfg.bias_momentum
            k = 1.0 / (g.removal_time_constant * (fb1 * fb1 + fb2 * fb2 + fb3 * fb3))
            m1, m2, m3 = k * (dh2 * fb3 - dh3 * fb2), k * (dh3 * fb1 - dh1 * fb3), k * (dh1 * fb2 - dh2 * fb1)
            peak = np.maximum(np.maximum(np.abs(m1), np.abs(m2)), np.abs(m3))
            scale = np.minimum(1.0, cfg.max_dipole / np.maximum(peak, 1e-300))
            m1, m2, m3 = m1 * scale, m2 * scale, m3 * scale
            tc = (m2 * fb3 - m3 * fb2, m3 * fb1 - m1 * fb3, m1 * fb2 - m2 * fb1)
            self._time = self._time + dt
        else:
            m1 = m2 = m3 = zero
            tc = (zero, zero, zero)

        ff = 1.0 if self.coil_feedforward else 0.0
        wanted = (hd1 + hc1 + ff * tc[0], hd2 + hc2 + ff * tc[1], hd3 + hc3 + ff * tc[2])
        # What the simulator will apply, by its own rule (torque, then
        # momentum limits of the nominal model).
        tau_max = cfg.max_wheel_torque
        applied, _ = limit_commands(tuple(np.clip(x / tau_max, -1.0, 1.0) for x in wanted) + (0.0,) * 3,
                                    (h1, h2, h3), p)
        # Torque on the body that is known but not absorbed by the wheels.
        self._known_prev = tuple(tc[i] - ff * tc[i] + (wanted[i] - applied[i]) for i in range(3))
        self._control_prev = (hc1, hc2, hc3)
        self._steps += 1

        action = np.empty((obs.shape[0], 6), dtype=np.float32)
        for i in range(3):
            action[:, i] = applied[i] / tau_max
        for i, m in enumerate((m1, m2, m3)):
            action[:, 3 + i] = m / cfg.max_dipole
        np.clip(action, -1.0, 1.0, out=action)
        return action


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
    (PHYSICS.md §6, from roll and pitch angles only) feeding the same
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
