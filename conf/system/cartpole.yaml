# The cart-pole swing-up as a plant gne cannot step: its live tests arrive as logs.
defaults:
  - base_system
  - _self_
name: cartpole
observations:
  - {name: x}
  - {name: xdot}
  - {name: cos, low: -1.0, high: 1.0}
  - {name: sin, low: -1.0, high: 1.0}
  - {name: thetadot}
actions:
  low: [-1.0]
  high: [1.0]
  names: [force]
T: 1000
reward: gne.systems.cartpole:reward  # dm_control's smooth swing-up reward, from the next observation
rbar: 0.5
