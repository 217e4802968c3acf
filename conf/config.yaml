# Every run composes one option of each group; see README "Config groups".
defaults:
  - base_config
  - env: acrobot
  - budget: ${env}
  - model: ${env}
  - guide: auto
  - explorer: random
  - value: total
  - _self_

seed: 0
threads: 1

hydra:
  job:
    chdir: false
  callbacks:
    prepare_store:
      _target_: gne.tracking.PrepareStore
