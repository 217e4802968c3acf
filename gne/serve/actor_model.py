"""The actor as an MLflow pyfunc model (``actor/`` of a run): MLflow's own format, loader and
server deploy it, nothing home-made.

``log_actor`` stores one artifact folder (``actor.pt``: the bricks' configs and the model,
guide and, for ``reward: logged``, reward states; ``actor.yaml``: the same configs readable)
and a signature: one double column per observable in, per decision out the action, the
chosen rollout's temperature or ε (``winner_param``), its ``predicted_return``, the model's
``predicted_<observable>``, ``planned_steps``, ``deadline_hit`` and ``decision_ms``. Params:
``deadline_ms`` (the request's time; every planner answers with its best action so far when
it passes, checked where the planner can stop: gne/serve/decide.py) and ``seed`` (a new
episode: a fresh planner, as the loop makes one per episode, and every RNG reseeded: the same
seed and observations give the loop actor's actions).
Within an episode the planner carries its state from one request to the next (CEM's warm
start, ``planner.keep_best``'s last best sequence) as the loop's does from step to step:
one server serves one plant's episode at a time, its rows and requests in step order.

Bad input raises ``MlflowException`` (INVALID_PARAMETER_VALUE): a missing observable
(MLflow's own check), a NaN or inf, a value outside the declared bounds, a bad param
(:mod:`gne.serve.requests` checks them). Over HTTP, :mod:`gne.serve.http` checks the whole
request itself before it calls :meth:`ActorModel.decide`. The user's modules the actor
needs (its reward's, :mod:`gne.serve.code`) are logged with it as ``code_paths``.
"""
from __future__ import annotations

import tempfile
import time
from dataclasses import asdict
from importlib import metadata
from pathlib import Path
from typing import Any, Optional

import mlflow
import numpy as np
import pandas as pd
import torch
from mlflow.exceptions import MlflowException
from mlflow.models import ModelSignature
from mlflow.pyfunc import PythonModel
from mlflow.types import ColSpec, ParamSchema, ParamSpec, Schema
from omegaconf import OmegaConf

from gne.bricks import GUIDES, LearnedReward
from gne.config import bricks_of
from gne.errors import ConfigError
from gne.logs import DECISION_COLUMNS, PREDICTED
from gne.serve.code import user_code_paths
from gne.serve.decide import Decider, DeployConfig, system_of_env
from gne.serve.requests import RequestError, check_observations, check_params, decide_rows
from gne.systems import make_system

ARTIFACT = "actor"  # the model's name in the run
_REQUIREMENTS = ("mlflow", "torch", "numpy", "pandas", "gymnasium", "stable-baselines3", "hydra-core")


def _bad(message: str) -> MlflowException:
    return MlflowException.invalid_parameter_value(message)


class ActorModel(PythonModel):
    """``predict(observations)`` -> one decision per row, rows planned in order."""

    def load_context(self, context: Any) -> None:
        """Build the actor from its artifact (MLflow calls it once, when the model is loaded)."""
        blob = read_blob(Path(context.artifacts[ARTIFACT]) / "actor.pt")
        self.cfg: DeployConfig = blob["config"]
        torch.set_num_threads(int(blob.get("threads", 1)))  # a decision is one small batch
        self.decider = Decider(self.cfg, blob["state"])
        self.names = self.cfg.system.obs_names

    def _observations(self, df: pd.DataFrame) -> np.ndarray:
        try:
            return check_observations(df[self.names].to_numpy(dtype=np.float64), self.cfg.system)
        except RequestError as err:
            raise _bad(str(err)) from None

    def predict(self, context: Any, model_input: pd.DataFrame,
                params: Optional[dict[str, Any]] = None) -> pd.DataFrame:
        """One decision per row of ``model_input`` (a column per observable), rows in
        order; ``params``: ``deadline_ms``, ``seed`` (the module docstring)."""
        t0 = time.perf_counter()
        if not isinstance(model_input, pd.DataFrame):
            model_input = pd.DataFrame(model_input)
        try:
            return self.decide(self._observations(model_input), check_params(params), t0)
        except RequestError as err:
            raise _bad(str(err)) from None

    def decide(self, obs: np.ndarray, params: dict[str, Any], t0: float,
               stop_at: Optional[float] = None, clock: Any = None) -> pd.DataFrame:
        """The decisions of checked observations (:mod:`gne.serve.requests` checks them).

        Args:
            obs: [rows, d_s] float32, in the system's order.
            params: :func:`~gne.serve.requests.check_params`'s dict.
            t0: the request's arrival (``time.perf_counter``): the deadline counts from it.
            stop_at: the request's time limit (``time.perf_counter``), None: none.
            clock: the clock ``stop_at`` is read on (``time.perf_counter``).
        Returns:
            one decision per row (:func:`decisions_frame`); RequestError when refused.
        """
        deadline = None
        if params["deadline_ms"] is not None:
            deadline = t0 + params["deadline_ms"] / 1e3
        if params["seed"] is not None:  # an episode's first request
            self.decider.begin(params["seed"])
        return decisions_frame(decide_rows(self.decider.decide, obs, deadline, stop_at, clock), self.cfg)


