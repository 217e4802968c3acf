"""Table 6 (Appendix B): importance of the explorer, with a weak DQN guide on Acrobot."""
import math

from experiments.common import QUICK, SEEDS, Experiment, Ref, Row

T6 = "Table 6"
INF = math.inf

# ε -> the paper's (MAR, CI, MRCP, CI); None where the paper prints "-"
FIXED_EPS = {
    0.0001: (1.475, 0.062, INF, INF),
    0.01: (1.664, 0.032, INF, INF),
    0.05: (1.932, 0.012, 3540, 520),
    0.1: (2.009, 0.031, 2400, None),
    0.2: (2.151, 0.034, 2400, None),
    0.4: (2.204, 0.01, 1910, 140),
    0.8: (2.196, 0.037, 2000, None),
    0.99: (2.118, 0.046, 2400, None),
    0.9999: (2.107, 0.042, 2000, None),
}

ROWS = (
    # the weak guide alone (greedy, no planning): MBPO(DQN) with the suboptimal DQN
    Row("DQN", ["guide=dqn_weak", "explorer=none"], paper=Ref(1.442, 0.014, INF, INF, T6)),
    *(Row(f"DQN(n=100,L=10)-EpsGreedyExplore(ε={eps:g})",
          ["guide=dqn_weak", "explorer=epsgreedy", f"explorer.epsilon={eps:g}"],
          paper=Ref(*ref, T6))
      for eps, ref in FIXED_EPS.items()),
    # one ε per rollout (the paper's list)
    Row("DQN(n=100,L=10)-EpsGreedyExplore", ["guide=dqn_weak", "explorer=epsgreedy"],
        paper=Ref(2.203, 0.012, 1880, 100, T6)),
    Row("RSActor(n=100,L=10)", ["explorer=random"], paper=Ref(2.075, 0.01, 2620, 320, T6)),
)

EXPERIMENT = Experiment(
    name="table6",
    title="Table 6: importance of the explorer (weak DQN guide, Acrobot; MAR ↑, MRCP(1.8) ↓)",
    rows=ROWS,
    seeds=SEEDS,
    quick=QUICK,
)
