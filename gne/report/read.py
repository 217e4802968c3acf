"""Reading runs back from MLflow: a pandas DataFrame of runs, one per (config, seed)."""
from __future__ import annotations

import contextlib
import hashlib
import json
from typing import Iterator, Optional, Sequence

import mlflow
import pandas as pd
from mlflow.tracking import MlflowClient

from gne.config import UNHASHED_PREFIXES
from gne.store import mean_rewards, resolve_uri, store_client
from gne.store.display import ARTIFACT_KIND, KIND_TAG

HASH = "tags.gne.config_hash"
BUDGET_KEYS = ("N", "T", "n", "L")
# params that do not make two runs different agents (the seed is what is pooled over)
NOT_CONFIG = tuple(f"params.{p}" for p in UNHASHED_PREFIXES) + ("params.seed",)


@contextlib.contextmanager
def _tracking(uri: str) -> Iterator[None]:
    previous = mlflow.get_tracking_uri()
    mlflow.set_tracking_uri(uri)
    try:
        yield
    finally:
        mlflow.set_tracking_uri(previous)


def with_systems(client: MlflowClient, experiments: Sequence[str]) -> list[str]:
    """The store's experiments among ``experiments`` and their per-system ones
    (``<name>/<system>``, :func:`gne.store.display.system_experiment`), in store order; an
    artifact's experiment of summary runs (``<name>/table1``, :mod:`gne.report.summary`) is
    not one of them."""
    wanted = set(experiments)
    return [e.name for e in client.search_experiments()
            if e.name in wanted or (e.name.rpartition("/")[0] in wanted and e.tags.get(KIND_TAG) != ARTIFACT_KIND)]


def search(uri: Optional[str], experiments: Sequence[str], filter_string: str = "",
           include_unfinished: bool = False) -> pd.DataFrame:
    """Runs of these experiments (each with its per-system ones ``<name>/<system>``)
    matching an MLflow filter, deduplicated per config hash.

    Only FINISHED runs unless ``include_unfinished``. When one config + seed has several
    runs (``tracking.rerun=true``), the newest FINISHED one stands for it (else the newest).
    """
    uri = resolve_uri(uri)
    client = store_client(uri)
    names = with_systems(client, experiments)
    if not names:
        return pd.DataFrame(columns=["run_id", "status", "start_time", HASH])
    with _tracking(uri):
        df = mlflow.search_runs(experiment_names=names, filter_string=filter_string,
                                output_format="pandas", order_by=["attributes.start_time DESC"])
    if df.empty:
        return df
    if not include_unfinished:
        df = df[df["status"] == "FINISHED"]
    if HASH in df.columns:
        df = df.assign(_finished=(df["status"] == "FINISHED"))
        df = df.sort_values(["_finished", "start_time"], ascending=[False, False])
        hashed = df[df[HASH].notna()].drop_duplicates(HASH)
        df = pd.concat([hashed, df[df[HASH].isna()]]).drop(columns="_finished")
    return df.reset_index(drop=True)


def runs_by_id(uri: Optional[str], experiments: Sequence[str], run_ids: Sequence[str]) -> pd.DataFrame:
    """These FINISHED runs as :func:`search` returns them (what ``group.group_runs`` takes)."""
    if not run_ids:
        return pd.DataFrame(columns=["run_id", "status", "start_time", HASH])
    ids = ", ".join(f"'{rid}'" for rid in run_ids)
    return search(uri, experiments, f"attributes.run_id IN ({ids})")


def histories(uri: Optional[str], run_ids: Sequence[str]) -> dict[str, list[float]]:
    """``mean_reward`` per episode τ = 0..N for each run (the last value per step)."""
    client = store_client(uri)
    return {rid: mean_rewards(client, rid) for rid in run_ids}


def fingerprint(row: pd.Series) -> str:
    """The run's ``gne.group`` tag (its result-relevant config without the seed), else a hash
    of its config params minus the seed and the knobs that do not change results."""
    tag = row.get("tags.gne.group")
    if tag is not None and pd.notna(tag) and tag:
        return str(tag)
    items = {k: row[k] for k in row.index
             if k.startswith("params.") and not k.startswith(NOT_CONFIG) and pd.notna(row[k])}
    return hashlib.sha1(json.dumps(items, sort_keys=True, default=str).encode()).hexdigest()[:12]


def col(df: pd.DataFrame, key: str) -> pd.Series:
    """A tag (``gne.agent``), param (``params.budget.N``) or any column, '' where missing."""
    for name in (key, f"tags.{key}", f"params.{key}"):
        if name in df.columns:
            return df[name].fillna("").astype(str)
    return pd.Series([""] * len(df), index=df.index)


def budget_of(row: pd.Series) -> Optional[dict[str, int]]:
    try:
        return {k: int(float(row[f"params.budget.{k}"])) for k in BUDGET_KEYS}
    except (KeyError, TypeError, ValueError):
        return None
