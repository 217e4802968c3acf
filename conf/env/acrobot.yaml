# gymnasium's Acrobot dynamics, the paper's continuous reward, fixed T, no termination
name: acrobot
id: Acrobot-v1
reward: gne.systems.acrobot:reward
ignore_termination: true
rbar: 1.8
