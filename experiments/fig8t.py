"""Fig. 8 for heating: the temperature T of the winning rollout per timestep (moving average
of log10 T over timesteps) for the first, middle and last episode of
DQN(n=100,L=10)-Guide&Explore on Acrobot — which part of the heated family the planner
picks as the guide improves (the heating counterpart of the paper's ε figure)."""
from experiments.common import QUICK, SEEDS, Experiment, made_with
from experiments.table1 import ACROBOT

GE = next(r for r in ACROBOT if r.label == "DQN(n=100,L=10)-Guide&Explore")

EXPERIMENT = Experiment(
    name="fig8t",
    title="Selected temperature per timestep (moving average of log10 T), Acrobot DQN-G&E",
    rows=made_with((GE,)),
    kind="selected_param",
    seeds=SEEDS,
    quick=QUICK,
    options={"epochs": ["first", "middle", "last"], "window": 10, "param": "T", "log": True},
)
