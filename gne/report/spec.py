"""What a paper artifact needs: rows (label + Hydra overrides + paper figures) and seeds.

The definitions are passed to the library, not imported by it: a folder of spec files
(``<name>.py``, each with one ``EXPERIMENT = Experiment(...)``; the project's are in
``experiments/``, ``$GNE_SPECS`` names another) or :func:`register_experiment`. Adding a row is
adding one ``Row(...)``.
"""
from __future__ import annotations

import importlib.util
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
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


# artifacts registered by code (:func:`register_experiment`), found before the spec folder's
REGISTERED: dict[str, Experiment] = {}
SPECS_ENV = "GNE_SPECS"  # the folder of artifact specs, when not the project's experiments/


def register_experiment(exp: Experiment) -> Experiment:
    """Make ``exp`` an artifact by its name, for :func:`load_experiment` and ``make``.

    Args:
        exp: the artifact's definition.
    Returns:
        ``exp`` (so a module can write ``EXPERIMENT = register_experiment(Experiment(...))``).
    """
    REGISTERED[exp.name] = exp
    return exp


def spec_folder() -> Path:
    """The folder of artifact specs (``<name>.py`` files, each defining ``EXPERIMENT``):
    ``$GNE_SPECS``, else ``experiments/`` of the project (the source checkout)."""
    env = os.environ.get(SPECS_ENV)
    return Path(env) if env else project_root() / "experiments"


def _spec_module(path: Path) -> ModuleType:
    """The module of a spec file, loaded by its path. A spec imports its siblings through
    their folder (``from experiments.common import ...``): the folder's parent goes on the
    path, and the module gets the name those imports give it, so it is loaded once."""
    parent = str(path.parent.parent)
    if parent not in sys.path:
        sys.path.insert(0, parent)
    name = f"{path.parent.name}.{path.stem}"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None, f"cannot load {path}"
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _spec_files(folder: Optional[Path] = None) -> dict[str, Path]:
    folder = folder or spec_folder()
    return {p.stem: p for p in sorted(folder.glob("*.py")) if not p.stem.startswith("_")}


def available(folder: Optional[Path] = None) -> list[str]:
    """Names of the artifacts: the registered ones and the spec files of ``folder`` (None:
    :func:`spec_folder`) that define EXPERIMENT."""
    names = set(REGISTERED)
    for name, path in _spec_files(folder).items():
        if isinstance(getattr(_spec_module(path), "EXPERIMENT", None), Experiment):
            names.add(name)
    return sorted(names)


def load_experiment(name: str, folder: Optional[Path] = None) -> Experiment:
    """The artifact ``name``: registered, else ``<folder>/<name>.py``'s EXPERIMENT (None:
    :func:`spec_folder`)."""
    if name in REGISTERED:
        return REGISTERED[name]
    path = _spec_files(folder).get(name)
    if path is None:
        raise SystemExit(f"error: no experiment {name!r} (have: {', '.join(available(folder))})")
    exp = getattr(_spec_module(path), "EXPERIMENT", None)
    if not isinstance(exp, Experiment):
        raise SystemExit(f"error: {path.parent.name}/{name}.py defines no EXPERIMENT = Experiment(...)")
    return exp


def needs_gpu(n: int, L: int) -> bool:
    return n * L >= GPU_ROLLOUT_STEPS


def seeds_of(row: Row, exp: Experiment, override: Optional[Sequence[int]] = None) -> tuple[int, ...]:
    if override is not None:
        return tuple(override)
    return row.seeds if row.seeds is not None else exp.seeds
