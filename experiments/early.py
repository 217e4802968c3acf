"""Early learning: mean reward over the first 20 episodes on Acrobot and 15 on Cartpole (mean ±
90 % CI over seeds), the paper's agents against ours: RSActor(n=100,L=10), DQN(n=100,L=10)-G&E
and Cartpole's SAC(n=500,L=20)-G&E in a panel each.

Each panel's first row is a Table 1 agent over its N = 100 episodes, drawn over the first 20:
RSActor with `model=acrobot_fast` (its first 11 fits are the default fit of
conf/model/acrobot.yaml, so up to τ = 11 it is the paper's agent as Table 1 runs it) and
Table 1's DQN-G&E row, the same runs. The others are ablation rows (N = 20, the capped fit
for every fit; experiments/ablation.py), the same runs. Cartpole's panel is Table 1's
SAC-G&E row (N = 35, 5 seeds) against the beyond-the-paper section's ensemble row (its seeds
0-2: experiments/beyond.py), both at the full budget, the same runs.
"""
import dataclasses

from experiments.ablation import ROWS
from experiments.beyond import ROWS as BEYOND
from experiments.common import Experiment, Row, made_with
from experiments.table1 import table1_row

PICK = ("RSActor, DMDN (E=1)", "RSActor, ensemble E=3 mean", "RSActor, ensemble E=3 TS1, optimistic κ=1",
        "DQN-G&E, DMDN (E=1)", "DQN-G&E, ensemble E=3 mean")

EXPERIMENT = Experiment(
    name="early",
    title="Early learning: the first 20 episodes (Acrobot) and 15 (Cartpole), the paper's agents and ours",
    rows=made_with((Row("RSActor(n=100,L=10), model=acrobot_fast (N=100)", ["explorer=random", "model=acrobot_fast"],
              seeds=(0, 1, 2, 3, 4)),
          *(r for r in ROWS if r.label.startswith("RSActor") and r.label in PICK),
          Row("DQN(n=100,L=10)-Guide&Explore (N=100)", ["explorer=heating", "value=bootstrap"],
              seeds=(0, 1, 2, 3, 4)),
          *(r for r in ROWS if r.label.startswith("DQN") and r.label in PICK),
          dataclasses.replace(table1_row("SAC(n=500,L=20)-Guide&Explore"),
                              label="SAC(n=500,L=20)-Guide&Explore (N=35)", seeds=(0, 1, 2, 3, 4)),
          *(r for r in BEYOND if r.env == "cartpole" and "ensemble" in r.label))),
    kind="curves",
    seeds=(0, 1, 2),
    options={"episodes": {"acrobot": 20, "cartpole": 15}, "panels": ["RSActor", "DQN", "SAC"]},
)
