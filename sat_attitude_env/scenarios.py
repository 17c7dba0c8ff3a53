"""Named evaluation scenarios: a registry of frozen :class:`Scenario`
records.

A scenario says what is simulated (``SatelliteConfig`` fields, reset
options, how evaluation seeds map to environment seeds) and what the
controller is told: ``nominal``, the satellite a controller for this
scenario is designed for.  The two differ on purpose in ``robust`` and
``generalization`` (the truth is randomised, the controller keeps the
paper's model); in ``other_satellite`` the nominal is that satellite, so a
controller built from it flies at the right orbit rate.  The evaluator
checks a controller's ``config`` against the simulated control and orbit
periods (:func:`sat_attitude_env.evaluation.check_policy_config`).

Adding a scenario is one :func:`register_scenario` call.
"""

from __future__ import annotations

import dataclasses
import math
import types
from dataclasses import dataclass, field
from typing import Mapping, Optional

import gymnasium as gym

from . import ENV_ID, FULL_STATE_ENV_ID
from .config import ONE_DAY, DomainRandomization, SatelliteConfig
from .faults import SensorOutages, WheelFailure
from .maneuver import MANEUVER_ENV_ID, ManeuverConfig
from .task import validate_options
from .validation import check_choice, check_finite_positive

__all__ = ["Scenario", "SCENARIOS", "ONE_DAY_ORBITS", "GENERALIZATION_SEED_OFFSET", "register_scenario",
           "get_scenario", "scenario", "make_env"]

#: One day in paper-orbit periods (12.42).
ONE_DAY_ORBITS = ONE_DAY / SatelliteConfig().orbit_period

#: Evaluation seed ``s`` of the ``generalization`` scenario runs environment
#: seed ``s + GENERALIZATION_SEED_OFFSET``.  Training uses seeds from its
#: ``--seed`` up to ``--seed + n_envs`` and its periodic evaluation
#: ``--eval-seed`` (10 000) onwards; 50 000 keeps clear of both for any
#: budget this project trains with.
GENERALIZATION_SEED_OFFSET = 50_000


def _frozen(mapping: Optional[Mapping]) -> Mapping:
    return types.MappingProxyType(dict(mapping or {}))


@dataclass(frozen=True)
class Scenario:
    """One evaluation scenario.

    Attributes:
        name: registry key.
        description: one line for tables.
        fields: ``SatelliteConfig`` fields of the simulated satellite
            (``episode_orbits`` is the default episode length).
        nominal: the ``SatelliteConfig`` a controller for this scenario is
            built from (its model of the satellite).
        reset_options: ``reset(options=...)`` of every episode (e.g. an exact
            initial attitude), or empty.
        seed_offset: evaluation seed ``s`` runs environment seed
            ``s + seed_offset``.
        yaw_settling: report the time for a yaw estimate to settle (the
            scenarios where yaw is observable).
        env_id: the registered environment simulated (default: Earth
            pointing, or its full-state twin when a controller measures yaw).
        env_kwargs: the environment's keywords that are not
            ``SatelliteConfig`` fields (e.g. the maneuver task's
            ``maneuver``).
    """

    name: str
    description: str
    fields: Mapping = field(default_factory=dict)
    nominal: SatelliteConfig = field(default_factory=SatelliteConfig)
    reset_options: Mapping = field(default_factory=dict)
    seed_offset: int = 0
    yaw_settling: bool = False
    env_id: Optional[str] = None
    env_kwargs: Mapping = field(default_factory=dict)

    def __post_init__(self):
        object.__setattr__(self, "fields", _frozen(self.fields))
        object.__setattr__(self, "reset_options", _frozen(self.reset_options))
        object.__setattr__(self, "env_kwargs", _frozen(self.env_kwargs))
        if not isinstance(self.nominal, SatelliteConfig):
            raise ValueError(f"scenario {self.name!r}: nominal must be a SatelliteConfig, "
                             f"got {type(self.nominal).__name__}")
        if isinstance(self.seed_offset, bool) or not isinstance(self.seed_offset, int) or self.seed_offset < 0:
            raise ValueError(f"scenario {self.name!r}: seed_offset={self.seed_offset!r} must be an int >= 0")
        if self.env_id is None:
            validate_options(dict(self.reset_options), self.config())

    def env_fields(self, orbits: Optional[float] = None, **overrides) -> dict:
        """The ``gymnasium.make`` keywords: the scenario's fields, the episode
        length ``orbits`` if given, then ``overrides``; validated."""
        fields = dict(self.fields)
        if orbits is not None:
            fields["episode_orbits"] = check_finite_positive("orbits", orbits)
        fields.update(overrides)
        SatelliteConfig.from_kwargs(**fields)
        return fields

    def config(self, orbits: Optional[float] = None, **overrides) -> SatelliteConfig:
        """The simulated ``SatelliteConfig``."""
        return SatelliteConfig.from_kwargs(**self.env_fields(orbits, **overrides))

    def env_seeds(self, seeds) -> list:
        """Environment seeds of evaluation ``seeds``."""
        return [int(s) + self.seed_offset for s in seeds]


