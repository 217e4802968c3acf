# the guide's distribution at n temperatures (logistic schedule with a linear end):
# a DQN guide's Q̃-softmax at T_i; a SAC guide's N(μ(s), (T_i·half-range)²), clipped
defaults:
  - base_heating
  - _self_
schedule: logistic
t_min: 0.001
t_knee: 0.05
knee: 0.9
t_max: 10.0
gauss_t_min: 0.01
gauss_t_knee: 0.3
gauss_t_max: 1.0
