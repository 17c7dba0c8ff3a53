"""Environment torques (PHYSICS.md §3): gravity gradient, magnetic, disturbance.

All functions work on components: each argument is a Python float or an
``(n,)`` array, and so is each returned component.  ``p`` is a
:class:`sat_attitude_env.dynamics.PhysicsParams`.

Time ``t`` (s) runs from the ascending node; the argument of latitude is
``u = Omega t``, and the same ``t`` drives the disturbance model.
"""

from __future__ import annotations

from ._elementwise import cos_sin

__all__ = [
    "disturbance_torque",
    "gravity_gradient_torque",
    "magnetic_torque",
    "orbit_phase",
]


def orbit_phase(t, p):
    """``(cos u, sin u)`` of the argument of latitude ``u = Omega t``."""
    return cos_sin(p.orbit_rate * t)


def gravity_gradient_torque(r1, r2, r3, p):
    """``T_G = 3 Omega^2 r x (I r)``, N m, body axes; ``r`` the radial unit
    vector in body axes (first column of ``C_bo``)."""
    k1, k2, k3 = p.gravity_gradient_coefficients  # 3 Omega^2 (C-B, A-C, B-A)
    return k1 * (r2 * r3), k2 * (r1 * r3), k3 * (r1 * r2)


def magnetic_torque(m1, m2, m3, b1, b2, b3):
    """``T_C = m x B``, N m; dipole ``m`` in A m^2 and field ``B`` in T, both body axes."""
    return m2 * b3 - m3 * b2, m3 * b1 - m1 * b3, m1 * b2 - m2 * b1


def disturbance_torque(cos_u, sin_u, p):
    """The paper's ``T_D = a0 + a1 cos(Omega t) + a2 sin(Omega t)``, N m, body axes.

    The coefficients in ``p`` are already scaled (and zero when the
    disturbance is off).
    """
    a0, a1, a2 = p.disturbance_a0, p.disturbance_a1, p.disturbance_a2
    return (
        a0[0] + a1[0] * cos_u + a2[0] * sin_u,
        a0[1] + a1[1] * cos_u + a2[1] * sin_u,
        a0[2] + a1[2] * cos_u + a2[2] * sin_u,
    )
