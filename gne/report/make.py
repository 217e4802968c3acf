"""``python -m gne.report.make table1 [table6 fig6 fig8 fig9 ...]``: run what a paper artifact
is missing, then write it under ``experiments/results/``.

For every row and seed the config is composed (Hydra compose API) and hashed exactly as
``gne.run`` does; a FINISHED run with that hash in the store is reused, an unfinished one
with a checkpoint is resumed and anything else is (re)run — through one Hydra multirun per
row (``python -m gne.run <overrides> -m seed=...``, joblib launcher, ``--jobs`` workers ×
``threads`` torch threads ≤ cores). A row whose config does not compose yet, or whose actor
cannot be built, is reported "unavailable: <reason>"; a row that fails prints its error; the
table renders in every case.

    python -m gne.report.make table1                 # the paper's protocol, seeds 0-4
    python -m gne.report.make table1 --quick --seeds 0,1 --jobs 2
    python -m gne.report.make table6 --dry-run       # print the plan and the table, run nothing
    python -m gne.report.make --list
"""
from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional, Sequence

import numpy as np
from mlflow.tracking import MlflowClient

from gne.config import Config, register, validate
from gne.report.aggregate import pool
from gne.report.spec import Experiment, Row, available, load_experiment, parse_seeds, seeds_of
from gne.report.table import TableRow, markdown, write
from gne.tracking import (config_hash, find_runs, mean_rewards, previous_runs, project_root,
                          resolve_uri, run_cost)

RESULTS = "experiments/results"
RUN_ACTIONS = ("new", "resume", "rerun")  # what gne.run will do with a seed that is not reused


def cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


# -- planning ---------------------------------------------------------------------------------
@dataclass
class SeedPlan:
    seed: int
    chash: str
    action: str  # reuse | new | resume | rerun
    run_id: Optional[str] = None  # the FINISHED run reused


@dataclass
class RowPlan:
    row: Row
    overrides: list[str]  # what composes the row (without seed / tracking / threads)
    seeds: list[SeedPlan] = field(default_factory=list)
    unavailable: Optional[str] = None
    config: Optional[Config] = None  # the validated config of the first seed
    gpu_skipped: bool = False
    failed: Optional[str] = None
    selected: bool = True  # False: `--rows` left it out, reported but not run

    @property
    def reuse(self) -> list[SeedPlan]:
        return [s for s in self.seeds if s.action == "reuse"]

    @property
    def to_run(self) -> list[SeedPlan]:
        return [s for s in self.seeds if s.action in RUN_ACTIONS]

    @property
    def env(self) -> str:
        return self.config.env.name if self.config is not None else self.row.env


def _reason(err: BaseException) -> str:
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
        self._outer = GlobalHydra.instance().is_initialized()
        if self._outer:  # e.g. called from inside a Hydra app or a test: compose afresh
            GlobalHydra.instance().clear()
        self._ctx = initialize_config_dir(config_dir=self.config_dir, version_base="1.3")
        self._ctx.__enter__()
        return self

    def __exit__(self, *exc) -> None:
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


def classify(uri: str, experiment: str, chash: str) -> tuple[str, Optional[str]]:
    """What gne.run will do with this config + seed: reuse / resume / rerun / new."""
    finished, resumable = previous_runs(uri, experiment, chash)
    if finished is not None:
        return "reuse", finished.info.run_id
    if resumable is not None:
        return "resume", resumable.info.run_id
    return ("rerun", None) if find_runs(uri, experiment, chash) else ("new", None)


def row_overrides(row: Row, exp: Experiment, quick: bool, extra: Sequence[str]) -> list[str]:
    return [*row.all_overrides(), *(exp.quick if quick else ()), *extra]


def plan(exp: Experiment, uri: str, experiment: str, seeds: Optional[Sequence[int]] = None,
         quick: bool = False, extra: Sequence[str] = (), gpu: bool = False,
         rows: Optional[Sequence[Row]] = None, config_dir: Optional[Path] = None,
         check_actor: bool = True) -> list[RowPlan]:
    """For each row and seed: compose, hash, look the hash up in the store."""
    uri = resolve_uri(uri)
    plans = []
    with Composer(config_dir) as composer:
        for row in (exp.rows if rows is None else rows):
            rp = RowPlan(row, row_overrides(row, exp, quick, extra))
            plans.append(rp)
            if row.unavailable:
                rp.unavailable = row.unavailable
                continue
            try:
                row_seeds = seeds_of(row, exp, seeds)
                cfgs = [composer.config([*rp.overrides, f"seed={s}"]) for s in row_seeds]
                rp.config = cfgs[0]
                if check_actor:
                    probe(cfgs[0])
            except Exception as err:  # noqa: BLE001  (anything: the row is reported, not fatal)
                rp.unavailable = _reason(err)
                continue
            for s, cfg in zip(row_seeds, cfgs):
                chash = config_hash(cfg)
                action, run_id = classify(uri, experiment, chash)
                rp.seeds.append(SeedPlan(s, chash, action, run_id))
            rp.gpu_skipped = row.gpu and not gpu and bool(rp.to_run)
    return plans


