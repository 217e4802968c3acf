# gymnasium's Acrobot dynamics, the paper's continuous reward, fixed T, no termination
name: acrobot
id: Acrobot-v1
reward: gne.systems.acrobot:reward
ignore_termination: true
rbar: 1.8
dynamics: gne.systems.acrobot:dynamics  # gymnasium's equations, batched torch (model=oracle)
