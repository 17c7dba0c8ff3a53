"""Record the controllers' reference trajectories in ``controller_reference.npz``.

The file was recorded once, with the numpy implementation of the
controllers (commit b9c8d86, before the compiled kernels), so that
``tests/test_baselines.py::test_kernels_match_the_recorded_numpy_implementation``
can check the kernels against it.  Re-running this script with a later
implementation records *that* implementation and makes the test vacuous:
do so only on purpose, after a deliberate change of the controllers' output.

Each case runs its controller in closed loop on three satellites of
``EarthPointingFullState-v0`` (paper scenario, seeds 0-2) for 500 steps
and stores the observations it received (float64), its actions and its
diagnostics.  The ``saturating`` cases feed synthetic observations (large
angles, wheel momenta at their limits) that drive the torque, momentum and
dipole limits.

Run from the repository root: ``python tests/data/record_controller_reference.py``.
"""

import json
import os

import gymnasium as gym
import numpy as np

import sat_attitude_env  # noqa: F401  (registers the environments)
from baselines.gains import design_gains, paper_gains
from baselines.paper import FullStateBaseline, PaperBaseline, SteadyStateYawBaseline
from sat_attitude_env import FULL_STATE_ENV_ID
from sat_attitude_env.config import SatelliteConfig
from sat_attitude_env.observation import ObservationLayout
from sat_attitude_env.scenarios import scenario

STEPS = 500
SEEDS = (0, 1, 2)
OTHER = SatelliteConfig(inertia=(400.0, 380.0, 120.0), bias_momentum=8.0, orbit_period=5700.0,
                        inclination_deg=97.0)

#: name -> (class name, keyword arguments); "other" marks the designed-gains case,
#: "synthetic" the synthetic observations, "high_gains" raised roll/pitch gains.
CASES = {
    "stage1": ("FullStateBaseline", {"rate_filter": "kalman2"}),
    "stage2": ("PaperBaseline", {"rate_filter": "kalman2"}),
    "stage3": ("SteadyStateYawBaseline", {"rate_filter": "kalman2"}),
    "stage4": ("SteadyStateYawBaseline", {"rate_filter": "kalman2", "raised": True}),
    "paper_kalman": ("PaperBaseline", {"rate_filter": "kalman"}),
    "paper_derivative": ("PaperBaseline", {"rate_filter": "derivative"}),
    "stage1_derivative": ("FullStateBaseline", {"rate_filter": "derivative"}),
    "paper_no_feedforward": ("PaperBaseline", {"rate_filter": "kalman2", "coil_feedforward": False}),
    "paper_no_removal": ("PaperBaseline", {"rate_filter": "kalman2", "momentum_removal": False}),
    "other_designed": ("PaperBaseline", {"rate_filter": "kalman2", "other": True}),
    "saturating_stage1": ("FullStateBaseline", {"rate_filter": "kalman2", "synthetic": True}),
    "saturating_stage2": ("PaperBaseline", {"rate_filter": "kalman2", "synthetic": True}),
    "saturating_high_gains": ("PaperBaseline", {"rate_filter": "kalman2", "synthetic": True,
                                                "high_gains": True}),
}


def make(cls_name, kwargs):
    kw = {k: v for k, v in kwargs.items() if k not in ("other", "synthetic", "high_gains")}
    cls = {"FullStateBaseline": FullStateBaseline, "PaperBaseline": PaperBaseline,
           "SteadyStateYawBaseline": SteadyStateYawBaseline}[cls_name]
    names = ObservationLayout(full_state=True).names()
    if kwargs.get("other"):
        return cls(OTHER, design_gains(OTHER), observation_names=names, **kw)
    if kwargs.get("high_gains"):
        # Roll/pitch gains 100x the paper's: the wheel-torque rating clips.
        gains = paper_gains()
        gains = gains.replace(k_p2=100 * gains.k_p2, k_p3=100 * gains.k_p3)
        return cls(None, gains, observation_names=names, **kw)
    return cls(observation_names=names, **kw)


def synthetic_observations(seed):
    rng = np.random.default_rng(100 + seed)
    n = len(SEEDS)
    obs = np.empty((STEPS, n, 8))
    u = rng.uniform(0, 2 * np.pi, n) + 1.1e-3 * np.arange(STEPS)[:, None]
    obs[:, :, 0] = 0.3 * np.sin(0.01 * np.arange(STEPS))[:, None] + rng.normal(0, 0.05, (STEPS, n))
    obs[:, :, 1] = rng.normal(0, 0.2, (STEPS, n))
    obs[:, :, 2] = rng.choice([-4.0, 3.999, 0.5], (STEPS, n))
    obs[:, :, 3] = rng.choice([4.0, -3.9995, -0.2], (STEPS, n))
    obs[:, :, 4] = rng.choice([16.0, 8.0005, 12.3], (STEPS, n))
    obs[:, :, 5], obs[:, :, 6] = np.cos(u), np.sin(u)
    obs[:, :, 7] = rng.normal(0, 0.2, (STEPS, n))
    return obs


def run(cls_name, kwargs):
    policy = make(cls_name, kwargs)
    n = len(SEEDS)
    policy.reset(num_envs=n)
    actions, diags = [], []
    if kwargs.get("synthetic"):
        observations = synthetic_observations(0)
        for k in range(STEPS):
            actions.append(policy.act(observations[k]))
            diags.append(policy.diagnostics())
    else:
        env_id, fields = scenario("paper", full_state=True)
        env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **fields)
        obs, _ = env.reset(seed=list(SEEDS))
        observations = []
        for _ in range(STEPS):
            o = np.asarray(obs, dtype=np.float64)
            observations.append(o)
            a = policy.act(o)
            actions.append(a)
            diags.append(policy.diagnostics())
            obs, *_ = env.step(a)
        env.close()
        observations = np.stack(observations)
    out = {"observations": np.asarray(observations), "actions": np.stack(actions)}
    for key in diags[0]:
        out["diag_" + key] = np.stack([d[key] for d in diags])
    return out


def main():
    assert FULL_STATE_ENV_ID
    data = {"cases": np.array(json.dumps(CASES))}
    for name, (cls_name, kwargs) in CASES.items():
        for key, value in run(cls_name, kwargs).items():
            data[f"{name}/{key}"] = value
        print(name, "recorded")
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "controller_reference.npz")
    np.savez_compressed(path, **data)
    print(path)


if __name__ == "__main__":
    main()
