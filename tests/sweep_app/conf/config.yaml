defaults:
  - mode: a
  - _self_

seed: 0
n: 1
out: ???
tracking:
  uri: ???
  experiment: sweep_app

hydra:
  job:
    chdir: false
  callbacks:
    prepare_store:
      _target_: gne.sweep.PrepareStore
