# python -m gne.fit system=<name> logs=<path or glob>: fit the model and train the guide on
# logged live tests, record one MLflow run with the actor for the next live test
# (docs/campaign.md). The brick groups are the loop's. No env group (the system is a file):
# model=ensemble names its members' model, model@model.member=acrobot (gne.fit says so).
# guide: dqn for a system with discrete actions, sac for a box, unless guide= says.
# The defaults are gne's agent (preset=agent in gne.run): G&E on the fast fit
# (model=acrobot_fast: the fit capped once 2 400 transitions are in). Not its compiled rollout:
# a served actor's first decision would compile it (seconds), and one graph cannot be cut by a
# request's deadline.
defaults:
  - base_fit
  - system: acrobot
  - budget: acrobot
  - model: acrobot_fast
  - guide: dqn
  - explorer: heating
  - planner: rs
  - value: bootstrap
  - actor: planning
  - override hydra/job_logging: none  # gne.fit logs to the terminal; no log file
  - _self_

logs: ???
seed: 0
threads: 1
tracking:
  experiment: campaign

# no outputs/<date>/<time>/ folder: the run's config, report and actor are in the MLflow run
hydra:
  output_subdir: null
  run:
    dir: .
  job:
    chdir: false
