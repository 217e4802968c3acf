"""Table 1: agent evaluation on Acrobot (N=100, T=200) and Cartpole swing-up (N=35, T=1000)."""
import math

from experiments.common import QUICK, SEEDS, Experiment, Ref, Row, made_with

T1 = "Table 1"

ACROBOT = (
    Row("MBPO(DQN)", ["explorer=none"],
        paper=Ref(2.113, 0.02, 4140, 720, T1)),
    Row("RSActor(n=100,L=10)", ["explorer=random"],
        paper=Ref(2.075, 0.01, 2620, 320, T1)),
    Row("DQN(n=100,L=10)-Guide&Explore", ["explorer=heating", "value=bootstrap"],
        paper=Ref(2.404, 0.017, 1800, 290, T1)),
    # ≈ 3 s per decision on the 2-core CPU (≈ 17 h per seed): GPU work, `--gpu` to run it
    Row("RSActor(n=100K,L=20)", ["explorer=random", "budget.n=100000", "budget.L=20"],
        paper=Ref(2.474, 0.022, 2280, 580, T1), gpu=True),
    # DQN trained on the real system (Table 3 settings); MRCP counts real steps. 250 episodes =
    # 50k real steps (≈ 4 min per seed on one core); the paper trained 10M steps (MRCP 1.58M),
    # ≈ 13 h per seed on one core: raise budget.N to get closer to its asymptote.
    Row("model-free DQN", ["runner=model_free", "guide=dqn_paper", "budget.N=249"],
        paper=Ref(2.16, 0.018, 1.58e6, 0.20e6, T1),
        footnote="50 000 real steps (250 episodes of 200) against the paper's 10M: its MAR is "
                 "not the paper's asymptote, its MRCP counts real steps"),
)

CARTPOLE = (
    Row("MBPO(SAC)", ["guide=sac", "explorer=none"], env="cartpole",
        paper=Ref(0.566, 0.055, 17750, 7430, T1)),
    Row("RSActor(n=500,L=20)", ["explorer=random"], env="cartpole",
        paper=Ref(0.304, 0.01, math.inf, math.inf, T1)),
    Row("SAC(n=500,L=20)-Guide&Explore", ["guide=sac", "explorer=heating", "value=bootstrap"],
        env="cartpole", paper=Ref(0.732, 0.021, 10500, 5020, T1)),
    # SAC on the real system at Table 5's settings (2 gradient steps per real step, measured
    # ≈ 43 real steps/s on one core, the other busy): 150 episodes = 150k real steps,
    # ≈ 58 min per seed; the paper trained it for 1M real steps (App. A.2), 6.7x this
    Row("model-free SAC", ["runner=model_free", "guide=sac_paper", "budget.N=149"], env="cartpole",
        paper=Ref(0.701, 0.05, 72250, 11000, T1),
        footnote="150 000 real steps (150 episodes of 1000) against the paper's 1M; MAR over "
                 "its last 74 episodes, MRCP in real steps"),
)


def table1_row(label: str) -> Row:
    """Table 1's row of this name (its runs, its paper reference), for the tables that put
    their rows beside it."""
    return next(r for r in ACROBOT + CARTPOLE if r.label == label)


EXPERIMENT = Experiment(
    name="table1",
    title="Table 1: agent evaluation (MAR ↑, MRCP(r̄) ↓, mean ± 90% CI over seeds)",
    rows=made_with(ACROBOT + CARTPOLE),
    seeds=SEEDS,
    quick=QUICK,
)
