"""Every registered environment id as a task the contract tests run over
(``tests/test_env_contracts.py``): a new task registered under
``sat_attitude_env/`` gets the checker, vector-equals-single, bad-input and
determinism tests for free.  What a task needs for short episodes (so that
autoreset is exercised) and its extra configurations go in :data:`CASES`."""

import importlib.util
import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import pytest

import sat_attitude_env
from sat_attitude_env import DomainRandomization, ManeuverConfig
from sat_attitude_env.faults import SensorOutages, WheelFailure

DEG = math.pi / 180.0
_IGRF = pytest.mark.skipif(importlib.util.find_spec("ppigrf") is None,
                           reason="the igrf extra (ppigrf) is not installed")


@dataclass(frozen=True)
class TaskCase:
    """A registered environment id and how the contract tests run it.

    Attributes:
        env_id: the registered id.
        short: keyword arguments that make episodes end within a few
            hundred steps, by termination and by truncation.
        steps: steps the vector-equals-single test takes.
        variants: further keyword arguments the vector test runs with
            (each a dict or a ``pytest.param``).
    """

    env_id: str
    short: dict = field(default_factory=dict)
    steps: int = 250
    variants: tuple = ()


def every_fault(duration: float, mode: str = "off") -> dict:
    """Config fields that turn every fault on within an episode of
    ``duration`` s: a wheel failure (drawn wheel and time), fixed and drawn
    outages, sensor biases and scale errors (fixed and drawn), a residual
    dipole and the command delay."""
    return dict(
        wheel_failure=WheelFailure(wheels=(0, 1, 2), time=(0.1 * duration, 0.5 * duration), mode=mode,
                                   friction_time_constant=30.0, stuck_torque=0.02, stuck_duration=0.2 * duration),
        earth_sensor_outages=SensorOutages(per_day=6.0 * 86400.0 / duration, duration=(2.0, 0.1 * duration),
                                           intervals=((0.05 * duration, 0.05 * duration),)),
        earth_sensor_bias=(1e-3, -2e-3), tachometer_bias=(0.01, -0.02, 0.03),
        tachometer_scale_error=(0.01, 0.0, -0.02), residual_dipole=(0.5, -1.0, 2.0), command_delay=True,
        randomization=DomainRandomization(earth_sensor_bias=1e-3, tachometer_bias=0.01,
                                          tachometer_scale_error=0.01, residual_dipole=1.0))


_EARTH_POINTING_SHORT = dict(episode_orbits=0.01, attitude_limit=0.006, initial_attitude_range=5e-3)
_EARTH_POINTING_VARIANTS = (
    dict(randomization=DomainRandomization.generalization_scenario()),
    pytest.param(dict(magnetic_field="igrf", raan_deg=40.0, igrf_epoch=2021.3), marks=_IGRF),
    dict(tachometer_sigma=1e-3, observe_magnetometer=True, observe_last_action=True),
    dict(randomization=DomainRandomization.robustness_scenario()),
    dict(full_state=True, magnetic_field="tilted_dipole"),
    dict(every_fault(69.59)),
    dict(every_fault(69.59, mode="stuck"), observe_last_action=True),
)

CASES = {
    sat_attitude_env.ENV_ID: TaskCase(sat_attitude_env.ENV_ID, _EARTH_POINTING_SHORT,
                                      variants=_EARTH_POINTING_VARIANTS),
    sat_attitude_env.FULL_STATE_ENV_ID: TaskCase(sat_attitude_env.FULL_STATE_ENV_ID, _EARTH_POINTING_SHORT),
    sat_attitude_env.MANEUVER_ENV_ID: TaskCase(
        sat_attitude_env.MANEUVER_ENV_ID,
        dict(episode_orbits=0.06, settle_time=50.0, attitude_limit=0.01, initial_attitude_range=5e-3,
             maneuver=ManeuverConfig(start=20.0, slews=(1, 3), slew_duration=(30.0, 60.0), dwell=(10.0, 40.0),
                                     max_roll=0.5 * DEG, max_pitch=0.5 * DEG, max_yaw=0.5 * DEG)),
        steps=900,
        variants=(dict(tachometer_sigma=1e-3, observe_magnetometer=True, full_state=True),
                  dict(randomization=DomainRandomization.generalization_scenario()),
                  dict(every_fault(417.5, mode="stuck")))),
}

#: Every environment id the package registers.
TASK_IDS = sorted(env_id for env_id in gym.registry if env_id.startswith("sat_attitude_env/"))


def task_case(env_id: str) -> TaskCase:
    """The case of ``env_id`` (a new task without one runs with its defaults)."""
    return CASES.get(env_id, TaskCase(env_id))


@pytest.fixture(params=TASK_IDS)
def task(request) -> TaskCase:
    """Each registered task in turn."""
    return task_case(request.param)


def pytest_generate_tests(metafunc):
    # ``task_variant``: every registered task with each of its variants.
    if "task_variant" in metafunc.fixturenames:
        params, ids = [], []
        for env_id in TASK_IDS:
            case = task_case(env_id)
            for k, variant in enumerate(({},) + case.variants):
                plain = isinstance(variant, dict)
                marks = () if plain else variant.marks
                kwargs = variant if plain else variant.values[0]
                params.append(pytest.param((case, kwargs), marks=marks))
                ids.append(f"{env_id.split('/')[-1]}-{k}")
        metafunc.parametrize("task_variant", params, ids=ids)


@pytest.fixture
def printed_array():
    """``run(code, jit_off)``: the array a Python snippet prints as JSON, run
    in a fresh interpreter with the kernels compiled or, with ``jit_off``,
    as the plain Python they are written in (``NUMBA_DISABLE_JIT=1``)."""
    def run(code: str, jit_off: bool) -> np.ndarray:
        env_vars = dict(os.environ, NUMBA_DISABLE_JIT="1" if jit_off else "0")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                             env=env_vars)
        return np.array(json.loads(out.stdout))
    return run
