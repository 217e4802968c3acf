"""Early learning on Acrobot: mean reward over the first 20 episodes (mean ± 90 % CI over
seeds), the paper's agents against the best rows of the ablation, RSActor(n=100,L=10) and
DQN(n=100,L=10)-G&E in a panel each.

Each panel's first row is a Table 1 agent over its N = 100 episodes, drawn over the first 20:
RSActor with `model=acrobot_fast` (its first 11 fits are the default fit of
conf/model/acrobot.yaml, so up to τ = 11 it is the paper's agent as Table 1 runs it) and
Table 1's DQN-G&E row, the same runs. The others are ablation rows (N = 20, the capped fit
for every fit; experiments/ablation.py), the same runs.
"""
from experiments.ablation import ROWS
from experiments.common import Experiment, Row

PICK = ("RSActor, DMDN (E=1)", "RSActor, ensemble E=3 mean", "RSActor, ensemble E=3 TS1, optimistic κ=1",
        "DQN-G&E, DMDN (E=1)", "DQN-G&E, ensemble E=3 mean")

EXPERIMENT = Experiment(
    name="early",
    title="Early learning: the first 20 episodes, Acrobot RSActor(n=100,L=10) and DQN(n=100,L=10)-G&E",
    rows=(Row("RSActor(n=100,L=10), model=acrobot_fast (N=100)", ["explorer=random", "model=acrobot_fast"],
              seeds=(0, 1, 2, 3, 4)),
          *(r for r in ROWS if r.label.startswith("RSActor") and r.label in PICK),
          Row("DQN(n=100,L=10)-Guide&Explore (N=100)", ["explorer=heating", "value=bootstrap"],
              seeds=(0, 1, 2, 3, 4)),
          *(r for r in ROWS if r.label.startswith("DQN") and r.label in PICK)),
    kind="curves",
    seeds=(0, 1, 2),
    options={"episodes": 20, "panels": ["RSActor", "DQN"]},
)
