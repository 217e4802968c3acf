# π0 for every rollout: with it the planner is RSActor
defaults:
  - base_random
  - _self_
