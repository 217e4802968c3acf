"""Fig. 8: the ε of the winning rollout per timestep (moving average over timesteps) for the
first, middle and last epoch, DQN(n=100,L=10)-EpsGreedyExplore with the weak guide."""
from experiments.common import QUICK, SEEDS, Experiment, made_with
from experiments.table6 import ROWS

MULTI_EPS = next(r for r in ROWS if r.label == "DQN(n=100,L=10)-EpsGreedyExplore")

EXPERIMENT = Experiment(
    name="fig8",
    title="Fig. 8: selected ε per timestep (moving average), Acrobot",
    rows=made_with((MULTI_EPS,)),
    kind="selected_param",
    seeds=SEEDS,
    quick=QUICK,
    # epochs: "first" (τ=1, the first planned episode), "middle" (N//2), "last" (N)
    options={"epochs": ["first", "middle", "last"], "window": 10, "param": "ε"},
)
