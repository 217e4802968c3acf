# Every run composes one option of each group; see README "Config groups".
defaults:
  - base_config
  - budget: ${env}
  - model: ${env}
  - guide: ${env}
  - actor: planning
  - explorer: random
  - planner: rs
  - value: total
  - runner: iterated
  # last: Hydra resolves the defaults from the bottom, so a nested default (model=ensemble's
  # member: ${env}) sees the env's choice only if env comes after the overridden groups
  - env: acrobot
  - preset: none
  - optional preset_env: ${preset}_${env}
  - _self_

seed: 0
threads: 1

hydra:
  job:
    chdir: false
  callbacks:
    prepare_store:
      _target_: gne.sweep.PrepareStore
