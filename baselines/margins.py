"""Linear closed-loop stability of the paper's controllers (docs/physics.md §4-§5).

The controller kernel (:func:`~baselines.paper.controller_step`) is linear
in its state and inputs when the wheel momenta are held at their nominal
values ``(0, 0, H)`` (no transverse momentum: no constant terms), the
momentum removal is off and nothing saturates.  Closed with the
linear model of docs/physics.md §4 (zero-order hold at the control period), one
control period is then a linear map ``z -> M z`` of the plant state and the
controller state, found here by stepping the kernel itself on unit
perturbations (one satellite per state component), so the analysis uses
the controller's own arithmetic rather than a re-derivation of it.

* :func:`closed_loop_matrix`: ``M``, without the controller's constant
  columns (states it never changes, e.g. the unknown-acceleration state of
  a filter without one) removed.
* :func:`spectral_radius`: ``max |eig(M)|``; below 1 the loop is stable.
* :func:`wheel_torque_gain_margin`: the range of a scalar factor on the
  applied wheel torque over which the loop stays stable (the classical
  gain margin of the loop broken at the wheels; it contains 1 for a stable
  loop).

Used by ``python -m baselines.sweep_rate_filter`` for the rate-filter
choice of ``docs/baselines.md``.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm

from sat_attitude_env.linear import linear_model

from .paper import STARTED, STATE_SIZE, YAW_RATE_MEASUREMENT, PaperBaseline, controller_step

__all__ = ["closed_loop_matrix", "spectral_radius", "wheel_torque_gain_margin"]

#: Perturbation size of the finite differences (rad, rad/s, N m ...); the
#: map is linear, so this only keeps the float32 actions well resolved.
_EPS = 1e-4


def closed_loop_matrix(policy: PaperBaseline, wheel_torque_factor: float = 1.0) -> tuple:
    """``(M, states)``: the one-period closed-loop map of ``policy`` (a
    :class:`~baselines.paper.PaperBaseline` or subclass, built with
    ``momentum_removal=False``) on the linear model of its nominal config.

    ``states`` indexes the full state ``z``: the plant ``(psi1, psi2, psi3,
    psi1_dot, psi2_dot, psi3_dot)`` (0-5) then the controller's state
    columns (``6 + column``), of which ``M`` keeps those that change.  It
    resets ``policy``.  The plant receives
    ``wheel_torque_factor`` times the applied wheel torque.  ``ValueError``
    if the removal is on (its dipole law is not linear).
    """
    if policy.momentum_removal:
        raise ValueError("closed_loop_matrix needs a policy built with momentum_removal=False")
    config = policy.config
    lm = linear_model(config)
    dt = config.control_period
    big = np.zeros((9, 9))
    big[:6, :6] = lm.a
    big[:6, 6:] = lm.b_torque
    phi = expm(big * dt)
    f, g = phi[:6, :6], phi[:6, 6:]
    size = 6 + STATE_SIZE
    z = np.eye(size) * _EPS
    policy.reset(num_envs=size)
    state = policy._state
    state[:, :] = z[:, 6:]
    state[:, STARTED] = 1.0
    x = z[:, :6]
    names = policy.observation_names
    obs = np.zeros((size, policy.obs_dim))
    obs[:, names.index("roll_measured")] = x[:, 1]
    obs[:, names.index("pitch_measured")] = x[:, 2]
    for k, h in enumerate(config.nominal_wheel_momentum):
        obs[:, names.index(f"wheel_momentum_{k + 1}")] = h
    obs[:, names.index("cos_orbit_phase")] = 1.0
    if "yaw_measured" in names:
        obs[:, names.index("yaw_measured")] = x[:, 0]
    action = np.empty((size, 6), dtype=np.float32)
    controller_step(obs, state, policy._kernel_params, action)
    wheel_torque = action[:, :3].astype(np.float64) * config.max_wheel_torque
    nxt = np.concatenate([x @ f.T - (wheel_torque_factor * wheel_torque) @ g.T, state], axis=1)
    # Flags and outputs are not dynamic states.
    nxt[:, 6 + STARTED] = 0.0
    nxt[:, 6 + YAW_RATE_MEASUREMENT] = 0.0
    m = nxt.T / _EPS
    policy.reset(num_envs=1)
    # A state the controller never changes (row = unit vector) holds its
    # reset value 0 for ever: not a mode of the loop.
    states = [i for i in range(size) if not np.array_equal(m[i], np.eye(size)[i])
              and i - 6 not in (STARTED, YAW_RATE_MEASUREMENT)]
    return m[np.ix_(states, states)], states


def spectral_radius(policy: PaperBaseline, wheel_torque_factor: float = 1.0) -> float:
    """``max |eig|`` of :func:`closed_loop_matrix` (stable below 1)."""
    return float(np.abs(np.linalg.eigvals(closed_loop_matrix(policy, wheel_torque_factor)[0])).max())


def wheel_torque_gain_margin(policy: PaperBaseline, limit: float = 100.0, iterations: int = 30) -> tuple:
    """``(low, high)``: the loop is stable for wheel-torque factors in
    ``(low, high)`` around 1 (bisection in ``log`` to a relative
    ``limit**(2**-iterations)``; ``0`` or ``inf`` where still stable at
    ``1/limit`` or ``limit``); ``None`` if unstable at 1."""
    if spectral_radius(policy) >= 1.0:
        return None

    def edge(stable, unstable):
        if spectral_radius(policy, unstable) < 1.0:
            return None
        for _ in range(iterations):
            mid = math.sqrt(stable * unstable)
            if spectral_radius(policy, mid) < 1.0:
                stable = mid
            else:
                unstable = mid
        return stable

    low, high = edge(1.0, 1.0 / limit), edge(1.0, limit)
    return (0.0 if low is None else low), (math.inf if high is None else high)
