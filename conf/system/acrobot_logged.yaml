# The same plant, its reward read from the logs: gne fits a reward model to them.
defaults:
  - acrobot
  - _self_
name: acrobot_logged
reward: logged
