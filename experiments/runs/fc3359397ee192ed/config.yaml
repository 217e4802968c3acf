budget:
  'N': 100
  T: 200
  'n': 100
  L: 10
model:
  kind: dmdn
  K: 1
  hidden:
  - 128
  - 128
  sampling: det
  lr: 0.001
  beta: 0.5
  batch_size: 256
  epoch_steps: 30
  min_batch: 32
  fused_adam: true
  max_epochs: 300
  patience: 30
  lr_drops: 2
  lr_factor: 0.3
  valid_frac: 0.1
  valid_split: draw
  first: 2000
  last: 3000
  warm_start: true
  max_steps: 1500
  min_delta: 0.0001
  warm_lr: null
  warm_patience: 10
  warm_lr_drops: 1
  warm_optimizer: false
  warm_from: 2400
  fast_tanh: false
guide:
  kind: dqn
  gamma: 0.99
  bootstrap_gamma: 0.95
  steps_per_episode: 40000
  n_envs: 16
  horizon: 200
  real_transitions: true
  learning_rate: 0.001
  buffer_size: 100000
  learning_starts: 1000
  batch_size: 256
  tau: 0.5
  train_freq: 1
  gradient_steps: 1
  target_update_interval: 1000
  exploration_fraction: 0.1
  exploration_final_eps: 0.01
  net_arch:
  - 128
  - 128
  fused_adam: false
  front_steps: 0
  front_episodes: 0
  imitate_steps: 0
  imitate_margin: 0.8
  q_heads: 5
  head_p: 0.5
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
  compile: true
value:
  kind: bootstrap
  alpha: 1.0
  kappa: 0.0
  kappa_v: 0.0
actor:
  kind: planning
seed: 1
device: cpu
env:
  name: acrobot
  reward: gne.systems.acrobot:reward
  rbar: 1.8
  reward_model: null
  id: Acrobot-v1
  kwargs: {}
  task: null
  ignore_termination: true
  dynamics: gne.systems.acrobot:dynamics
runner:
  kind: iterated
tracking:
  uri: sqlite:///mlflow.db
  experiment: gne/acrobot
  log_traces: true
  rerun: false
  archive: experiments/runs
  log_actor: false
  registered_model_name: null
threads: 1
progress: true
