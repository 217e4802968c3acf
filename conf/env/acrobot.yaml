# gymnasium's Acrobot dynamics, the paper's continuous reward, fixed T, no termination
defaults:
  # gne.run's defaults for Acrobot: the levers that keep Table 1's numbers (the capped fit,
  # the compiled rollout); model=acrobot planner=rs are the paper's (what Table 1 ran)
  - override /model@_global_.model: acrobot_fast
  - override /planner@_global_.planner: rs_compiled
  - _self_
name: acrobot
id: Acrobot-v1
reward: gne.systems.acrobot:reward
ignore_termination: true
rbar: 1.8
dynamics: gne.systems.acrobot:dynamics  # gymnasium's equations, batched torch (model=oracle)
