"""Planning an artifact: for every row and seed, compose the config exactly as ``gne.run``
would, hash it, and look the hash up in the store (reuse / resume / rerun / new).

Nothing here runs an experiment; :func:`plan` only reads the store (and builds each row's
actor once, cheaply, so that a brick that does not exist yet shows up in the plan).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence

from gne.config import Config, config_hash, register, validate
from gne.report.spec import Experiment, Row, seeds_of
from gne.store import find_runs, live_owner, previous_runs, project_root, resolve_uri
from gne.store.display import lookup_experiments, system_experiment

RUN_ACTIONS = ("new", "resume", "rerun")  # what gne.run will do with a seed that is not reused


@dataclass
class SeedPlan:
    seed: int
    chash: str
    action: str  # reuse | new | resume | rerun | running (another process writes it now)
    run_id: Optional[str] = None  # the FINISHED run reused
    experiment: str = ""  # the MLflow experiment its run is in, or goes to


@dataclass
class RowPlan:
    row: Row
    overrides: list[str]  # what composes the row (without seed / tracking / threads)
    seeds: list[SeedPlan] = field(default_factory=list)
    unavailable: Optional[str] = None
    config: Optional[Config] = None  # the validated config of the first seed
    gpu_skipped: bool = False
    failed: Optional[str] = None  # set by the execute step
    selected: bool = True  # False: `--rows` left it out, reported but not run
    experiments: list[str] = field(default_factory=list)  # where its runs are looked up, new ones first

    @property
    def reuse(self) -> list[SeedPlan]:
        return [s for s in self.seeds if s.action == "reuse"]

    @property
    def to_run(self) -> list[SeedPlan]:
        return [s for s in self.seeds if s.action in RUN_ACTIONS]

    @property
    def env(self) -> str:
        return self.config.env.name if self.config is not None else self.row.env


def reason(err: BaseException) -> str:
    """One line for a table cell: the exception's type and the first line of its message."""
    lines = [ln.strip() for ln in str(err).strip().splitlines() if ln.strip()]
    text = lines[0] if lines else ""
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


class Composer:
    """Hydra's compose API over the project's ``conf/`` (what ``gne.run`` composes)."""

    def __init__(self, config_dir: Optional[Path] = None):
        self.config_dir = str((config_dir or project_root() / "conf").resolve())

    def __enter__(self) -> "Composer":
        from hydra import initialize_config_dir
        from hydra.core.global_hydra import GlobalHydra

        register()
        if GlobalHydra.instance().is_initialized():  # e.g. inside a Hydra app or a test
            GlobalHydra.instance().clear()
        self._ctx = initialize_config_dir(config_dir=self.config_dir, version_base="1.3")
        self._ctx.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        self._ctx.__exit__(*exc)

    def config(self, overrides: Sequence[str]) -> Config:
        from hydra import compose

        return validate(compose("config", overrides=list(overrides)))


def probe(cfg: Config) -> None:
    """Build the system and the actor (cheap) so that a brick that is not there yet shows up
    in the plan instead of as a failed run."""
    from gne.actors import make_actor
    from gne.systems import make_system

    system = make_system(cfg.env, cfg.budget.T)
    make_actor(cfg, system)


def classify(uri: str, experiments: Sequence[str], chash: str) -> tuple[str, Optional[str], str]:
    """What gne.run will do with this config + seed: reuse / resume / rerun / new, or
    running: a live process writes it now (not run: gne.run would refuse a second writer);
    and the experiment of ``experiments`` (the first one new runs go to) that its run is in.
    A FINISHED run in any of them is reused, else one to resume where it is."""
    found = [(name, *previous_runs(uri, name, chash)) for name in experiments]
    for name, finished, _ in found:
        if finished is not None:
            return "reuse", finished.info.run_id, name
    for name, _, resumable in found:
        if resumable is not None:
            return ("running" if live_owner(resumable) else "resume"), resumable.info.run_id, name
    stale = any(find_runs(uri, name, chash) for name in experiments)
    return ("rerun" if stale else "new"), None, experiments[0]


