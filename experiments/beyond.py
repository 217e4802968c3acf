"""Beyond the paper: the best uncertainty-aware agent per system next to the paper's agent,
at the paper's budget (Table 1's N-T-n-L), 5 seeds (Cartpole's ensemble row 3).

The paper's rows are Table 1's (the same runs). Ours take the ablation's winners
(experiments/ablation.py, Acrobot over the first 20 episodes): the members' mean of an E = 3
ensemble for both RSActor and G&E (the G&E ablation's best row too); every Acrobot member
fitted with the ablation's capped fit, which is what keeps an E = 3 ensemble's N = 100
episodes on a CPU. Cartpole's row takes the Acrobot choice untested (no Cartpole ablation: its
seed is ≈ 1 CPU-hour before the ensemble's E fits), its members with Cartpole's own fit (the
cap was measured on Acrobot only), seeds 0-2: 64-83 CPU min a seed on a 2-core CPU. `make beyond`
runs what is missing; many cores via `hydra/launcher=slurm` (docs/cluster.md).
"""
from experiments.ablation import ensemble
from experiments.common import SEEDS, Experiment, Row, made_with
from experiments.table1 import table1_row

ROWS = (
    table1_row("RSActor(n=100,L=10)"),
    Row("RSActor(n=100,L=10), ensemble E=3 mean", ["explorer=random", *ensemble(3, "mean")]),
    table1_row("DQN(n=100,L=10)-Guide&Explore"),
    Row("DQN(n=100,L=10)-G&E, ensemble E=3 mean",
        ["explorer=heating", "value=bootstrap", *ensemble(3, "mean")]),
    table1_row("SAC(n=500,L=20)-Guide&Explore"),
    Row("SAC(n=500,L=20)-G&E, ensemble E=3 mean",
        ["guide=sac", "explorer=heating", "value=bootstrap", "model=ensemble", "model.members=3",
         "model.propagation=mean"], env="cartpole", seeds=(0, 1, 2),
        footnote="3 seeds, not 5: a seed costs 64-83 CPU min on a 2-core AVX512 EPYC "
                 "(E fits, and E models in every decision)"),
)

EXPERIMENT = Experiment(
    name="beyond",
    title="Beyond the paper: uncertainty-aware agents at Table 1's budget (MAR ↑, MRCP(r̄) ↓, "
          "mean ± 90% CI over seeds)",
    rows=made_with(ROWS),
    seeds=SEEDS,
)
