"""Early learning on Acrobot: mean reward over the first 20 episodes (mean ± 90 % CI over
seeds), RSActor(n=100,L=10) with the paper's fit against the best rows of the ablation.

The first row is Table 1's agent with `model=acrobot_fast` over its N = 100 episodes, drawn
over the first 20: its first 11 fits are the default fit of conf/model/acrobot.yaml, so up
to τ = 11 it is the paper's agent as Table 1 runs it. The others are ablation rows (N = 20,
the capped fit for every fit; experiments/ablation.py), the same runs.
"""
from experiments.ablation import ROWS
from experiments.common import Experiment, Row

PICK = ("RSActor, DMDN (E=1)", "RSActor, ensemble E=3 mean", "RSActor, ensemble E=3 TS1, optimistic κ=1")

EXPERIMENT = Experiment(
    name="early",
    title="Early learning: the first 20 episodes, Acrobot RSActor(n=100,L=10)",
    rows=(Row("RSActor(n=100,L=10), model=acrobot_fast (N=100)", ["explorer=random", "model=acrobot_fast"],
              seeds=(0, 1, 2, 3, 4)),
          *(r for r in ROWS if r.label in PICK)),
    kind="curves",
    seeds=(0, 1, 2),
    options={"episodes": 20},
)
