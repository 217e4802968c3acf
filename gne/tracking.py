"""MLflow tracking: one run per (config, seed), its traces and checkpoints as artifacts.

The default store is the sqlite file ``mlflow.db`` at the project root (an absolute URI, so
Hydra's job folders don't scatter it) with artifacts in ``mlartifacts/`` beside it. A Hydra
callback creates the store and the experiment before any job starts: parallel jobs on a
fresh sqlite store otherwise race on its schema creation.
"""
from __future__ import annotations

import hashlib
import json
import logging
import tempfile
import time
from pathlib import Path
from typing import Any, Optional
from urllib.parse import urlparse

import mlflow
import torch
from hydra.experimental.callback import Callback
from mlflow.entities import Run
from mlflow.tracking import MlflowClient
from omegaconf import DictConfig

from gne.bricks import RUNNERS
from gne.config import Config, flatten
from gne.traces import Trace

log = logging.getLogger("gne")

# keys that do not change results and so do not enter the config hash
UNHASHED_PREFIXES = ("tracking.", "threads", "progress")
CHECKPOINT = "checkpoint/state.pt"


def project_root() -> Path:
    """The source checkout that holds this package (editable install), else the cwd."""
    here = Path(__file__).resolve().parents[1]
    return here if (here / "pyproject.toml").exists() else Path.cwd()


def resolve_uri(uri: Optional[str]) -> str:
    if uri:
        return uri
    return f"sqlite:///{project_root() / 'mlflow.db'}"


def artifact_location(uri: str, experiment: str) -> Optional[str]:
    """Artifacts of a sqlite store live next to the database file, in ``mlartifacts/``."""
    parsed = urlparse(uri)
    if parsed.scheme != "sqlite":
        return None  # a tracking server decides for itself
    db = Path(uri[len("sqlite:///"):])
    return (db.parent / "mlartifacts" / experiment).resolve().as_uri()