def row_overrides(row: Row, exp: Experiment, quick: bool, extra: Sequence[str]) -> list[str]:
    return [*row.all_overrides(), *(exp.quick if quick else ()), *extra]


def plan(exp: Experiment, uri: Optional[str], experiment: str,
         seeds: Optional[Sequence[int]] = None, quick: bool = False, extra: Sequence[str] = (),
         gpu: bool = False, rows: Optional[Sequence[Row]] = None,
         config_dir: Optional[Path] = None, check_actor: bool = True) -> list[RowPlan]:
    """For each row and seed: compose, hash, look the hash up in the store: in the row's
    system experiment ``<experiment>/<system>``, where its new runs go, then in
    ``experiment`` itself (:func:`gne.store.display.lookup_experiments`)."""
    uri = resolve_uri(uri)
    plans = []
    with Composer(config_dir) as composer:
        for row in (exp.rows if rows is None else rows):
            rp = RowPlan(row, row_overrides(row, exp, quick, extra),
                         experiments=[system_experiment(experiment, row.env), experiment])
            plans.append(rp)
            if row.unavailable:
                rp.unavailable = row.unavailable
                continue
            try:
                row_seeds = seeds_of(row, exp, seeds)
                cfgs = [composer.config([*rp.overrides, f"seed={s}"]) for s in row_seeds]
                rp.config = cfgs[0]
                rp.experiments = lookup_experiments(experiment, cfgs[0].env.name)
                if check_actor:
                    probe(cfgs[0])
            except Exception as err:  # noqa: BLE001  (anything: the row is reported, not fatal)
                rp.unavailable = reason(err)
                continue
            for s, cfg in zip(row_seeds, cfgs, strict=True):
                chash = config_hash(cfg)
                action, run_id, where = classify(uri, rp.experiments, chash)
                rp.seeds.append(SeedPlan(s, chash, action, run_id, where))
            rp.gpu_skipped = row.gpu and not gpu and bool(rp.to_run)
    return plans


def seedlist(seeds: Sequence[int]) -> str:
    return ",".join(str(s) for s in seeds)


def describe(rp: RowPlan) -> str:
    if rp.unavailable:
        return f"unavailable: {rp.unavailable}"
    reuse, run = rp.reuse, rp.to_run
    if rp.gpu_skipped:
        return f"reuse {len(reuse)}, not run {len(run)} (needs GPU; --gpu to include)"
    details = [f"{a} {seedlist([s.seed for s in run if s.action == a])}"
               for a in RUN_ACTIONS if any(s.action == a for s in run)]
    running = [s.seed for s in rp.seeds if s.action == "running"]
    if running:
        details.append(f"running elsewhere {seedlist(running)}")
    text = f"reuse {len(reuse)} / run {len(run)}"
    return text + (f" (seed {'; '.join(details)})" if details else "")


def print_plan(plans: Sequence[RowPlan], header: str) -> None:
    print(header)
    width = max((len(p.row.label) for p in plans), default=10)
    for p in plans:
        skip = "" if p.selected or p.unavailable or not p.to_run else "  [not selected: not run]"
        print(f"  {p.row.label:<{width}}  {describe(p)}{skip}")
    reuse = sum(len(p.reuse) for p in plans)
    run = sum(len(p.to_run) for p in plans if not p.gpu_skipped and p.selected)
    extra = []
    if n := sum(1 for p in plans if p.unavailable):
        extra.append(f"{n} row(s) unavailable")
    if n := sum(1 for p in plans if p.gpu_skipped):
        extra.append(f"{n} GPU row(s) skipped")
    print(f"plan: reuse {reuse} / run {run}" + (f"; {', '.join(extra)}" if extra else ""), flush=True)
