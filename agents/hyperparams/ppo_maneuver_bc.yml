# Stand-alone policy on the maneuver task (`sat_attitude_env/Maneuver-v0`) trained by
# imitation of ManeuverBaseline with the nonlinear one-way decoupling (the registry's
# `paper-maneuver`): behaviour cloning with DART noise, then DAgger, no RL
# (agents.train's own key `warm_start`, not an RL Zoo file):
#   sat-attitude train --algo ppo --env sat_attitude_env/Maneuver-v0 --hyperparams ppo_maneuver_bc \
#       --timesteps 0 --seed 1000 --eval-scenarios maneuver --eval-orbits 2 --out runs/maneuver_bc
# Everything not stated here is inherited from ppo_maneuver.yml.  Timesteps are agent
# decisions of 10 simulated seconds.  See agents/README.md.
base: ppo_maneuver.yml
sat_attitude_env/Maneuver-v0:
  n_timesteps: 0
  env_wrapper:
    - agents.wrappers.AgentWrapper:
        # 32 decisions = 320 s of observations (nadir angles, sensor flag, wheel
        # momenta, orbit phase, the plan's desired angles, rates and
        # accelerations) and own actions: the expert's filters, integrators and
        # yaw observer remember that far back and further (its actions carry
        # the rest); a least-squares linear map of the history explains the
        # expert's wheel torques to 2.5e-4 N m rms from 80 s, 1.0e-4 from 320 s
        # (agents/README.md).  Wheel scale 0.2: +-2e-2 N m, the largest a drawn smooth
        # slew asks of the wheels (wheel_need); coil scale 0.15 (+-4.5 A m^2).
        spec: {history: 32, include_actions: true, decision_period: 10,
               wheel_scale: 0.2, coil_scale: 0.15,
               reward_scales: [1.0e-3, 1.0e-2, 0.1],
               privileged: [tracking_error, tracking_rate, body_rate, wheel_momentum, disturbance_torque]}
  env_kwargs:
    # The benchmark's day: 32 smooth slews drawn per episode from 2000 s on
    # (the `maneuver` scenario's plans), so the expert's data covers 15 h of
    # slews back to back and the wheel momenta they build up, not the long
    # holds after 2-4 slews that the default ManeuverConfig() draws.
    episode_orbits: 12.415576950711309
    maneuver: {slews: [32, 32]}
  # Behaviour cloning of ManeuverBaseline (nonlinear decoupling) at the
  # decision period, its satellites driven with DART noise (0.02 agent units
  # = 4e-4 N m on the wheels), then 3 DAgger rounds; the expert is told the
  # wheel torque actually executed (agents/imitation.py).  fit: linear: the
  # actor is the least-squares linear map of its observation (the skip path;
  # the MLP's share zeroed).  Adam-fitted MLPs, with or without the skip path,
  # lost the plans within two orbits (agents/README.md).
  warm_start: {expert: paper-maneuver, n_envs: 24, orbits: 12.415576950711309, epochs: 30, batch_size: 512,
               learning_rate: 1.0e-3, log_std: -3.5, noise: 0.02,
               dagger_iterations: 3, dagger_epochs: 10, fit: linear}
  learning_rate: !!float 3e-5
  clip_range: 0.1
  # actor_skip: the actor's mean is a linear map of its (normalised) observation
  # plus the MLP's output; the linear fit sets the MLP's share to zero (the
  # small pi tower is there for the skip path's form only).
  policy_kwargs: "dict(net_arch=dict(pi=[64], vf=[256, 256]), log_std_init=-3.5, actor_skip=True)"
