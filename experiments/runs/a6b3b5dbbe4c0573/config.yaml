budget:
  'N': 35
  T: 1000
  'n': 500
  L: 20
model:
  kind: darmdn
  K: 1
  hidden:
  - 128
  sampling: det
  lr: 0.001
  beta: 0.5
  batch_size: 256
  epoch_steps: null
  min_batch: 32
  fused_adam: false
  max_epochs: 300
  patience: 10
  lr_drops: 0
  lr_factor: 0.3
  valid_frac: 0.1
  valid_split: draw
  first: null
  last: null
  warm_start: true
  max_steps: 0
  min_delta: 0.0001
  warm_lr: null
  warm_patience: null
  warm_lr_drops: null
  warm_optimizer: false
  warm_from: 0
  fast_tanh: true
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
explorer:
  kind: heating
  schedule: logistic
  t_min: 0.001
  t_max: 10.0
  t_knee: 0.05
  knee: 0.9
  gauss_t_min: 0.01
  gauss_t_knee: 0.3
  gauss_t_max: 1.0
planner:
  kind: rs
  aggregate: best
  temperature: 1.0
  keep_best: false
  compile: false
value:
  kind: bootstrap
  alpha: 1.0
  kappa: 0.0
  kappa_v: 0.0
actor:
  kind: planning
seed: 4
device: cpu
env:
  name: cartpole
  reward: gne.systems.cartpole:reward
  rbar: 0.5
  reward_model: null
  id: gne.systems.cartpole:CartpoleSwingup-v0
  kwargs: {}
  task: null
  ignore_termination: true
  dynamics: gne.systems.cartpole:dynamics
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
threads: 1
progress: true
