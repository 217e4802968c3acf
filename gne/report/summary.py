"""Each paper artifact as an MLflow experiment of its rows: ``<experiment>/<artifact>``
(``gne/table1``, ``gne/table6``, ...), one summary run per row.

The per-seed runs live in the per-system experiments (``gne/acrobot``), where the runs table
shows 100 runs a page and groups what is on the page only; a summary run is one table row
whatever the store holds: per episode τ the mean over the row's seeds of ``mean_reward`` and
its 90 % band (``<system>/mean_reward``, ``…_lo``, ``…_hi``: the chart view draws them, one
section per system), ``mar`` / ``mrcp`` with their CIs (``mar_ci90``, ``mrcp_ci90``) and
``seeds``, the table's own cells (tags ``gne.mar``, ``gne.mrcp``), the row's overrides, its seed
runs (tag ``gne.seed_runs`` and links in its description) and the artifact's ``.md`` / ``.png``.
Its run name is the row's label shortened to fit the runs table (:func:`short_name`), the
label itself in tag ``gne.label`` and the description.

What a row is made of is committed beside the table, ``experiments/results/<stem>.rows.json``
(:func:`write_rows`: labels, overrides and each seed's config hash), so a fresh clone gets
the summaries from the restored archive without composing a config (:func:`publish_all`).
A summary run whose row is unchanged is kept as it is (its tags and files refreshed); one
whose row changed (another seed, another run) is replaced, and one whose row is gone is
deleted: the experiment holds one run per row, never two.
"""
from __future__ import annotations

import hashlib
import json
import math
import re
from pathlib import Path
from typing import Any, Optional, Sequence

import numpy as np
import pandas as pd
from mlflow.entities import Metric
from mlflow.tracking import MlflowClient

from gne.report.aggregate import fmt_pooled
from gne.report.group import group_runs
from gne.report.read import HASH, search
from gne.report.table import TableRow
from gne.store import prepare_store, store_client
from gne.store.display import ARTIFACT_KIND, KIND_TAG, LABEL_TAG, NOTE_TAG, OVERRIDES_TAG

ROWS_SUFFIX = ".rows.json"
ARTIFACT_TAG, ROW_TAG, SIGNATURE_TAG = "gne.artifact", "gne.row", "gne.summary"
SEED_RUNS_TAG = "gne.seed_runs"
FIRST = "table1"  # the artifact the UI opens on (gne.report.ui)
# MLflow 3 opens an experiment as GenAI or model training by this tag (and the UI's toggle)
EXPERIMENT_KIND = ("mlflow.experimentKind", "custom_model_development")
VIEW_KEY = "gne"  # the shared view ``?viewStateShareKey=gne`` (experiment tag mlflow.sharedViewState.gne)
NAME_WIDTH = 260  # px of the runs table's name column in that view (MLflow's own: 188)
NAME_COLUMN = "attributes.`Run Name`"  # that column's id in the UI's table
SHORT = 20  # characters a run name keeps: what the chart view's run list shows whole
Z90 = 1.645


def rows_record(name: str, stem: str, plans: Sequence[Any]) -> dict[str, Any]:
    """What ``<stem>.rows.json`` holds: each row's label, system, overrides and the config
    hash of each seed (the plan's), store-independent so that verify compares it.

    Args:
        name: the experiment's name (``table1``).
        stem: the artifact's file stem (``table1``, ``table1.quick``).
        plans: the artifact's ``gne.report.plan.RowPlan`` list.

    Returns:
        ``{"artifact": stem, "experiment": name, "rows": [{"label", "env", "overrides", "seeds"}]}``.
    """
    rows = [{"label": rp.row.label, "env": rp.env, "overrides": list(rp.overrides),
             "seeds": {str(sp.seed): sp.chash for sp in rp.seeds}} for rp in plans]
    return {"artifact": stem, "experiment": name, "rows": rows}


def write_rows(prefix: Path, record: dict[str, Any]) -> Path:
    """``<prefix>.rows.json`` (one row a line: diffable)."""
    path = prefix.with_name(prefix.name + ROWS_SUFFIX)
    lines = ",\n".join(f"  {json.dumps(r, ensure_ascii=False, sort_keys=True)}" for r in record["rows"])
    head = {k: v for k, v in record.items() if k != "rows"}
    text = json.dumps(head, ensure_ascii=False, sort_keys=True)[:-1] + f', "rows": [\n{lines}\n]}}\n'
    path.write_text(text, encoding="utf-8")
    return path


