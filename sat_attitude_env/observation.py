"""What the policy sees: the observation layout and the measurement step.

Shared by the single and the vectorised environments.  The measurement
functions work on components (Python floats or ``(n,)`` arrays).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._elementwise import clip
from .config import SatelliteConfig
from .dynamics import PhysicsParams
from .field import field_orbit
from .frames import attitude_and_nadir_angles, dcm_components
from .sensors import earth_sensor
from .torques import disturbance_torque, orbit_phase

__all__ = ["ObservationLayout", "measure"]


@dataclass(frozen=True)
class ObservationLayout:
    """Which optional parts an environment observes, its names and bounds.

    The base observation is always, in this order: measured roll and pitch
    (rad), the three measured wheel momenta (N m s), and cos and sin of the
    orbit phase ``Omega t``.  ``full_state`` appends the measured yaw (rad);
    ``last_action`` appends the previous normalised action (6);
    ``magnetometer`` appends the measured body-frame field (T, 3).
    """

    full_state: bool = False
    last_action: bool = False
    magnetometer: bool = False

    @classmethod
    def from_flags(cls, full_state, observe_last_action, observe_magnetometer) -> "ObservationLayout":
        """The layout from the environments' keyword arguments, checked."""
        for name, flag in (("full_state", full_state), ("observe_last_action", observe_last_action),
                           ("observe_magnetometer", observe_magnetometer)):
            if not isinstance(flag, bool):
                raise ValueError(f"{name}={flag!r}: must be True or False")
        return cls(full_state, observe_last_action, observe_magnetometer)

    def names(self) -> tuple:
        names = ["roll_measured", "pitch_measured", "wheel_momentum_1", "wheel_momentum_2",
                 "wheel_momentum_3", "cos_orbit_phase", "sin_orbit_phase"]
        if self.full_state:
            names.append("yaw_measured")
        if self.last_action:
            names += [f"last_action_{i}" for i in range(6)]
        if self.magnetometer:
            names += ["field_body_1", "field_body_2", "field_body_3"]
        return tuple(names)

    def bounds(self, config: SatelliteConfig):
        """``(low, high)`` float32 arrays.  Wheel momenta are bounded by the
        momentum limits about the largest bias randomisation can draw; the
        field by three times the dipole's strength at this orbit."""
        r = config.earth_sensor_range
        span = config.max_wheel_momentum
        bias_hi = config.bias_momentum * (1.0 + (config.randomization.bias_momentum
                                                 if config.randomization else 0.0))
        bias_lo = config.bias_momentum * (1.0 - (config.randomization.bias_momentum
                                                 if config.randomization else 0.0))
        low = [-r, -r, -span, -span, bias_lo - span, -1.0, -1.0]
        high = [r, r, span, span, bias_hi + span, 1.0, 1.0]
        if self.full_state:
            low.append(-r)
            high.append(r)
        if self.last_action:
            low += [-1.0] * 6
            high += [1.0] * 6
        if self.magnetometer:
            b = self.field_range(config)
            low += [-b] * 3
            high += [b] * 3
        return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)

    @staticmethod
    def field_range(config: SatelliteConfig) -> float:
        return 3.0 * config.earth_magnetic_moment / config.orbit_radius**3

    def noise_channels(self, config: SatelliteConfig) -> int:
        """Standard-normal draws per step: roll, pitch, [yaw], [3 tachometer],
        [3 magnetometer]."""
        return (2 + self.full_state + 3 * (config.tachometer_sigma > 0.0)
                + 3 * self.magnetometer)


def measure(q, w, h, t, p: PhysicsParams, noise, sigma, last_action, layout: ObservationLayout,
            config: SatelliteConfig):
    """Observation components and the truth at one instant.

    ``noise`` is a sequence of standard-normal components in the order of
    :meth:`ObservationLayout.noise_channels`; ``sigma`` the earth-sensor
    1-sigma noise (rad, per satellite under randomisation).

    Returns ``(observation, truth)``: ``observation`` a list of components;
    ``truth`` a dict of component tuples: ``attitude`` (yaw, roll, pitch,
    rad), ``body_rate`` (relative to the orbit frame, body axes, rad/s),
    ``magnetic_field`` (body, T) and ``disturbance_torque`` (body, N m).
    """
    c11, c12, c13, c21, c22, c23, c31, c32, c33 = dcm_components(*q)
    yaw, roll, pitch, nadir_roll, nadir_pitch = attitude_and_nadir_angles(c11, c12, c13, c21, c23, c31, c33)
    omega = p.orbit_rate
    rate = (w[0] - omega * c13, w[1] - omega * c23, w[2] - omega * c33)
    cos_u, sin_u = orbit_phase(t, p)
    if p.field_model is not None:
        bo = field_orbit(t, cos_u, sin_u, p)
        field = (c11 * bo[0] + c12 * bo[1] + c13 * bo[2],
                 c21 * bo[0] + c22 * bo[1] + c23 * bo[2],
                 c31 * bo[0] + c32 * bo[1] + c33 * bo[2])
    else:
        zero = 0.0 * cos_u
        field = (zero, zero, zero)
    dist = disturbance_torque(cos_u, sin_u, p) if p.disturbance else (0.0 * cos_u,) * 3

    r = config.earth_sensor_range
    roll_m, pitch_m = earth_sensor(nadir_roll, nadir_pitch, noise[0], noise[1], sigma, r)
    obs = [roll_m, pitch_m]
    k = 2
    if layout.full_state:
        yaw_m = clip(yaw + sigma * noise[2], -r, r)
        k = 3
    span = p.max_wheel_momentum
    bias = p.bias_momentum
    if config.tachometer_sigma > 0.0:
        s = config.tachometer_sigma
        h_m = (h[0] + s * noise[k], h[1] + s * noise[k + 1], h[2] + s * noise[k + 2])
        k += 3
    else:
        h_m = h
    obs += [clip(h_m[0], -span, span), clip(h_m[1], -span, span),
            clip(h_m[2], bias - span, bias + span)]
    obs += [cos_u, sin_u]
    if layout.full_state:
        obs.append(yaw_m)
    if layout.last_action:
        obs += list(last_action)
    if layout.magnetometer:
        s, b = config.magnetometer_sigma, layout.field_range(config)
        obs += [clip(field[i] + s * noise[k + i], -b, b) for i in range(3)]
    truth = {
        "attitude": (yaw, roll, pitch),
        "body_rate": rate,
        "magnetic_field": field,
        "disturbance_torque": dist,
    }
    return obs, truth


def is_finite_state(q, w, h) -> bool:
    """Whether every state component is finite (scalar components)."""
    # One sum is finite exactly when no term is NaN or infinite, short of an
    # overflow of terms near 1e308, which is no satellite state either.
    return math.isfinite(q[0] + q[1] + q[2] + q[3] + w[0] + w[1] + w[2] + h[0] + h[1] + h[2])