def _seedlist(seeds: Sequence[int]) -> str:
    return ",".join(str(s) for s in seeds)


def describe(rp: RowPlan) -> str:
    if rp.unavailable:
        return f"unavailable: {rp.unavailable}"
    reuse, run = rp.reuse, rp.to_run
    text = f"reuse {len(reuse)} / run {len(run)}"
    if rp.gpu_skipped:
        return f"reuse {len(reuse)}, not run {len(run)} (needs GPU; --gpu to include)"
    details = [f"{a} {_seedlist([s.seed for s in run if s.action == a])}"
               for a in RUN_ACTIONS if any(s.action == a for s in run)]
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


# -- running ----------------------------------------------------------------------------------
def command(rp: RowPlan, uri: str, experiment: str, jobs: int, sweep_dir: Path) -> list[str]:
    """The Hydra multirun that runs this row's missing seeds."""
    seeds = [s.seed for s in rp.to_run]
    n_jobs = max(1, min(jobs, len(seeds)))
    threads = max(1, cores() // n_jobs)
    return [sys.executable, "-m", "gne.run", "-m", *rp.overrides,
            f"tracking.uri={uri}", f"tracking.experiment={experiment}", f"threads={threads}",
            "hydra/launcher=joblib", f"hydra.launcher.n_jobs={n_jobs}",
            f"hydra.sweep.dir={sweep_dir}", f"seed={_seedlist(seeds)}"]


def _error_line(tail: Sequence[str]) -> str:
    for line in reversed(tail):
        if any(k in line for k in ("Error", "Exception", "error:")):
            return line.strip()
    return tail[-1].strip() if tail else "no output"


def execute(rp: RowPlan, cmd: list[str]) -> bool:
    """Run one row's multirun, streaming its output; on failure remember the error."""
    print(f"\n>>> {rp.row.label}: " + " ".join(cmd[1:]), flush=True)
    tail: collections.deque[str] = collections.deque(maxlen=40)
    start = time.perf_counter()
    try:
        proc = subprocess.Popen(cmd, cwd=project_root(), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, bufsize=1)
    except OSError as err:
        rp.failed = _reason(err)
        print(f"!!! {rp.row.label} failed to start: {rp.failed}", flush=True)
        return False
    assert proc.stdout is not None
    for line in proc.stdout:
        tail.append(line.rstrip("\n"))
        print(f"  | {line}", end="", flush=True)
    rc = proc.wait()
    elapsed = time.perf_counter() - start
    if rc != 0:
        rp.failed = _error_line(tail)
        print(f"!!! {rp.row.label} failed (exit {rc}, {elapsed:.0f}s): {rp.failed}", flush=True)
        return False
    print(f"<<< {rp.row.label} done in {elapsed:.0f}s", flush=True)
    return True


# -- collecting -------------------------------------------------------------------------------
def collect(rp: RowPlan, uri: str, experiment: str, planned_seeds: int) -> TableRow:
    """The row's FINISHED runs (by config hash) pooled into a table row."""
    c = rp.config
    tr = TableRow(env=rp.env, agent=rp.row.label, paper=rp.row.paper,
                  rbar=c.env.rbar if c is not None else None,
                  budget={k: getattr(c.budget, k) for k in ("N", "T", "n", "L")} if c else None)
    if rp.unavailable:
        tr.status = f"unavailable: {rp.unavailable}"
        if tr.rbar is None:
            from gne.report.spec import PAPER_RBAR
            tr.rbar = PAPER_RBAR.get(rp.env)
        return tr
    client = MlflowClient(tracking_uri=uri)
    seeds, hs = [], []
    for sp in rp.seeds:
        _, run_id = classify(uri, experiment, sp.chash)
        if run_id is None:
            continue
        seeds.append(sp.seed)
        hs.append(mean_rewards(client, run_id))
        tr.run_ids[sp.seed] = run_id
        wall, ms = run_cost(client, client.get_run(run_id))
        tr.wall_min.append(wall)
        tr.decision_ms.append(ms)
    tr.histories = {s: h for s, h in zip(seeds, hs) if h}
    tr.pooled = pool(hs, seeds, c.env.rbar, c.budget.T)
    missing = planned_seeds - tr.pooled.m
    status = []
    if rp.failed:
        status.append(f"failed: {rp.failed}")
    if rp.gpu_skipped:
        status.append("not run (needs GPU)" if tr.pooled.m == 0 else f"{missing} seed(s) not run (needs GPU)")
    elif missing > 0 and not rp.failed:
        status.append(f"{missing} seed(s) missing")
    tr.status = "; ".join(status)
    return tr


def selected_param_series(tr: TableRow, uri: str, epochs: Sequence[str]) -> tuple[dict, list[str]]:
    """Per epoch label, the winning rollout's parameter per timestep averaged over seeds."""
    if not tr.run_ids or not tr.budget:
        return {}, ["no finished runs"]
    N = tr.budget["N"]
    where = {"first": 1, "middle": max(1, N // 2), "last": N}
    client = MlflowClient(tracking_uri=uri)
    series, notes = {}, []
    with tempfile.TemporaryDirectory() as tmp:
        for name in epochs:
            tau = where[name] if name in where else int(name)
            values = []
            for seed, run_id in sorted(tr.run_ids.items()):
                try:
                    path = client.download_artifacts(run_id, f"traces/episode_{tau:03d}.npz", tmp)
                    with np.load(path) as data:
                        if "info_winner_param" in data.files:
                            values.append(np.asarray(data["info_winner_param"], dtype=float))
                except Exception as err:  # noqa: BLE001
                    notes.append(f"seed {seed} τ={tau}: {_reason(err)}")
            if values:
                length = min(len(v) for v in values)
                series[f"{name} epoch τ={tau} ({len(values)} seeds)"] = np.mean(
                    [v[:length] for v in values], axis=0)
            else:
                notes.append(f"τ={tau}: no trace with info_winner_param")
    return series, notes


# -- the command ------------------------------------------------------------------------------
def outputs_prefix(exp: Experiment, quick: bool, extra: Sequence[str], out: Optional[str]) -> Path:
    if out:
        return Path(out)
    suffix = ".custom" if extra else ".quick" if quick else ""
    return project_root() / RESULTS / f"{exp.name}{suffix}"


def protocol(exp: Experiment, quick: bool, extra: Sequence[str]) -> str:
    parts = []
    if quick:
        parts.append("quick: " + " ".join(exp.quick))
    if extra:
        parts.append("custom: " + " ".join(extra))
    return "; ".join(parts) if parts else "paper protocol"


def make(exp: Experiment, uri: Optional[str] = None, experiment: str = "gne",
         seeds: Optional[Sequence[int]] = None, quick: bool = False, extra: Sequence[str] = (),
         jobs: int = 1, gpu: bool = False, dry_run: bool = False, out: Optional[str] = None,
         only: Optional[Sequence[str]] = None, config_dir: Optional[Path] = None,
         check_actor: bool = True) -> list[TableRow]:
    """Plan, run what is missing (unless dry_run), write the artifact; returns its rows."""
    uri = resolve_uri(uri)
    # `only` restricts what is run; the artifact still shows every row (what the store has)
    selected = {r.label for r in exp.rows if not only or any(o == r.label or o in r.label for o in only)}
    if not selected:
        raise SystemExit(f"error: no row of {exp.name} matches {', '.join(only or ())}")
    proto = protocol(exp, quick, extra)
    seeds_txt = _seedlist(seeds) if seeds is not None else _seedlist(exp.seeds)
    t0 = time.perf_counter()
    plans = plan(exp, uri, experiment, seeds, quick, extra, gpu, None, config_dir, check_actor)
    for rp in plans:
        rp.selected = rp.row.label in selected
    print_plan(plans, f"{exp.name}: {len(plans)} row(s), seeds {seeds_txt}, {proto}\n"
                      f"store {uri}, experiment {experiment!r} ({time.perf_counter() - t0:.1f}s to plan)")

    if not dry_run:
        stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
        for i, rp in enumerate(plans):
            if rp.unavailable or rp.gpu_skipped or not rp.to_run or not rp.selected:
                continue
            sweep = project_root() / "multirun" / "report" / stamp / f"{exp.name}-{i:02d}"
            execute(rp, command(rp, uri, experiment, jobs, sweep))

    table = [collect(rp, uri, experiment, len(rp.seeds) or len(seeds_of(rp.row, exp, seeds)))
             for rp in plans]
    for tr, rp in zip(table, plans):
        if not rp.unavailable and rp.to_run and not rp.gpu_skipped:
            if not rp.selected:
                tr.status = f"{len(rp.to_run)} seed(s) missing (row not selected)"
            elif dry_run:
                tr.status = f"dry run: {len(rp.to_run)} seed(s) to run"
    title = f"{exp.title} — {proto}"
    notes = [f"seeds {seeds_txt}; store {uri}, experiment {experiment!r}",
             "rows marked 'needs GPU' are run with --gpu (make ... GPU=1)"]
    prefix = outputs_prefix(exp, quick, extra, out)
    md, csv = write(table, prefix, title, notes)
    print("\n" + markdown(table, title, notes))
    print(f"wrote {md} and {csv}")
    figure(exp, table, prefix, uri, title)
    return table


def figure(exp: Experiment, table: Sequence[TableRow], prefix: Path, uri: str, title: str) -> None:
    from gne.report import plots

    png = prefix.with_name(prefix.name + ".png")
    if exp.kind == "curves":
        path = plots.learning_curves(table, png, title, dashed=exp.options.get("dashed", ()))
    elif exp.kind == "grid":
        path = plots.grid(table, png, title)
    elif exp.kind == "selected_param":
        import pandas as pd

        opts = exp.options
        series, notes = {}, []
        for tr in table:
            s, n = selected_param_series(tr, uri, opts.get("epochs", ("first", "middle", "last")))
            series.update({(f"{tr.agent}: {k}" if len(table) > 1 else k): v for k, v in s.items()})
            notes += n
        for n in notes:
            print(f"fig: {n}")
        path = plots.selected_param(series, png, opts.get("window", 10), title,
                                    ylabel=f"selected {opts.get('param', 'parameter')}")
        if series:
            recs = [{"epoch": k, "t": t, "value": float(v)} for k, y in series.items() for t, v in enumerate(y)]
            pd.DataFrame.from_records(recs).to_csv(prefix.with_name(prefix.name + ".series.csv"), index=False)
    else:
        return
    print(f"wrote {path}" if path else f"{exp.name}: nothing to plot yet (no finished runs)")


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m gne.report.make", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("names", nargs="*", help="experiments/<name>.py to make (figures = fig6 fig8 fig9)")
    p.add_argument("--seeds", type=parse_seeds, default=None, help="e.g. 0,1,2 or 0-4 (default: the experiment's)")
    p.add_argument("--quick", action="store_true", help="the reduced budget (experiments/common.py QUICK)")
    p.add_argument("--set", dest="extra", action="append", default=[], metavar="OVERRIDE",
                   help="extra Hydra override for every row (repeatable; the table is labelled custom)")
    p.add_argument("--jobs", type=int, default=1, help="parallel runs (joblib workers); threads = cores // jobs")
    p.add_argument("--gpu", action="store_true", help="also run the rows marked as GPU work")
    p.add_argument("--uri", default=None, help="MLflow tracking URI (default: sqlite mlflow.db at the project root)")
    p.add_argument("--experiment", default="gne", help="MLflow experiment (default: gne, as gne.run)")
    p.add_argument("--rows", default=None, help="row labels (or parts of them) to make, separated by ';'")
    p.add_argument("--out", default=None, help="output prefix (default experiments/results/<name>[.quick])")
    p.add_argument("--dry-run", action="store_true", help="print the plan and the table; run nothing")
    p.add_argument("--list", action="store_true", help="list the experiments and their rows")
    a = p.parse_args(argv)
    if a.jobs < 1:
        p.error("--jobs must be >= 1")
    if not a.names and not a.list:
        p.error("name an experiment (" + ", ".join(available()) + ") or --list")
    return a


FIGURES = ("fig6", "fig8", "fig9")


def main(argv=None) -> int:
    a = parse_args(argv)
    if a.list:
        for name in available():
            exp = load_experiment(name)
            print(f"{name}: {exp.title}")
            for r in exp.rows:
                flags = " [GPU]" if r.gpu else ""
                flags += f" [unavailable: {r.unavailable}]" if r.unavailable else ""
                print(f"    {r.label}{flags}: {' '.join(r.all_overrides())}")
        return 0
    names = [n for name in a.names for n in (FIGURES if name == "figures" else (name,))]
    if a.out and len(names) > 1:
        raise SystemExit("error: --out takes one experiment")
    # labels hold commas ("RSActor(n=100,L=10)"): several selections are separated by ";"
    only = [s.strip() for s in a.rows.split(";")] if a.rows else None
    for name in names:
        make(load_experiment(name), a.uri, a.experiment, a.seeds, a.quick, a.extra, a.jobs,
             a.gpu, a.dry_run, a.out, only)
    return 0


if __name__ == "__main__":
    sys.exit(main())