def read_blob(path: Path) -> dict[str, Any]:
    """Read an actor's file.

    Args:
        path: ``actor.pt`` of a logged actor.
    Returns:
        {"config": its DeployConfig, "state": the model / actor / reward states}.
    """
    return torch.load(path, map_location="cpu", weights_only=False)


def load_logged_actor(ref: str, tracking_uri: Optional[str] = None) -> dict[str, Any]:
    """The configs and states of a logged actor, without building it.

    Args:
        ref: ``runs:/<id>/actor`` (any MLflow model URI).
        tracking_uri: the store (None: MLflow's current one).
    Returns:
        what :func:`read_blob` returns; ConfigError when ``ref`` cannot be read or holds no
        gne actor.
    """
    before = mlflow.get_tracking_uri()
    if tracking_uri:  # download_artifacts resolves a runs:/ model through the global URI only
        mlflow.set_tracking_uri(tracking_uri)
    try:
        with tempfile.TemporaryDirectory() as tmp:
            try:
                local = mlflow.artifacts.download_artifacts(artifact_uri=ref, dst_path=tmp)
            except MlflowException as err:
                raise ConfigError(f"{ref}: cannot be read: {str(err).splitlines()[0]}") from err
            found = sorted(Path(local).rglob("actor.pt"))
            if not found:
                raise ConfigError(f"{ref} holds no actor (no actor.pt): is it the actor/ of a gne run?")
            return read_blob(found[0])
    finally:
        mlflow.set_tracking_uri(before)


def decisions_frame(rows: list[dict[str, Any]], cfg: DeployConfig) -> pd.DataFrame:
    """The decisions as the signature's columns (the plant logs them beside each step).

    Args:
        rows: one :meth:`Decider.decide` result per observation.
        cfg: the deployed actor's config (column names).
    Returns:
        one row per decision.
    """
    a = cfg.system.actions
    out: dict[str, Any] = {}
    if a.n is not None:
        out[a.names[0]] = np.asarray([r["action"] for r in rows], dtype=np.int64)
    else:
        acts = np.stack([r["action"] for r in rows]).reshape(len(rows), -1)
        for j, name in enumerate(a.names):
            out[name] = acts[:, j].astype(np.float64)
    for c in DECISION_COLUMNS:
        out[c] = [r[c] for r in rows]
    nxt = np.stack([r["predicted_next"] for r in rows]).reshape(len(rows), -1)
    for j, name in enumerate(cfg.system.obs_names):
        out[PREDICTED + name] = nxt[:, j]
    return pd.DataFrame(out)


def signature(cfg: DeployConfig) -> ModelSignature:
    """The model's signature.

    Args:
        cfg: the deployed actor's config.
    Returns:
        inputs: one double per observable; outputs: the decision columns; params:
        ``deadline_ms``, ``seed``.
    """
    a = cfg.system.actions
    act = ([ColSpec("long", a.names[0])] if a.n is not None else [ColSpec("double", n) for n in a.names])
    outputs = Schema([*act, ColSpec("double", "winner_param"), ColSpec("double", "predicted_return"),
                      ColSpec("boolean", "deadline_hit"), ColSpec("long", "planned_steps"),
                      ColSpec("double", "decision_ms"),
                      *(ColSpec("double", PREDICTED + n) for n in cfg.system.obs_names)])
    return ModelSignature(inputs=Schema([ColSpec("double", n) for n in cfg.system.obs_names]),
                          outputs=outputs,
                          params=ParamSchema([ParamSpec("deadline_ms", "double", None),
                                              ParamSpec("seed", "long", None)]))


