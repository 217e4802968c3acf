defaults:
  - base_mdn
  - _self_
kind: dmdn
K: 1
