"""Writing one run: params, tags, per-episode metrics, traces and checkpoints.

One run per (config, seed), found again by its config hash (tag ``gne.config_hash``): a
FINISHED run is reused, an unfinished one with a checkpoint resumed (:mod:`gne.store.resume`),
and a run is written by one process at a time (:mod:`gne.store.owners`). Its work runs
inside :meth:`Recorder.running` (:mod:`gne.store.lifecycle`).
"""
from __future__ import annotations

import dataclasses
import logging
import os
import socket
import tempfile
import threading
import time
import uuid
from pathlib import Path
from typing import Optional

import mlflow
import torch
from mlflow.entities import Run

from gne import provenance
from gne.config import Config, config_hash, flatten, group_hash, trained_guide
from gne.errors import OwnerLost, describe
from gne.store import owners
from gne.store.display import LABEL_TAG, display_tags, lookup_experiments, portable_values
from gne.store.lifecycle import ERROR_TAG, RunLifecycle
from gne.store.location import prepare_store, project_root, resolve_uri, store_client
from gne.store.owners import HEARTBEAT_TAG, OWNER_TAG, TOKEN_TAG, Owner, live_owner, slurm_job
from gne.store.resume import Resumable
from gne.store.runs import find_runs, previous_runs
from gne.traces import Trace

log = logging.getLogger("gne")


