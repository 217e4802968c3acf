# p̂ = p_real: plan on the system's true dynamics (env.dynamics); nothing is learned, the
# loop skips LEARN and every episode is an independent test episode (Figs. 9-10)
defaults:
  - base_oracle
  - _self_
