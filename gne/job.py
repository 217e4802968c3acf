"""One job of ``python -m gne.run``: a validated config's run of one seed, tracked in MLflow
(a FINISHED run with the same config and seed is reused, an interrupted one resumed from
its last finished episode). Imported once the config is valid (:func:`gne.run.run`): the
libraries of a run (torch, MLflow, the bricks) load here, not before a refusal.
"""
from __future__ import annotations

import logging
from typing import Optional

import gymnasium as gym
import mlflow
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import OmegaConf

from gne import metrics
from gne.bricks import RUNNERS, Runner
from gne.config import Config
from gne.errors import ConfigError
from gne.guards import check_reward
from gne.planning.compiled import fresh_graphs
from gne.runners.common import EpisodeLog
from gne.store import Recorder, mean_rewards
from gne.systems import System, make_system

log = logging.getLogger("gne")


def _sweep() -> str:
    """The Hydra sweep folder of a multirun job (tag ``gne.sweep``), else "single"."""
    try:
        hc = HydraConfig.get()
    except ValueError:  # not under Hydra (tests call run() directly)
        return "single"
    multirun = hc.mode is not None and hc.mode.name == "MULTIRUN"
    return str(hc.sweep.dir) if multirun else "single"


def _action_example(space):
    """One action as the planner passes it, without drawing from the space's RNG."""
    return np.int64(0) if isinstance(space, gym.spaces.Discrete) else np.asarray(space.low)


def run_seed(c: Config) -> float:
    """Run (or reuse, or resume) one seed of a validated config; returns its MAR.

    The bricks are checked against the system, the reward's shape and the store before
    anything is written; a resumed checkpoint must match the system. The work runs inside
    ``rec.running()``: a kill marks the run KILLED (resumable), an error FAILED with the
    error recorded in the run.

    Args:
        c: the config, as :func:`gne.config.validate` returned it.
    Returns:
        the run's MAR (its test mean where nothing is learned).
    """
    torch.set_num_threads(c.threads)  # joblib reuses workers: set it every job
    fresh_graphs()  # a sweep's jobs in one process each start under the recompile limit
    if mlflow.active_run() is not None:  # likewise a stale active run from a previous job
        mlflow.end_run()
    system = make_system(c.env, c.budget.T)
    if system.learned is None:  # a function of the user's: its shape is checked; a learned one is ours
        check_reward(c.env.reward, system.reward, system.obs_dim, _action_example(system.env.action_space))
    runner = RUNNERS.get(c.runner)(c, system)  # builds every brick: a misfit fails here
    if c.tracking.log_actor and runner.deployable() is None:
        raise ConfigError(f"tracking.log_actor=true: runner={c.runner.kind} deploys no actor on a model")
    rec = Recorder(c, runner.name, OmegaConf.to_yaml(OmegaConf.structured(c)), sweep=_sweep())
    tag = f"[{c.env.name} {rec.label} seed={c.seed}]"  # the run's name in the UI, overrides included

    finished, resumable = rec.previous()
    if finished is not None and not c.tracking.rerun:
        mr = mean_rewards(rec.client, finished.info.run_id)
        log.info("%s reusing FINISHED run %s (tracking.rerun=true to run again)", tag, finished.info.run_id)
        return metrics.mar(mr)

    traces = None
    if resumable is not None:
        state, traces = rec.load(resumable, obs_dim=system.obs_dim)
        runner.restore(state)
        log.info("%s resuming run %s after episode %d", tag, resumable.info.run_id, state["episode"])
    # "test": nothing is learned (model=oracle), every episode after τ = 0 is a test episode
    rec.start(resume=resumable, tags={"gne.episodes": runner.episodes})
    log.info("%s MLflow run %s in %s", tag, rec.run_id, rec.uri)
    with rec.running():
        mr = runner.run(EpisodeLog(rec, tag, c.budget.N, c.progress), traces)
        return _finish(c, rec, mr, test=runner.episodes == "test", runner=runner, system=system)


def _log_actor(c: Config, rec: Recorder, runner: Runner, system: System, mar: float) -> None:
    """The run's actor as an MLflow pyfunc model under ``actor/`` of its own run."""
    from gne.serve.actor_model import log_run_actor

    deployable = runner.deployable()
    assert deployable is not None, "checked before the run started"
    model, actor = deployable
    mlflow.set_tracking_uri(rec.uri)
    with mlflow.start_run(run_id=rec.rid):
        uri = log_run_actor(c, model, actor, c.tracking.registered_model_name,
                            f"{rec.agent} on {c.env.name}, seed {c.seed}: MAR {mar:.4f} over {c.budget.N} episodes",
                            reward=system.learned)
    log.info("[%s %s seed=%d] actor logged: %s", c.env.name, rec.label, c.seed, uri)


def _finish(c: Config, rec: Recorder, mr: list[float], test: bool = False,
            runner: Optional[Runner] = None, system: Optional[System] = None) -> float:
    if test:  # independent test episodes: their mean; no learning curve, so no MRCP
        summary = {"mar": metrics.test_mean(mr), "mrcp": float("nan")}
    else:
        summary = {"mar": metrics.mar(mr), "mrcp": metrics.mrcp(mr, c.env.rbar, c.budget.T)}
    rec.summary({k: v for k, v in summary.items() if np.isfinite(v)})
    if c.tracking.log_actor and runner is not None and system is not None:
        _log_actor(c, rec, runner, system, summary["mar"])
    rec.end("FINISHED")
    log.info("[%s %s seed=%d] done: MAR %.3f MRCP(%g) %s", c.env.name, rec.label, c.seed,
             summary["mar"], c.env.rbar, summary["mrcp"])
    return summary["mar"]
