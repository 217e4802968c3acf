# the paper's Acrobot model: DMDN(1)det fit on the first 2000 + last 3000 transitions
defaults:
  - base_mdn
  - _self_
kind: dmdn
K: 1
hidden: [128, 128]
sampling: det
first: 2000
last: 3000
# fit: about 30 gradient steps an epoch (minibatch n/30 in [32, 256]), patience 30 and two
# lr drops before stopping. Chosen in docs/model_error.md: on 2-20 episodes of data it cuts
# the 10-step return error 1.7-2.6x and RSActor's MRCP(1.8) 2867 -> 1800 (3 seeds, 25 eps).
epoch_steps: 30
patience: 30
lr_drops: 2
fused_adam: true
# Fit-cost levers (gne/models/mdn.py; defaults off, so this fit and its config hash are
# unchanged): max_steps, min_delta, warm_lr, warm_patience, warm_lr_drops, warm_optimizer.
# Measured in docs/benchmarks.md ("Where a seed's time goes"): model.max_steps=1500
# model.warm_patience=10 model.warm_lr_drops=1 fits 3-6x cheaper, at a later MRCP.
