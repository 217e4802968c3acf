"""RSActor over an (n, L) grid on Acrobot, planning on the *learned* model (the iterated
loop; not the paper's Fig. 9, which plans on the real system: that is experiments/fig9.py).

It shows MAR per (n, L) of the full learning loop. Rows with n·L >= 100k rollout-steps per
decision are GPU work (≈ 50 min per seed and more on the 2-core CPU) and skipped unless
``--gpu``.
"""
from experiments.common import QUICK, SEEDS, Experiment, Row, made_with
from gne.report.spec import needs_gpu

NS = (10, 100, 1_000, 10_000, 100_000)
LS = (1, 5, 10, 20)

ROWS = tuple(
    Row(f"RSActor(n={n},L={L})", ["explorer=random", f"budget.n={n}", f"budget.L={L}"],
        gpu=needs_gpu(n, L))
    for L in LS for n in NS
)

EXPERIMENT = Experiment(
    name="fig9_model",
    title="RSActor (n, L) grid on Acrobot, planning on the learned model (iterated loop)",
    rows=made_with(ROWS),
    kind="grid",
    seeds=SEEDS,
    quick=QUICK,
)
