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
