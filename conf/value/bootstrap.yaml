# @package _global_
# total reward + alpha * V(s_L), V = max_a Q of the guide; the paper's guide discount 0.95
value:
  kind: bootstrap
  alpha: 1.0
guide:
  gamma: 0.95
