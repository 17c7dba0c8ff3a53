"""Named evaluation scenarios: the SatelliteConfig fields of each and the
vectorised environment that runs it."""

from __future__ import annotations

import math
from typing import Optional

import gymnasium as gym

from . import ENV_ID, FULL_STATE_ENV_ID
from .config import ONE_DAY, DomainRandomization, SatelliteConfig

__all__ = ["SCENARIOS", "ONE_DAY_ORBITS", "scenario", "make_env"]

#: One day in paper-orbit periods (12.42).
ONE_DAY_ORBITS = ONE_DAY / SatelliteConfig().orbit_period

#: Named scenarios: SatelliteConfig fields (``episode_orbits`` is the default
#: length, overridden by ``orbits``).
SCENARIOS = {
    "paper": dict(description="the paper's satellite, disturbances and earth-sensor noise; one day",
                  fields=dict(episode_orbits=ONE_DAY_ORBITS)),
    "robust": dict(description="DomainRandomization.robustness_scenario(): inertia +-10 %, "
                               "disturbance x3, sensor noise x2; one day",
                   fields=dict(episode_orbits=ONE_DAY_ORBITS,
                               randomization=DomainRandomization.robustness_scenario())),
    "noiseless": dict(description="paper satellite and disturbances, no sensor noise; one day",
                      fields=dict(episode_orbits=ONE_DAY_ORBITS, earth_sensor_sigma=0.0)),
    "quiet": dict(description="paper satellite, no disturbance, no sensor noise; one day",
                  fields=dict(episode_orbits=ONE_DAY_ORBITS, earth_sensor_sigma=0.0,
                              disturbance=False)),
    "other_satellite": dict(description="a different satellite: inertia (400, 380, 120) kg m^2, "
                                        "bias 8 N m s, 5700 s polar orbit (97 deg); one day",
                            fields=dict(episode_orbits=ONE_DAY / 5700.0, inertia=(400.0, 380.0, 120.0),
                                        bias_momentum=8.0, orbit_period=5700.0,
                                        inclination_deg=97.0)),
}

def scenario(name: str, orbits: Optional[float] = None, full_state: bool = False, **overrides) -> tuple:
    """``(env_id, config_fields)`` for scenario ``name`` (one of
    :data:`SCENARIOS`): ``gymnasium.make_vec(env_id, num_envs=n,
    vectorization_mode="vector_entry_point", **config_fields)``.
    ``orbits`` sets the episode length; ``overrides`` replace config
    fields."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; known: {sorted(SCENARIOS)}")
    fields = dict(SCENARIOS[name]["fields"])
    if orbits is not None:
        if not isinstance(orbits, (int, float)) or not math.isfinite(orbits) or orbits <= 0:
            raise ValueError(f"orbits={orbits!r}: must be a finite number > 0")
        fields["episode_orbits"] = float(orbits)
    fields.update(overrides)
    SatelliteConfig.from_kwargs(**fields)  # validates
    return (FULL_STATE_ENV_ID if full_state else ENV_ID), fields


def make_env(name: str, num_envs: int, orbits: Optional[float] = None, full_state: bool = False,
             **overrides):
    """The vectorised environment of a scenario (NextStep autoreset)."""
    env_id, fields = scenario(name, orbits, full_state, **overrides)
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **fields)
