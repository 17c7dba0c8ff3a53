# linear_actor_crn_day.yml with the momentum-removal time constant held at the LQG's (1 orbit):
# on whole days the search otherwise stretches it to 18-23 orbits, which the one-day figure
# rewards and the robust scenario's fixed 3x disturbance punishes (wheels at their limit,
# terminations): docs/linear-actor.md.  Keys of agents.crn_search.SearchConfig.
scenario: generalization
train_days: 8
val_days: 8
day_orbits: null
pairs: 4
sigma: 0.2
step: 0.6
max_step: 1.0
min_step: 0.02
iterations: 200
budget_s: 1100
curve_seeds: 5
searched: [q_yaw, q_roll, q_pitch, q_yaw_rate, q_roll_rate, torque_noise, disturbance_noise]
