# a deliberately weak guide (paper App. B, a DQN whose asymptote is about 1.6): a small
# network and few gradient steps per episode, so that Table 6's ε ablation can be run
defaults:
  - base_dqn
  - _self_
steps_per_episode: 4000
n_envs: 16
horizon: 200
learning_rate: 0.0005
buffer_size: 20000
learning_starts: 1000
batch_size: 64
tau: 0.5
gamma: 0.99
train_freq: 4
gradient_steps: 1
target_update_interval: 1000
exploration_fraction: 0.1
exploration_final_eps: 0.01
net_arch: [32]