# the paper's long names and the artifacts' long phrases, as a run name shortens them
SHORTER = ((r"Guide&Explore", "G&E"), (r"EpsGreedyExplore\(ε=([^)]*)\)", r"εGreedy ε=\1"),
           (r"EpsGreedyExplore", "εGreedy"), (r"ensemble E=", "E="), (r", ", " "), (r"DMDN \(E=1\)", "DMDN"),
           (r"(optimistic|pessimistic) κ", "κ"), (r"keep best \(iCEM\)", "iCEM"), (r"MPPI λ=[0-9.]+", "MPPI"),
           (r"POPLIN-A \(i=2\)", "POPLIN"), (r" \+ real transitions", "+real"),
           (r"fast fit \+ compiled rollout", "fast+compile"), (r"SBX guide \+ fast tanh", "SBX+tanh"),
           (r"SBX guide", "SBX"), (r"model=acrobot_fast", "fast"),
           # the paper's future work (experiments/ablation.py FUTURE)
           (r"front-loaded guide \([^)]*\)", "frontload"), (r"dual policy iteration \([^)]*\)", "dual PI"),
           (r"value uncertainty \(K=\d+ heads κ_V=([0-9.]+)\)", r"σQ κ=\1"),
           (r"K=\d+ Q heads no optimism \(κ_V=0\)", "Q heads"),
           (r"gne's agent \+ K=\d+ Q heads \(κ_V=0\)", "agent+Q heads"))


def short_name(label: str) -> str:
    """A row's run name: its label as the table prints it, the long names shortened
    (:data:`SHORTER`: ``Guide&Explore`` → ``G&E``, ``EpsGreedyExplore(ε=x)`` → ``εGreedy ε=x``,
    ``ensemble E=3`` → ``E=3``, …) and, where that is still longer than :data:`SHORT`
    characters, the planning budget ``(n=…,L=…)`` dropped, so that the runs table and the
    chart view show it whole.

    Args:
        label: the row's label (``DQN(n=100,L=10)-EpsGreedyExplore(ε=0.0001)``).

    Returns:
        E.g. ``DQN-εGreedy ε=0.0001``.
    """
    s = label
    for pattern, repl in SHORTER:
        s = re.sub(pattern, repl, s)
    if len(s) > SHORT:
        s = re.sub(r"\(n=[^,()]+,L=[^,()]+\)", "", s, count=1)
    return s


def experiment_name(experiment: str, stem: str) -> str:
    return f"{experiment}/{stem}"


def _view(systems: Sequence[str]) -> str:
    """The shared view the artifact's address opens: the rows sorted by MAR, every row shown
    (not the first 10), the table's cells as columns, names wide enough, and the chart view
    filtered to the learning curves."""
    columns = [NAME_COLUMN, "tags.`gne.mar`", "tags.`gne.mrcp`", "metrics.`mar`", "metrics.`mrcp`",
               "metrics.`seeds`", "tags.`gne.env`", "metrics.`mar_ci90`", "metrics.`mrcp_ci90`"]
    return json.dumps({
        "searchFilter": "", "orderByKey": "metrics.`mar`", "orderByAsc": False, "startTime": "ALL",
        "lifecycleFilter": "Active", "datasetsFilter": [], "modelVersionFilter": "All Runs",
        "selectedColumns": columns[1:], "columnOrder": columns,
        "columnWidths": {NAME_COLUMN: NAME_WIDTH},
        "runsHiddenMode": "SHOW_ALL", "chartsSearchFilter": "mean_reward", "hideEmptyCharts": True,
        "useGroupedValuesInCharts": True, "groupBy": None, "viewMaximized": False, "runListHidden": False,
    })


