# the guide that follows the system (continuous actions): none until the SAC guide lands
defaults:
  - none
  - _self_
