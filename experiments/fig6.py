"""Fig. 6(a): learning curves (mean reward per episode, mean ± 90% CI over seeds) of the
Table 1 Acrobot rows; the model-free row is drawn as a dashed line at its MAR."""
from experiments.common import QUICK, SEEDS, Experiment, made_with
from experiments.table1 import ACROBOT

EXPERIMENT = Experiment(
    name="fig6",
    title="Fig. 6(a): learning curves on Acrobot",
    rows=made_with(ACROBOT),
    kind="curves",
    seeds=SEEDS,
    quick=QUICK,
    options={"dashed": ["model-free DQN"]},
)
