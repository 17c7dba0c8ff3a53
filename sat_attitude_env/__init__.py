"""sat-attitude-env: Earth-pointing bias-momentum satellite attitude control
without a yaw sensor, as a Gymnasium environment.

Importing the package registers three environment ids (Gymnasium 1.x has no
entry-point plugins):

* ``sat_attitude_env/EarthPointing-v0``: roll/pitch earth sensor, wheel
  tachometers and orbit phase; yaw is not measured.
* ``sat_attitude_env/EarthPointingFullState-v0``: the same plus a measured
  yaw with the same noise (the paper's stage 1).
* ``sat_attitude_env/Maneuver-v0``: large-angle slews of a desired frame
  relative to the orbit frame, tracked without a yaw sensor
  (:mod:`sat_attitude_env.maneuver`).

Each has a native vectorised entry point for ``gymnasium.make_vec``.
"""

from gymnasium.envs.registration import register, registry

from .config import DomainRandomization, SatelliteConfig
from .env import EarthPointingEnv
from .maneuver import MANEUVER_ENV_ID, ManeuverConfig, ManeuverPlan, Slew
from .maneuver_env import ManeuverEnv, ManeuverVectorEnv
from .vector_env import EarthPointingVectorEnv

__all__ = [
    "DomainRandomization",
    "EarthPointingEnv",
    "EarthPointingVectorEnv",
    "SatelliteConfig",
    "ENV_ID",
    "FULL_STATE_ENV_ID",
    "MANEUVER_ENV_ID",
    "ManeuverConfig",
    "ManeuverEnv",
    "ManeuverPlan",
    "ManeuverVectorEnv",
    "Slew",
]

__version__ = "0.1.0"

ENV_ID = "sat_attitude_env/EarthPointing-v0"
FULL_STATE_ENV_ID = "sat_attitude_env/EarthPointingFullState-v0"

for _id, _kwargs in ((ENV_ID, {}), (FULL_STATE_ENV_ID, {"full_state": True})):
    if _id not in registry:
        register(
            id=_id,
            entry_point="sat_attitude_env.env:EarthPointingEnv",
            vector_entry_point="sat_attitude_env.vector_env:EarthPointingVectorEnv",
            kwargs=_kwargs,
        )

if MANEUVER_ENV_ID not in registry:
    register(
        id=MANEUVER_ENV_ID,
        entry_point="sat_attitude_env.maneuver_env:ManeuverEnv",
        vector_entry_point="sat_attitude_env.maneuver_env:ManeuverVectorEnv",
    )
