"""The Cartpole G&E seed's two cost levers that change its numbers (issue #30), each against
Table 1's row at the paper's budget (N=35, T=1000, n=500, L=20), seeds 0-2.

- ``guide=sac_sbx``: the SAC guide trained by SBX on JAX (≈ 2.5x its gradient steps per
  CPU-second, docs/guide_profile.md "SBX"), XLA's pool at one thread;
- ``model.fast_tanh=true``: the DARMDN's tanh as a rational approximation (the G&E decision
  1.32x, bench/bench_fast_tanh.py; rollout scores within 4e-6 of torch.tanh's);
- both: the faster Cartpole preset, if it keeps the numbers.

Each is its own config hash (neither is bit for bit the default), so its seeds are new runs;
the paper's row is Table 1's runs. The table's CPU min/seed is the cost to compare; a lever
becomes the default only if its MAR / MRCP stay within the CIs of Table 1's row. ≈ 1 CPU-hour
a seed on a 2-core CPU: `make levers` runs what is missing (resumable), 9 runs.
"""
from experiments.common import Experiment, Row
from experiments.table1 import table1_row

GE = ["guide=sac", "explorer=heating", "value=bootstrap"]

ROWS = (
    table1_row("SAC(n=500,L=20)-Guide&Explore"),
    Row("SAC(n=500,L=20)-G&E, SBX guide", ["guide=sac_sbx", *GE[1:]], env="cartpole"),
    Row("SAC(n=500,L=20)-G&E, fast tanh", [*GE, "model.fast_tanh=true"], env="cartpole"),
    Row("SAC(n=500,L=20)-G&E, SBX guide + fast tanh", ["guide=sac_sbx", *GE[1:], "model.fast_tanh=true"],
        env="cartpole"),
)

EXPERIMENT = Experiment(
    name="levers",
    title="Cartpole SAC-G&E's cost levers: the SBX guide and the fast tanh against Table 1's row "
          "(MAR ↑, MRCP(0.5) ↓, CPU min a seed)",
    rows=ROWS,
    seeds=(0, 1, 2),
)
