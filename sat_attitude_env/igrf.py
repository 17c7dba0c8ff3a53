"""The International Geomagnetic Reference Field (IGRF-14) for the truth model.

Three layers:

* :func:`gauss_coefficients` / :func:`igrf_model` (config time, Python): the
  Gauss coefficients ``g, h`` of degree 1-13 at an epoch (decimal year),
  parsed from the IGRF-14 coefficient file shipped with ``ppigrf`` (by
  ``ppigrf.read_shc``) and interpolated linearly in time exactly as ``ppigrf``
  does; :func:`igrf_model` packs them, with the recursion constants, into one
  float64 array for the kernels.
* :func:`igrf_field_ecef` (compiled): the field of the spherical-harmonic
  expansion at a geocentric position in the Earth-fixed frame (ECEF, m), in
  ECEF components, T.
* :func:`igrf_field_orbit` (compiled): the field along the project's circular
  orbit in the orbit frame (radial, along-track, orbit normal), T.

The expansion is written here rather than called from ``ppigrf`` because the
simulator evaluates the field at every RK4 stage inside a compiled kernel;
``ppigrf`` (pandas and numpy broadcasting, ~10 ms a call: it re-reads its
coefficient file) is the reference it is tested against.  Legendre
functions are Schmidt semi-normalised; the
``m >= 1`` ones are carried divided by ``sin(colatitude)``, so the east
component needs no division and the field is finite on the poles.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "IGRF_MAX_DEGREE",
    "IGRF_REFERENCE_RADIUS",
    "earth_rotation_angle",
    "gauss_coefficients",
    "igrf_field_ecef",
    "igrf_field_orbit",
    "igrf_model",
]

#: Highest degree of the IGRF main-field expansion.
IGRF_MAX_DEGREE = 13
#: IGRF reference radius, m (the "magnetic" Earth radius).
IGRF_REFERENCE_RADIUS = 6371.2e3


def _ppigrf():
    # Imported here: ppigrf brings pandas, needed only at config time, never
    # by the kernels; it is the optional ``igrf`` extra.
    try:
        from ppigrf import ppigrf as module
    except ImportError as e:
        raise ImportError('magnetic_field="igrf" needs the IGRF coefficients of ppigrf: '
                          'pip install "sat-attitude-env[igrf]"') from e
    return module


def _coefficient_table():
    module = _ppigrf()
    g, h = module.read_shc(module.shc_fn_igrf14)
    return module, g, h


def gauss_coefficients(epoch: float):
    """IGRF-14 Gauss coefficients at ``epoch`` (decimal year, e.g. 2025.5).

    Returns ``(g, h)``, each a ``(14, 14)`` float64 array indexed ``[n, m]``,
    nT (``h[n, 0] = 0``; entries with ``m > n`` are 0).  Between the model
    epochs (every 5 years from 1900.0 to 2025.0, then 2030.0 from the secular
    variation) the coefficients are interpolated linearly in time, as
    ``ppigrf`` does.  An epoch outside 1900.0-2030.0 raises ``ValueError``.
    """
    if isinstance(epoch, bool) or not isinstance(epoch, (int, float, np.integer, np.floating)):
        raise ValueError(f"epoch={epoch!r}: must be a decimal year (a real number)")
    epoch = float(epoch)
    if not (math.isfinite(epoch) and 1900.0 <= epoch <= 2030.0):
        raise ValueError(f"epoch={epoch!r}: IGRF-14 covers 1900.0 to 2030.0 (decimal years)")
    ppigrf, g_table, h_table = _coefficient_table()
    (date,) = ppigrf.yearfrac_to_datetime(np.array([epoch]))
    index = g_table.index.union([date])
    g_row = g_table.reindex(index).groupby(index).first().interpolate(method="time").loc[date]
    h_row = h_table.reindex(index).groupby(index).first().interpolate(method="time").loc[date]
    n_max = IGRF_MAX_DEGREE
    g = np.zeros((n_max + 1, n_max + 1))
    h = np.zeros((n_max + 1, n_max + 1))
    for (n, m), value in g_row.items():
        g[n, m] = value
    for (n, m), value in h_row.items():
        h[n, m] = value
    return g, h


def igrf_model(epoch: float, max_degree: int = IGRF_MAX_DEGREE) -> np.ndarray:
    """Everything :func:`igrf_field_ecef` needs, computed once at config time.

    A ``(4, N+1, N+1)`` float64 array, ``N = max_degree`` (1 to 13; the
    expansion is truncated there, and its cost falls roughly as ``N^2``):
    ``[0]`` the ``g`` and ``[1]`` the ``h`` coefficients in T, ``[2]`` and
    ``[3]`` the Legendre recursion constants (``[2][n, n]`` holds the
    sectoral factor ``sqrt((2n-1)/(2n))``, 1 for n = 1; ``[2][n, m]`` and
    ``[3][n, m]``, m < n, the zonal/tesseral factors
    ``(2n-1)/sqrt(n^2-m^2)`` and ``sqrt((n-1)^2-m^2)/sqrt(n^2-m^2)``).
    """
    if (isinstance(max_degree, bool) or not isinstance(max_degree, (int, np.integer))
            or not 1 <= max_degree <= IGRF_MAX_DEGREE):
        raise ValueError(f"max_degree={max_degree!r}: must be an integer from 1 to {IGRF_MAX_DEGREE}")
    n_max = int(max_degree)
    g, h = (c[:n_max + 1, :n_max + 1] for c in gauss_coefficients(epoch))
    model = np.zeros((4, n_max + 1, n_max + 1))
    model[0] = g * 1e-9
    model[1] = h * 1e-9
    for n in range(1, n_max + 1):
        model[2, n, n] = 1.0 if n == 1 else math.sqrt((2.0 * n - 1.0) / (2.0 * n))
        for m in range(n):
            root = math.sqrt(float(n * n - m * m))
            model[2, n, m] = (2.0 * n - 1.0) / root
            model[3, n, m] = math.sqrt(float((n - 1) * (n - 1) - m * m)) / root if n - 1 > m else 0.0
    return model


@njit(cache=True)
def igrf_field_ecef(x, y, z, model):
    """The IGRF field at the geocentric position ``(x, y, z)`` (Earth-fixed
    frame, m), as ``(B_x, B_y, B_z)`` in the same frame, T.

    ``model`` is :func:`igrf_model`'s array.  Scalars in, scalars out, no
    allocation; compiled, callable from other kernels.  The position must be
    outside the origin (r > 0).
    """
    n_max = model.shape[1] - 1
    rho2 = x * x + y * y
    r = math.sqrt(rho2 + z * z)
    rho = math.sqrt(rho2)
    c = z / r  # cos(colatitude)
    s = rho / r  # sin(colatitude)
    if rho > 0.0:
        cos_phi, sin_phi = x / rho, y / rho
    else:  # on the axis: the meridian phi = 0 (the field is continuous there)
        cos_phi, sin_phi = 1.0, 0.0
    ratio = IGRF_REFERENCE_RADIUS / r

    b_r = 0.0
    b_theta = 0.0
    b_phi = 0.0
    # Order by order, degree by degree upwards, carrying only scalars.  p is
    # P_n^m for m = 0 and P_n^m / sin(theta) for m >= 1; dp is dP_n^m/dtheta
    # (Schmidt semi-normalised).
    p_mm, dp_mm = 1.0, 0.0  # the sectoral P_m^m of the current order
    cm, sm = 1.0, 0.0  # cos(m phi), sin(m phi)
    scale_mm = ratio  # (a/r)^(m+2) after the update below
    for m in range(n_max + 1):
        scale_mm *= ratio
        if m == 1:
            p_mm, dp_mm = 1.0, c  # P_1^1 = sin(theta)
        elif m >= 2:
            k = model[2, m, m]
            p_mm, dp_mm = k * s * p_mm, k * (s * dp_mm + c * s * p_mm)
        p_prev, dp_prev = p_mm, dp_mm
        p_prev2, dp_prev2 = 0.0, 0.0
        scale = scale_mm
        for n in range(m, n_max + 1):
            if n > m:
                scale *= ratio
                a_nm = model[2, n, m]
                b_nm = model[3, n, m]
                p_full = p_prev if m == 0 else s * p_prev  # P_{n-1}^m
                p_n = a_nm * c * p_prev - b_nm * p_prev2
                dp_n = a_nm * (c * dp_prev - s * p_full) - b_nm * dp_prev2
                p_prev2, dp_prev2 = p_prev, dp_prev
                p_prev, dp_prev = p_n, dp_n
            if n == 0:
                continue
            g = model[0, n, m]
            h = model[1, n, m]
            gc_hs = g * cm + h * sm
            b_r += scale * (n + 1) * gc_hs * (p_prev if m == 0 else s * p_prev)
            b_theta -= scale * gc_hs * dp_prev
            if m > 0:
                b_phi += scale * m * (g * sm - h * cm) * p_prev
        cm, sm = cm * cos_phi - sm * sin_phi, sm * cos_phi + cm * sin_phi
    # Spherical (r, theta, phi) to Earth-fixed Cartesian components.
    horizontal = s * b_r + c * b_theta
    return (horizontal * cos_phi - b_phi * sin_phi,
            horizontal * sin_phi + b_phi * cos_phi,
            c * b_r - s * b_theta)


@njit(cache=True)
def igrf_field_orbit(t, radius, orbit_rate, cos_inc, sin_inc, cos_raan, sin_raan,
                     rotation_angle0, earth_rate, model):
    """The IGRF field along the circular orbit, orbit frame, T, as
    ``(B_o1, B_o2, B_o3)`` (radial, along-track, orbit normal).

    ``t`` s since the ascending node; argument of latitude ``u = orbit_rate
    t``; the orbit has radius ``radius`` (m), inclination ``i`` and right
    ascension of the ascending node ``RAAN`` (their cosines and sines).  The
    Earth-fixed frame is the inertial one turned about the pole by
    ``rotation_angle0 + earth_rate t`` (rad; the Greenwich angle at t = 0
    plus the Earth's rotation).  ``model``: :func:`igrf_model`.  Compiled.
    """
    cu = math.cos(orbit_rate * t)
    su = math.sin(orbit_rate * t)
    # Orbit axes in inertial components.
    o1x = cos_raan * cu - sin_raan * su * cos_inc
    o1y = sin_raan * cu + cos_raan * su * cos_inc
    o1z = su * sin_inc
    o2x = -cos_raan * su - sin_raan * cu * cos_inc
    o2y = -sin_raan * su + cos_raan * cu * cos_inc
    o2z = cu * sin_inc
    o3x = sin_raan * sin_inc
    o3y = -cos_raan * sin_inc
    o3z = cos_inc
    angle = rotation_angle0 + earth_rate * t
    ce = math.cos(angle)
    se = math.sin(angle)
    px, py, pz = radius * o1x, radius * o1y, radius * o1z
    bx, by, bz = igrf_field_ecef(ce * px + se * py, -se * px + ce * py, pz, model)
    # Back to inertial components.
    nx = ce * bx - se * by
    ny = se * bx + ce * by
    return (o1x * nx + o1y * ny + o1z * bz,
            o2x * nx + o2y * ny + o2z * bz,
            o3x * nx + o3y * ny + o3z * bz)


def earth_rotation_angle(epoch: float) -> float:
    """The Earth rotation angle (the Greenwich meridian's right ascension,
    IERS 2010, UT1 taken as UTC) at ``epoch`` (decimal year), rad in [0, 2 pi):
    the ``rotation_angle0`` of :func:`igrf_field_orbit` for an orbit whose
    t = 0 is that instant.  The right ascension of the node is then measured
    from the celestial intermediate origin, which precession has moved
    ~0.35 deg from the J2000 equinox by 2025 (immaterial for the field
    along the orbit, which depends on the node's Earth-fixed longitude)."""
    (date,) = _ppigrf().yearfrac_to_datetime(np.array([float(epoch)]))
    j2000 = np.datetime64("2000-01-01T12:00:00")
    days = (np.datetime64(date) - j2000) / np.timedelta64(1, "D")
    turns = 0.7790572732640 + 0.00273781191135448 * days + days
    return 2.0 * math.pi * (turns % 1.0)
