# Policy search with common random numbers for agents.linear_actor (agents/crn_search.py), on
# benchmark-length days.  Keys of agents.crn_search.SearchConfig; flags of
# `python -m agents.crn_search train` override them.  linear_actor_crn.yml (4-orbit days) let the
# search lengthen the momentum-removal time constant to 26-39 orbits, whose wheel build-up only a
# whole day shows (a held-out generalization day then terminated): docs/linear-actor.md.
scenario: generalization    # training and validation days: this scenario's randomisation (disturbance draw per day)
train_days: 8               # the fixed bank every candidate flies (common random numbers)
val_days: 8                 # held-out days that accept or reject a step
day_orbits: null            # the scenario's own day (86 400 s), scored after the first orbit
pairs: 4                    # antithetic pairs per iteration (9 candidates with the centre)
sigma: 0.2                  # perturbation, natural-log units of each design weight
step: 0.6                   # first step length, log units; x1.5 on acceptance, x0.5 on rejection
max_step: 1.0
min_step: 0.02              # stop when the step falls below this
iterations: 200
budget_s: 2900              # wall clock, s
curve_seeds: 5              # benchmark evaluation seeds 0-4 of paper and generalization, one day
