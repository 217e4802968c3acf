# The paper's SAC guide (App. A.2, Table 5): a fresh SB3 SAC every episode, trained for
# 250 000 model steps on MBPO short rollouts (length 100) from real observations, with every
# real transition in its replay buffer. Table 5 fixes the SB3 knobs below; n_envs and
# learning_starts it leaves open (1 env: Table 5's train_freq/gradient_steps then mean 2
# gradient steps per model step; SB3's default learning_starts). Measured cost here
# (bench/bench_sac.py, CPU seconds on the loaded 2-core machine): ≈ 6 400 s per episode,
# ≈ 62 h of guide training per Cartpole seed (N=35); conf/guide/sac.yaml is the default.
defaults:
  - base_sac
  - _self_

kind: sac
gamma: 1.0
tau: 0.1
learning_rate: 0.0005
buffer_size: 1000000
train_freq: 10
batch_size: 128
target_update_interval: 1000
net_arch: [256, 256]
gradient_steps: 20
ent_coef: auto
steps_per_episode: 250000
n_envs: 1
horizon: 100
learning_starts: 100
from_scratch: true
real_transitions: true
