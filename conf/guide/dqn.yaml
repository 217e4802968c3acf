# DQN guide trained on the model: our default schedule (fits 2 cores; see README "Compute")
kind: dqn
steps_per_episode: 10000
n_envs: 16
horizon: 200
learning_rate: 0.001
buffer_size: 100000
learning_starts: 1000
batch_size: 128
tau: 0.5
gamma: 0.99
train_freq: 4
gradient_steps: 1
target_update_interval: 1000
exploration_fraction: 0.1
exploration_final_eps: 0.01
net_arch: [256, 256]
