# conf/model/acrobot.yaml's model and fit, at about a third of its gradient steps: the first
# fits (on < 2 400 transitions, episodes 1-11) run the full schedule, the later ones are
# capped at 1 500 steps with a warm patience of 10 and one lr drop. RSActor(n=100,L=10),
# 5 seeds: MAR 2.087 ± 0.008, MRCP(1.8) 2000 ± 275, ≈ 1 550 fit steps an episode against
# ≈ 4 900 (docs/benchmarks.md). Not the default: the archived Acrobot runs (Table 1, Table 6)
# were made with the full fit, and a new default changes their config hash.
defaults:
  - acrobot
  - _self_
max_steps: 1500
warm_patience: 10
warm_lr_drops: 1
warm_from: 2400
