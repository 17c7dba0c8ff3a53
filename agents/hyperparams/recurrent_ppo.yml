# RecurrentPPO (sb3-contrib), RL Zoo format; see ppo.yml and agents/README.md.
# Training episodes of 3 orbits: the 1-orbit PPO agent diverged slowly over the benchmark day.
# The LSTM carries the memory, so the agent sees only the current observation and its last action.
sat_attitude_env/EarthPointing-v0: &rppo
  n_envs: 16
  n_timesteps: !!float 2e6
  policy: MlpLstmPolicy
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  env_wrapper:
    - agents.wrappers.AgentWrapper:
        spec: {history: 1, include_actions: true, decision_period: 10,
               wheel_scale: 0.01, coil_scale: 0.05,
               reward_scales: [1.0e-3, 1.0e-2, 0.1]}
  env_kwargs:
    episode_orbits: 3.0
    initial_attitude_range: 0.01
    initial_rate_range: 2.0e-5
    initial_wheel_range: 1.0
  n_steps: 128
  batch_size: 512
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 3e-4
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[64], vf=[64]), lstm_hidden_size=64, log_std_init=-1.5)"

sat_attitude_env/EarthPointingFullState-v0: *rppo
