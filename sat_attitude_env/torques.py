"""Environment torques (docs/physics.md §3): gravity gradient, magnetic, disturbance.

Compiled scalar functions (Numba), called by the integrator for one
satellite at a time and callable from Python.  ``sat`` holds the
satellites' parameter rows (:mod:`sat_attitude_env.params`, ``S_*``
columns) and ``i`` picks one.

Time ``t`` (s) runs from the ascending node; the argument of latitude is
``u = Omega t``, and the same ``t`` drives the disturbance model.
"""

from __future__ import annotations

from numba import njit

from .params import S_DISTURBANCE, S_GRAVITY_GRADIENT

__all__ = [
    "disturbance_torque",
    "gravity_gradient_torque",
    "magnetic_torque",
]

@njit(cache=True)
def gravity_gradient_torque(sat, i, r1, r2, r3):
    """``T_G = 3 Omega^2 r x (I r)``, N m, body axes; ``r`` the radial unit
    vector in body axes (first column of ``C_bo``)."""
    k = S_GRAVITY_GRADIENT  # 3 Omega^2 (C-B, A-C, B-A)
    return sat[i, k] * (r2 * r3), sat[i, k + 1] * (r1 * r3), sat[i, k + 2] * (r1 * r2)


@njit(cache=True)
def magnetic_torque(m1, m2, m3, b1, b2, b3):
    """``T_C = m x B``, N m; dipole ``m`` in A m^2 and field ``B`` in T, both body axes."""
    return m2 * b3 - m3 * b2, m3 * b1 - m1 * b3, m1 * b2 - m2 * b1


@njit(cache=True)
def disturbance_torque(sat, i, cos_u, sin_u):
    """``T_D = a0 + a1 cos(Omega t) + a2 sin(Omega t)``, N m, body axes.

    The coefficients in ``sat`` are already scaled (the paper's by default,
    or drawn per episode by disturbance randomisation).
    """
    k = S_DISTURBANCE
    return (
        sat[i, k] + sat[i, k + 3] * cos_u + sat[i, k + 6] * sin_u,
        sat[i, k + 1] + sat[i, k + 4] * cos_u + sat[i, k + 7] * sin_u,
        sat[i, k + 2] + sat[i, k + 5] * cos_u + sat[i, k + 8] * sin_u,
    )
