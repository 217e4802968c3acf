# dm_control suite cartpole/swingup (obs [x, ẋ, cos θ, sin θ, θ̇], action in [-1, 1]),
# the suite's product-of-tolerances reward, fixed T (dm_control's own time limit is off)
defaults:
  # gne.run's default Cartpole model: the fast tanh, a lever that keeps Table 1's numbers;
  # model=cartpole is the paper's (what Table 1 ran)
  - override /model@_global_.model: cartpole_fast
  - _self_
name: cartpole
id: gne.systems.cartpole:CartpoleSwingup-v0
reward: gne.systems.cartpole:reward
ignore_termination: true
rbar: 0.5
dynamics: gne.systems.cartpole:dynamics  # MuJoCo's physics on dm_control's model (model=oracle)