def _describe(client: MlflowClient, exp_id: str, stem: str, title: str, systems: Sequence[str]) -> None:
    tags = {KIND_TAG: ARTIFACT_KIND, EXPERIMENT_KIND[0]: EXPERIMENT_KIND[1],
            f"mlflow.sharedViewState.{VIEW_KEY}": _view(systems),
            NOTE_TAG: (f"{title}: one run per row of `experiments/results/{stem}.md` (made by `make "
                       f"{stem.partition('.')[0]}` and by the archive's restore). The chart view (second "
                       "icon above the table) draws each row's `<system>/mean_reward`: per episode τ the "
                       "mean over its seeds, `_lo` / `_hi` its 90 % band; `mar`, `mrcp` and their "
                       "`_ci90` are the table's, `gne.mar` / `gne.mrcp` its cells as printed. A run's "
                       "description links its seed runs (in the per-system experiments).")}
    exp = client.get_experiment(exp_id)
    for key, value in tags.items():
        if exp.tags.get(key) != value:
            client.set_experiment_tag(exp_id, key, value)


def _curve(tr: TableRow) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per τ the mean over the seeds that reached τ and its 90 % band (mean ± 1.645·s/√m,
    the mean alone where one seed has τ)."""
    hs = [np.asarray(h, dtype=float) for h in tr.histories.values() if h]
    n = max((len(h) for h in hs), default=0)
    mean, lo, hi = np.full(n, np.nan), np.full(n, np.nan), np.full(n, np.nan)
    for t in range(n):
        v = np.array([h[t] for h in hs if len(h) > t and np.isfinite(h[t])])
        if v.size == 0:
            continue
        half = Z90 * v.std(ddof=1) / math.sqrt(v.size) if v.size > 1 else 0.0
        mean[t], lo[t], hi[t] = v.mean(), v.mean() - half, v.mean() + half
    return mean, lo, hi


def _metrics(tr: TableRow, env: str, ts: int) -> list[Metric]:
    out = []
    for key, series in zip(("mean_reward", "mean_reward_lo", "mean_reward_hi"), _curve(tr), strict=True):
        out += [Metric(f"{env}/{key}", float(v), ts, t) for t, v in enumerate(series) if np.isfinite(v)]
    p = tr.pooled
    if p.m:
        (mar, mar_ci), (mrcp, mrcp_ci) = p.mar_mean_ci, p.mrcp_mean_ci
        for key, v in (("mar", mar), ("mar_ci90", mar_ci), ("mrcp", mrcp), ("mrcp_ci90", mrcp_ci),
                       ("seeds", float(p.m))):
            if v is not None and np.isfinite(v):  # an MRCP never reached is the tag's "inf"
                out.append(Metric(key, float(v), ts, 0))
    return out


def _description(row: dict[str, Any], tr: TableRow, exp_ids: dict[str, str], title: str) -> str:
    mar, mrcp = fmt_pooled(tr.pooled)
    seeds = "\n".join(f"- seed {s}: [{rid}](#/experiments/{exp_ids.get(rid, '0')}/runs/{rid})"
                      for s, rid in sorted(tr.run_ids.items()))
    return (f"**{row['label']}** ({row['env']}), a row of {title}.\n\nMAR {mar}, MRCP {mrcp}, "
            f"{tr.pooled.m} seed(s)" + (f"; {tr.status}" if tr.status else "") +
            f".\n\nOverrides: `{' '.join(row['overrides'])}`\n\nSeed runs:\n{seeds or '- none yet'}\n")


def _summary_runs(client: MlflowClient, exp_id: str) -> dict[str, list[Any]]:
    """The experiment's live summary runs by row label (newest first)."""
    out: dict[str, list[Any]] = {}
    for run in client.search_runs([exp_id], max_results=5000, order_by=["attributes.start_time DESC"]):
        out.setdefault(run.data.tags.get(ROW_TAG, ""), []).append(run)
    return out