#: The registry: name -> :class:`Scenario`.
SCENARIOS: dict = {}


def register_scenario(scenario: Scenario) -> Scenario:
    """Add ``scenario`` to :data:`SCENARIOS` (``ValueError`` if the name is
    taken)."""
    if scenario.name in SCENARIOS:
        raise ValueError(f"scenario {scenario.name!r} is already registered")
    SCENARIOS[scenario.name] = scenario
    return scenario


def get_scenario(name) -> Scenario:
    """The registered scenario ``name`` (a :class:`Scenario` passes through)."""
    if isinstance(name, Scenario):
        return name
    check_choice("scenario", name, SCENARIOS)
    return SCENARIOS[name]


_OTHER = dict(inertia=(400.0, 380.0, 120.0), bias_momentum=8.0, orbit_period=5700.0, inclination_deg=97.0)

register_scenario(Scenario(
    "paper", "the paper's satellite, disturbances and earth-sensor noise; one day",
    dict(episode_orbits=ONE_DAY_ORBITS)))
register_scenario(Scenario(
    "robust", "DomainRandomization.robustness_scenario(): inertia +-10 %, disturbance x3, "
              "sensor noise x2; one day",
    dict(episode_orbits=ONE_DAY_ORBITS, randomization=DomainRandomization.robustness_scenario())))
register_scenario(Scenario(
    "noiseless", "paper satellite and disturbances, no sensor noise; one day",
    dict(episode_orbits=ONE_DAY_ORBITS, earth_sensor_sigma=0.0)))
register_scenario(Scenario(
    "quiet", "paper satellite, no disturbance, no sensor noise; one day",
    dict(episode_orbits=ONE_DAY_ORBITS, earth_sensor_sigma=0.0, disturbance=False)))
register_scenario(Scenario(
    "other_satellite", "a different satellite: inertia (400, 380, 120) kg m^2, bias 8 N m s, "
                       "5700 s polar orbit (97 deg); controllers designed for it; one day",
    dict(episode_orbits=ONE_DAY / 5700.0, **_OTHER), nominal=SatelliteConfig(**_OTHER)))
register_scenario(Scenario(
    "generalization", "DomainRandomization.generalization_scenario(): every episode draws each axis' "
                      "constant and orbit-rate disturbance with amplitudes up to 3x the paper's, random "
                      "phases and signs, and a true field the onboard dipole gets wrong (a dipole tilted "
                      "10-15 deg at a random right ascension, turning with the Earth, strength +-10 %); "
                      f"evaluation seeds offset by {GENERALIZATION_SEED_OFFSET}, disjoint from training "
                      "seeds; one day",
    dict(episode_orbits=ONE_DAY_ORBITS, randomization=DomainRandomization.generalization_scenario()),
    seed_offset=GENERALIZATION_SEED_OFFSET))
# The same draws of the disturbance with the true field equal to the onboard
# model: a controller that uses its coils as a yaw sensor beats the
# yaw-blind floor here, and only here (docs/physics.md, active sensing).
register_scenario(Scenario(
    "generalization_exact_field", "as generalization with the true field exactly the onboard non-tilted "
                                  "dipole (the scenario before the field-model error; it lets active "
                                  "magnetic sensing beat the yaw-blind floor); one day",
    dict(episode_orbits=ONE_DAY_ORBITS,
         randomization=DomainRandomization.generalization_scenario(field_error=False)),
    seed_offset=GENERALIZATION_SEED_OFFSET))
register_scenario(Scenario(
    "yaw_observable", "yaw starts 0.5 deg off (roll, pitch 0), no disturbance torque (the paper's has "
                      "parts the sensors cannot see): an estimator can find yaw; 3 orbits",
    dict(episode_orbits=3.0, disturbance=False),
    reset_options=dict(attitude=(math.radians(0.5), 0.0, 0.0)), yaw_settling=True))

