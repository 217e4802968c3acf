defaults:
  - base_mdn
  - _self_
kind: darmdn
K: 1
