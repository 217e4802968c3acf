# SAC guide, our default: Table 5's SB3 knobs on a schedule that fits this machine. The
# paper's (sac_paper: a fresh SAC every episode, 250 000 model steps at 2 gradient steps
# each) measures ≈ 62 h of guide training per Cartpole seed here (bench/bench_sac.py, CPU
# seconds on the loaded 2-core machine); this one ≈ 45 s per episode, ≈ 0.45 h per seed, so
# that a SAC-G&E seed (N=35, T=1000, n=500, L=20) stays under an hour on one core. How:
# - one SAC continued across episodes (weights, optimisers, α, replay buffer) instead of a
#   fresh one each episode: 6 000 gradient steps per episode add up to 210 000 over a run;
# - 50 model envs per VecEnv step (one batched model forward): with Table 5's
#   train_freq 10 / gradient_steps 20 that is 0.04 gradient steps per model transition, so
#   150 000 model transitions (1 500 rollouts of the paper's horizon 100 from real states)
#   cost about a tenth of the training; one env per forward costs 4.7x more per step;
# - MLP(128, 128) (in the paper's search space, Table 4) instead of Table 5's MLP(256, 256):
#   training is ~25 % cheaper per gradient step (SB3's per-step overhead dominates), and the
#   guide is read L=20 times per decision on n=500 rows: ≈ 10 ms per decision instead of
#   ≈ 28 ms, i.e. 10 s instead of 28 s of every 1000-step episode;
# - gamma 0.99, not Table 5's 1.0: rollouts are cut at the horizon and bootstrapped through
#   the cut, so with gamma 1 the critic has no fixed point and V(s) (BOOTSTRAP) grows with
#   training; 0.99 bounds V by 100 × max reward;
# - buffer 200 000 >= steps_per_episode + N·T, so every transition written in an episode
#   (the real ones first) survives it.
defaults:
  - base_sac
  - _self_

kind: sac
gamma: 0.99
tau: 0.1
learning_rate: 0.0005
buffer_size: 200000
train_freq: 10
batch_size: 128
target_update_interval: 1000
net_arch: [128, 128]
gradient_steps: 20
ent_coef: auto
steps_per_episode: 150000
n_envs: 50
horizon: 100
learning_starts: 1000
from_scratch: false
real_transitions: true
