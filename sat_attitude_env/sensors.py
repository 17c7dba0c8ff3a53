"""Sensor models and their noise streams.

* Earth (horizon) sensor: roll and pitch of the nadir direction,
  ``roll = atan2(r3, r1)``, ``pitch = atan2(-r2, r1)``, where ``r`` is the
  radial unit vector in body axes (docs/physics.md §3;
  :func:`sat_attitude_env.frames.nadir_angles`).  A rotation about the
  nadir leaves both unchanged: yaw is not measured.
* Wheel tachometers: the wheel momenta, optionally with white noise.
* Magnetometer (optional observation): the body-frame field with white noise.

Every sensor saturates at its range, so observations stay inside the
observation space whatever the noise draw.
"""

from __future__ import annotations

from typing import Optional

import numpy as np
from numba import njit

__all__ = ["NoiseBlocks", "earth_sensor"]


@njit(cache=True)
def earth_sensor(nadir_roll, nadir_pitch, noise_roll, noise_pitch, sigma, sensor_range):
    """Measured ``(roll, pitch)``, rad.

    ``nadir_roll``, ``nadir_pitch`` are the noise-free readings
    (:func:`sat_attitude_env.frames.nadir_angles`), ``noise_*``
    standard-normal draws, ``sigma`` the 1-sigma noise (rad); readings
    saturate at ``+-sensor_range`` (rad).  Scalars; compiled.
    """
    return (min(max(nadir_roll + sigma * noise_roll, -sensor_range), sensor_range),
            min(max(nadir_pitch + sigma * noise_pitch, -sensor_range), sensor_range))


class NoiseBlocks:
    """Standard-normal sensor noise for ``n`` satellites, drawn ``block``
    rows at a time.

    ``groups`` lists the sensors that draw, as ``(sensor, channels)`` pairs
    (:meth:`~sat_attitude_env.observation.ObservationLayout.noise_groups`):
    the earth sensor (roll, pitch) is always sensor 0.  Every sensor of every
    satellite draws from its own ``numpy.random.Generator``, so the earth
    sensor's noise is the same whatever else is observed (a full-state or
    magnetometer layout does not shift the roll and pitch draws).

    ``buffer[position[i], i]`` is satellite ``i``'s next row of draws, the
    sensors' channels side by side in the order of ``groups``; the compiled
    episode step reads it and advances ``position``, and :meth:`refill` draws
    the next block of every satellite that used up its own.  The buffer is
    laid out ``(block, n, channels)`` so that one step's draws of all
    satellites (whose positions mostly agree) sit side by side in memory:
    read satellite by satellite from ``(n, block, channels)`` they would cost
    a cache miss each.  Drawing in blocks makes noise cheap for thousands of
    satellites while satellite ``i`` still sees exactly the streams a lone
    satellite seeded the same way would, so the single and the vectorised
    environments agree bit for bit.
    """

    def __init__(self, n: int, groups, block: Optional[int] = None):
        self.groups = tuple((int(sensor), int(width)) for sensor, width in groups)
        self.channels = channels = sum(width for _, width in self.groups)
        # About 32 MB of buffer whatever n: long blocks amortise the
        # per-draw call cost, which dominates for thousands of satellites.
        self.block = block or int(min(4096, max(64, 2**22 // (n * max(channels, 1)))))
        self.buffer = np.zeros((self.block, n, max(channels, 1)))
        self.position = np.zeros(n, dtype=np.int64)
        self._rngs: list = [None] * n

    def restart(self, index: int, rng: np.random.Generator) -> int:
        """Start new noise streams for satellite ``index``, seeded by one draw
        from ``rng`` (called at each reset, after the reset's other draws),
        and return that seed:
        the earth sensor's generator from that seed, every other sensor's
        from the seed and the sensor's number.

        The streams have their own generators, so how many of their values
        were buffered and discarded never shifts ``rng``; and numpy's normal
        draws do not depend on how they are chunked, so the block length
        (which depends on ``n``) does not change any value."""
        seed = int(rng.integers(2**63))
        self._rngs[index] = [np.random.Generator(np.random.PCG64(
            seed if sensor == 0 else np.random.SeedSequence([seed, sensor]))) for sensor, _ in self.groups]
        self._fill(index)
        return seed

    def _fill(self, index: int) -> None:
        start = 0
        for generator, (_, width) in zip(self._rngs[index], self.groups):
            self.buffer[:, index, start:start + width] = generator.standard_normal((self.block, width))
            start += width
        self.position[index] = 0

    def refill(self) -> None:
        """Draw the next block for every satellite whose block is used up."""
        for index in np.flatnonzero(self.position >= self.block):
            self._fill(index)
