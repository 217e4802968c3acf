"""``python -m gne.report.make table1 [table6 fig6 fig8 fig9 ...]``: run what a paper artifact
is missing, then write it under ``experiments/results/``.

For every row and seed the config is composed (Hydra compose API) and hashed exactly as
``gne.run`` does; a FINISHED run with that hash in the store is reused, an unfinished one
with a checkpoint is resumed and anything else is (re)run — through one Hydra multirun per
row (``python -m gne.run <overrides> -m seed=...``, joblib launcher, ``--jobs`` workers ×
``--threads`` torch threads each, default 1). A row whose config does not compose yet, or whose actor
cannot be built, is reported "unavailable: <reason>"; a row that fails prints its error; the
table renders in every case.

    python -m gne.report.make table1                 # the paper's protocol, seeds 0-4
    python -m gne.report.make table1 --quick --seeds 0,1 --jobs 2
    python -m gne.report.make table6 --dry-run       # print the plan and the table; run, write nothing
    python -m gne.report.make --list

The steps are modules of their own: plan (gne.report.plan), run (gne.report.execute),
collect (gne.report.collect), write (gne.report.write).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

import numpy as np

from gne.report import summary
from gne.report.collect import collect
from gne.report.execute import run_missing
from gne.report.plan import RowPlan, plan, print_plan, seedlist
from gne.report.spec import Experiment, available, load_experiment, seeds_of
from gne.report.table import TableRow, finite_median, markdown
from gne.report.write import check_kind, outputs_prefix, protocol, store_label, write_artifact
from gne.seeds import parse_seeds
from gne.store import archive as run_archive
from gne.store import resolve_uri

# what `make figures` / the name `figures` stands for
FIGURES = ("fig6", "fig6b", "fig8", "fig8t", "fig9", "fig10", "frontier")
# the kinds whose rows are agents with learning curves: each row a summary run in the UI
SUMMARIZED = ("table", "curves")


def selected_rows(exp: Experiment, only: Optional[Sequence[str]]) -> set[str]:
    """Labels of the rows to run: every row, or per entry of ``only`` the row of exactly that
    label where there is one (Table 6's multi-ε label is a part of every fixed-ε one), else
    those containing it."""
    labels = [r.label for r in exp.rows]
    if not only:
        return set(labels)
    selected = {label for o in only for label in ([o] if o in labels else [x for x in labels if o in x])}
    if not selected:
        raise SystemExit(f"error: no row of {exp.name} matches {', '.join(only or ())}")
    return selected


def make(exp: Experiment, uri: Optional[str] = None, experiment: str = "gne",
         seeds: Optional[Sequence[int]] = None, quick: bool = False, extra: Sequence[str] = (),
         jobs: int = 1, gpu: bool = False, dry_run: bool = False, out: Optional[str] = None,
         only: Optional[Sequence[str]] = None, config_dir: Optional[Path] = None,
         check_actor: bool = True, threads: Optional[int] = None,
         archive: Optional[Path] = None, plans_out: Optional[list[RowPlan]] = None) -> list[TableRow]:
    """Plan, run what is missing (unless dry_run), write the artifact (a dry run only to ``out``);
    returns its rows.

    ``only`` restricts what is run; the artifact still shows every row (what the store has).
    With an ``archive`` (:mod:`gne.store.archive`) its runs missing from the store are
    restored before planning, each run made saves itself to it as it finishes
    (``tracking.archive``), and every run the artifact shows is saved to it afterwards.
    ``plans_out`` (a list) receives the row plans (what ``gne.report.verify`` counts).
    """
    uri = resolve_uri(uri)
    check_kind(exp)
    selected = selected_rows(exp, only)
    proto = protocol(exp, quick, extra)
    seeds_txt = seedlist(seeds if seeds is not None else exp.seeds)

    t0 = time.perf_counter()
    if archive is not None and (n := run_archive.restore(uri, archive)):
        print(f"{exp.name}: restored {n} run(s) from the archive {archive}", flush=True)
    plans = plan(exp, uri, experiment, seeds, quick, extra, gpu, None, config_dir, check_actor)
    for rp in plans:
        rp.selected = rp.row.label in selected
    if plans_out is not None:
        plans_out.extend(plans)
    print_plan(plans, f"{exp.name}: {len(plans)} row(s), seeds {seeds_txt}, {proto}\n"
                      f"store {uri}, experiment {experiment!r} ({time.perf_counter() - t0:.1f}s to plan)")

    if not dry_run:
        run_missing(plans, exp.name, uri, experiment, jobs, threads, archive)

    table = [collect(rp, uri, experiment, len(rp.seeds) or len(seeds_of(rp.row, exp, seeds)), dry_run)
             for rp in plans]
    if archive is not None and (saved := run_archive.save(uri, [r for row in table for r in row.run_ids.values()],
                                                          archive)):
        print(f"{exp.name}: archived {len(saved)} run(s) in {archive}", flush=True)
    if dry_run and (left := time_left(plans, table, jobs)):
        print(f"{exp.name}: {left}", flush=True)
    notes = [f"seeds {seeds_txt}; {store_label(uri)}, experiment {experiment!r}",
             "rows marked 'needs GPU' are run with --gpu (make ... GPU=1)"]
    if not quick and not extra:  # a row's footnote speaks of its paper-protocol runs
        notes += [f"{rp.row.label}: {rp.row.footnote}" for rp in plans if rp.row.footnote]
    if timed := _timed(table):
        # the table's cost: what its runs took, however many interruptions and cores they spanned
        notes.append(f"run time: {len(timed)} run(s) behind this table, {_duration(sum(timed))} summed "
                     f"(each run's episodes' minutes; runs side by side take less wall time)")
    for check in exp.checks:
        found = check(table)
        for line in found:
            print(f"{exp.name}: {line}")
        notes += found
    title = f"{exp.title} — {proto}"
    if dry_run and out is None:
        # a dry run shows what is there; it does not overwrite the artifact with "dry run:" statuses
        print("\n" + markdown(table, title, notes))
        print(f"dry run: nothing written ({outputs_prefix(exp, quick, extra, None)}.md is as it was; --out writes)")
    else:
        prefix = outputs_prefix(exp, quick, extra, out)
        write_artifact(exp, table, prefix, uri, title, notes)
        if exp.kind in SUMMARIZED:
            rows = summary.rows_record(exp.name, prefix.name, plans)
            print(f"wrote {summary.write_rows(prefix, rows)}")
            if out is None and not dry_run:  # the committed artifact: its rows in the UI too
                exp_id = summary.publish(uri, experiment, rows, [prefix.with_name(prefix.name + ext)
                                                                 for ext in (".md", ".png")], exp.title)
                print(f"{exp.name}: its rows as summary runs in experiment "
                      f"{summary.experiment_name(experiment, prefix.name)!r} (id {exp_id})", flush=True)
    return table


def _timed(table: Sequence[TableRow]) -> list[float]:
    """The rows' per-seed wall minutes that were measured (NaN: a run that could not be timed)."""
    return [w for row in table for w in row.wall_min if np.isfinite(w)]


def _duration(minutes: float) -> str:
    return f"{minutes / 60:.1f} h" if minutes >= 60 else f"{minutes:.1f} min"


def time_left(plans: Sequence[RowPlan], table: Sequence[TableRow], jobs: int = 1) -> Optional[str]:
    """How many runs a (dry-run) plan has left and about how long they take: each run timed by
    its row's median wall minutes over finished seeds, a row with none by the median over every
    finished seed of the artifact; a run to resume counts whole (an upper bound). None when
    nothing is left."""
    todo = [(rp, row) for rp, row in zip(plans, table, strict=True)
            if rp.selected and not rp.unavailable and not rp.gpu_skipped and rp.to_run]
    if not todo:
        return None
    n = sum(len(rp.to_run) for rp, _ in todo)
    every = _timed(table)
    if not every:
        return f"left: {n} run(s) (no finished run to time them by)"
    fallback = float(np.median(every))
    medians = [finite_median(row.wall_min) for _, row in todo]  # NaN-skipping, None when untimed
    minutes = sum(len(rp.to_run) * (fallback if m is None else m) for (rp, _), m in zip(todo, medians, strict=True))
    slots = f"; ≈ {minutes / 60 / jobs:.1f} h at --jobs {jobs}" if jobs > 1 else ""
    return (f"left: {n} run(s), ≈ {minutes / 60:.1f} h of one job (rows' median minutes per "
            f"finished seed; a resume counted whole){slots}")


def parse_args(argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m gne.report.make", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("names", nargs="*", help="experiments/<name>.py to make (figures = " + " ".join(FIGURES) + ")")
    p.add_argument("--seeds", type=parse_seeds, default=None, help="e.g. 0,1,2 or 0-4 (default: the experiment's)")
    p.add_argument("--quick", action="store_true", help="the reduced budget (experiments/common.py QUICK)")
    p.add_argument("--set", dest="extra", action="append", default=[], metavar="OVERRIDE",
                   help="extra Hydra override for every row (repeatable; the table is labelled custom)")
    p.add_argument("--jobs", type=int, default=1, help="parallel runs (joblib workers)")
    p.add_argument("--threads", type=int, default=None,
                   help="torch threads per run (default 1; more on an idle machine: jobs x threads <= cores)")
    p.add_argument("--gpu", action="store_true", help="also run the rows marked as GPU work")
    p.add_argument("--uri", default=None, help="MLflow tracking URI (default: sqlite mlflow.db at the project root)")
    p.add_argument("--experiment", default="gne",
                   help="MLflow experiment (default: gne, as gne.run); its runs are kept per system, "
                        "in <experiment>/<system>, and found in <experiment> too")
    p.add_argument("--rows", default=None,
                   help="row labels (an exact one: that row alone) or parts of them, separated by ';'")
    p.add_argument("--out", default=None, help="output prefix (default experiments/results/<name>[.quick])")
    p.add_argument("--dry-run", action="store_true",
                   help="print the plan and the table; run nothing (write only with --out)")
    p.add_argument("--archive", type=Path, default=None,
                   help="the run archive restored from and saved to (default experiments/runs)")
    p.add_argument("--no-archive", action="store_true", help="neither restore from nor save to the archive")
    p.add_argument("--list", action="store_true", help="list the experiments and their rows")
    a = p.parse_args(argv)
    if a.jobs < 1:
        p.error("--jobs must be >= 1")
    if a.threads is not None and a.threads < 1:
        p.error("--threads must be >= 1")
    if not a.names and not a.list:
        p.error("name an experiment (" + ", ".join(available()) + ") or --list")
    return a


def list_experiments() -> None:
    for name in available():
        exp = load_experiment(name)
        print(f"{name}: {exp.title}")
        for r in exp.rows:
            flags = " [GPU]" if r.gpu else ""
            flags += f" [unavailable: {r.unavailable}]" if r.unavailable else ""
            print(f"    {r.label}{flags}: {' '.join(r.all_overrides())}")


def main(argv: Optional[Sequence[str]] = None) -> int:
    a = parse_args(argv)
    if a.list:
        list_experiments()
        return 0
    names = [n for name in a.names for n in (FIGURES if name == "figures" else (name,))]
    if a.out and len(names) > 1:
        raise SystemExit("error: --out takes one experiment")
    # labels hold commas ("RSActor(n=100,L=10)"): several selections are separated by ";"
    only = [s.strip() for s in a.rows.split(";")] if a.rows else None
    for name in names:
        make(load_experiment(name), a.uri, a.experiment, a.seeds, a.quick, a.extra, a.jobs,
             a.gpu, a.dry_run, a.out, only, threads=a.threads,
             archive=None if a.no_archive else (a.archive or run_archive.default_dir()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
