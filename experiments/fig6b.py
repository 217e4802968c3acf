"""Fig. 6(b): learning curves (mean reward per episode, mean ± 90% CI over seeds) of the
Table 1 Cartpole swing-up rows; the model-free row is drawn as a dashed line at its MAR."""
from experiments.common import QUICK, SEEDS, Experiment, made_with
from experiments.table1 import CARTPOLE

EXPERIMENT = Experiment(
    name="fig6b",
    title="Fig. 6(b): learning curves on Cartpole swing-up",
    rows=made_with(CARTPOLE),
    kind="curves",
    seeds=SEEDS,
    quick=QUICK,
    options={"dashed": ["model-free SAC"]},
)