def publish(uri: str, experiment: str, record: dict[str, Any], files: Sequence[Path] = (),
            title: str = "", found: Optional[pd.DataFrame] = None) -> str:
    """Write (or bring up to date) the summary runs of one artifact.

    Args:
        uri: the store.
        experiment: the experiment the artifact's runs are made for (``gne``).
        record: its :func:`rows_record` (or the committed ``<stem>.rows.json``).
        files: the artifact's ``.md`` / ``.png`` to attach to each summary run.
        title: the artifact's title (for the descriptions).
        found: the store's FINISHED runs as :func:`gne.report.read.search` returns them
            (read once for many artifacts); None: read here.

    Returns:
        The id of the MLflow experiment ``<experiment>/<stem>``.
    """
    client = store_client(uri)
    stem = record["artifact"]
    title = title or stem
    systems = sorted({r["env"] for r in record["rows"]})
    found = search(uri, [experiment]) if found is None else found  # every FINISHED run, by config hash
    by_hash = {h: rid for h, rid in zip(found.get(HASH, []), found.get("run_id", []), strict=False)
               if isinstance(h, str)}
    exp_of = dict(zip(found.get("run_id", []), found.get("experiment_id", []), strict=False))
    exp_id = prepare_store(uri, experiment_name(experiment, stem))
    _describe(client, exp_id, stem, title, systems)
    existing = _summary_runs(client, exp_id)
    files = [f for f in files if f.is_file()]
    for row in record["rows"]:
        ids = [by_hash[h] for h in row["seeds"].values() if h in by_hash]
        trs = group_runs(found[found["run_id"].isin(ids)], uri, group=(), costs=False) if ids else []
        tr = trs[0] if trs else TableRow(env=row["env"], agent=row["label"])
        mar, mrcp = fmt_pooled(tr.pooled)
        seed_runs = " ".join(f"{s}:{rid}" for s, rid in sorted(tr.run_ids.items()))
        # what the run's metrics are made of: unchanged, the run stays as it is
        signature = hashlib.sha256(json.dumps([row, seed_runs], sort_keys=True).encode()).hexdigest()[:16]
        runs = existing.pop(row["label"], [])
        keep = next((r for r in runs if r.data.tags.get(SIGNATURE_TAG) == signature), None)
        for old in runs:
            if old is not keep:
                client.delete_run(old.info.run_id)  # a changed row is replaced, never doubled
        tags = {ROW_TAG: row["label"], LABEL_TAG: row["label"], ARTIFACT_TAG: stem, SIGNATURE_TAG: signature,
                "gne.env": row["env"], OVERRIDES_TAG: " ".join(row["overrides"]), SEED_RUNS_TAG: seed_runs,
                "gne.mar": mar, "gne.mrcp": mrcp, "gne.status": tr.status or "",
                NOTE_TAG: _description(row, tr, exp_of, title), "mlflow.runName": short_name(row["label"])}
        if keep is None:
            run = client.create_run(exp_id, tags=tags, run_name=tags["mlflow.runName"])
            rid = run.info.run_id
            client.log_batch(rid, metrics=_metrics(tr, row["env"], run.info.start_time))
        else:
            rid = keep.info.run_id
            for key, value in tags.items():
                if keep.data.tags.get(key) != value:
                    client.set_tag(rid, key, value)
        for f in files:
            client.log_artifact(rid, str(f))
        if keep is None:
            client.set_terminated(rid, "FINISHED")
    for runs in existing.values():  # rows the artifact no longer has
        for old in runs:
            client.delete_run(old.info.run_id)
    return exp_id


def committed_rows(results: Path) -> list[Path]:
    """The ``<stem>.rows.json`` of a results folder, :data:`FIRST`'s first (a fresh store
    numbers its experiment right after the per-system ones), then by name."""
    paths = results.glob(f"*{ROWS_SUFFIX}") if results.is_dir() else []
    return sorted(paths, key=lambda p: (p.name != FIRST + ROWS_SUFFIX, p.name))


def publish_all(uri: str, results: Path, experiment: str = "gne",
                progress: Optional[Any] = None) -> dict[str, str]:
    """:func:`publish` every artifact committed in ``results`` (its rows.json, .md and .png).

    Args:
        uri: the store.
        results: ``experiments/results``.
        experiment: the experiment the runs were made for.
        progress: called with one line per artifact (e.g. ``print``), or None.

    Returns:
        Artifact stem -> the id of its experiment.
    """
    out: dict[str, str] = {}
    paths = committed_rows(results)
    found = search(uri, [experiment]) if paths else None
    for path in paths:
        record = json.loads(path.read_text(encoding="utf-8"))
        stem = record["artifact"]
        md = results / f"{stem}.md"
        title = md.read_text(encoding="utf-8").splitlines()[0].lstrip("# ").split(" — ")[0] if md.is_file() else stem
        out[stem] = publish(uri, experiment, record, [md, results / f"{stem}.png"], title, found)
        if progress is not None:
            progress(f"  summary runs of {stem}: {len(record['rows'])} row(s)")
    return out
