# E bootstrapped members of the system's own model (conf/model/<env>.yaml), stepped in one
# batched forward (PETS); gne/models/ensemble.py. Another member: model@model.member=darmdn
defaults:
  - base_ensemble
  - /model@member: ${env}
  - _self_
members: 5          # E
propagation: TS1    # TS1: a member per rollout and step | TSinf: per rollout | mean
bootstrap: true     # each member on its own resample of the transitions
