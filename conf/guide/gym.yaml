# the guide that follows the system (continuous actions): SAC, our default schedule
defaults:
  - sac
  - _self_
