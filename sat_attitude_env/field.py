"""Geomagnetic field models along the circular orbit (docs/physics.md §3).

Compiled scalar functions (Numba).  ``phys`` is the shared physics array of
:mod:`sat_attitude_env.params` (``P_*`` entries), ``sat`` the satellites'
rows (``S_*``).  :func:`field_orbit` is the configured model (what an
onboard model built from the config computes); :func:`true_field` is what a
satellite flies through, which differs from it where domain randomisation
drew a field-model error.
"""

from __future__ import annotations

import math

import numpy as np

from numba import njit

from .igrf import igrf_field_orbit
from .params import (FIELD_DIPOLE, FIELD_IGRF, FIELD_TILTED_DIPOLE, P_COS_INC, P_COS_RAAN, P_COS_TILT,
                     P_EARTH_RATE, P_FIELD_MODEL, P_FIELD_STRENGTH, P_ORBIT_RADIUS, P_ORBIT_RATE,
                     P_ROTATION_ANGLE, P_SIN_INC, P_SIN_RAAN, P_SIN_TILT, S_FIELD_COS_TILT, S_FIELD_ERROR,
                     S_FIELD_RIGHT_ASCENSION, S_FIELD_SCALE, S_FIELD_SIN_TILT)

__all__ = ["DRAWN_FIELD", "dipole_field", "field_orbit", "tilted_dipole_field", "true_field"]

#: The kernels' ``igrf`` argument where satellites draw their own true field
#: (``DomainRandomization.field_tilt_deg``): an empty model, so that
#: :func:`true_field` reads the satellite rows only then.
DRAWN_FIELD = np.zeros((0, 0, 0))


@njit(cache=True)
def dipole_field(strength, sin_inc, cos_inc, cos_u, sin_u):
    """The non-tilted dipole along the circular inclined orbit, orbit frame, T:
    ``B_o = k (-2 sin i sin u, sin i cos u, cos i)`` with ``k = M_e / a^3``
    (``strength``, T) and ``u`` the argument of latitude.  Scalars; compiled,
    callable from Python and from other kernels."""
    return (-2.0 * strength * sin_inc) * sin_u, (strength * sin_inc) * cos_u, strength * cos_inc


@njit(cache=True)
def tilted_dipole_field(strength, sin_inc, cos_inc, sin_tilt, cos_tilt, earth_angle, cos_u, sin_u):
    """A dipole tilted from the spin axis, turning with the Earth, orbit
    frame, T.  ``earth_angle`` (rad) is the dipole axis' right ascension
    (0 at ``t = 0``, when the ascending node and the dipole axis both lie in
    the inertial x-z plane).  The field is then no longer orbit-periodic."""
    # Dipole direction d (the moment is -M_e d: it points to the south).
    dx, dy, dz = sin_tilt * math.cos(earth_angle), sin_tilt * math.sin(earth_angle), cos_tilt
    # Orbit axes in inertial components (right ascension of the node = 0).
    d_r = dx * cos_u + (dy * cos_inc + dz * sin_inc) * sin_u
    d_t = -dx * sin_u + (dy * cos_inc + dz * sin_inc) * cos_u
    d_n = -dy * sin_inc + dz * cos_inc
    return -2.0 * strength * d_r, strength * d_t, strength * d_n


@njit(cache=True)
def field_orbit(t, cos_u, sin_u, phys, igrf):
    """Geomagnetic field in the orbit frame, T, as ``(B_o1, B_o2, B_o3)``, of
    the model ``phys`` names at time ``t`` (s), ``u`` the argument of
    latitude: the dipole, the tilted dipole, the IGRF
    (:func:`sat_attitude_env.igrf.igrf_field_orbit`), or zeros without a
    field model.

    ``igrf`` is the IGRF model array with ``magnetic_field="igrf"`` and
    ``None`` otherwise (:func:`sat_attitude_env.params.igrf_array` of
    ``phys``).  Numba compiles the two cases apart, so the dipole models'
    kernels carry none of the IGRF expansion: with it inlined they ran
    ~1.6x slower, a branch never taken included.  An IGRF ``phys`` without
    its array gives NaN, which the episode step reports as a non-finite
    state, rather than a wrong field."""
    if igrf is not None:
        if igrf.shape[0] > 0:  # not DRAWN_FIELD
            return igrf_field_orbit(t, phys[P_ORBIT_RADIUS], phys[P_ORBIT_RATE], phys[P_COS_INC],
                                    phys[P_SIN_INC], phys[P_COS_RAAN], phys[P_SIN_RAAN],
                                    phys[P_ROTATION_ANGLE], phys[P_EARTH_RATE], igrf)
    model = phys[P_FIELD_MODEL]
    k = phys[P_FIELD_STRENGTH]
    if model == FIELD_DIPOLE:
        return dipole_field(k, phys[P_SIN_INC], phys[P_COS_INC], cos_u, sin_u)
    if model == FIELD_TILTED_DIPOLE:
        return tilted_dipole_field(k, phys[P_SIN_INC], phys[P_COS_INC], phys[P_SIN_TILT],
                                   phys[P_COS_TILT], phys[P_EARTH_RATE] * t, cos_u, sin_u)
    if model == FIELD_IGRF:
        return math.nan, math.nan, math.nan
    return 0.0, 0.0, 0.0


@njit(cache=True)
def true_field(t, cos_u, sin_u, sat, i, phys, igrf):
    """The field satellite ``i`` flies through, orbit frame, T: the drawn
    tilted dipole of its ``sat`` row where it has one
    (``DomainRandomization.field_tilt_deg``: strength ``S_FIELD_SCALE``
    times ``M_e / a^3``, axis right ascension ``S_FIELD_RIGHT_ASCENSION``
    at ``t = 0``, turning with the Earth), else :func:`field_orbit`
    unchanged.

    The rows are read only when ``igrf`` is :data:`DRAWN_FIELD`, so the
    kernels of scenarios without the draw are compiled without the branch
    (with it, the vector env at n = 4096 stepped 1.9 M instead of 2.7 M
    satellites per second)."""
    if igrf is not None:
        if igrf.shape[0] == 0 and sat[i, S_FIELD_ERROR] != 0.0:
            return tilted_dipole_field(phys[P_FIELD_STRENGTH] * sat[i, S_FIELD_SCALE], phys[P_SIN_INC],
                                       phys[P_COS_INC], sat[i, S_FIELD_SIN_TILT], sat[i, S_FIELD_COS_TILT],
                                       sat[i, S_FIELD_RIGHT_ASCENSION] + phys[P_EARTH_RATE] * t, cos_u, sin_u)
    return field_orbit(t, cos_u, sin_u, phys, igrf)
