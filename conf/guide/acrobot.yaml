# the guide that follows the system (discrete actions): DQN, our default schedule
defaults:
  - dqn
  - _self_
