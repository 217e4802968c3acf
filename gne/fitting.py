"""One round of ``python -m gne.fit``: read and validate the logs, fit the model and train
the guide as the loop does after that many episodes, record the MLflow run with the actor
for the next live test (the command and its config: :mod:`gne.fit`). Imported once the
config is valid: torch, MLflow and the bricks load here, not before a refusal.
"""
from __future__ import annotations

import json
import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

import mlflow
import numpy as np
import torch
from omegaconf import OmegaConf

from gne.actors import agent_name, make_actor
from gne.bricks import MODELS
from gne.config import ACTOR_BRICKS, bricks_of, flatten, trained_guide
from gne.errors import ConfigError
from gne.guards import check_reward
from gne.logs import Logs, read_logs
from gne.models.prediction_errors import HELDOUT, horizon_predictions, model_errors
from gne.schemas.fit import FitConfig
from gne.seeds import episode_seed, seed_everything
from gne.serve.actor_model import load_logged_actor, log_actor
from gne.serve.decide import DeployConfig
from gne.store import prepare_store, resolve_uri, safe_uri
from gne.systems.spec import spec_system

log = logging.getLogger("gne")


@dataclass
class FitResult:
    run_id: str
    actor_uri: Optional[str]
    logs: Logs
    report: dict[str, float]
    model: Any
    actor: Any
    policy: Any


def _split(logs: Logs, holdout: int) -> tuple[list, list]:
    k = len(logs.traces)
    if holdout == 0 or k <= holdout:
        return logs.traces, []
    return logs.traces[:k - holdout], logs.traces[k - holdout:]


def fit(c: FitConfig) -> FitResult:
    """One round: validate the logs, fit, train, record (see the module docstring).

    Args:
        c: the validated config.
    Returns:
        the run id, the actor's URI, the logs, the report and the fitted bricks.
    """
    torch.set_num_threads(c.threads)
    system = spec_system(c.system)
    learned = system.learned
    if learned is None:
        acts = c.system.actions
        example = np.int64(0) if acts.n is not None else np.asarray(acts.low, dtype=np.float32)
        check_reward(c.system.reward, system.reward, system.obs_dim, example)
    logs = read_logs(c.logs, c.system, None if learned is not None else system.reward)
    model = MODELS.make(c.model, system, device=c.device)
    actor = make_actor(c, system, c.device)  # a misfit guide fails here
    uri = resolve_uri(c.tracking.uri)
    if c.previous:
        continue_from(c, c.previous, uri, model, actor, len(logs.traces))
    exp_id = prepare_store(uri, c.tracking.experiment)
    names, k = c.system.obs_names, len(logs.traces)
    H = c.error_horizon or c.budget.L
    report: dict[str, float] = {"episodes": k, "rows": logs.rows, "transitions": logs.transitions}
    if learned is not None:  # the planner scores imagined rollouts with a reward fitted to the logged one
        report.update(learned.learn(logs.traces, seed=episode_seed(c.seed, k)))
    train, held = _split(logs, c.holdout)
    report["holdout_episodes"] = len(held)
    twin_predictions: list[dict[str, Any]] = []
    if held:
        seed_everything(episode_seed(c.seed, len(train)))
        twin = MODELS.make(c.model, system, device=c.device)
        twin.fit(train)
        report.update(model_errors(twin, held, H, names))
        # the held-out episodes beside the twin's predictions, for gne.report.model
        twin_predictions = [{"obs": tr.obs, "actions": np.asarray(tr.actions), "H": np.int64(H),
                             "one_step": horizon_predictions(twin, tr, 1), "h_step": horizon_predictions(twin, tr, H)}
                            for tr in held]
    else:
        log.warning("no held-out episode (holdout=%d, %d episodes): no model errors", c.holdout, k)
    seed_everything(episode_seed(c.seed, k))  # as the loop's episode τ = k
    report.update({f"fit/{key}": float(v) for key, v in (model.fit(logs.traces) or {}).items()})
    policy, actor_stats = actor.update(model, logs.traces)
    report.update({f"guide/{key}": float(v) for key, v in actor_stats.items()})

    mlflow.set_tracking_uri(uri)
    agent = agent_name(c)
    tags = {"gne.kind": "fit", "gne.system": c.system.name, "gne.agent": agent, "gne.seed": str(c.seed),
            "gne.logs_sha256": logs.sha256}
    with mlflow.start_run(experiment_id=exp_id, tags=tags) as run:
        mlflow.log_params({k_: str(v)[:500] for k_, v in flatten(c).items()})
        mlflow.log_metrics({key: v for key, v in report.items() if np.isfinite(v)})
        with tempfile.TemporaryDirectory() as tmp:
            p = Path(tmp)
            (p / "config.yaml").write_text(OmegaConf.to_yaml(OmegaConf.structured(c)))
            files = [{"file": Path(f).name} for f in logs.files]
            (p / "fit_report.json").write_text(json.dumps(
                {"report": report, "logs": {"sha256": logs.sha256, "files": files, "rows": logs.rows,
                                            "episodes": [list(e) for e in logs.episodes]}}, indent=1))
            mlflow.log_artifacts(tmp)
        with tempfile.TemporaryDirectory() as tmp:
            for (name, ep), pred in zip(logs.episodes[len(train):], twin_predictions, strict=True):
                np.savez_compressed(Path(tmp) / f"{Path(name).stem}.{ep}.npz", names=np.asarray(names), **pred)
            if twin_predictions:
                mlflow.log_artifacts(tmp, HELDOUT)
        actor_uri = None
        if c.log_actor:
            state = {"model": model.state_dict(), "actor": actor.state_dict(),
                     "reward": learned.state_dict() if learned is not None else None}
            acfg = DeployConfig(system=c.system, meta={"run_id": run.info.run_id, "agent": agent, "episodes": k},
                                **bricks_of(c))
            actor_uri = log_actor(acfg, state, c.registered_model_name, describe(c, report),
                                  example=logs.traces[-1].obs[0])  # where the last test started
    log.info("fit %s on %d episodes (%d rows, logs sha256 %s…): run %s in %s%s", agent, k, logs.rows,
             logs.sha256[:12], run.info.run_id, safe_uri(uri), f", actor {actor_uri}" if actor_uri else "")
    return FitResult(run.info.run_id, actor_uri, logs, report, model, actor, policy)


