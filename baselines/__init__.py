"""Classical controllers for the satellite: the paper's method and its
variants (:mod:`baselines.paper`), their gain design (:mod:`baselines.gains`)
and observers (:mod:`baselines.observers`), and the controller registry
(:mod:`baselines.registry`) the benchmark and the command line read.

Every controller is a :class:`sat_attitude_env.policy.Policy` designed from
a nominal :class:`~sat_attitude_env.SatelliteConfig`::

    from baselines import PaperBaseline
    from sat_attitude_env.evaluation import evaluate

    rows = evaluate(PaperBaseline(), "paper", seeds=[0, 1], orbits=2.0)
"""

from .gains import design_gains
from .lqg import LQGBaseline
from .paper import FullStateBaseline, PaperBaseline, SteadyStateYawBaseline
from .registry import CONTROLLERS, ControllerSpec, make_controller, register

__all__ = ["PaperBaseline", "FullStateBaseline", "SteadyStateYawBaseline", "LQGBaseline", "design_gains",
           "CONTROLLERS", "ControllerSpec", "make_controller", "register"]
