# ppo_lqg_memory.yml with a fourth, orbit-long filter (10000 s) in the bank
# (`filters: [300, 1000, 3000, 10000]`, time constants in s, agents/spec.py).
# Everything else is inherited from ppo_lqg_memory.yml and ppo_lqg.yml
# (`sat-attitude train --algo ppo --hyperparams ppo_lqg_memory4`).  n_timesteps 0:
# the imitation alone.
base: ppo_lqg_memory.yml
sat_attitude_env/EarthPointing-v0:
  # A list is replaced whole: ppo_lqg.yml's spec with the four filters.
  env_wrapper:
    - agents.wrappers.AgentWrapper:
        spec: {history: 64, include_actions: true, decision_period: 10,
               wheel_scale: 0.01, coil_scale: 0.15,
               reward_scales: [5.0e-4, 2.0e-3, 1.0e-2],
               privileged: [attitude, body_rate, wheel_momentum, disturbance_torque],
               filters: [300, 1000, 3000, 10000]}
