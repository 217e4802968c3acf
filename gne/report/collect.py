"""Collecting an artifact's rows from the store after its runs: each planned row's FINISHED
runs (found by config hash, seed by seed) pooled over seeds by
:func:`gne.report.group.group_runs`, the function ``python -m gne.report`` uses, then labelled
with the row's name, the paper's figures and what happened to the seeds that are missing.
"""
from __future__ import annotations

import tempfile
from typing import Sequence

import numpy as np

from gne.bricks import RUNNERS
from gne.config import Config
from gne.report.aggregate import seeds_label
from gne.report.group import group_runs
from gne.report.plan import RowPlan, reason
from gne.report.read import BUDGET_KEYS, runs_by_id
from gne.report.spec import PAPER_RBAR
from gne.report.table import TableRow
from gne.store import previous_runs, store_client
from gne.store.archive import epoch_episodes


def status(rp: RowPlan, found: int, planned: int, dry_run: bool) -> str:
    """The status cell of an available row with ``found`` of its ``planned`` seeds pooled."""
    running = [str(sp.seed) for sp in rp.seeds if sp.action == "running"]
    text = _status(rp, found, planned, dry_run)
    if running:  # written by another process now: in the table once it finishes
        text += f"{'; ' if text else ''}seed {', '.join(running)} running"
    return text


def _status(rp: RowPlan, found: int, planned: int, dry_run: bool) -> str:
    if rp.to_run and not rp.gpu_skipped:  # seeds that were (or would have been) run
        if not rp.selected:
            # a killed run resumes from its last finished episode: say which seeds have one
            resumable = [str(sp.seed) for sp in rp.to_run if sp.action == "resume"]
            part = f"; seed {', '.join(resumable)} resumable" if resumable else ""
            return f"{len(rp.to_run)} seed(s) missing (row not selected{part})"
        if dry_run:
            return f"dry run: {len(rp.to_run)} seed(s) to run"
    missing = planned - found
    parts = []
    if rp.failed:
        parts.append(f"failed: {rp.failed}")
    if rp.gpu_skipped:
        why = rp.row.note or "needs GPU"  # a row may say what its heavy cost needs instead
        parts.append(f"not run ({why})" if found == 0 else f"{missing} seed(s) not run ({why})")
    elif missing > 0 and not rp.failed:
        parts.append(f"{missing} seed(s) missing")
    return "; ".join(parts)


def used_budget(c: Config) -> dict[str, int]:
    """The budget keys the row's agent uses, as its runner declares (and hashes) them: N and T
    where nothing plans (model-free, MBPO's greedy guide), else N, T, n, L."""
    used = RUNNERS.get(c.runner).uses(c)["budget"]
    have = used if isinstance(used, dict) else vars(used)
    return {k: int(have[k]) for k in BUDGET_KEYS if k in have}


def collect(rp: RowPlan, uri: str, experiment: str, planned: int, dry_run: bool = False) -> TableRow:
    """One table row: the row's FINISHED runs pooled over seeds (``planned`` seeds asked)."""
    c = rp.config  # None when the row does not compose
    budget = used_budget(c) if c is not None else None
    rbar = c.env.rbar if c is not None else None
    if rp.unavailable:
        return TableRow(env=rp.env, agent=rp.row.label, paper=rp.row.paper,
                        rbar=PAPER_RBAR.get(rp.env) if rbar is None else rbar,
                        budget=budget, status=f"unavailable: {rp.unavailable}")
    names = rp.experiments or [experiment]  # its system's experiment first (gne.report.plan)
    run_ids = []
    for sp in rp.seeds:
        finished = next((f for name in names if (f := previous_runs(uri, name, sp.chash)[0]) is not None), None)
        if finished is not None:
            run_ids.append(finished.info.run_id)
    # The runs of one row differ only in their seed, so they share one gne.group: one row.
    found = group_runs(runs_by_id(uri, names, run_ids), uri, group=())
    tr = found[0] if found else TableRow(env=rp.env, agent=rp.row.label)
    tr.agent, tr.variant, tr.paper = rp.row.label, "", rp.row.paper
    tr.rbar = rbar if rbar is not None else tr.rbar  # the config's, which the runs' params echo
    tr.budget = budget or tr.budget
    tr.status = status(rp, tr.pooled.m, planned, dry_run)
    if len(found) > 1:  # only if other code wrote the tags: say so rather than pool silently
        split = f"its runs carry {len(found)} different gne.group tags, the first shown"
        tr.status = f"{tr.status}; {split}" if tr.status else split
    return tr


def selected_param_series(tr: TableRow, uri: str, epochs: Sequence[str]) -> tuple[dict[str, np.ndarray], list[str]]:
    """Per epoch label (``first``, ``middle``, ``last`` or a τ), the winning rollout's
    parameter per timestep (``info_winner_param`` of the traces), averaged over seeds."""
    if not tr.run_ids or not tr.budget:
        return {}, ["no finished runs"]
    N = tr.budget["N"]
    where = epoch_episodes(N)
    client = store_client(uri)
    series: dict[str, np.ndarray] = {}
    notes: list[str] = []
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
                except Exception as err:  # noqa: BLE001  (a missing trace is a note, not fatal)
                    notes.append(f"seed {seed} τ={tau}: {reason(err)}")
            if values:
                length = min(len(v) for v in values)
                series[f"{name} epoch τ={tau} ({seeds_label(len(values))})"] = np.mean(
                    [v[:length] for v in values], axis=0)
            else:
                notes.append(f"τ={tau}: no trace with info_winner_param")
    return series, notes
