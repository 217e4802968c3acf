"""Resuming a run: its checkpoint and traces, read back and checked before any work.

A killed or failed run with a checkpoint resumes from its last finished episode; what
cannot be resumed (a missing or corrupt artifact, traces that do not fit the system) is
refused with a :class:`~gne.errors.ResumeError` that names the run, the artifact, and the
command that starts the seed afresh. Nothing is changed in the run.
"""
from __future__ import annotations

import logging
import shlex
import tempfile
import time
from pathlib import Path
from typing import Any, Optional

import torch
from mlflow.entities import Metric, Run
from mlflow.tracking import MlflowClient

from gne import provenance
from gne.config import Config
from gne.errors import OwnerError, ResumeError, describe
from gne.store.location import safe_uri
from gne.store.owners import Owner, live_owner, owner_timeout
from gne.store.runs import CHECKPOINT
from gne.traces import Trace

log = logging.getLogger("gne")


def afresh_command(seed: Any) -> str:
    """The command that starts this (config, seed) afresh: this job's own command line with
    ``tracking.rerun=true``."""
    parts = [p for p in shlex.split(provenance.command()) if not p.startswith("tracking.rerun=")]
    parts = [p for p in parts if p not in ("-m", "--multirun")]
    if not any(p.startswith("seed=") for p in parts):
        parts.append(f"seed={seed}")
    return shlex.join(parts + ["tracking.rerun=true"])


class Resumable:
    """Reading back an unfinished run of ``cfg`` from the store at ``uri`` (a part of
    :class:`~gne.store.Recorder`)."""

    cfg: Config
    uri: str
    client: MlflowClient
    run_id: Optional[str]
    # (run id, episode, metrics) of the checkpoint load() read: completed by the take-over
    _checkpointed: tuple[Optional[str], int, dict[str, float]] = (None, -1, {})

    def _refuse(self, run: Run, owner: Owner) -> OwnerError:
        return OwnerError(
            f"run {run.info.run_id} ({run.data.tags.get('mlflow.runName', '?')}) is RUNNING, "
            f"written by {owner}; not starting a second writer. Wait for it, stop it "
            f"(kill {owner.pid} on {owner.host}), or let its heartbeat age past "
            f"GNE_OWNER_TIMEOUT={owner_timeout():.0f} s")

    def _resume_error(self, run: Run, what: str) -> ResumeError:
        name = run.data.tags.get("mlflow.runName", "?")
        return ResumeError(
            f"cannot resume run {run.info.run_id} ({name}) of {safe_uri(self.uri)}: {what}. "
            f"The run is left as it was ({run.info.status}). To start seed {self.cfg.seed} "
            f"afresh: {afresh_command(self.cfg.seed)}")

    def load(self, run: Run, obs_dim: Optional[int] = None) -> tuple[dict, list[Trace]]:
        """The checkpoint of an unfinished run and its traces up to that episode.

        Refused (:class:`OwnerError`) while a live process writes the run; a missing or
        corrupt checkpoint / trace, or traces whose observation width is not ``obs_dim``,
        raise :class:`ResumeError` naming the run and the artifact. Nothing is changed."""
        run = self.client.get_run(run.info.run_id)
        owner = live_owner(run)
        if owner is not None:
            raise self._refuse(run, owner)
        run_id = run.info.run_id
        with tempfile.TemporaryDirectory() as tmp:
            path = self._download(run, CHECKPOINT, tmp)
            try:
                state = torch.load(path, weights_only=False)
            except Exception as err:  # noqa: BLE001 - pickle / zip / torch errors alike
                raise self._resume_error(run, f"artifact {CHECKPOINT} is corrupt ({describe(err)})") from err
            if not isinstance(state, dict) or not isinstance(state.get("episode"), int):
                raise self._resume_error(run, f"artifact {CHECKPOINT} holds no episode number")
            traces = []
            for tau in range(state["episode"] + 1):
                name = f"traces/episode_{tau:03d}.npz"
                p = self._download(run, name, tmp)
                try:
                    traces.append(Trace.load(Path(p)))
                except ValueError as err:
                    raise self._resume_error(run, f"artifact {name} is corrupt ({err})") from err
        if obs_dim is not None:
            width = traces[0].obs.shape[-1] if traces and traces[0].obs.ndim > 1 else None
            if width is not None and width != obs_dim:
                raise self._resume_error(
                    run, f"its traces hold observations of width {width}, the system "
                    f"{self.cfg.env.name!r} ({self.cfg.env.id}) has width {obs_dim}")
        log.debug("loaded run %s after episode %d", run_id, state["episode"])
        self._checkpointed = (run_id, state["episode"], dict(state.get("metrics") or {}))
        return state, traces

    def _complete_checkpointed_episode(self) -> None:
        """Log the checkpointed episode's metrics if its process died between the checkpoint
        and the metrics (they are one ``log_batch``: one key tells). Checkpoints written
        before the metrics were kept in them hold none: nothing to do."""
        run_id, tau, metrics = self._checkpointed
        if run_id is None or not metrics or run_id != self.run_id:
            return
        key = "mean_reward" if "mean_reward" in metrics else next(iter(metrics))
        if any(m.step == tau for m in self.client.get_metric_history(run_id, key)):
            return
        log.warning("run %s: episode %d was checkpointed but its metrics were not logged; "
                    "logging them from the checkpoint", run_id, tau)
        ts = int(time.time() * 1000)
        self.client.log_batch(run_id, metrics=[Metric(k, v, ts, tau) for k, v in metrics.items()])

    def _download(self, run: Run, artifact: str, tmp: str) -> str:
        try:
            path = self.client.download_artifacts(run.info.run_id, artifact, tmp)
        except Exception as err:  # noqa: BLE001 - MlflowException / OSError by store
            raise self._resume_error(run, f"artifact {artifact} is missing ({describe(err)})") from err
        if not Path(path).is_file():
            raise self._resume_error(run, f"artifact {artifact} is missing")
        return path
