"""What a paper artifact needs: rows (label + Hydra overrides + paper figures) and seeds.

The definitions themselves live in ``experiments/<name>.py`` at the project root, each a
module with one ``EXPERIMENT = Experiment(...)``. Adding a row is adding one ``Row(...)``.
"""
from __future__ import annotations

import importlib
import pkgutil
import sys
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any, Callable, Optional, Sequence

from gne.store import project_root

DEFAULT_SEEDS: tuple[int, ...] = (0, 1, 2, 3, 4)

# r̄ of the paper's MRCP(r̄) per system, only for labelling rows that do not compose
PAPER_RBAR = {"acrobot": 1.8, "cartpole": 0.5}

# Above this many rollout-steps per decision (n·L) a row is marked GPU work: on the 2-core
# CPU n·L = 100k costs ≈ 0.15 s/decision, ≈ 50 min per seed for 20k decisions.
GPU_ROLLOUT_STEPS = 100_000


@dataclass(frozen=True)
class Ref:
    """The paper's figures for a row: MAR ± CI and MRCP ± CI (None where the paper has '-')."""

    mar: Optional[float] = None
    mar_ci: Optional[float] = None
    mrcp: Optional[float] = None
    mrcp_ci: Optional[float] = None
    source: str = ""  # e.g. "Table 1"


@dataclass(frozen=True)
class Row:
    """One agent of an artifact: run for every seed with these overrides."""

    label: str  # the paper's name for the agent
    overrides: tuple[str, ...] = ()  # Hydra overrides on top of `env=<env>`
    env: str = "acrobot"
    paper: Ref = Ref()
    gpu: bool = False  # too slow on a CPU: skipped unless `--gpu`
    unavailable: Optional[str] = None  # force "unavailable: <reason>" (normally detected)
    seeds: Optional[tuple[int, ...]] = None  # None: the experiment's seeds
    note: str = ""  # what its heavy cost needs (the status of a row skipped as 'needs GPU')
    footnote: str = ""  # under a paper-protocol table (not a quick or custom one): "<label>: <footnote>"

    def __post_init__(self) -> None:
        object.__setattr__(self, "overrides", tuple(self.overrides))
        if self.seeds is not None:
            object.__setattr__(self, "seeds", tuple(self.seeds))

    def all_overrides(self) -> list[str]:
        return [f"env={self.env}", *self.overrides]


@dataclass(frozen=True)
class Experiment:
    """A paper artifact: a table (``kind="table"``) or a figure over the same kind of rows."""

    name: str
    title: str
    rows: tuple[Row, ...]
    kind: str = "table"  # table | curves | selected_param | grid | frontier
    seeds: tuple[int, ...] = DEFAULT_SEEDS
    quick: tuple[str, ...] = ()  # the reduced-budget override list (`--quick`)
    description: str = ""
    options: dict[str, Any] = field(default_factory=dict)  # figure knobs (epochs, window, ...)
    # findings printed under the table: each takes the table's rows (gne.report.table.TableRow)
    # and returns lines; they state what they find, they are not tests (Table 6's U check)
    checks: tuple[Callable[[Sequence[Any]], list[str]], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "rows", tuple(self.rows))
        object.__setattr__(self, "seeds", tuple(self.seeds))
        object.__setattr__(self, "quick", tuple(self.quick))
        object.__setattr__(self, "checks", tuple(self.checks))
        labels = [r.label for r in self.rows]
        dupes = sorted({x for x in labels if labels.count(x) > 1})
        if dupes:
            raise ValueError(f"experiment {self.name}: duplicate row labels {dupes}")


def _experiments_package() -> ModuleType:
    root = str(project_root())
    if root not in sys.path:
        sys.path.insert(0, root)
    return importlib.import_module("experiments")


def available() -> list[str]:
    """Names of the experiment modules under ``experiments/`` that define EXPERIMENT."""
    pkg = _experiments_package()
    names = []
    for info in pkgutil.iter_modules(pkg.__path__):
        if info.name.startswith("_") or info.name == "common":
            continue
        names.append(info.name)
    return sorted(names)


def load_experiment(name: str) -> Experiment:
    """``experiments/<name>.py``'s EXPERIMENT."""
    _experiments_package()
    try:
        module = importlib.import_module(f"experiments.{name}")
    except ModuleNotFoundError as err:
        if err.name != f"experiments.{name}":
            raise
        raise SystemExit(f"error: no experiment {name!r} (have: {', '.join(available())})") from None
    exp = getattr(module, "EXPERIMENT", None)
    if not isinstance(exp, Experiment):
        raise SystemExit(f"error: experiments/{name}.py defines no EXPERIMENT = Experiment(...)")
    return exp


def needs_gpu(n: int, L: int) -> bool:
    return n * L >= GPU_ROLLOUT_STEPS


def seeds_of(row: Row, exp: Experiment, override: Optional[Sequence[int]] = None) -> tuple[int, ...]:
    if override is not None:
        return tuple(override)
    return row.seeds if row.seeds is not None else exp.seeds
