# the suboptimal guide of the paper's Appendix B (a DQN whose greedy policy reaches about 1.6
# on the real system; Table 6's "DQN" row: 1.442 ± 0.014). Calibrated by measurement, not
# by guessing a smaller net: our default schedule (conf/guide/dqn.yaml, ≈ 1 % of the paper's
# gradient steps) with model rollouts alone in its buffer already is such a guide: MBPO(DQN)
# with it reaches MAR 1.598 ± 0.018 (5 seeds, N=100: Table 6's "DQN" row, the runs of the
# frontier's "MBPO(DQN) 40k"), inside the 1.4-1.6 this ablation needs. So Table 6 ablates the explorer
# of a guide one step from Table 1's (which also has the real transitions: MBPO 1.65).
defaults:
  - dqn
  - _self_
# pinned off: the guide calibrated above is dqn.yaml before it took the real transitions into
# its buffer (issue #9). At the schema's (hash-neutral) default this key leaves the config hash
# as it was, so Table 6's "DQN" row is those MBPO(DQN) runs (also the frontier's
# "MBPO(DQN) 40k"), reused, not rerun
real_transitions: false
