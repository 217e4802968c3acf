# Every run composes one option of each group; see README "Config groups".
defaults:
  - base_config
  - env: acrobot
  - budget: ${env}
  - model: ${env}
  - guide: ${env}
  - actor: planning
  - explorer: random
  - planner: rs
  - value: total
  - runner: iterated
  - _self_

seed: 0
threads: 1

hydra:
  job:
    chdir: false
  callbacks:
    prepare_store:
      _target_: gne.sweep.PrepareStore
