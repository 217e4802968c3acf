# @package _global_
# total reward + alpha * V(s_L), V the guide's value; the guide then trains with its
# guide.bootstrap_gamma (DQN: the paper's 0.95; SAC: its own gamma), see GuideConfig
defaults:
  - base_bootstrap@value
  - _self_
value:
  alpha: 1.0