class Recorder(Resumable, RunLifecycle):
    """Writes one run: params, tags, per-episode metrics, traces and checkpoints.

    The runner's work goes inside :meth:`running`::

        rec = Recorder(cfg, agent, resolved_yaml, sweep=...)
        with rec.running():
            finished, resumable = rec.previous()
            ...
            state, traces = rec.load(resumable, obs_dim=system.obs_dim)
            rec.start(resume=resumable)
            ...  rec.episode(tau, trace, metrics, state) per episode
            rec.summary(...); rec.end("FINISHED")
    """

    def __init__(self, cfg: Config, agent: str, resolved_yaml: str, sweep: str = "single"):
        self.cfg, self.agent, self.sweep = cfg, agent, sweep
        self.uri = resolve_uri(cfg.tracking.uri)
        self.experiment_id = prepare_store(self.uri, cfg.tracking.experiment)
        self.client = store_client(self.uri)
        self.chash = config_hash(cfg)
        self.resolved_yaml = resolved_yaml
        # the config as strings, paths relative to the project root (no machine's folders); the
        # guide as it is trained (value=bootstrap's discount applied), as the hash sees it
        applied = dataclasses.replace(cfg, guide=trained_guide(cfg))
        self._flat = portable_values({k: str(v) for k, v in flatten(applied).items()})
        # how the UI names the run (gne.label, the run name): the log lines name it the same way
        self._shown = display_tags(agent, self._flat, provenance.job_overrides(), cfg.env.name, cfg.seed)
        self.run_id: Optional[str] = None
        self.owner: Optional[Owner] = None  # set while this process owns the run
        self._ended = False
        self._in_running = False
        self._beat_stop: Optional[threading.Event] = None
        self._beat_thread: Optional[threading.Thread] = None

    @property
    def label(self) -> str:
        """Tag ``gne.label``: the run's name as the tables and the UI show it."""
        return self._shown[LABEL_TAG]

    # -- finding earlier work -------------------------------------------------------------
    def previous(self) -> tuple[Optional[Run], Optional[Run]]:
        """(FINISHED run to reuse, unfinished run to resume) of this config and seed; with
        ``tracking.rerun=true`` neither: the seed starts afresh in a new run. Use
        :meth:`owner_of` to tell whether the resumable run is being written right now."""
        if self.cfg.tracking.rerun:
            return None, None
        # also in the system's experiment <experiment>/<system>, where `make <artifact>` and
        # the archive put runs: a FINISHED run in either is reused, else one to resume
        found = [previous_runs(self.uri, name, self.chash)
                 for name in lookup_experiments(self.cfg.tracking.experiment, self.cfg.env.name)]
        finished = next((f for f, _ in found if f is not None), None)
        return finished, (None if finished is not None else next((r for _, r in found if r is not None), None))

    def owner_of(self, run: Run) -> Optional[Owner]:
        """The live owner of ``run`` (a process writing it now), else None."""
        return live_owner(self.client.get_run(run.info.run_id))

    # -- writing ------------------------------------------------------------------------------
    def _claim_tags(self) -> dict[str, str]:
        token = uuid.uuid4().hex
        self.owner = Owner(socket.gethostname(), os.getpid(), token, time.time(), slurm_job(),
                           owners.slurm_array_task())
        tags = {OWNER_TAG: f"{self.owner.host}:{self.owner.pid}", TOKEN_TAG: token,
                HEARTBEAT_TAG: f"{self.owner.heartbeat:.3f}", **owners.slurm_tags()}
        return tags

    def _hold(self, run_id: str) -> None:
        assert self.owner is not None
        self.run_id, self._ended = run_id, False
        owners.hold(self.owner.token, run_id)
        if self._in_running:
            self._start_heartbeat()

    def _release(self) -> None:
        self._stop_heartbeat()
        if self.owner is not None:
            owners.release(self.owner.token)

    def start(self, resume: Optional[Run] = None, tags: Optional[dict[str, str]] = None) -> str:
        """Create the run (or take over ``resume``) and become its owner; ``tags`` are the
        runner's own (e.g. ``gne.episodes``), set on a new run.

        Taking over is refused with :class:`OwnerError` while the run's owner is alive
        (:func:`live_owner`); of two processes that create the same (config, seed) at once
        the later one yields (its fresh run is deleted) unless ``tracking.rerun=true``."""
        if resume is not None:
            return self._take_over(resume)
        cfg = self.cfg
        tags = {
            "gne.env": cfg.env.name, "gne.agent": self.agent, "gne.seed": str(cfg.seed),
            "gne.config_hash": self.chash, "gne.group": group_hash(cfg), "gne.value": cfg.value.kind,
            "gne.sweep": self.sweep,
            # how the UI names it: gne.label, gne.overrides, the run name
            **self._shown,
            **(tags or {}),
        }
        root = str(project_root())
        tags.update(provenance.tags(root))
        tags = portable_values(tags)
        tags.update(self._claim_tags())
        run = self.client.create_run(self.experiment_id, tags=tags)
        if not cfg.tracking.rerun:
            self._yield_to_earlier(run)
        self._hold(run.info.run_id)
        params = [mlflow.entities.Param(k, v[:6000]) for k, v in self._flat.items()]
        self.client.log_batch(self.rid, params=params)  # split into MLflow's 100-a-request by the client
        self.client.log_text(self.rid, portable_values({"yaml": self.resolved_yaml})["yaml"], "config.yaml")
        if tags.get("mlflow.source.git.dirty") == "true":
            diff = provenance.git_diff(root)
            if diff:
                self.client.log_text(self.rid, diff, "provenance/git_diff.patch")
        return self.rid

    def _yield_to_earlier(self, mine: Run) -> None:
        """Two processes created this (config, seed) at once: the earliest live run wins."""
        key = (mine.info.start_time, mine.info.run_id)
        for other in find_runs(self.uri, self.cfg.tracking.experiment, self.chash):
            if other.info.run_id == mine.info.run_id or other.info.status != "RUNNING":
                continue
            owner = live_owner(other)
            if owner is not None and (other.info.start_time, other.info.run_id) < key:
                self.client.delete_run(mine.info.run_id)
                self.owner = None
                raise self._refuse(other, owner)

    def _take_over(self, resume: Run) -> str:
        run = self.client.get_run(resume.info.run_id)
        owner = live_owner(run)
        if owner is not None:
            raise self._refuse(run, owner)
        tags = self._claim_tags()
        old = run.data.tags
        tags.update({"gne.resumed": "true", "gne.resumes": str(int(old.get("gne.resumes", "0")) + 1),
                     "gne.resumed.by": portable_values({"by": provenance.command()})["by"][:5000]})
        commit = provenance.git_info(str(project_root())).get("mlflow.source.git.commit")
        if commit and commit != old.get("mlflow.source.git.commit"):
            tags["gne.resumed.commit"] = commit
            log.warning("run %s was started at commit %s and resumes at %s",
                        run.info.run_id, old.get("mlflow.source.git.commit"), commit)
        if ERROR_TAG in old:
            tags["gne.previous_error"] = old[ERROR_TAG]
        self.client.log_batch(run.info.run_id, tags=[mlflow.entities.RunTag(k, v) for k, v in tags.items()])
        if ERROR_TAG in old:
            self.client.delete_tag(run.info.run_id, ERROR_TAG)
        self.client.update_run(run.info.run_id, status="RUNNING")
        self._hold(run.info.run_id)
        self._check_owner()  # another process that took it over at the same moment wins
        self._complete_checkpointed_episode()
        return self.rid

    def _check_owner(self) -> None:
        """Raise :class:`OwnerLost` when another process has taken this run over."""
        run = self.client.get_run(self.rid)
        if self.owner is None or run.data.tags.get(TOKEN_TAG) != self.owner.token:
            theirs = Owner.of(run)
            self._release()
            lost = self.run_id
            self.run_id, self.owner = None, None
            raise OwnerLost(f"run {lost} was taken over by {theirs}; this process stops "
                            "without writing to it")


    def episode(self, tau: int, trace: Trace, metrics: dict[str, float], state: Optional[dict]) -> None:
        """Record one live test: trace, checkpoint (model, actor), then its metrics (and the
        owner's heartbeat). Refused with :class:`OwnerLost` if another process took the run."""
        self._check_owner()
        with tempfile.TemporaryDirectory() as tmp:
            if self.cfg.tracking.log_traces:
                path = Path(tmp) / f"episode_{tau:03d}.npz"
                trace.save(path)
                self.client.log_artifact(self.run_id, str(path), "traces")
            if state is not None:
                ckpt = Path(tmp) / "state.pt"
                # the episode's metrics too: a process killed after this upload and before
                # log_batch below loses no point (the resume logs them, :meth:`_take_over`)
                torch.save({"episode": tau, "metrics": {k: float(v) for k, v in metrics.items()},
                            **state}, ckpt)
                self.client.log_artifact(self.run_id, str(ckpt), "checkpoint")
        ts = int(time.time() * 1000)
        self.client.log_batch(self.rid, metrics=[
            mlflow.entities.Metric(k, float(v), ts, tau) for k, v in metrics.items()],
            tags=[mlflow.entities.RunTag(HEARTBEAT_TAG, f"{time.time():.3f}")])

    def summary(self, metrics: dict[str, float]) -> None:
        """Log the run's summary metrics (``mar``, ``mrcp``) once, at its end."""
        for k, v in metrics.items():
            self.client.log_metric(self.rid, k, float(v))

    def end(self, status: str = "FINISHED") -> None:
        """Release the run's claim and mark it ``status`` (once)."""
        self._release()
        if self.run_id is not None and not self._ended:
            self.client.set_terminated(self.run_id, status=status)
            self._ended = True
            if status == "FINISHED" and self.cfg.tracking.archive:
                self._archive(Path(self.cfg.tracking.archive))

    def _archive(self, root: Path) -> None:
        """Save the FINISHED run to the run archive; a failure is a warning, the run stands."""
        try:
            # imported here: the package would otherwise import the archive, and
            # `python -m gne.store.archive` would run a module already imported (runpy's
            # warning); inside the try: a long run's worker may meet newer code on disk
            from gne.store.archive import save_run

            save_run(self.client, self.rid, root if root.is_absolute() else project_root() / root)
        except Exception as err:  # noqa: BLE001 - a full disk must not fail a finished run
            log.warning("run %s is FINISHED but could not be archived in %s: %s", self.run_id, root,
                        describe(err))
