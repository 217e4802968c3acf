# dm_control suite cartpole/swingup (obs [x, ẋ, cos θ, sin θ, θ̇], action in [-1, 1]),
# the suite's product-of-tolerances reward, fixed T (dm_control's own time limit is off)
name: cartpole
id: gne.systems.cartpole:CartpoleSwingup-v0
reward: gne.systems.cartpole:reward
ignore_termination: true
rbar: 0.5
dynamics: gne.systems.cartpole:dynamics  # MuJoCo's physics on dm_control's model (model=oracle)
