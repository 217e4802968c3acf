# gymnasium's Acrobot dynamics, the paper's continuous reward, fixed T, no termination
defaults:
  # gne.run's default model for Acrobot: the capped fit, a lever that keeps Table 1's numbers;
  # model=acrobot is the paper's (what Table 1 ran). The compiled rollout (planner=rs_compiled)
  # is not a default: each episode's planner compiles a new graph, and a process that plans
  # many episodes or runs passes dynamo's recompile limit
  - override /model@_global_.model: acrobot_fast
  - _self_
name: acrobot
id: Acrobot-v1
reward: gne.systems.acrobot:reward
ignore_termination: true
rbar: 1.8
dynamics: gne.systems.acrobot:dynamics  # gymnasium's equations, batched torch (model=oracle)
