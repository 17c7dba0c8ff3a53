# SAC, RL Zoo format; see ppo.yml and agents/README.md.
# Training episodes of 3 orbits: the 1-orbit PPO agent diverged slowly over the benchmark day.
sat_attitude_env/EarthPointing-v0: &sac
  n_envs: 4
  n_timesteps: !!float 5e5
  policy: MlpPolicy
  normalize: "{'norm_obs': True, 'norm_reward': False, 'clip_obs': 10.0}"
  env_wrapper:
    - agents.wrappers.AgentWrapper:
        spec: {history: 16, include_actions: true, decision_period: 10,
               wheel_scale: 0.01, coil_scale: 0.05,
               reward_scales: [1.0e-3, 1.0e-2, 0.1]}
  env_kwargs:
    episode_orbits: 3.0
    initial_attitude_range: 0.01
    initial_rate_range: 2.0e-5
    initial_wheel_range: 1.0
  buffer_size: 300000
  learning_starts: 5000
  batch_size: 256
  train_freq: 1
  gradient_steps: 1
  gamma: 0.99
  tau: 0.005
  learning_rate: !!float 3e-4
  ent_coef: auto
  policy_kwargs: "dict(net_arch=[256, 256], log_std_init=-1.5)"

sat_attitude_env/EarthPointingFullState-v0: *sac
