# PPO, RL Zoo format (`python -m rl_zoo3.train --algo ppo --env ... --gym-packages sat_attitude_env
# --conf-file agents/hyperparams/ppo.yml`); `sat-attitude train` reads the same entry.
# Timesteps are agent decisions: with decision_period 10 one decision is 10 simulated seconds.
# Choices are explained in agents/README.md.  Training episodes of 3 orbits and gamma 0.995
# (~2000 s horizon): a first agent trained on 1-orbit episodes with gamma 0.99 held ~0.03 rad
# for an orbit but drifted into a slowly growing nutation over the benchmark day.
sat_attitude_env/EarthPointing-v0: &ppo
  n_envs: 16
  n_timesteps: !!float 3e6
  policy: MlpPolicy
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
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
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[128, 128]), log_std_init=-1.5)"

sat_attitude_env/EarthPointingFullState-v0: *ppo
