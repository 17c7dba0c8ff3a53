# PPO residual agent on the maneuver task (`sat_attitude_env/Maneuver-v0`) on top of
# baselines.maneuver.ManeuverBaseline with the nonlinear one-way decoupling (base
# controller paper-maneuver, the registry's name); plans drawn every episode by
# the environment's default ManeuverConfig() (2-4 slews; the `maneuver` scenario draws 32
# per day) (agents.train's own key `policy: AsymmetricMlpPolicy`, not an RL Zoo file):
#   sat-attitude train --algo ppo --env sat_attitude_env/Maneuver-v0 --hyperparams ppo_residual_maneuver \
#       --eval-scenarios maneuver --eval-orbits 2 --out runs/maneuver_ppo_residual
# The base controller acts every 1-s period; the agent adds a held correction every
# 10 s.  Timesteps are agent decisions of 10 simulated seconds.  See agents/README.md.
sat_attitude_env/Maneuver-v0:
  n_envs: 16
  n_timesteps: !!float 4e6
  policy: AsymmetricMlpPolicy
  normalize: "{'norm_obs': True, 'norm_reward': True, 'clip_obs': 10.0}"
  env_wrapper:
    - agents.wrappers.AgentWrapper:
        # Corrections of +-3e-4 N m on the wheels (wheel_scale 0.003: the base
        # already supplies the plan's feed-forward; exploration ~4e-5 N m) and
        # +-0.3 A m^2 on the coils; reward scales tighter than the stand-alone's:
        # the base holds ~2e-3 rad on drawn plans.
        spec: {history: 16, include_actions: true, decision_period: 10,
               wheel_scale: 0.003, coil_scale: 0.01,
               reward_scales: [3.0e-4, 1.0e-3, 1.0e-2], residual: paper-maneuver,
               privileged: [tracking_error, tracking_rate, body_rate, wheel_momentum, disturbance_torque]}
  env_kwargs:
    episode_orbits: 2.0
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
  # log_std -2: the correction starts near zero (the agent begins as its base).
  policy_kwargs: "dict(net_arch=dict(pi=[128, 128], vf=[256, 256]), log_std_init=-2.0)"