def _requirements(cfg: DeployConfig) -> list[str]:
    """The pinned distributions the served actor loads with, its guide's own
    (``Guide.requirements``: SBX's checkpoint needs sbx-rl and jax) included."""
    out = []
    for dist in (*_REQUIREMENTS, *GUIDES.get(cfg.guide).requirements(cfg.guide)):
        try:
            out.append(f"{dist}=={metadata.version(dist)}")
        except metadata.PackageNotFoundError:
            continue
    return out


def log_actor(cfg: DeployConfig, state: dict[str, Any], registered_model_name: Optional[str] = None,
              description: Optional[str] = None, example: Optional[np.ndarray] = None) -> str:
    """Log the actor into the active MLflow run as ``actor/``.

    Args:
        cfg: the bricks' configs.
        state: the model / actor (/ reward) states.
        registered_model_name: also register it in the model registry under this name.
        description: written on the new registered version (the run's MAR, the fit's errors).
        example: an observation [d_s] the system starts in: stored as the model's input
            example (the request `mlflow models serve` shows), which MLflow serves once
            through the logged model before it returns, so a model that cannot serve is said.
    Returns:
        its ``runs:/<run_id>/actor`` URI.
    """
    run = mlflow.active_run()
    if run is None:
        raise RuntimeError("log_actor needs an active MLflow run")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / ARTIFACT
        folder.mkdir()
        torch.save({"config": cfg, "state": state, "threads": 1}, folder / "actor.pt")
        readable = {k: v for k, v in asdict(cfg).items() if k != "meta"}
        (folder / "actor.yaml").write_text(OmegaConf.to_yaml(OmegaConf.create(readable)))
        names = cfg.system.obs_names
        sample = None if example is None else pd.DataFrame(
            np.asarray(example, dtype=np.float64).reshape(1, len(names)), columns=names)
        threads = torch.get_num_threads()  # MLflow's check loads the model here, at 1 thread
        try:
            info = mlflow.pyfunc.log_model(name=ARTIFACT, python_model=ActorModel(),
                                           artifacts={ARTIFACT: str(folder)}, signature=signature(cfg),
                                           input_example=sample, pip_requirements=_requirements(cfg),
                                           code_paths=user_code_paths(cfg) or None,
                                           registered_model_name=registered_model_name)
        finally:
            torch.set_num_threads(threads)
    if registered_model_name and description:
        client = mlflow.MlflowClient()
        version = info.registered_model_version
        if version is not None:
            client.update_model_version(registered_model_name, str(version), description=description)
    return f"runs:/{run.info.run_id}/{ARTIFACT}"


def log_run_actor(cfg: Any, model: Any, actor: Any, registered_model_name: Optional[str] = None,
                  description: Optional[str] = None, reward: Optional[LearnedReward] = None) -> str:
    """Log the actor of a loop run into the active MLflow run, as :func:`log_actor`.

    Args:
        cfg: the run's :class:`gne.config.Config`.
        model, actor: as the run left them.
        registered_model_name, description: as for :func:`log_actor`.
        reward: the system's learned reward as the run left it (``env.reward=logged``).
    Returns:
        its ``runs:/<run_id>/actor`` URI.
    """
    deploy = DeployConfig(system=system_of_env(cfg.env, cfg.budget.T), meta={"agent": actor.name},
                          **bricks_of(cfg))
    start = make_system(cfg.env, cfg.budget.T).reset(cfg.seed)  # a state a test starts in
    learned = reward.state_dict() if reward is not None else None
    return log_actor(deploy, {"model": model.state_dict(), "actor": actor.state_dict(), "reward": learned},
                     registered_model_name, description, example=start)


__all__ = ["ARTIFACT", "ActorModel", "decisions_frame", "load_logged_actor", "log_actor", "log_run_actor",
           "read_blob", "signature"]
