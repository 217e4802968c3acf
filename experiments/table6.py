"""Table 6 (Appendix B): importance of the explorer, with a weak DQN guide on Acrobot."""
import math

from experiments.common import QUICK, SEEDS, Experiment, Ref, Row, made_with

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

FIXED = {f"DQN(n=100,L=10)-EpsGreedyExplore(ε={eps:g})": eps for eps in FIXED_EPS}
MULTI = "DQN(n=100,L=10)-EpsGreedyExplore"


def u_shape(table) -> list[str]:
    """The paper's Appendix B claim, checked on our rows: the fixed-ε MARs trace a U (both
    ends below the best interior ε by more than their 90 % CIs: the upper end of each end's
    CI below the lower end of the best's), and the multi-ε row lies within the CI of the
    best fixed ε. It states what it finds; it is not a test that must pass."""
    rows = {r.label: r for r in table}
    fixed = sorted(((FIXED[k], rows[k]) for k in FIXED if k in rows and rows[k].pooled.m >= 2),
                   key=lambda x: x[0])
    if len(fixed) < 3:
        return [f"U check: needs >= 3 fixed-ε rows with >= 2 seeds, have {len(fixed)}"]
    cell = [(eps, *r.pooled.mar_mean_ci) for eps, r in fixed]
    best_eps, best, best_ci = max(cell[1:-1], key=lambda c: c[1])
    ends = [cell[0], cell[-1]]
    below = [mean + ci < best - best_ci for _, mean, ci in ends]
    txt = ", ".join(f"ε={e:g}: {m:.3f} ± {c:.3f}" for e, m, c in ends)
    out = [f"U check: best interior ε={best_eps:g} (MAR {best:.3f} ± {best_ci:.3f}); ends {txt}; "
           + ("a U: both ends below the best by more than their CIs" if all(below) else
              f"not a U by the CIs: {sum(below)} of 2 ends clearly below the best")]
    multi = rows.get(MULTI)
    if multi is not None and multi.pooled.m >= 2:
        m, c = multi.pooled.mar_mean_ci
        lo, hi = best - best_ci, best + best_ci
        # how far outside, at a precision that shows it: 3 decimals can print a near miss as the bound
        where = "within" if lo <= m <= hi else (f"{lo - m:.4f} below" if m < lo else f"{m - hi:.4f} above")
        out.append(f"multi-ε check: MAR {m:.3f} ± {c:.3f} is {where} "
                   f"the CI of the best fixed ε ({lo:.3f} .. {hi:.3f})")
    else:
        out.append("multi-ε check: the multi-ε row has < 2 seeds")
    return out


EXPERIMENT = Experiment(
    name="table6",
    title="Table 6: importance of the explorer (weak DQN guide, Acrobot; MAR ↑, MRCP(1.8) ↓)",
    rows=made_with(ROWS),
    seeds=SEEDS,
    quick=QUICK,
    checks=(u_shape,),
)
