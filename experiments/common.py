"""Shared settings of the experiment definitions.

QUICK is THE reduced-budget switch (``--quick`` / ``make table1 QUICK=1``): appended to the
overrides of every row. It changes the config hash, so quick runs are never pooled with
paper-protocol runs, and their tables are written as ``<name>.quick.md``.
"""
from gne.report.spec import DEFAULT_SEEDS, Experiment, Ref, Row  # noqa: F401  (re-export)

QUICK = (
    "budget.N=10",                  # 10 learning episodes instead of 100 (Acrobot) / 35 (Cartpole)
    "guide.steps_per_episode=2000",  # guide (DQN) model steps per episode instead of 10 000
)

SEEDS = DEFAULT_SEEDS  # 0..4; the paper used at least 4 seeds per agent

# A row whose config does not compose (an option that does not exist yet), or whose actor
# cannot be built, is reported "unavailable: <reason>" automatically: nothing to mark. To
# hide a row on purpose, give it Row(..., unavailable="why").
