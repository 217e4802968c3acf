# Σ r over the rollout
defaults:
  - base_total
  - _self_
