# the greedy guide, no planning: the agent is MBPO(guide)
defaults:
  - base_none
  - _self_
