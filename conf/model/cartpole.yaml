# the paper's Cartpole model: DARMDN, 1 hidden layer of 128, all transitions
defaults:
  - base_mdn
  - _self_
kind: darmdn
K: 1
hidden: [128]
sampling: det
first: null
last: null
