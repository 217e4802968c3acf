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
