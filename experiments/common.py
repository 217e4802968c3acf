"""Shared settings of the experiment definitions.

QUICK is THE reduced-budget switch (``--quick`` / ``make table1 QUICK=1``): appended to the
overrides of every row. It changes the config hash, so quick runs are never pooled with
paper-protocol runs, and their tables are written as ``<name>.quick.md``.
"""
import dataclasses
from typing import Sequence

from gne.pins import paper_choices
from gne.report.spec import DEFAULT_SEEDS, Experiment, Ref, Row  # noqa: F401  (re-export)

QUICK = (
    "budget.N=10",                  # 10 learning episodes instead of 100 (Acrobot) / 35 (Cartpole)
    "guide.steps_per_episode=2000",  # guide (DQN) model steps per episode instead of 10 000
)

SEEDS = DEFAULT_SEEDS  # 0..4; the paper used at least 4 seeds per agent

# A row whose config does not compose (an option that does not exist yet), or whose actor
# cannot be built, is reported "unavailable: <reason>" automatically: nothing to mark. To
# hide a row on purpose, give it Row(..., unavailable="why").

# gne.run's defaults are now the levers that keep Table 1's numbers (conf/env/<env>.yaml:
# Acrobot model=acrobot_fast, Cartpole model=cartpole_fast); each
# artifact pins the paper's model and plain random shooting (gne.pins.PAPER_CHOICES) for
# the rows that do not choose the group themselves, so its archived runs keep their config
# hashes and are reused.


def pinned(row: Row) -> tuple[str, ...]:
    """The row's overrides after the paper's choices of the groups it leaves to the defaults."""
    return (*paper_choices(list(row.overrides), row.env), *row.overrides)


def made_with(rows: Sequence[Row]) -> tuple[Row, ...]:
    """``rows``, each with ``model=<its env>`` and ``planner=rs`` put before its overrides
    for every group its overrides do not choose (``<group>=...``)."""
    return tuple(dataclasses.replace(r, overrides=pinned(r)) for r in rows)
