# PPO residual agent on top of baselines.paper.PaperBaseline, trained on the
# disturbance randomisation (`sat-attitude train --algo ppo --hyperparams ppo_residual_dr`;
# agents.train's own key `policy: AsymmetricMlpPolicy`, not an RL Zoo file).
# ppo_residual.yml trains on the paper's one disturbance, and its agent learns that
# disturbance's feed-forward against the orbit phase; here every episode draws a new
# disturbance, so nothing tied to the orbit phase pays.  The base controller acts every
# 1-s period; the agent adds a held correction every 10 s, +-1e-4 N m on the wheels
# (wheel_scale 0.001) and +-0.3 A m^2 on the coils.  Timesteps are agent decisions of
# 10 simulated seconds.  See agents/README.md.
sat_attitude_env/EarthPointing-v0:
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: AsymmetricMlpPolicy
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  env_wrapper:
    - agents.wrappers.AgentWrapper:
        # 32 decisions = 320 s of observations and own actions.  The critic
        # (training only) also reads the truth, the drawn disturbance among it.
        spec: {history: 32, include_actions: true, decision_period: 10,
               wheel_scale: 0.001, coil_scale: 0.01,
               reward_scales: [3.0e-4, 1.0e-3, 1.0e-2], residual: paper,
               privileged: [attitude, body_rate, wheel_momentum, disturbance_torque]}
  env_kwargs:
    # Three orbits: every orbit phase of the field several times per episode.
    # The benchmark's initial conditions: with wheel momenta of +-1 N m s
    # (ppo_residual.yml's) the transient they start dominated the returns.
    episode_orbits: 3.0
    # Every episode a new disturbance (the generalization scenario's draw,
    # amplitudes up to 3x the paper's, random phases and signs) and the
    # robustness scenario's inertia and sensor-noise ranges.
    randomization: {disturbance_coefficients: 3.0, inertia: 0.1, sensor_noise_scale: [1.0, 2.0]}
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  # A horizon of ~10^4 s (1/(1-gamma) decisions of 10 s), about two orbits:
  # with 0.995 (2000 s) the agent lowered roll and raised yaw, which grows
  # over an orbit; with 0.999 yaw stayed nearer the base controller's and
  # pitch rose instead.  Neither run beat the base controller on `paper`
  # (agents/README.md), and neither is shipped.
  gamma: 0.999
  gae_lambda: 0.98
  learning_rate: !!float 1e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[256, 256]), log_std_init=-2.0)"
