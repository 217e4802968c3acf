# Random shooting with the L-step rollout as one compiled graph (planner.compile; the G&E
# decision 1.65x, bench/bench_compile.py). With
# model=acrobot_fast, G&E at the paper's budget, 5 seeds: MAR 2.424 ± 0.044, MRCP(1.8)
# 1720 ± 287 at 7.0 CPU min a seed against Table 1's 2.408 / 3920 at 10.1 on the same CPU
# (experiments/results/levers.md). Not a default (conf/env/acrobot.yaml says why); planner=rs is
# the plain rollout Table 1's runs used (and the one planner.keep_best and a value that
# reads the model's disagreement need).
defaults:
  - rs
  - _self_
compile: true
