"""Fig. 10 (Appendix C.2): RSActor and CEM over an (n, L) grid, planning on the *real*
Cartpole swing-up dynamics (model=oracle: MuJoCo's physics on dm_control's model, batched
by ``mujoco.rollout``; nothing is learned).

CEM runs 5 iterations of n rollouts of horizon L, a budget of 5·n·L model steps per
decision (the paper's setting); RS spends n·L. Each seed plays the random episode τ = 0 and
then N = 3 independent test episodes of 1000 steps; the figure is the mean reward per
(n, L) with a 90 % CI over seeds. MRCP is not meaningful here (no learning curve). The
paper's claim to check: a mean reward of 0.8 (swung up and balanced) needs CEM and L > 100.

CPU minutes per seed (3000 decisions), from ``bench/bench_oracle.py --grid`` (CPU ms per
decision on a 2-core CPU, torch / MuJoCo threads = 1; * = extrapolated
linearly in n·L from the largest measured n at that L; start-up and MLflow not included):

    RS              L=10    L=20    L=50    L=100   L=200
    n=100           1.0     2.0     4.9     9.6     17.7
    n=1k            7.9    15.5    38      67      138
    n=10k          74     141     380*    670*   1375*
    CEM (i=5)
    n=100           5.2     9.7    23.5    48.5    88
    n=1k           39      78     190*    335*    690*
    n=10k         370*    700*   1900*   3350*   6900*

Cells over 30 CPU-min per seed are marked heavy (``gpu=True``: run with ``--gpu``); the
others sum to ≈ 97 CPU-min per seed (≈ 4.9 CPU-hours for 3 seeds, wall 1.5-3x that with the
cores shared). The Cartpole oracle is MuJoCo on CPU threads, so a heavy cell needs CPU
cores, not a GPU: on a 16-core machine add ``threads=16`` (the rollout pool uses
torch's thread count; results are identical at any thread count).
"""
from experiments.common import Experiment, Row, made_with

NS = (100, 1_000, 10_000)
LS = (10, 20, 50, 100, 200)
N_TEST = 3  # test episodes per seed after the random one
HEAVY_CPU_MIN = 30.0  # per seed, above which a cell is not run by default

# CPU-min per seed (module docstring): {(planner, n, L): minutes}
CPU_MIN_PER_SEED = {
    ("rs", 100, 10): 1.0, ("rs", 100, 20): 2.0, ("rs", 100, 50): 4.9, ("rs", 100, 100): 9.6,
    ("rs", 100, 200): 17.7,
    ("rs", 1_000, 10): 7.9, ("rs", 1_000, 20): 15.5, ("rs", 1_000, 50): 38, ("rs", 1_000, 100): 67,
    ("rs", 1_000, 200): 138,
    ("rs", 10_000, 10): 74, ("rs", 10_000, 20): 141, ("rs", 10_000, 50): 380,
    ("rs", 10_000, 100): 670, ("rs", 10_000, 200): 1375,
    ("cem", 100, 10): 5.2, ("cem", 100, 20): 9.7, ("cem", 100, 50): 23.5, ("cem", 100, 100): 48.5,
    ("cem", 100, 200): 88,
    ("cem", 1_000, 10): 39, ("cem", 1_000, 20): 78, ("cem", 1_000, 50): 190,
    ("cem", 1_000, 100): 335, ("cem", 1_000, 200): 690,
    ("cem", 10_000, 10): 370, ("cem", 10_000, 20): 700, ("cem", 10_000, 50): 1900,
    ("cem", 10_000, 100): 3350, ("cem", 10_000, 200): 6900,
}
ITERATIONS = 5  # the paper's CEM iterations


def _row(planner: str, n: int, L: int) -> Row:
    label = f"RSActor(n={n},L={L})" if planner == "rs" else f"CEMActor(n={n},L={L},i={ITERATIONS})"
    extra = [f"planner.iterations={ITERATIONS}"] if planner == "cem" else []
    heavy = CPU_MIN_PER_SEED[(planner, n, L)] > HEAVY_CPU_MIN
    return Row(label,
               ["model=oracle", f"planner={planner}", *extra, "explorer=random",
                f"budget.N={N_TEST}", f"budget.n={n}", f"budget.L={L}"],
               env="cartpole", gpu=heavy,
               note=(f"heavy: ≈ {CPU_MIN_PER_SEED[(planner, n, L)]:g} CPU-min a seed; MuJoCo on CPU "
                     "threads, run with --gpu on many cores, threads=16") if heavy else "")


ROWS = tuple(_row(planner, n, L) for planner in ("rs", "cem") for L in LS for n in NS)

EXPERIMENT = Experiment(
    name="fig10",
    title=(f"Fig. 10: RSActor and CEM (n, L) on the real Cartpole swing-up dynamics "
           f"(model=oracle), {N_TEST} test episodes of 1000 steps per seed; MRCP not meaningful"),
    rows=made_with(ROWS),
    kind="grid",
    seeds=(0, 1, 2),
    quick=("budget.N=2", "budget.T=300"),  # 2 test episodes of 300 steps (swing-up + a little)
    description=("Planning on the true dynamics: every episode after τ = 0 is an independent "
                 "test episode (nothing is learned), so the per-seed score should be the mean "
                 "reward over all τ >= 1; MRCP(r̄) does not apply."),
)
