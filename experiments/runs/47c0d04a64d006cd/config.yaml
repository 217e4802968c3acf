env:
  name: cartpole
  id: gne.systems.cartpole:CartpoleSwingup-v0
  reward: gne.systems.cartpole:reward
  kwargs: {}
  ignore_termination: true
  rbar: 0.5
  dynamics: gne.systems.cartpole:dynamics
budget:
  'N': 3
  T: 1000
  'n': 100
  L: 10
model:
  kind: oracle
guide:
  kind: sac
  gamma: 0.99
  bootstrap_gamma: null
  tau: 0.1
  learning_rate: 0.0005
  buffer_size: 200000
  train_freq: 10
  batch_size: 128
  target_update_interval: 1000
  net_arch:
  - 128
  - 128
  gradient_steps: 20
  ent_coef: auto
  steps_per_episode: 150000
  n_envs: 50
  horizon: 100
  learning_starts: 1000
  from_scratch: false
  real_transitions: true
  fused_adam: false
  backend: sb3
  xla_threads: 0
explorer:
  kind: random
planner:
  kind: cem
  aggregate: best
  temperature: 1.0
  keep_best: false
  iterations: 5
  elites: 0.1
  init_std: 0.5
  momentum: 0.1
  warm_start: true
  min_std: 0.0
  min_prob: 0.0
value:
  kind: total
  kappa: 0.0
actor:
  kind: planning
runner:
  kind: iterated
tracking:
  uri: sqlite:///mlflow.db
  experiment: gne/cartpole
  log_traces: true
  rerun: false
  archive: experiments/runs
  log_actor: false
  registered_model_name: null
seed: 2
threads: 1
device: cpu
progress: true
