"""Group runs into table rows: by env, the grouping tag(s) (``gne.agent``) and the budget.

Runs with the same name but a different config (another budget, model, guide schedule, …)
are never pooled: every distinct config (all params but the seed) is its own row, and rows
that share a name are told apart by a ``variant`` listing the params that differ.
"""
from __future__ import annotations

from typing import Optional, Sequence

import pandas as pd

from gne.report.aggregate import pool
from gne.report.read import budget_of, col, fingerprint, histories
from gne.report.table import TableRow
from gne.store import run_cost, store_client

MAX_VARIANT_KEYS = 4


def _seed(row: pd.Series) -> Optional[int]:
    for key in ("tags.gne.seed", "params.seed"):
        v = row.get(key)
        if v is not None and pd.notna(v) and str(v) != "":
            return int(float(v))
    return None


def _float(row: pd.Series, key: str) -> Optional[float]:
    v = row.get(key)
    try:
        return None if v is None or pd.isna(v) else float(v)
    except (TypeError, ValueError):
        return None


def _variants(df: pd.DataFrame, fps: list[str]) -> dict[str, str]:
    """For configs that share a name: fingerprint -> 'key=value, ...' of the differing params."""
    first = {fp: df[df["_fp"] == fp].iloc[0] for fp in fps}
    params = [c for c in df.columns if c.startswith("params.") and c != "params.seed"
              and not c.startswith(("params.tracking.", "params.threads", "params.progress"))]
    differing = [c for c in params if len({str(first[fp].get(c)) for fp in fps}) > 1]
    out = {}
    for fp in fps:
        kv = [f"{c[len('params.'):]}={first[fp].get(c)}" for c in differing[:MAX_VARIANT_KEYS]]
        if len(differing) > MAX_VARIANT_KEYS:
            kv.append(f"+{len(differing) - MAX_VARIANT_KEYS} more")
        out[fp] = ", ".join(kv) or f"config {fp}"
    return out


def group_runs(df: pd.DataFrame, uri: Optional[str], group: Sequence[str] = ("gne.agent",),
               rbar: Optional[float] = None, costs: bool = True) -> list[TableRow]:
    """One TableRow per (env, group values, budget, config); MAR/MRCP per seed, then pooled;
    ``costs=False`` leaves out each run's minutes (a read of three metrics per run)."""
    if df.empty:
        return []
    df = df.copy()
    df["_env"] = col(df, "gne.env")
    df["_name"] = [" / ".join(v) for v in zip(*(col(df, g) for g in group), strict=True)] if group else ""
    df["_budget"] = [str(budget_of(r)) for _, r in df.iterrows()]
    df["_fp"] = [fingerprint(r) for _, r in df.iterrows()]
    hist = histories(uri, list(df["run_id"]))
    client = store_client(uri)

    rows: list[TableRow] = []
    for (env, name, _budget), same in df.groupby(["_env", "_name", "_budget"], sort=False):
        fps = list(dict.fromkeys(same["_fp"]))
        variants = _variants(same, fps) if len(fps) > 1 else {fps[0]: ""}
        for fp in fps:
            runs = same[same["_fp"] == fp]
            first = runs.iloc[0]
            budget = budget_of(first)
            r_bar = rbar if rbar is not None else _float(first, "params.env.rbar")
            T = budget["T"] if budget else None
            seeds, hs, ids = [], [], {}
            for i, (_, run) in enumerate(runs.iterrows()):
                s = _seed(run)
                s = s if s is not None else -(i + 1)  # untagged runs still count, once each
                if s in ids:  # two configs-identical runs of one seed: keep the newest
                    continue
                seeds.append(s)
                hs.append(hist[run["run_id"]])
                ids[s] = run["run_id"]
            timed = [run_cost(client, client.get_run(rid)) for rid in ids.values()] if costs else []
            test = str(first.get("tags.gne.episodes", "")) == "test"
            rows.append(TableRow(
                env=env or "?", agent=name or "?", pooled=pool(hs, seeds, r_bar, T, test), rbar=r_bar,
                budget=budget, variant=variants[fp],
                histories={s: h for s, h in zip(seeds, hs, strict=True) if h}, run_ids=ids,
                wall_min=[c.wall_min for c in timed], decision_ms=[c.decision_ms for c in timed],
                cpu_min=[c.cpu_min for c in timed],
                status=("some runs have no mean_reward" if not all(h for h in hs) else
                        "test episodes: MAR = mean over τ ≥ 1, no MRCP" if test else ""),
            ))
    return rows