register_scenario(Scenario(
    "igrf", "the paper's satellite in the IGRF-14 field (epoch 2025.0, node at right ascension 0, the "
            "Earth turning under the orbit); controllers keep their onboard non-tilted dipole, as in "
            "flight; needs the igrf extra; one day",
    dict(episode_orbits=ONE_DAY_ORBITS, magnetic_field="igrf", igrf_epoch=2025.0)))

# Faults (docs/faults.md): the paper's day with one fault each; the
# controllers' nominal is the fault-free satellite (they learn of a failure
# or an outage from the observation's validity flags, never from the config).
register_scenario(Scenario(
    "wheel_failure", "the paper's day; the yaw or the roll wheel (drawn) fails off at a time drawn in the first "
                     "half of the day and coasts down (friction time constant 600 s); the observation's "
                     "wheel_valid flags say which and when",
    dict(episode_orbits=ONE_DAY_ORBITS,
         wheel_failure=WheelFailure(wheels=(0, 1), time=(0.0, 0.5 * ONE_DAY), friction_time_constant=600.0))))
register_scenario(Scenario(
    "sensor_outage", "the paper's day with earth-sensor outages (Sun or Moon in view): 4 a day expected "
                     "(Poisson), each 30-600 s; the reading holds its last valid value, earth_sensor_valid is 0",
    dict(episode_orbits=ONE_DAY_ORBITS, earth_sensor_outages=SensorOutages(per_day=4.0, duration=(30.0, 600.0)))))
register_scenario(Scenario(
    "biased_sensors", "the paper's day with biased sensors, drawn per episode: earth-sensor bias +-0.05 deg per "
                      "axis, tachometer bias +-0.02 N m s and scale error +-1 % per wheel",
    dict(episode_orbits=ONE_DAY_ORBITS,
         randomization=DomainRandomization(earth_sensor_bias=math.radians(0.05), tachometer_bias=0.02,
                                           tachometer_scale_error=0.01))))

#: The maneuver scenarios' plans: as many slews as the wheel budget allows
#: to fill most of the day (32 drawn; those past its end are dropped), so
#: that what the evaluator scores after the first orbit is mostly maneuvers
#: (median largest target angle over seeds 0-4: 8.1 deg before 28000 s,
#: 6.8 deg after; docs/physics.md §9).
_DAY_PLAN = ManeuverConfig(slews=(32, 32))

register_scenario(Scenario(
    "maneuver", f"Maneuver-v0: a plan drawn per seed ({_DAY_PLAN.describe()}), from 2000 s to ~55000 s, "
                "then Earth pointing; the paper's satellite, disturbances and noise; one day",
    dict(episode_orbits=ONE_DAY_ORBITS), env_id=MANEUVER_ENV_ID, env_kwargs=dict(maneuver=_DAY_PLAN)))
register_scenario(Scenario(
    "maneuver_nonsmooth", "as maneuver with constant-rate slews (the desired rate steps at each slew's start "
                          "and end: smooth=False); one day",
    dict(episode_orbits=ONE_DAY_ORBITS), env_id=MANEUVER_ENV_ID,
    env_kwargs=dict(maneuver=dataclasses.replace(_DAY_PLAN, smooth=False))))


def scenario(name, orbits: Optional[float] = None, full_state: bool = False, **overrides) -> tuple:
    """``(env_id, kwargs)`` for scenario ``name``:
    ``gymnasium.make_vec(env_id, num_envs=n,
    vectorization_mode="vector_entry_point", **kwargs)``.
    ``orbits`` sets the episode length; ``overrides`` replace config
    fields.  ``full_state`` selects the Earth-pointing twin that measures
    yaw; a scenario with its own ``env_id`` has none (``ValueError``)."""
    sc = get_scenario(name)
    fields = sc.env_fields(orbits, **overrides)
    if sc.env_id is not None:
        if full_state:
            raise ValueError(f"scenario {sc.name!r} simulates {sc.env_id}, which has no full-state "
                             "(measured yaw) variant")
        return sc.env_id, fields | dict(sc.env_kwargs)
    return (FULL_STATE_ENV_ID if full_state else ENV_ID), fields


def make_env(name, num_envs: int, orbits: Optional[float] = None, full_state: bool = False,
             **overrides):
    """The vectorised environment of a scenario (NextStep autoreset)."""
    env_id, fields = scenario(name, orbits, full_state, **overrides)
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **fields)
