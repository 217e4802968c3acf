# model-free DQN on the real system with Table 3's parameters; runs budget.N + 1 episodes of T
kind: dqn_real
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
