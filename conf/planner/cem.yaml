# CEM-MPC (Appendix C.2): `iterations` rounds of n sampled action sequences of horizon L,
# refit to the elites; plays a_1 of the best sequence evaluated (gne/planning/cem.py)
defaults:
  - base_cem
  - _self_

iterations: 5      # the paper's 5: a budget of 5·n·L model steps per decision
elites: 0.1        # top 10 % of n (a whole number >= 1 is a count)
init_std: 0.5      # in half-ranges of the action bounds (PETS: range / 4)
momentum: 0.1      # smoothing α of the mean/std refits (PETS' 0.1); 0 = none
warm_start: true   # start from the last decision's mean shifted by one step
min_std: 0.0       # std floor, in half-ranges (continuous actions)
min_prob: 0.0      # probability floor per action and step (discrete actions)