def prepare_store(uri: Optional[str], experiment: str) -> str:
    """Create the store (schema) and the experiment if missing; return the experiment id."""
    uri = resolve_uri(uri)
    if uri.startswith("sqlite:///"):
        Path(uri[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is not None:
        return exp.experiment_id
    try:
        return client.create_experiment(experiment, artifact_location=artifact_location(uri, experiment))
    except mlflow.exceptions.MlflowException:  # created by a concurrent process meanwhile
        return client.get_experiment_by_name(experiment).experiment_id


class PrepareStore(Callback):
    """Hydra callback: make the store and experiment before the (parallel) jobs start."""

    def _prepare(self, config: DictConfig) -> None:
        prepare_store(config.tracking.uri, config.tracking.experiment)

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._prepare(config)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._prepare(config)


def relevant(cfg: Config) -> dict[str, Any]:
    """The flattened config values that can change a run's numbers: the seed and the knobs
    of exactly the bricks the run uses, as its runner declares them (``uses``). So a knob
    added to (or retuned in) a brick a run does not use does not orphan its finished runs,
    and tracking, threads and progress never count."""
    keep: dict[str, Any] = {"seed": cfg.seed}
    for group, obj in RUNNERS.get(cfg.runner).uses(cfg).items():
        keep.update(flatten(obj, group))
    return keep


def group_hash(cfg: Config) -> str:
    """:func:`config_hash` without the seed: the runs a table pools over seeds (tag ``gne.group``)."""
    flat = {k: v for k, v in relevant(cfg).items() if k != "seed"}
    return hashlib.sha1(json.dumps(flat, sort_keys=True, default=str).encode()).hexdigest()[:16]


def config_hash(cfg: Config) -> str:
    """Hash of every result-relevant config value (:func:`relevant`), seed included."""
    flat = relevant(cfg)
    return hashlib.sha1(json.dumps(flat, sort_keys=True, default=str).encode()).hexdigest()[:16]


def find_runs(uri: str, experiment: str, chash: str) -> list[Run]:
    """Runs of this exact config (and seed), newest first."""
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        return []
    return client.search_runs([exp.experiment_id], f"tags.`gne.config_hash` = '{chash}'",
                              order_by=["attributes.start_time DESC"])


def has_checkpoint(client: MlflowClient, run_id: str) -> bool:
    return any(f.path == CHECKPOINT for f in client.list_artifacts(run_id, "checkpoint"))


def previous_runs(uri: str, experiment: str, chash: str) -> tuple[Optional[Run], Optional[Run]]:
    """(the newest FINISHED run of this config and seed, the newest unfinished one with a
    checkpoint): what ``gne.run`` reuses, and what it resumes."""
    client = MlflowClient(tracking_uri=uri)
    finished, resumable = None, None
    for run in find_runs(uri, experiment, chash):
        if run.info.status == "FINISHED":
            finished = finished or run
        elif resumable is None and has_checkpoint(client, run.info.run_id):
            resumable = run
    return finished, resumable


class Recorder:
    """Writes one run: params, tags, per-episode metrics, traces and checkpoints."""

    def __init__(self, cfg: Config, agent: str, resolved_yaml: str, sweep: str = "single"):
        self.cfg, self.agent, self.sweep = cfg, agent, sweep
        self.uri = resolve_uri(cfg.tracking.uri)
        self.experiment_id = prepare_store(self.uri, cfg.tracking.experiment)
        self.client = MlflowClient(tracking_uri=self.uri)
        self.chash = config_hash(cfg)
        self.resolved_yaml = resolved_yaml
        self.run_id: Optional[str] = None

    # -- finding earlier work -------------------------------------------------------------
    def previous(self) -> tuple[Optional[Run], Optional[Run]]:
        return previous_runs(self.uri, self.cfg.tracking.experiment, self.chash)

    def load(self, run: Run) -> tuple[dict, list[Trace]]:
        """The checkpoint of an unfinished run and its traces up to that episode."""
        with tempfile.TemporaryDirectory() as tmp:
            path = self.client.download_artifacts(run.info.run_id, CHECKPOINT, tmp)
            state = torch.load(path, weights_only=False)
            traces = []
            for tau in range(state["episode"] + 1):
                p = self.client.download_artifacts(run.info.run_id, f"traces/episode_{tau:03d}.npz", tmp)
                traces.append(Trace.load(Path(p)))
        return state, traces

    # -- writing ------------------------------------------------------------------------------
    def start(self, resume: Optional[Run] = None) -> str:
        cfg = self.cfg
        if resume is not None:
            self.run_id = resume.info.run_id
            self.client.update_run(self.run_id, status="RUNNING")
            self.client.set_tag(self.run_id, "gne.resumed", "true")
            return self.run_id
        tags = {
            "gne.env": cfg.env.name, "gne.agent": self.agent, "gne.seed": str(cfg.seed),
            "gne.config_hash": self.chash, "gne.group": group_hash(cfg), "gne.value": cfg.value.kind,
            "gne.sweep": self.sweep,
            "mlflow.runName": f"{self.agent}-seed{cfg.seed}",
        }
        run = self.client.create_run(self.experiment_id, tags=tags)
        self.run_id = run.info.run_id
        params = [mlflow.entities.Param(k, str(v)[:6000]) for k, v in flatten(cfg).items()]
        for i in range(0, len(params), 100):  # MLflow takes at most 100 params a batch
            self.client.log_batch(self.run_id, params=params[i:i + 100])
        self.client.log_text(self.run_id, self.resolved_yaml, "config.yaml")
        return self.run_id

    def episode(self, tau: int, trace: Trace, metrics: dict[str, float], state: Optional[dict]) -> None:
        """Record one live test: trace, checkpoint (model, actor), then its metrics."""
        with tempfile.TemporaryDirectory() as tmp:
            if self.cfg.tracking.log_traces:
                path = Path(tmp) / f"episode_{tau:03d}.npz"
                trace.save(path)
                self.client.log_artifact(self.run_id, str(path), "traces")
            if state is not None:
                ckpt = Path(tmp) / "state.pt"
                torch.save({"episode": tau, **state}, ckpt)
                self.client.log_artifact(self.run_id, str(ckpt), "checkpoint")
        ts = int(time.time() * 1000)
        self.client.log_batch(self.run_id, metrics=[
            mlflow.entities.Metric(k, float(v), ts, tau) for k, v in metrics.items()])

    def summary(self, metrics: dict[str, float]) -> None:
        for k, v in metrics.items():
            self.client.log_metric(self.run_id, k, float(v))

    def end(self, status: str = "FINISHED") -> None:
        if self.run_id is not None:
            self.client.set_terminated(self.run_id, status=status)


def run_cost(client: MlflowClient, run: Run) -> tuple[float, float]:
    """(wall minutes from start to end, mean ``decision_ms`` over the learning episodes)."""
    info = run.info
    wall = (info.end_time - info.start_time) / 60e3 if info.end_time else float("nan")
    ms = [m.value for m in client.get_metric_history(info.run_id, "decision_ms") if m.step > 0]
    return wall, (sum(ms) / len(ms) if ms else float("nan"))


def mean_rewards(client: MlflowClient, run_id: str) -> list[float]:
    """The per-episode ``mean_reward`` of a run, τ = 0..N (the last value logged per step)."""
    by_step: dict[int, float] = {}
    for m in client.get_metric_history(run_id, "mean_reward"):
        by_step[m.step] = m.value
    return [by_step[k] for k in sorted(by_step)]
