# Acrobot as an engineer describes a plant gne cannot step: observables, actions, T, reward.
# The live tests arrive as logs (python -m gne.fit system=acrobot logs=...); see docs/campaign.md.
defaults:
  - base_system
  - _self_
name: acrobot
observations:
  - {name: cos1, low: -1.0, high: 1.0}
  - {name: sin1, low: -1.0, high: 1.0}
  - {name: cos2, low: -1.0, high: 1.0}
  - {name: sin2, low: -1.0, high: 1.0}
  - {name: dtheta1, low: -12.566371, high: 12.566371}  # ±4π, the plant's velocity limits
  - {name: dtheta2, low: -28.274334, high: 28.274334}  # ±9π
actions:
  n: 3  # torques −1, 0, +1 as 0, 1, 2
  names: [torque]
T: 200
reward: gne.systems.acrobot:reward  # 2 − cos θ1 − cos(θ1 + θ2), from the next observation
rbar: 1.8
