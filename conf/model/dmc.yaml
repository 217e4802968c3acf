# Cartpole's model (DARMDN, 1 hidden layer of 128, all transitions) for any continuous system
defaults:
  - cartpole
  - _self_
