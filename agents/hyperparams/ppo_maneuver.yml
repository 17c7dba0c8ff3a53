# Stand-alone PPO on the maneuver task (`sat_attitude_env/Maneuver-v0`), plans drawn
# every episode by the environment's default ManeuverConfig() (2-4 slews; the `maneuver`
# scenario draws 32 per day) (agents.train's own key `policy: AsymmetricMlpPolicy`, not an
# RL Zoo file):
#   sat-attitude train --algo ppo --env sat_attitude_env/Maneuver-v0 --hyperparams ppo_maneuver \
#       --eval-scenarios maneuver --eval-orbits 2 --out runs/maneuver_ppo
# Timesteps are agent decisions of 10 simulated seconds.  See agents/README.md.
sat_attitude_env/Maneuver-v0:
  n_envs: 16
  n_timesteps: !!float 6e6
  policy: AsymmetricMlpPolicy
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  env_wrapper:
    - agents.wrappers.AgentWrapper:
        # 16 decisions = 160 s of observations (nadir angles, wheel momenta,
        # orbit phase, the plan's desired angles, rates and accelerations)
        # and own actions.  Wheel scale 0.15: +-1.5e-2 N m, what the drawn
        # smooth plans ask of the wheels (up to ~2e-2 N m on the largest,
        # wheel_need) against the resolution a Gaussian policy needs to hold
        # ~1e-4 N m; coil scale 0.15 (+-4.5 A m^2) for momentum removal.
        # The critic (training only) also reads the truth: the tracking error
        # and rate among it.
        spec: {history: 16, include_actions: true, decision_period: 10,
               wheel_scale: 0.15, coil_scale: 0.15,
               reward_scales: [1.0e-3, 1.0e-2, 0.1],
               privileged: [tracking_error, tracking_rate, body_rate, wheel_momentum, disturbance_torque]}
  env_kwargs:
    # Two orbits: the plan (2-4 slews from 2000 s) and a long hold after it,
    # where the nadir-pointing drift shows (a one-orbit Earth-pointing agent
    # drifted over the benchmark day).
    episode_orbits: 2.0
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  # log_std -2.5: exploration ~1e-3 N m on the wheels (0.08 of the 1.5e-2 N m scale).
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[256, 256]), log_std_init=-2.5)"
