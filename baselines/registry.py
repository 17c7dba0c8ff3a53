"""The controller registry: every classical controller the benchmark, the
paper reproduction and the command line know, one entry each.

An entry names a factory ``factory(config, *, observation_names=None,
name=None) -> Policy`` that designs the controller from a nominal
``SatelliteConfig`` (so a scenario's nominal satellite gives a controller
tuned for it), plus what the reports need: a label, whether it sees yaw,
the environment id it is meant for, and its stage in the paper (or None).
Adding a controller is one :func:`register` call.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Callable, Optional, Sequence

from sat_attitude_env import ENV_ID, FULL_STATE_ENV_ID
from sat_attitude_env.observation import ObservationLayout
from sat_attitude_env.scenarios import get_scenario
from sat_attitude_env.validation import check_choice

from .lqg import LQGBaseline
from .lqg_dither import LQGDitherBaseline
from .maneuver import ManeuverBaseline
from .maneuver_lqg import PlanLQG
from .paper import FullStateBaseline, PaperBaseline, SteadyStateYawBaseline

__all__ = ["ControllerSpec", "CONTROLLERS", "register", "make_controller", "controllers_for", "flies_on",
           "observation_names_of",
           "stage_policies"]


@dataclass(frozen=True)
class ControllerSpec:
    """One registered controller.

    Attributes:
        name: registry key and command-line name (``--policy paper``).
        label: the row label in tables (prefixed ``stage N:`` when ``stage``
            is set).
        factory: ``factory(config, *, observation_names=None, name=None)``.
        sees_yaw: reads the measured yaw (only on ``EarthPointingFullState-v0``).
        env_id: the environment id the controller is meant for.
        stage: its stage in the paper's reproduction (1-4), or None.
        description: one line for ``--help``.
    """

    name: str
    label: str
    factory: Callable
    sees_yaw: bool = False
    env_id: str = ENV_ID
    stage: Optional[int] = None
    description: str = ""

    @property
    def row_label(self) -> str:
        return self.label if self.stage is None else f"stage {self.stage}: {self.label}"


#: The registry: name -> :class:`ControllerSpec`, in registration order.
CONTROLLERS: dict = {}


def register(spec: ControllerSpec) -> ControllerSpec:
    """Add ``spec`` to :data:`CONTROLLERS` (``ValueError`` if the name or
    stage is taken)."""
    if spec.name in CONTROLLERS:
        raise ValueError(f"controller {spec.name!r} is already registered")
    if spec.stage is not None and any(s.stage == spec.stage for s in CONTROLLERS.values()):
        raise ValueError(f"stage {spec.stage} already has a controller")
    CONTROLLERS[spec.name] = spec
    return spec


def make_controller(name: str, config=None, *, observation_names: Optional[Sequence[str]] = None,
                    label: Optional[str] = None):
    """The registered controller ``name`` designed for nominal ``config``
    (default: the paper's satellite), labelled ``label`` (default: its row
    label)."""
    check_choice("controller", name, CONTROLLERS)
    spec = CONTROLLERS[name]
    return spec.factory(config, observation_names=observation_names, name=label or spec.row_label)


def flies_on(env_id: str, scenario) -> bool:
    """Whether a controller or agent made for ``env_id`` can fly
    ``scenario``: the Earth-pointing ids (with or without measured yaw) fly
    the Earth-pointing scenarios, any other id only the scenarios that
    simulate it."""
    simulated = get_scenario(scenario).env_id
    if simulated is None:
        return env_id in (ENV_ID, FULL_STATE_ENV_ID)
    return env_id == simulated


def controllers_for(scenario, names: Optional[Sequence[str]] = None, full_state: bool = True) -> list:
    """The controllers ``names`` (default: all registered that fly
    ``scenario``, :func:`flies_on`) built from the nominal config of
    ``scenario``.  On Earth pointing they read the full-state observation
    layout by name (so they can share one simulation with stage 1) unless
    ``full_state`` is False; a named controller that cannot fly the
    scenario raises ``ValueError``."""
    sc = get_scenario(scenario)
    if names is None:
        names = [n for n, spec in CONTROLLERS.items() if flies_on(spec.env_id, sc)]
    for n in names:
        check_choice("controller", n, CONTROLLERS)
        if not flies_on(CONTROLLERS[n].env_id, sc):
            raise ValueError(f"controller {n!r} is made for {CONTROLLERS[n].env_id} and cannot fly "
                             f"scenario {sc.name!r}")
    layout = observation_names_of(sc, full_state)
    return [make_controller(n, sc.nominal, observation_names=layout) for n in names]


def observation_names_of(scenario, full_state: bool) -> Optional[tuple]:
    """The observation names of ``scenario``'s Earth-pointing environment
    (with the measured yaw when ``full_state``; with the validity flags
    when it configures outages or a wheel failure), or None on another
    task (its controllers take their own environment's)."""
    sc = get_scenario(scenario)
    if sc.env_id is not None:
        return None
    return ObservationLayout(full_state=full_state).for_config(sc.config()).names()


def stage_policies(config=None) -> list:
    """``[(stage, policy)]`` for the registered paper stages in stage order,
    all reading the full-state observation layout by name."""
    names = ObservationLayout(full_state=True).names()
    staged = sorted((s for s in CONTROLLERS.values() if s.stage is not None), key=lambda s: s.stage)
    return [(s.stage, make_controller(s.name, config, observation_names=names)) for s in staged]


register(ControllerSpec("full-state", "FullStateBaseline", FullStateBaseline, sees_yaw=True,
                        env_id=FULL_STATE_ENV_ID, stage=1,
                        description="the paper's controller fed the measured yaw (full-state env)"))
register(ControllerSpec("paper", "PaperBaseline", PaperBaseline, stage=2,
                        description="the paper's method: pseudo-measurement and yaw observer"))
register(ControllerSpec("steady-state", "SteadyStateYawBaseline", SteadyStateYawBaseline, stage=3,
                        description="the steady-state yaw-rate estimate, paper gains"))
register(ControllerSpec("steady-state-raised", "SteadyStateYawBaseline(raised)",
                        functools.partial(SteadyStateYawBaseline, raised=True), stage=4,
                        description="the steady-state yaw-rate estimate, raised gains"))
register(ControllerSpec("lqg", "LQGBaseline", LQGBaseline,
                        description="reference at the yaw-blind limit: Kalman filter with roll/pitch "
                                    "disturbance states, LQR, disturbance feed-forward"))
register(ControllerSpec("lqg-dither", "LQGDitherBaseline", LQGDitherBaseline,
                        description="active magnetic sensing: the LQG with yaw disturbance states, the "
                                    "bilinear coil term and a square-wave dither on the radial coil "
                                    "(needs the exact field: docs/physics.md §8)"))
register(ControllerSpec("paper-maneuver", "ManeuverBaseline(nonlinear)",
                        functools.partial(ManeuverBaseline, decoupling="nonlinear"),
                        env_id=ManeuverBaseline.env_id,
                        description="the paper's method in the desired frame, nonlinear one-way "
                                    "decoupling (eqs. 17-18)"))
register(ControllerSpec("paper-maneuver-linear", "ManeuverBaseline(linear)",
                        functools.partial(ManeuverBaseline, decoupling="linear"),
                        env_id=ManeuverBaseline.env_id,
                        description="the paper's method in the desired frame, linear one-way "
                                    "decoupling plus the desired motion's feed-forward"))
register(ControllerSpec("lqg-maneuver", "PlanLQG", PlanLQG, env_id=PlanLQG.env_id,
                        description="the LQG reference in deviation coordinates, its filter re-linearised "
                                    "along the plan"))
