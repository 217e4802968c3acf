# the paper's setting: Table 3 hyperparameters, 100 000 model steps per episode (~13 h/seed here)
defaults:
  - base_dqn
  - _self_
steps_per_episode: 100000
n_envs: 1
horizon: 200
learning_rate: 0.001
buffer_size: 10000
learning_starts: 1000
batch_size: 128
tau: 0.5
gamma: 0.99
train_freq: 4
gradient_steps: 10
target_update_interval: 1000
exploration_fraction: 0.1
exploration_final_eps: 0.01
net_arch: [256, 256]
# the real traces in the replay buffer beside the model rollouts (paper Sec. 4.3)
real_transitions: true
