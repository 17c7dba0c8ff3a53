"""Sensor models and their noise streams.

* Earth (horizon) sensor: roll and pitch of the nadir direction,
  ``roll = atan2(r3, r1)``, ``pitch = atan2(-r2, r1)``, where ``r`` is the
  radial unit vector in body axes (PHYSICS.md §3;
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
    """Standard-normal sensor noise for ``n`` satellites, each from its own
    ``numpy.random.Generator``, drawn ``block`` rows at a time.

    ``buffer[position[i], i]`` is satellite ``i``'s next row of draws; the
    compiled episode step reads it and advances ``position``, and
    :meth:`refill` draws the next block of every satellite that used up its
    own.  The buffer is laid out ``(block, n, channels)`` so that one step's
    draws of all satellites (whose positions mostly agree) sit side by side
    in memory: read satellite by satellite from ``(n, block, channels)``
    they would cost a cache miss each.  Drawing in blocks makes noise cheap for thousands of satellites
    while satellite ``i`` still sees exactly the stream a lone satellite
    seeded the same way would, so the single and the vectorised
    environments agree bit for bit.
    """

    def __init__(self, n: int, channels: int, block: Optional[int] = None):
        self.channels = channels
        # About 32 MB of buffer whatever n: long blocks amortise the
        # per-draw call cost, which dominates for thousands of satellites.
        self.block = block or int(min(4096, max(64, 2**22 // (n * max(channels, 1)))))
        self.buffer = np.zeros((self.block, n, max(channels, 1)))
        self.position = np.zeros(n, dtype=np.int64)
        self._rngs: list = [None] * n

    def restart(self, index: int, rng: np.random.Generator) -> None:
        """Start a new noise stream for satellite ``index``, seeded by one draw
        from ``rng`` (called at each reset, after the reset's other draws).

        The stream has its own generator, so how many of its values were
        buffered and discarded never shifts ``rng``; and numpy's normal
        draws do not depend on how they are chunked, so the block length
        (which depends on ``n``) does not change any value."""
        self._rngs[index] = np.random.Generator(np.random.PCG64(int(rng.integers(2**63))))
        self._fill(index)

    def _fill(self, index: int) -> None:
        if self.channels:
            self.buffer[:, index, :self.channels] = self._rngs[index].standard_normal((self.block, self.channels))
        self.position[index] = 0

    def refill(self) -> None:
        """Draw the next block for every satellite whose block is used up."""
        for index in np.flatnonzero(self.position >= self.block):
            self._fill(index)
