"""``python -m gne.fit system=<name> logs=<path or glob>``: learn from logged live tests.

For a system described by its file alone (``conf/system/``): read and validate the logs
(``gne.logs``, before any work), fit the model and train the guide exactly as the loop does
after that many episodes (episode τ = the number of logged episodes: every RNG seeded from
(seed, τ), ``Model.fit`` on all traces, ``actor.update``), and record one MLflow run: the
config, the logs' content hash and row counts, the fit report, the held-out one-step and
H-step error per observable, and the actor for the next live test (``actor/``, an MLflow
pyfunc model; ``registered_model_name=...`` registers it).

The held-out errors come from a second model fitted without the last ``holdout`` episodes:
the deployed model is fitted on every episode, as the loop's is. ``previous=runs:/<id>/actor``
(the round before's actor) continues its model and guide, as the loop continues them from
one episode to the next: rounds of fits on the loop's own traces end with the loop's model
and guide, bit for bit (tests/test_campaign.py).
"""
from __future__ import annotations

import json
import logging
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional

import hydra
import mlflow
import numpy as np
import torch
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from gne.actors import agent_name, make_actor
from gne.bricks import MODELS
from gne.cli import captured, cli, unknown_keys
from gne.config import (
    ACTOR_BRICKS,
    Bricks,
    TrackingConfig,
    bricks_of,
    check_bricks,
    flatten,
    register,
    require,
    trained_guide,
)
from gne.errors import ConfigError
from gne.guards import check_reward
from gne.logs import Logs, read_logs
from gne.models.prediction_errors import HELDOUT, horizon_predictions, model_errors
from gne.seeds import episode_seed, seed_everything
from gne.serve.actor_model import load_logged_actor, log_actor
from gne.serve.decide import DeployConfig
from gne.store import prepare_store, resolve_uri, safe_uri
from gne.systems.spec import SystemConfig, spec_system

log = logging.getLogger("gne")


@dataclass
class FitConfig(Bricks):
    """A fit's config: the system file, the logs, and the bricks (budget: n, L of the deployed
    planner; N, T unused here)."""

    system: SystemConfig = MISSING
    logs: str = MISSING  # a file, or a glob of Parquet / CSV logs
    tracking: TrackingConfig = field(default_factory=lambda: TrackingConfig(experiment="campaign"))
    holdout: int = 1  # last episodes held out for the model's errors (0: none)
    error_horizon: Optional[int] = None  # H of the H-step error; None: budget.L
    log_actor: bool = True
    # runs:/<id>/actor of the previous round's fit: its model and guide continue here, as the
    # loop's do from one episode to the next (None: both start afresh)
    previous: Optional[str] = None
    registered_model_name: Optional[str] = None
    threads: int = 1


ConfigStore.instance().store(name="base_fit", node=FitConfig)


def validate(cfg: DictConfig) -> FitConfig:
    """Type- and range-check a composed fit config.

    Args:
        cfg: the config Hydra composed from ``conf/fit.yaml``.
    Returns:
        the typed config, checked as every actor's bricks are (:func:`gne.config.check_bricks`).
    """
    unknown_keys(cfg)  # also a key added with +key=value
    missing = sorted(OmegaConf.missing_keys(cfg))
    if missing:
        raise ConfigError(f"missing config value(s): {', '.join(missing)}")
    c: FitConfig = OmegaConf.to_object(cfg)  # type: ignore[assignment]
    c.system.check()
    require(c.holdout >= 0, f"holdout must be >= 0, got {c.holdout}")
    require(c.error_horizon is None or c.error_horizon >= 1,
            f"error_horizon must be >= 1 or null, got {c.error_horizon}")
    require(c.threads >= 1, f"threads must be >= 1, got {c.threads}")
    check_bricks(c)
    return c


CONF = Path(__file__).resolve().parents[1] / "conf"
MEMBER = "model@model.member"  # the override that names an ensemble's members' model


