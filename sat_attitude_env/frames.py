"""Frames, rotations and the yaw-roll-pitch angle convention (docs/physics.md §1).

Frames
------
* Orbit frame ``o`` (rotating): ``o1`` radial (Earth centre to satellite),
  ``o2`` along-track, ``o3 = o1 x o2`` the orbit normal.
* Body frame ``b``: principal axes, nominally aligned with ``o``.

Attitude error angles, all in radians: yaw ``psi1`` about ``b1`` (local
vertical), roll ``psi2`` about ``b2`` (along-track), pitch ``psi3`` about
``b3`` (orbit normal), with the orbit-to-body direction cosine matrix

    C_bo = R1(psi1) @ R2(psi2) @ R3(psi3)

of passive elementary rotations (pitch first, then roll, then yaw).  ``C_bo``
maps orbit-frame components of a vector to body-frame components.

Quaternions are scalar first, ``q = (q0, q1, q2, q3)``, in the attitude-matrix
convention of Shuster (1993):
``C(q) = (q0^2 - |v|^2) I + 2 v v^T - 2 q0 [v x]`` with ``v = (q1, q2, q3)``,
so for small angles ``v ~ psi / 2`` and ``C ~ I - [psi x]``.

Array functions take and return numpy arrays shaped ``(n, ...)`` (or
unbatched ``(...)``), for analysis and tests.  :func:`dcm_components`,
:func:`nadir_angles` and :func:`attitude_and_nadir_angles` are compiled
(Numba) scalar functions: what the simulator's kernels call, one satellite at
a time.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "angles_from_dcm",
    "angles_from_quaternion",
    "angles_from_quaternion_components",
    "attitude_and_nadir_angles",
    "nadir_angles",
    "dcm_components",
    "dcm_from_angles",
    "dcm_from_quaternion",
    "quaternion_from_angles",
    "quaternion_from_dcm",
    "elementary_rotation",
]


def elementary_rotation(axis: int, angle) -> np.ndarray:
    """Passive elementary rotation ``R1``, ``R2`` or ``R3`` (``axis`` 1, 2, 3).

    ``angle`` in rad, scalar or shape ``(n,)``; returns ``(3, 3)`` or ``(n, 3, 3)``.
    """
    if axis not in (1, 2, 3):
        raise ValueError(f"axis must be 1, 2 or 3, got {axis!r}")
    a = np.asarray(angle, dtype=float)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    if axis == 1:
        rows = [[one, zero, zero], [zero, c, s], [zero, -s, c]]
    elif axis == 2:
        rows = [[c, zero, -s], [zero, one, zero], [s, zero, c]]
    else:
        rows = [[c, s, zero], [-s, c, zero], [zero, zero, one]]
    return np.moveaxis(np.array(rows), (0, 1), (-2, -1))


def dcm_from_angles(angles) -> np.ndarray:
    """``C_bo`` from (yaw, roll, pitch) in rad, shape ``(..., 3)`` -> ``(..., 3, 3)``."""
    a = np.asarray(angles, dtype=float)
    return (
        elementary_rotation(1, a[..., 0])
        @ elementary_rotation(2, a[..., 1])
        @ elementary_rotation(3, a[..., 2])
    )


def angles_from_dcm(dcm) -> np.ndarray:
    """(yaw, roll, pitch) in rad from ``C_bo``, shape ``(..., 3, 3)`` -> ``(..., 3)``.

    Roll lies in ``[-pi/2, pi/2]``; yaw and pitch in ``(-pi, pi]``.
    """
    c = np.asarray(dcm, dtype=float)
    yaw = np.arctan2(c[..., 1, 2], c[..., 2, 2])
    roll = -np.arcsin(np.clip(c[..., 0, 2], -1.0, 1.0))
    pitch = np.arctan2(c[..., 0, 1], c[..., 0, 0])
    return np.stack([yaw, roll, pitch], axis=-1)


@njit(cache=True)
def dcm_components(q0, q1, q2, q3):
    """The nine entries ``(C11, C12, ..., C33)`` of ``C(q)``, row by row.

    The quaternion is assumed to be of unit norm.
    """
    q00, q11, q22, q33 = q0 * q0, q1 * q1, q2 * q2, q3 * q3
    q01, q02, q03 = q0 * q1, q0 * q2, q0 * q3
    q12, q13, q23 = q1 * q2, q1 * q3, q2 * q3
    return (
        q00 + q11 - q22 - q33, 2.0 * (q12 + q03), 2.0 * (q13 - q02),
        2.0 * (q12 - q03), q00 - q11 + q22 - q33, 2.0 * (q23 + q01),
        2.0 * (q13 + q02), 2.0 * (q23 - q01), q00 - q11 - q22 + q33,
    )


def dcm_from_quaternion(q) -> np.ndarray:
    """``C_bo`` from a unit quaternion, shape ``(..., 4)`` -> ``(..., 3, 3)``."""
    q = np.asarray(q, dtype=float)
    c = dcm_components(q[..., 0], q[..., 1], q[..., 2], q[..., 3])
    return np.stack(c, axis=-1).reshape(q.shape[:-1] + (3, 3))


def quaternion_from_dcm(dcm) -> np.ndarray:
    """Unit quaternion (scalar first, ``q0 >= 0``) from ``C_bo``.

    Shepperd's method: the largest of the four squared components is taken
    from the diagonal, which keeps the result accurate near 180 deg.
    Shape ``(..., 3, 3)`` -> ``(..., 4)``.
    """
    c = np.asarray(dcm, dtype=float)
    batch = c.shape[:-2]
    c = c.reshape((-1, 3, 3))
    tr = c[:, 0, 0] + c[:, 1, 1] + c[:, 2, 2]
    cand = np.stack([tr, c[:, 0, 0], c[:, 1, 1], c[:, 2, 2]], axis=1)
    k = np.argmax(cand, axis=1)
    q = np.empty((c.shape[0], 4))
    for i in range(c.shape[0]):
        m = c[i]
        if k[i] == 0:
            s = 2.0 * math.sqrt(max(0.0, 1.0 + tr[i]))
            q[i] = (s / 4, (m[1, 2] - m[2, 1]) / s, (m[2, 0] - m[0, 2]) / s, (m[0, 1] - m[1, 0]) / s)
        elif k[i] == 1:
            s = 2.0 * math.sqrt(max(0.0, 1.0 + 2 * m[0, 0] - tr[i]))
            q[i] = ((m[1, 2] - m[2, 1]) / s, s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s)
        elif k[i] == 2:
            s = 2.0 * math.sqrt(max(0.0, 1.0 + 2 * m[1, 1] - tr[i]))
            q[i] = ((m[2, 0] - m[0, 2]) / s, (m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s)
        else:
            s = 2.0 * math.sqrt(max(0.0, 1.0 + 2 * m[2, 2] - tr[i]))
            q[i] = ((m[0, 1] - m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4)
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    return q.reshape(batch + (4,))


def quaternion_from_angles(angles) -> np.ndarray:
    """Unit quaternion of ``C_bo`` from (yaw, roll, pitch) in rad.

    Composes the three elementary half-angle quaternions directly (no DCM),
    shape ``(..., 3)`` -> ``(..., 4)``.
    """
    a = np.asarray(angles, dtype=float)
    c1, s1 = np.cos(a[..., 0] / 2), np.sin(a[..., 0] / 2)
    c2, s2 = np.cos(a[..., 1] / 2), np.sin(a[..., 1] / 2)
    c3, s3 = np.cos(a[..., 2] / 2), np.sin(a[..., 2] / 2)
    # q(R1 R2 R3) = q1 (x) q2 (x) q3 in the attitude-matrix (Shuster) product,
    # whose composition order matches the matrix product.
    q0 = c1 * c2 * c3 + s1 * s2 * s3
    qx = s1 * c2 * c3 - c1 * s2 * s3
    qy = c1 * s2 * c3 + s1 * c2 * s3
    qz = c1 * c2 * s3 - s1 * s2 * c3
    return np.stack([q0, qx, qy, qz], axis=-1)


def angles_from_quaternion_components(q0, q1, q2, q3):
    """(yaw, roll, pitch) in rad from quaternion components (numpy scalars or ``(n,)`` arrays).

    Roll is ``atan2(-C13, sqrt(C11^2 + C12^2))``, equal to ``-asin(C13)`` for
    an orthonormal matrix but never NaN when rounding pushes ``|C13|`` past 1.
    """
    c12 = 2.0 * (q1 * q2 + q0 * q3)
    c11 = q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3
    c13 = 2.0 * (q1 * q3 - q0 * q2)
    c23 = 2.0 * (q2 * q3 + q0 * q1)
    c33 = q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3
    return (np.arctan2(c23, c33), np.arctan2(-c13, np.sqrt(c11 * c11 + c12 * c12)),
            np.arctan2(c12, c11))


@njit(cache=True)
def nadir_angles(r1, r2, r3):
    """Roll and pitch of the nadir direction, ``(atan2(r3, r1), atan2(-r2, r1))``
    in rad: what a noise-free two-axis earth sensor reads.  ``r`` is the
    radial unit vector in body axes (first column of ``C_bo``).  For small
    angles these are roll and pitch; a rotation about the nadir leaves them
    unchanged, so they carry no yaw."""
    return math.atan2(r3, r1), math.atan2(-r2, r1)


@njit(cache=True)
def attitude_and_nadir_angles(c11, c12, c13, c21, c23, c31, c33):
    """``(yaw, roll, pitch, nadir_roll, nadir_pitch)`` in rad from the
    entries of ``C_bo`` (:func:`dcm_components`): the angles of
    :func:`angles_from_quaternion_components` and :func:`nadir_angles`."""
    nadir_roll, nadir_pitch = nadir_angles(c11, c21, c31)
    return (math.atan2(c23, c33), math.atan2(-c13, math.sqrt(c11 * c11 + c12 * c12)),
            math.atan2(c12, c11), nadir_roll, nadir_pitch)


def angles_from_quaternion(q) -> np.ndarray:
    """(yaw, roll, pitch) in rad from a unit quaternion, ``(..., 4)`` -> ``(..., 3)``."""
    q = np.asarray(q, dtype=float)
    return np.stack(
        angles_from_quaternion_components(q[..., 0], q[..., 1], q[..., 2], q[..., 3]), axis=-1
    )
