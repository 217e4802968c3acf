"""Fig. 9 (Appendix C.1): RSActor over an (n, L) grid, planning on the *real* Acrobot
dynamics (model=oracle: gymnasium's equations, batched; nothing is learned).

Each seed plays the random episode τ = 0 and then N = 3 independent test episodes of 200
steps (the loop skips LEARN for the oracle); the paper reports the mean reward of "several
randomly initialized episodes", so the figure is the mean reward per (n, L) with a 90 % CI
over seeds. MRCP is not meaningful here (there is no learning curve). Note that for L = 10
there are only 3^10 = 59 049 distinct sequences, so n = 100 000 is near-exhaustive.

CPU cost per seed, 600 decisions (3 × 200), from ``bench/bench_oracle.py --grid`` (CPU ms
per decision, torch threads = 1, on a 2-core CPU; wall time 1.5-3x the CPU time with the
cores shared; per-run start-up and MLflow not included):

    CPU min / seed    n=10   n=100  n=1k   n=10k  n=100k
    L=1               0.01   0.01   0.02   0.04   0.6
    L=5               0.06   0.07   0.08   0.23   2.6
    L=10              0.12   0.11   0.16   0.49   5.4  (gpu)
    L=20              0.24   0.25   0.33   1.0   10.8  (gpu)

The CPU cells sum to ≈ 6.4 CPU-min per seed (≈ 32 for 5 seeds); the two n = 100k cells
with L >= 10 (> 5 CPU-min per seed each) are marked GPU work and run with ``--gpu``.
"""
from experiments.common import SEEDS, Experiment, Row, made_with

NS = (10, 100, 1_000, 10_000, 100_000)
LS = (1, 5, 10, 20)
N_TEST = 3  # test episodes per seed after the random one
# measured > 5 CPU-min per seed on the 2-core CPU (module docstring)
GPU_CELLS = {(100_000, 10), (100_000, 20)}

ROWS = tuple(
    Row(f"RSActor(n={n},L={L})",
        ["model=oracle", "planner=rs", "explorer=random", f"budget.N={N_TEST}",
         f"budget.n={n}", f"budget.L={L}"],
        gpu=(n, L) in GPU_CELLS)
    for L in LS for n in NS
)

EXPERIMENT = Experiment(
    name="fig9",
    title=(f"Fig. 9: RSActor (n, L) on the real Acrobot dynamics (model=oracle), "
           f"{N_TEST} test episodes of 200 steps per seed; MRCP not meaningful"),
    rows=made_with(ROWS),
    kind="grid",
    seeds=SEEDS,
    quick=("budget.N=2",),  # 2 test episodes per seed
    description=("Planning on the true dynamics: every episode after τ = 0 is an independent "
                 "test episode (nothing is learned), so the per-seed score should be the mean "
                 "reward over all τ >= 1; MRCP(r̄) does not apply."),
)
