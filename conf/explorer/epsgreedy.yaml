# one ε per rollout (null: the paper's {0.001, 0.01, ..., 0.99}); set `epsilon` for a fixed ε
defaults:
  - base_epsgreedy
  - _self_
eps: null
epsilon: null
