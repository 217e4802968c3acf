# gne.run's default Cartpole model: conf/model/cartpole.yaml's DARMDN with its tanh as
# 2·σ(2x) − 1 (model.fast_tanh, rollout scores within 4e-6 of torch.tanh's). G&E at the
# paper's budget, 3 seeds: MAR 0.849 ± 0.015, MRCP(0.5) 7333, 24.4 CPU min a seed against
# Table 1's 0.836 / 8667 at 55.6 (experiments/results/levers.md). model=cartpole is the
# paper's model, the one Table 1's runs were made with.
defaults:
  - cartpole
  - _self_
fast_tanh: true
