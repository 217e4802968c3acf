# ITERATEDMBRL: learn the model, update the actor, one live test, per episode
defaults:
  - base_iterated
  - _self_
