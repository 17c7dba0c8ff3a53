# ppo_lqg.yml with a linear skip path in the actor (`actor_skip=True`: the
# actor's mean is a linear map of its observation and action history plus the
# MLP's output), so that behaviour cloning can fit the LQG's linear filter and
# feedback on that path; everything else is inherited from ppo_lqg.yml
# (`sat-attitude train --algo ppo --hyperparams ppo_lqg_skip`).  n_timesteps 0:
# the imitation alone.  Measured over seeds 0 and 1 (agents/README.md): 6-21 %
# lower than ppo_lqg.yml on the paper day, mixed on robust and generalization;
# not shipped.
base: ppo_lqg.yml
sat_attitude_env/EarthPointing-v0:
  policy_kwargs: "dict(net_arch=dict(pi=[256, 256], vf=[256, 256]), log_std_init=-3.5, actor_skip=True)"
