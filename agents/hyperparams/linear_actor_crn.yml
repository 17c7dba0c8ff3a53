# Policy search with common random numbers for agents.linear_actor (agents/crn_search.py):
# the keys of agents.crn_search.SearchConfig.  Flags of `python -m agents.crn_search train` override them.
scenario: generalization    # training and validation days: this scenario's randomisation (disturbance draw per day)
train_days: 16              # the fixed bank every candidate flies (common random numbers)
val_days: 16                # held-out days that accept or reject a step
day_orbits: 4.0             # length of a training/validation day, orbits (scored after the first)
pairs: 6                    # antithetic pairs per iteration (13 candidates with the centre)
sigma: 0.2                  # perturbation, natural-log units of each design weight
step: 0.4                   # first step length, log units; x1.5 on acceptance, x0.5 on rejection
max_step: 1.0
min_step: 0.02              # stop when the step falls below this
iterations: 200
budget_s: 3300              # wall clock, s
curve_seeds: 5              # benchmark evaluation seeds 0-4 of paper and generalization, one day
