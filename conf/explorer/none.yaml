# no shooting policies: the same as actor=greedy (the greedy guide alone, MBPO(guide))
defaults:
  - base_none
  - override /actor@_global_.actor: greedy
  - _self_
