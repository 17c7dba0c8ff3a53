"""The linearised model of docs/physics.md §4 as state-space matrices.

Small angles on a circular orbit, with the wheel momenta ``h = (h1, h2, H)``
held as parameters.  State ``x = (psi1, psi2, psi3, psi1_dot, psi2_dot,
psi3_dot)`` (yaw, roll, pitch in rad and their rates in rad/s), wheel
torque ``u = h_dot`` (N m) and external torque ``T = T_C + T_D`` (N m, body
axes):

    x_dot = a x + b_wheel u + b_torque T + offset

``offset`` holds the constant terms ``h2 Omega`` (yaw) and ``-h1 Omega``
(roll) that a non-zero transverse wheel momentum brings.  Gravity gradient
is part of ``a`` when the configuration enables it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import SatelliteConfig

__all__ = ["LinearModel", "linear_coefficients", "linear_model"]


@dataclass(frozen=True)
class LinearModel:
    """``x_dot = a x + b_wheel u + b_torque T + offset`` (see module docstring)."""

    a: np.ndarray
    b_wheel: np.ndarray
    b_torque: np.ndarray
    offset: np.ndarray


def linear_coefficients(config: SatelliteConfig, wheel_momentum=None, inertia=None) -> dict:
    """The coefficients ``b1, a2, c2, a3, b3, c3`` of docs/physics.md §4.

    ``wheel_momentum`` (N m s, default ``(0, 0, bias)``) and ``inertia``
    (kg m^2, default the config's) may differ from the config, as for a
    controller's nominal model at the current wheel speeds.  With gravity
    gradient off, its stiffness parts ``3 (C-A) Omega^2`` (roll) and
    ``3 (B-A) Omega^2`` (pitch) are left out; the orbit-rate parts stay.
    """
    a, b, c = config.inertia if inertia is None else inertia
    h1, h2, h_pitch = config.nominal_wheel_momentum if wheel_momentum is None else wheel_momentum
    w = config.orbit_rate
    gg = 1.0 if config.gravity_gradient else 0.0
    # Linearised gravity gradient adds no yaw stiffness (its yaw torque is of
    # second order), 3 (C-A) W^2 to roll and all of pitch's; the rest is the
    # orbit-rate (kinematic) coupling, present with gravity gradient off too.
    return {
        "b1": (c - b) * w * w + w * h_pitch,
        "a2": (a + b - c) * w - h_pitch,
        "c2": (3.0 * gg + 1.0) * (c - a) * w * w + w * h_pitch,
        "a3": h2,
        "b3": -w * h1,
        "c3": 3.0 * gg * w * w * (b - a),
        "A": a, "B": b, "C": c, "H": h_pitch, "h1": h1, "h2": h2, "Omega": w,
    }


def linear_model(config: SatelliteConfig, wheel_momentum=None, inertia=None) -> LinearModel:
    """State-space matrices of docs/physics.md §4 (arguments as for
    :func:`linear_coefficients`)."""
    k = linear_coefficients(config, wheel_momentum, inertia)
    a, b, c, w = k["A"], k["B"], k["C"], k["Omega"]
    h1, h2, h_pitch = k["h1"], k["h2"], k["H"]
    m = np.zeros((6, 6))
    m[0:3, 3:6] = np.eye(3)
    # yaw:   A psi1'' + b1 psi1 + [(C-A-B) W + H] psi2' - h2 (W + psi3') + h1_dot = T1
    m[3, 0] = -k["b1"] / a
    m[3, 4] = -((c - a - b) * w + h_pitch) / a
    m[3, 5] = h2 / a
    # roll:  B psi2'' + c2 psi2 + a2 psi1' + h1 (W + psi3') + h2_dot = T2
    m[4, 1] = -k["c2"] / b
    m[4, 3] = -k["a2"] / b
    m[4, 5] = -h1 / b
    # pitch: C psi3'' + c3 psi3 + a3 psi1' + b3 psi1 - W h2 psi2 - h1 psi2' + h3_dot = T3
    m[5, 2] = -k["c3"] / c
    m[5, 3] = -k["a3"] / c
    m[5, 0] = -k["b3"] / c
    m[5, 1] = w * h2 / c
    m[5, 4] = h1 / c
    b_torque = np.zeros((6, 3))
    b_torque[3:6] = np.diag([1.0 / a, 1.0 / b, 1.0 / c])
    offset = np.array([0.0, 0.0, 0.0, h2 * w / a, -h1 * w / b, 0.0])
    return LinearModel(a=m, b_wheel=-b_torque, b_torque=b_torque, offset=offset)
