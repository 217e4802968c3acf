# the greedy guide alone, no planning: the agent is MBPO(guide)
defaults:
  - base_greedy
  - _self_
