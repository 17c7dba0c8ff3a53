"""Geomagnetic field models along the circular orbit (PHYSICS.md §3).

Components in and out: each argument is a Python float or an ``(n,)`` array.
``p`` is a :class:`sat_attitude_env.dynamics.PhysicsParams`.
"""

from __future__ import annotations

from numba import njit

from ._elementwise import cos_sin

__all__ = ["dipole_field", "field_orbit"]


@njit(cache=True)
def dipole_field(strength, sin_inc, cos_inc, cos_u, sin_u):
    """The non-tilted dipole along the circular inclined orbit, orbit frame, T:
    ``B_o = k (-2 sin i sin u, sin i cos u, cos i)`` with ``k = M_e / a^3``
    (``strength``, T) and ``u`` the argument of latitude.  Scalars; compiled,
    callable from Python and from other kernels."""
    return (-2.0 * strength * sin_inc) * sin_u, (strength * sin_inc) * cos_u, strength * cos_inc


def field_orbit(t, cos_u, sin_u, p):
    """Geomagnetic field in the orbit frame, T, as ``(B_o1, B_o2, B_o3)``.

    ``"dipole"``: the non-tilted dipole along the circular inclined orbit,
    ``B_o = (M_e / a^3) (-2 sin i sin u, sin i cos u, cos i)``.

    ``"tilted_dipole"``: a dipole tilted by ``dipole_tilt_deg`` from the spin
    axis, turning with the Earth; at ``t = 0`` the ascending node and the
    dipole axis both lie in the inertial x-z plane (right ascension 0).  The
    field is then no longer orbit-periodic.

    ``None``: no field (zeros).
    """
    model = p.field_model
    k = p.field_strength
    if model == "dipole":
        return (-2.0 * k * p.sin_inc) * sin_u, (k * p.sin_inc) * cos_u, k * p.cos_inc + 0.0 * cos_u
    if model is None:
        zero = 0.0 * cos_u
        return zero, zero, zero
    # Dipole direction d (the moment is -M_e d: it points to the south).
    cos_l, sin_l = cos_sin(p.earth_rotation_rate * t)
    dx, dy, dz = p.sin_tilt * cos_l, p.sin_tilt * sin_l, p.cos_tilt
    si, ci = p.sin_inc, p.cos_inc
    # Orbit axes in inertial components (right ascension of the node = 0).
    d_r = dx * cos_u + (dy * ci + dz * si) * sin_u
    d_t = -dx * sin_u + (dy * ci + dz * si) * cos_u
    d_n = -dy * si + dz * ci
    return -2.0 * k * d_r, k * d_t, k * d_n
