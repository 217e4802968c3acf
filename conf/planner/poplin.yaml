# POPLIN-A on Guide&Explore: TRAJOPT over `fraction` of the explorer's n shooting policies,
# then `iterations` CEM iterations in action-sequence space from their elites; n rollouts of
# horizon L in all; plays a_1 of the best sequence of any iteration (gne/planning/poplin.py)
defaults:
  - base_poplin
  - _self_

iterations: 2      # CEM iterations after the proposals
fraction: 0.5      # share of n for the proposals; the rest is split over the iterations
samples: 0         # > 0: sequences per CEM iteration instead, beyond the n-rollout budget
elites: 0.1        # top 10 % of each iteration's rollouts (a whole number >= 1 is a count)
min_prob: 0.05     # probability floor per action and step (discrete actions)
min_std: 0.05      # std floor, in half-ranges of the action bounds (continuous actions)
