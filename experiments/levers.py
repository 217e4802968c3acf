"""The cost levers that change a G&E seed's numbers (issue #30), each against Table 1's row at
the paper's budget. Cartpole (N=35, T=1000, n=500, L=20), seeds 0-2:

- ``guide=sac_sbx``: the SAC guide trained by SBX on JAX (≈ 2.5x its gradient steps per
  CPU-second, docs/guide_profile.md "SBX"), XLA's pool at one thread;
- ``model.fast_tanh=true``: the DARMDN's tanh as 2·σ(2x) − 1 (the G&E decision 1.32-1.74x,
  bench/bench_fast_tanh.py; rollout scores within 4e-6 of torch.tanh's);
- both: the faster Cartpole preset, if it keeps the numbers;
- MBPO(SAC) with ``guide=sac_sbx``: MBPO's seed is its guide (the greedy guide acts, no
  planner), so the SBX guide is its whole lever.

Acrobot (N=100, T=200, n=100, L=10), seeds 0-4: ``model=acrobot_fast`` (the fit capped after
the first 11 fits) with ``planner.compile=true`` (the rollout as one compiled graph: the G&E
decision 1.65x): 6.9 CPU-min a seed against 10.1 for Table 1's config on the same CPU (1.46x;
docs/results.md).

Each is its own config hash (none is bit for bit the default), so its seeds are new runs;
the paper's row is Table 1's runs. The table's CPU min/seed is the cost to compare; a lever
becomes the default only if its MAR / MRCP stay within the CIs of Table 1's row. 15-31 CPU
min a Cartpole G&E seed, 6 an MBPO seed, on a 2-core AVX512 EPYC: `make levers` runs what is
missing (resumable); the 17 runs beyond Table 1's are archived.
"""
import dataclasses

from experiments.common import Experiment, Row, made_with
from experiments.table1 import table1_row

GE = ["guide=sac", "explorer=heating", "value=bootstrap"]

SEEDS5 = (0, 1, 2, 3, 4)

ROWS = (
    dataclasses.replace(table1_row("DQN(n=100,L=10)-Guide&Explore"), seeds=SEEDS5),
    Row("DQN(n=100,L=10)-G&E, fast fit + compiled rollout",
        ["explorer=heating", "value=bootstrap", "model=acrobot_fast", "planner.compile=true"], seeds=SEEDS5),
    table1_row("SAC(n=500,L=20)-Guide&Explore"),
    Row("SAC(n=500,L=20)-G&E, SBX guide", ["guide=sac_sbx", *GE[1:]], env="cartpole"),
    Row("SAC(n=500,L=20)-G&E, fast tanh", [*GE, "model.fast_tanh=true"], env="cartpole"),
    Row("SAC(n=500,L=20)-G&E, SBX guide + fast tanh", ["guide=sac_sbx", *GE[1:], "model.fast_tanh=true"],
        env="cartpole"),
    table1_row("MBPO(SAC)"),
    Row("MBPO(SAC), SBX guide", ["guide=sac_sbx", "explorer=none"], env="cartpole"),
)

EXPERIMENT = Experiment(
    name="levers",
    title="G&E's cost levers against Table 1's rows: Acrobot's fast fit and compiled rollout, "
          "Cartpole's SBX guide and fast tanh (MAR ↑, MRCP ↓, CPU min a seed)",
    rows=made_with(ROWS),
    seeds=(0, 1, 2),
)