def check_overrides(overrides: list[str]) -> None:
    """Refuse, in one line, what Hydra would refuse with an unresolved ``${env}``: the
    ensemble's members follow ``env`` (``conf/model/ensemble.yaml``), which gne.run has and
    gne.fit, whose system is a file, has not; so ``model=ensemble`` here names its members'
    model.

    Args:
        overrides: the command line's overrides (``key=value``, ``+key=value``, ...).
    Raises:
        ConfigError: ``model=ensemble`` without ``model@model.member=<option>``.
    """
    chosen = dict(o.lstrip("+~").split("=", 1) for o in overrides if "=" in o)
    if chosen.get("model") == "ensemble" and MEMBER not in chosen:
        options = sorted(p.stem for p in (CONF / "model").glob("*.yaml") if p.stem not in ("ensemble", "oracle"))
        raise ConfigError(f"model=ensemble in gne.fit needs its members' model (gne.fit has no env group to "
                          f"take it from): add {MEMBER}=<{'|'.join(options)}>, e.g. {MEMBER}=acrobot")


def with_guide(overrides: list[str]) -> list[str]:
    """The overrides, with ``guide=sac`` added for a system whose actions are a box (the
    default guide, DQN, takes discrete actions) unless a ``guide=`` is given.

    Args:
        overrides: the command line's overrides.
    Returns:
        them, or them and ``guide=sac``.
    """
    chosen = dict(o.lstrip("+~").split("=", 1) for o in overrides if "=" in o)
    if "guide" in chosen:
        return overrides
    path = CONF / "system" / f"{chosen.get('system', 'acrobot')}.yaml"
    try:
        loaded = OmegaConf.load(path)
    except (OSError, ValueError):
        return overrides  # Hydra says what is wrong with the system file
    actions = loaded.get("actions") if isinstance(loaded, DictConfig) else None
    actions = actions if isinstance(actions, DictConfig) else {}
    box = actions.get("n") is None and "low" in actions
    return [*overrides, "guide=sac"] if box else overrides


def with_fixed_split(overrides: list[str]) -> list[str]:
    """The overrides, with the model's validation split fixed per transition
    (``model.valid_split=fixed``; an ensemble's members': ``model.member.valid_split``)
    unless given: a round's ``fit/valid_nll`` never scores a transition an earlier round's
    warm fit trained on. The oracle fits nothing.

    Args:
        overrides: the command line's overrides.
    Returns:
        them, or them and the split.
    """
    chosen = dict(o.lstrip("+~").split("=", 1) for o in overrides if "=" in o)
    model = chosen.get("model", "acrobot")
    key = "model.member.valid_split" if model == "ensemble" else "model.valid_split"
    if model == "oracle" or key in chosen:
        return overrides
    return [*overrides, f"{key}=fixed"]


def compose(*overrides: str) -> FitConfig:
    """The validated config that ``python -m gne.fit <overrides>`` would run (for scripts,
    benchmarks and notebooks), as :func:`gne.config.compose` is for ``gne.run``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir

    overrides = tuple(with_fixed_split(with_guide(list(overrides))))
    check_overrides(list(overrides))
    register()
    conf = CONF
    with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
        return validate(hydra_compose("fit", overrides=list(overrides)))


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


register()


@hydra.main(version_base="1.3", config_path="../conf", config_name="fit")
@captured
def _hydra_main(cfg: DictConfig) -> None:
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    res = fit(validate(cfg))
    print(json.dumps({"run_id": res.run_id, "actor": res.actor_uri,
                      **{k: v for k, v in res.report.items() if np.isfinite(v)}}, indent=1))


def main() -> None:
    import sys

    from gne.cli import exit_with

    sys.argv = [sys.argv[0], *with_fixed_split(with_guide(sys.argv[1:]))]
    try:
        check_overrides(sys.argv[1:])
    except ConfigError as err:
        exit_with(err)
    cli(_hydra_main)()


if __name__ == "__main__":
    main()
