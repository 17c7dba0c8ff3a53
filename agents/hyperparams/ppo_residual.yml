# PPO residual agent on top of baselines.paper.PaperBaseline (RL Zoo format):
#   sat-attitude train --algo ppo --hyperparams agents/hyperparams/ppo_residual.yml --out runs/ppo_residual
# The base controller acts every 1-s period; the agent adds a held correction every 10 s,
# +-1e-4 N m on the wheels (wheel_scale 0.001) and +-0.3 A m^2 on the coils. See agents/README.md.
sat_attitude_env/EarthPointing-v0:
  n_envs: 16
  n_timesteps: !!float 1e6
  policy: MlpPolicy
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  env_wrapper:
    - agents.wrappers.AgentWrapper:
        spec: {history: 16, include_actions: true, decision_period: 10,
               wheel_scale: 0.001, coil_scale: 0.01,
               reward_scales: [3.0e-4, 1.0e-3, 1.0e-2], residual: paper}
  env_kwargs:
    episode_orbits: 1.0
    initial_wheel_range: 1.0
  n_steps: 256
  batch_size: 512
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  learning_rate: !!float 1e-4
  clip_range: 0.2
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-2.0)"
