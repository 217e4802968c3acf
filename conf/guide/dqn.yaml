# DQN guide trained on the model, continued every episode: our default schedule, ~6 s of
# guide training per episode on one core (see README "Compute"); dqn_paper is Table 3's
defaults:
  - base_dqn
  - _self_
steps_per_episode: 40000
n_envs: 16
horizon: 200
learning_rate: 0.001
buffer_size: 100000
learning_starts: 1000
batch_size: 256
tau: 0.5
gamma: 0.99
train_freq: 1
gradient_steps: 1
target_update_interval: 1000
exploration_fraction: 0.1
exploration_final_eps: 0.01
net_arch: [128, 128]
# every real transition of the traces in the replay buffer beside the model rollouts (paper
# Sec. 4.3; the SAC guide's default too): measured in issue #9 at this schedule on the same 3
# seeds, MBPO(DQN) +0.08 (1.581 -> 1.661) and DQN-G&E +0.06 (2.389 -> 2.446), README "The
# compute frontier"
real_transitions: true