def continue_from(c: FitConfig, ref: str, uri: str, model: Any, actor: Any, episodes: int) -> None:
    """Restore the model and the guide of the previous round's actor.

    Args:
        c: this round's config.
        ref: ``runs:/<id>/actor`` of the round before.
        uri: the tracking URI.
        model, actor: this round's bricks, restored in place.
        episodes: the episodes this round fits on; the previous actor must have seen fewer.
    """
    blob = load_logged_actor(ref, uri)
    prev = blob["config"]
    for key in ACTOR_BRICKS:  # the guide as trained: an actor logged before it was built so compares equal
        mine, theirs = ((trained_guide(prev), trained_guide(c)) if key == "guide"
                        else (getattr(prev, key), getattr(c, key)))
        if mine != theirs:
            raise ConfigError(f"previous={ref} has another {key} ({mine}): a round continues "
                              f"the bricks of the one before it")
    if prev.system.obs_names != c.system.obs_names or prev.system.actions != c.system.actions:
        raise ConfigError(f"previous={ref} is an actor of system {prev.system.name!r} with other observables "
                          f"or actions than {c.system.name!r}")
    seen = int(prev.meta.get("episodes", -1))
    if seen >= episodes:
        raise ConfigError(f"previous={ref} was fitted on {seen} episodes; these logs hold {episodes}: "
                          "a round continues on more episodes")
    model.load_state_dict(blob["state"]["model"])
    actor.load_state_dict(blob["state"]["actor"])


def describe(c: FitConfig, report: dict[str, float]) -> str:
    """The registered version's description.

    Args:
        c: the config.
        report: the fit's report.
    Returns:
        the agent, the data and the model's held-out errors, in one line.
    """
    errs = "; ".join(f"{key} {v:.4g}" for key, v in report.items() if "rmse/" in key)
    return (f"{agent_name(c)} fitted on {int(report['episodes'])} logged episodes "
            f"({int(report['transitions'])} transitions) of {c.system.name}; held-out errors: "
            f"{errs or 'none (no held-out episode)'}")
