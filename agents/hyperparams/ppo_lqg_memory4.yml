# ppo_lqg_memory.yml with a fourth, orbit-long filter (10000 s) in the bank
# (`filters: [300, 1000, 3000, 10000]`, time constants in s, agents/spec.py): for
# each, an exponential moving average of every observation channel and of the
# agent's previous action, updated at each 10-s decision, so that the actor has
# memory beyond its 640-s history (the LQG's estimator integrates its sensors
# over ~1000-2000 s).  Everything else as ppo_lqg.yml (`sat-attitude train
# --algo ppo --hyperparams ppo_lqg_memory4`).  n_timesteps 0: the imitation alone.
sat_attitude_env/EarthPointing-v0:
  n_envs: 16
  n_timesteps: 0
  policy: AsymmetricMlpPolicy
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  env_wrapper:
    - agents.wrappers.AgentWrapper:
        # 64 decisions = 640 s of observations and own actions; the actions
        # carry the imitated filter's state further back.  Wheel scale
        # 1e-3 N m and coil scale 4.5 A m^2: the LQG's largest commands
        # (3e-4 N m, 3.7 A m^2 on the generalisation draws) fit.
        spec: {history: 64, include_actions: true, decision_period: 10,
               wheel_scale: 0.01, coil_scale: 0.15,
               reward_scales: [5.0e-4, 2.0e-3, 1.0e-2],
               privileged: [attitude, body_rate, wheel_momentum, disturbance_torque],
               filters: [300, 1000, 3000, 10000]}
  env_kwargs:
    # The benchmark's initial conditions: wider ones (+-0.01 rad, +-1 N m s)
    # saturate the expert's wheels and it loses a third of the satellites.
    # Episodes of a benchmark day.
    episode_orbits: 12.5
    # Every episode a new disturbance (the generalization scenario's draw)
    # and the robustness scenario's ranges: nothing to memorise.
    randomization: {disturbance_coefficients: 3.0, inertia: 0.1, sensor_noise_scale: [1.0, 2.0]}
  # Behaviour cloning of the LQG at the decision period on day-long episodes
  # (the states a benchmark day reaches), its satellites driven with DART
  # noise (0.075 agent units), then 3 DAgger rounds; the LQG's filter is told
  # the wheel torque actually executed (agents/imitation.py).
  warm_start: {expert: lqg, n_envs: 24, orbits: 12.5, epochs: 30, batch_size: 512,
               learning_rate: 1.0e-3, log_std: -3.5, noise: 0.075,
               dagger_iterations: 3, dagger_epochs: 10}
  actor_freeze_timesteps: 300000
  n_steps: 512
  batch_size: 1024
  n_epochs: 5
  gamma: 0.995
  gae_lambda: 0.95
  learning_rate: !!float 3e-5
  clip_range: 0.1
  target_kl: 0.02
  ent_coef: 0.0
  vf_coef: 0.5
  max_grad_norm: 0.5
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), log_std_init=-3.5)"
