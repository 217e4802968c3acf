# Σ r + κ·Σ_t u_t, u_t the model's per-step disagreement (model=ensemble; a single model
# has none): κ > 0 seeks what the members disagree on, κ < 0 (pessimistic) avoids it.
# With the guide's value: value=bootstrap value.kappa=...
defaults:
  - base_total
  - _self_
kappa: 1.0
