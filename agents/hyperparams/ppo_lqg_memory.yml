# ppo_lqg.yml with a fixed bank of low-pass filters in the agent observation
# (`filters: [300, 1000, 3000]`, time constants in s, agents/spec.py): for
# each, an exponential moving average of every observation channel and of the
# agent's previous action, updated at each 10-s decision, so that the actor has
# memory beyond its 640-s history (the LQG's estimator integrates its sensors
# over ~1000-2000 s).  Everything else is inherited from ppo_lqg.yml
# (`sat-attitude train --algo ppo --hyperparams ppo_lqg_memory`).  n_timesteps 0:
# the imitation alone.
base: ppo_lqg.yml
sat_attitude_env/EarthPointing-v0:
  # A list is replaced whole: ppo_lqg.yml's spec with the filter bank added.
  env_wrapper:
    - agents.wrappers.AgentWrapper:
        spec: {history: 64, include_actions: true, decision_period: 10,
               wheel_scale: 0.01, coil_scale: 0.15,
               reward_scales: [5.0e-4, 2.0e-3, 1.0e-2],
               privileged: [attitude, body_rate, wheel_momentum, disturbance_torque],
               filters: [300, 1000, 3000]}
