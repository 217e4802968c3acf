# @package _global_
# total reward + alpha * V(s_L), V the guide's value; the paper's guide discount 0.95
defaults:
  - base_bootstrap@value
  - _self_
value:
  alpha: 1.0
guide:
  gamma: 0.95
