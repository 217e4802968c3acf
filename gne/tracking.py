"""MLflow tracking: one run per (config, seed), its traces and checkpoints as artifacts.

The default store is the sqlite file ``mlflow.db`` at the project root (an absolute URI, so
Hydra's job folders don't scatter it) with artifacts in ``mlartifacts/`` beside it. Many
writers (a Slurm sweep, several machines) use an MLflow tracking server on PostgreSQL
instead (``make server``; ``tracking.uri=http://HOST:PORT``), whose artifacts go through
the server (``mlflow server --artifacts-destination``), never to a job's own disk. A Hydra
callback creates the store and the experiment before any job starts: parallel jobs on a
fresh sqlite store otherwise race on its schema creation.

**Fail fast.** :func:`check_store` tries the store before anything is written: an
unwritable sqlite file, a server that does not answer, a database that refuses the
connection each give a :class:`~gne.errors.StoreError` within seconds (MLflow itself
retries for minutes). MLflow's http client is bounded to ride out a server restart
(about 30 s) and no more; values already in the environment win.

**One writer per run.** A RUNNING run has an owner: tags ``gne.owner`` (``host:pid``),
``gne.owner.token`` and ``gne.owner.heartbeat`` (unix seconds, refreshed every episode
and, inside :meth:`Recorder.running`, every :func:`heartbeat_interval` seconds by a
thread). Another process takes the run over only when the owner is gone: its pid is dead
on the same host, or its heartbeat is older than :func:`owner_timeout` (``GNE_OWNER_TIMEOUT``
seconds, default 600). Otherwise it stops with :class:`~gne.errors.OwnerError` naming the
run and its owner.
"""
from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import shlex
import signal
import socket
import sqlite3
import tempfile
import threading
import time
import traceback
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Optional
from urllib.parse import urlparse

import mlflow
import torch
from hydra.experimental.callback import Callback
from mlflow.entities import Run
from mlflow.tracking import MlflowClient
from omegaconf import DictConfig

from gne import provenance
from gne.bricks import RUNNERS
from gne.config import Config, flatten
from gne.errors import JobKilled, OwnerError, OwnerLost, ResumeError, StoreError, describe
from gne.traces import Trace

log = logging.getLogger("gne")

# keys that do not change results and so do not enter the config hash
UNHASHED_PREFIXES = ("tracking.", "threads", "progress")
CHECKPOINT = "checkpoint/state.pt"
ERROR_TAG, ERROR_ARTIFACT = "gne.error", "error.txt"
OWNER_TAG, TOKEN_TAG, HEARTBEAT_TAG = "gne.owner", "gne.owner.token", "gne.owner.heartbeat"
JOB_TAG = "gne.owner.job"  # "<SLURM_JOB_ID>.<SLURM_RESTART_COUNT>" under Slurm
# the experiment tag that makes MLflow 3's UI open an experiment on its runs table (model
# training) rather than on its GenAI (traces) page
EXPERIMENT_KIND_TAG, EXPERIMENT_KIND = "mlflow.experimentKind", "custom_model_development"

# MLflow's http client retries 7 times with backoff 2 (about 4 minutes) and waits 120 s per
# request by default: bound it to ride out a server restart (2+4+8+16 s) and no more.
HTTP_ENV = {"MLFLOW_HTTP_REQUEST_MAX_RETRIES": "4", "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "2",
            "MLFLOW_HTTP_REQUEST_TIMEOUT": "60", "MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR": "false"}
for _k, _v in HTTP_ENV.items():
    os.environ.setdefault(_k, _v)
CHECK_TIMEOUT = 5.0  # seconds the store gets to answer check_store
# "Creating initial MLflow database tables..." on every fresh store: noise on stderr
logging.getLogger("mlflow.store.db.utils").setLevel(logging.WARNING)


def project_root() -> Path:
    """The source checkout that holds this package (editable install), else the cwd."""
    here = Path(__file__).resolve().parents[1]
    return here if (here / "pyproject.toml").exists() else Path.cwd()


def resolve_uri(uri: Optional[str]) -> str:
    if uri:
        return uri
    return f"sqlite:///{project_root() / 'mlflow.db'}"


def safe_uri(uri: str) -> str:
    """``uri`` without its password, for messages and logs."""
    p = urlparse(uri)
    if p.password:
        return uri.replace(f":{p.password}@", ":***@", 1)
    return uri


def artifact_location(uri: str, experiment: str) -> Optional[str]:
    """Artifacts of a sqlite store live next to the database file, in ``mlartifacts/``.

    Any other store decides for itself: an MLflow server started with
    ``--artifacts-destination`` (``make server``) gives new experiments
    ``mlflow-artifacts:/<id>``, so jobs upload through the server
    (:func:`prepare_store` refuses an experiment whose artifacts would land on each job's
    own disk)."""
    parsed = urlparse(uri)
    if parsed.scheme != "sqlite":
        return None
    db = Path(uri[len("sqlite:///"):])
    return (db.parent / "mlartifacts" / experiment).resolve().as_uri()


# -- fail fast ----------------------------------------------------------------------------------
def check_store(uri: str, timeout: float = CHECK_TIMEOUT) -> None:
    """Raise :class:`StoreError` within about ``timeout`` seconds unless the store at ``uri``
    can be reached and written (sqlite: the file opens for writing; http(s): an MLflow
    server answers ``/health``; postgresql / mysql: the database accepts a connection)."""
    scheme = urlparse(uri).scheme
    if scheme == "sqlite":
        _check_sqlite(uri, timeout)
    elif scheme in ("http", "https"):
        _check_http(uri, timeout)
    elif scheme.split("+")[0] in ("postgresql", "postgres", "mysql", "mssql"):
        _check_database(uri, timeout)
    elif scheme in ("", "file"):
        _check_folder(uri)


def _check_sqlite(uri: str, timeout: float) -> None:
    path = Path(uri[len("sqlite:///"):])
    hint = "choose a writable file: tracking.uri=sqlite:////abs/path/mlflow.db"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise StoreError(f"tracking.uri={uri}: cannot create {path.parent} ({err}); {hint}") from err
    try:
        con = sqlite3.connect(str(path), timeout=timeout)
        try:
            con.execute("PRAGMA user_version").fetchone()
            con.execute("BEGIN IMMEDIATE")  # takes the write lock: a read-only file fails here
            con.rollback()
        finally:
            con.close()
    except sqlite3.OperationalError as err:
        if "locked" in str(err) or "busy" in str(err):
            return  # another writer holds the lock right now: writable, just busy
        raise StoreError(f"tracking.uri={uri}: cannot write the sqlite store {path} ({err}); "
                         f"{hint}") from err
    except sqlite3.DatabaseError as err:
        raise StoreError(f"tracking.uri={uri}: {path} is not a usable sqlite database ({err}); "
                         f"{hint}") from err


def _check_http(uri: str, timeout: float) -> None:
    import requests

    url = uri.rstrip("/") + "/health"
    for attempt in range(3):  # a busy server may be slow; a refused connection is final
        try:
            resp = requests.get(url, timeout=timeout)
            break
        except requests.Timeout as err:
            if attempt == 2:
                raise StoreError(f"tracking.uri={safe_uri(uri)}: the server does not answer "
                                 f"{url} within {timeout:.0f} s (3 tries)") from err
        except requests.RequestException as err:
            reason = type(err).__name__
            inner = str(err).split("Caused by")[-1].strip(" ()'\"") if "Caused by" in str(err) else str(err)
            raise StoreError(
                f"tracking.uri={safe_uri(uri)}: no MLflow server answers ({reason}: {inner[:200]}). "
                "Start one (make server) or fix tracking.uri") from err
    if resp.status_code != 200:
        raise StoreError(f"tracking.uri={safe_uri(uri)}: {url} answers HTTP {resp.status_code}, "
                         "not an MLflow tracking server's health check")


def _check_database(uri: str, timeout: float) -> None:
    import sqlalchemy

    try:
        engine = sqlalchemy.create_engine(uri, connect_args={"connect_timeout": int(max(1, timeout))})
        with engine.connect():
            pass
        engine.dispose()
    except Exception as err:  # noqa: BLE001 - driver errors vary; all mean "not reachable"
        msg = str(getattr(err, "orig", err) or err).strip().splitlines()
        raise StoreError(f"tracking.uri={safe_uri(uri)}: the database refuses the connection "
                         f"({msg[0] if msg else type(err).__name__})") from err


def _check_folder(uri: str) -> None:
    path = Path(urlparse(uri).path if uri.startswith("file:") else uri)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path):
            pass
    except OSError as err:
        raise StoreError(f"tracking.uri={uri}: cannot write {path} ({err})") from err


# -- the store and the experiment ---------------------------------------------------------------
def _remote(uri: str) -> bool:
    return urlparse(uri).scheme not in ("", "file", "sqlite")


def _check_artifacts(uri: str, exp) -> None:
    """An experiment of a remote store whose artifacts would go to each job's own disk."""
    loc = exp.artifact_location or ""
    if not _remote(uri) or urlparse(loc).scheme not in ("", "file"):
        return
    msg = (f"experiment {exp.name!r} of {safe_uri(uri)} stores artifacts at {loc!r}, a path on "
           "each job's own disk, not through the tracking server")
    if urlparse(uri).scheme in ("http", "https"):
        raise StoreError(msg + ": start the server with --artifacts-destination (make server "
                         "does) and use a new tracking.experiment")
    log.warning("%s; use an MLflow server (tracking.uri=http://...) so artifacts are shared", msg)


@contextlib.contextmanager
def _schema_lock(uri: str) -> Iterator[None]:
    """Processes that open a fresh sqlite store at once race on creating its tables ("table
    ... already exists"): one at a time (a lock file in the temp folder, keyed by path)."""
    if urlparse(uri).scheme != "sqlite":
        yield
        return
    import fcntl

    key = hashlib.sha1(str(Path(uri[len("sqlite:///"):]).resolve()).encode()).hexdigest()[:16]
    with open(Path(tempfile.gettempdir()) / f"gne-store-{key}.lock", "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def prepare_store(uri: Optional[str], experiment: str) -> str:
    """Check the store (:func:`check_store`), create its schema and the experiment (a
    model-training experiment, tag ``mlflow.experimentKind``) if missing; return its id."""
    uri = resolve_uri(uri)
    check_store(uri)
    with _schema_lock(uri):
        return _prepare(uri, experiment)


def _prepare(uri: str, experiment: str) -> str:
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    if exp is None:
        try:
            exp_id = client.create_experiment(experiment, artifact_location=artifact_location(uri, experiment),
                                              tags={EXPERIMENT_KIND_TAG: EXPERIMENT_KIND})
        except mlflow.exceptions.MlflowException:  # created by a concurrent process meanwhile
            exp = client.get_experiment_by_name(experiment)
            assert exp is not None, f"experiment {experiment!r} vanished from {uri}"
            exp_id = exp.experiment_id
        exp = client.get_experiment(exp_id)
    if EXPERIMENT_KIND_TAG not in exp.tags:  # made before gne tagged experiments, or elsewhere
        client.set_experiment_tag(exp.experiment_id, EXPERIMENT_KIND_TAG, EXPERIMENT_KIND)
    _check_artifacts(uri, exp)
    return exp.experiment_id


class PrepareStore(Callback):
    """Hydra callback: make the store and experiment before the (parallel) jobs start (a
    store that cannot be written stops the sweep here, before any job); in a multirun,
    collect the jobs that failed, let the others go on, and at the end print which
    (config, seed) failed with the command that reruns just those, and exit non-zero
    (:mod:`gne.sweep`)."""

    def _prepare(self, config: DictConfig) -> None:
        from gne.errors import exit_with

        try:
            prepare_store(config.tracking.uri, config.tracking.experiment)
        except StoreError as err:  # Hydra would turn it into a warning and start the jobs
            exit_with(err)

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        self._prepare(config)

    def on_run_end(self, config: DictConfig, job_return: Any = None, **kwargs: Any) -> None:
        from gne import sweep

        sweep.run_end(config, job_return)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        from gne import sweep

        self._prepare(config)
        sweep.start(config)

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        from gne import sweep

        sweep.job_start(config)

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        from gne import sweep

        sweep.job_end(config, job_return)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        from gne import sweep

        sweep.end(config)


def relevant(cfg: Config) -> dict[str, Any]:
    """The flattened config values that can change a run's numbers: the seed and the knobs
    of exactly the bricks the run uses, as its runner declares them (``uses``). So a knob
    added to (or retuned in) a brick a run does not use does not orphan its finished runs,
    and tracking, threads and progress never count."""
    keep: dict[str, Any] = {"seed": cfg.seed}
    for group, obj in RUNNERS.get(cfg.runner).uses(cfg).items():
        keep.update(flatten(obj, group, hashing=True))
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


# -- owners -------------------------------------------------------------------------------------
def owner_timeout() -> float:
    """Seconds after which a RUNNING run's heartbeat counts as stale, so that another host
    may take it over (``GNE_OWNER_TIMEOUT``, default 600). On the same host a dead pid frees
    the run at once."""
    return float(os.environ.get("GNE_OWNER_TIMEOUT", "600"))


def heartbeat_interval() -> float:
    """Seconds between heartbeats of a running run (``GNE_HEARTBEAT_INTERVAL``, default
    min(60, timeout / 5))."""
    return float(os.environ.get("GNE_HEARTBEAT_INTERVAL", min(60.0, owner_timeout() / 5)))


_HELD: set[str] = set()  # owner tokens of the runs this process is writing now
_LAST_RUN: dict[str, Optional[str]] = {"run_id": None}  # the run of the current job


def current_run_id() -> Optional[str]:
    """The run started by the latest :meth:`Recorder.start` in this process (for the sweep
    callback, which names it beside a failed job)."""
    return _LAST_RUN["run_id"]


@dataclass(frozen=True)
class Owner:
    """Who writes a RUNNING run: ``host``, ``pid``, the claim's ``token``, its last heartbeat."""

    host: str
    pid: int
    token: str
    heartbeat: float
    job: str = ""  # the Slurm job and its restart count, "" outside Slurm

    @classmethod
    def of(cls, run: Run) -> Optional["Owner"]:
        tags = run.data.tags
        try:
            host, _, pid = tags[OWNER_TAG].rpartition(":")
            return cls(host, int(pid), tags.get(TOKEN_TAG, ""), float(tags[HEARTBEAT_TAG]),
                       tags.get(JOB_TAG, ""))
        except (KeyError, ValueError):
            return None

    def earlier_incarnation(self) -> bool:
        """Owned by this very Slurm job before it was requeued (same job id, a lower restart
        count): Slurm runs one incarnation of a job at a time, so that owner is gone."""
        mine = slurm_job()
        if not (self.job and mine):
            return False
        (their_id, _, their_n), (my_id, _, my_n) = self.job.partition("."), mine.partition(".")
        try:
            return their_id == my_id and int(their_n or 0) < int(my_n or 0)
        except ValueError:
            return False

    def age(self) -> float:
        return max(0.0, time.time() - self.heartbeat)

    def __str__(self) -> str:
        return f"pid {self.pid} on {self.host} (last heartbeat {self.age():.0f} s ago)"


def slurm_job() -> str:
    """``"<SLURM_JOB_ID>.<SLURM_RESTART_COUNT>"`` inside a Slurm job, else ""."""
    job = os.environ.get("SLURM_JOB_ID", "")
    return f"{job}.{os.environ.get('SLURM_RESTART_COUNT', '0')}" if job else ""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie (dead, not yet reaped) answers kill(pid, 0)
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except OSError:
        return True


def live_owner(run: Run) -> Optional[Owner]:
    """The owner of ``run`` if it is RUNNING and its owner is alive, else None (the run may
    be taken over). Alive: held by this process now; else, on this host, its pid lives and
    its heartbeat is fresh; on another host, its heartbeat is younger than
    :func:`owner_timeout`. Gone at once: an earlier incarnation of this requeued Slurm job
    (:meth:`Owner.earlier_incarnation`). A RUNNING run without owner tags (older gne)
    counts as gone."""
    if run.info.status != "RUNNING":
        return None
    owner = Owner.of(run)
    if owner is None:
        return None
    if owner.token and owner.token in _HELD:
        return owner
    if owner.age() > owner_timeout() or owner.earlier_incarnation():
        return None
    if owner.host == socket.gethostname():
        if owner.pid == os.getpid():  # left over from an earlier job of this (reused) worker
            return None
        return owner if _pid_alive(owner.pid) else None
    return owner


def previous_runs(uri: str, experiment: str, chash: str) -> tuple[Optional[Run], Optional[Run]]:
    """(the newest FINISHED run of this config and seed, the newest unfinished one with a
    checkpoint or with a live owner): what ``gne.run`` reuses, and what it resumes (a run
    with a live owner is returned so that resuming it is refused, see :func:`live_owner`)."""
    client = MlflowClient(tracking_uri=uri)
    finished, resumable = None, None
    for run in find_runs(uri, experiment, chash):
        if run.info.status == "FINISHED":
            finished = finished or run
        elif resumable is None and (live_owner(run) is not None
                                    or has_checkpoint(client, run.info.run_id)):
            resumable = run
    return finished, resumable


def _job_of_a_worker_sweep() -> bool:
    """A multirun job run by a worker of its launcher (joblib, submitit): a SIGTERM is aimed at
    this job, and the sweep goes on. Where the jobs run one after another in this process
    (Hydra's basic launcher) a SIGTERM is aimed at the sweep."""
    try:
        from hydra.core.hydra_config import HydraConfig

        hc = HydraConfig.get()
        multirun = hc.mode is not None and hc.mode.name == "MULTIRUN"
        target = str(hc.launcher.get("_target_", ""))
    except (ImportError, ValueError, AttributeError):
        return False
    return multirun and not target.endswith("BasicLauncher")


class _Stopped(KeyboardInterrupt):
    """SIGTERM (``kill``, a scheduler stopping the job), raised in the main thread."""


def afresh_command(seed: Any) -> str:
    """The command that starts this (config, seed) afresh: this job's own command line with
    ``tracking.rerun=true``."""
    parts = [p for p in shlex.split(provenance.command()) if not p.startswith("tracking.rerun=")]
    parts = [p for p in parts if p not in ("-m", "--multirun")]
    if not any(p.startswith("seed=") for p in parts):
        parts.append(f"seed={seed}")
    return shlex.join(parts + ["tracking.rerun=true"])


class Recorder:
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
        self.client = MlflowClient(tracking_uri=self.uri)
        self.chash = config_hash(cfg)
        self.resolved_yaml = resolved_yaml
        self.run_id: Optional[str] = None
        self.owner: Optional[Owner] = None  # set while this process owns the run
        self._ended = False
        self._in_running = False
        self._beat_stop: Optional[threading.Event] = None
        self._beat_thread: Optional[threading.Thread] = None

    # -- finding earlier work -------------------------------------------------------------
    @property
    def rid(self) -> str:
        """The id of the run being written (after ``start``)."""
        assert self.run_id is not None, "Recorder.start() has not been called"
        return self.run_id

    def previous(self) -> tuple[Optional[Run], Optional[Run]]:
        """(FINISHED run to reuse, unfinished run to resume) of this config and seed; with
        ``tracking.rerun=true`` neither: the seed starts afresh in a new run. Use
        :meth:`owner_of` to tell whether the resumable run is being written right now."""
        if self.cfg.tracking.rerun:
            return None, None
        return previous_runs(self.uri, self.cfg.tracking.experiment, self.chash)

    def owner_of(self, run: Run) -> Optional[Owner]:
        """The live owner of ``run`` (a process writing it now), else None."""
        return live_owner(self.client.get_run(run.info.run_id))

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
        return state, traces

    def _download(self, run: Run, artifact: str, tmp: str) -> str:
        try:
            path = self.client.download_artifacts(run.info.run_id, artifact, tmp)
        except Exception as err:  # noqa: BLE001 - MlflowException / OSError by store
            raise self._resume_error(run, f"artifact {artifact} is missing ({describe(err)})") from err
        if not Path(path).is_file():
            raise self._resume_error(run, f"artifact {artifact} is missing")
        return path

    # -- writing ------------------------------------------------------------------------------
    def _claim_tags(self) -> dict[str, str]:
        token = uuid.uuid4().hex
        self.owner = Owner(socket.gethostname(), os.getpid(), token, time.time(), slurm_job())
        tags = {OWNER_TAG: f"{self.owner.host}:{self.owner.pid}", TOKEN_TAG: token,
                HEARTBEAT_TAG: f"{self.owner.heartbeat:.3f}"}
        if self.owner.job:
            tags[JOB_TAG] = self.owner.job
        return tags

    def _hold(self, run_id: str) -> None:
        assert self.owner is not None
        self.run_id, self._ended = run_id, False
        _HELD.add(self.owner.token)
        _LAST_RUN["run_id"] = run_id
        if self._in_running:
            self._start_heartbeat()

    def _release(self) -> None:
        self._stop_heartbeat()
        if self.owner is not None:
            _HELD.discard(self.owner.token)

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
            "mlflow.runName": f"{self.agent}-seed{cfg.seed}",
            **(tags or {}),
        }
        root = str(project_root())
        tags.update(provenance.tags(root))
        tags.update(self._claim_tags())
        run = self.client.create_run(self.experiment_id, tags=tags)
        if not cfg.tracking.rerun:
            self._yield_to_earlier(run)
        self._hold(run.info.run_id)
        params = [mlflow.entities.Param(k, str(v)[:6000]) for k, v in flatten(cfg).items()]
        self.client.log_batch(self.rid, params=params)  # split into MLflow's 100-a-request by the client
        self.client.log_text(self.rid, self.resolved_yaml, "config.yaml")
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
                     "gne.resumed.by": provenance.command()[:5000]})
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

    def heartbeat(self) -> None:
        """Refresh this process's heartbeat on its run."""
        if self.run_id is not None and self.owner is not None and not self._ended:
            self.client.set_tag(self.run_id, HEARTBEAT_TAG, f"{time.time():.3f}")

    def _start_heartbeat(self) -> None:
        if self._beat_thread is not None:
            return
        stop = threading.Event()
        interval = heartbeat_interval()

        def beat() -> None:
            while not stop.wait(interval):
                try:
                    self.heartbeat()
                except Exception as err:  # noqa: BLE001 - a store blip must not kill the run
                    log.warning("heartbeat of run %s failed: %s", self.run_id, describe(err))

        self._beat_stop = stop
        self._beat_thread = threading.Thread(target=beat, name="gne-heartbeat", daemon=True)
        self._beat_thread.start()

    def _stop_heartbeat(self) -> None:
        if self._beat_thread is not None:
            assert self._beat_stop is not None
            self._beat_stop.set()
            self._beat_thread.join(timeout=5)
            self._beat_thread, self._beat_stop = None, None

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
                torch.save({"episode": tau, **state}, ckpt)
                self.client.log_artifact(self.run_id, str(ckpt), "checkpoint")
        ts = int(time.time() * 1000)
        self.client.log_batch(self.rid, metrics=[
            mlflow.entities.Metric(k, float(v), ts, tau) for k, v in metrics.items()],
            tags=[mlflow.entities.RunTag(HEARTBEAT_TAG, f"{time.time():.3f}")])

    def summary(self, metrics: dict[str, float]) -> None:
        for k, v in metrics.items():
            self.client.log_metric(self.rid, k, float(v))

    def end(self, status: str = "FINISHED") -> None:
        self._release()
        if self.run_id is not None and not self._ended:
            self.client.set_terminated(self.run_id, status=status)
            self._ended = True
            if status == "FINISHED" and self.cfg.tracking.archive:
                self._archive(Path(self.cfg.tracking.archive))

    def _archive(self, root: Path) -> None:
        """Save the FINISHED run to the run archive; a failure is a warning, the run stands."""
        from gne.report.archive import save_run  # the report package imports this module

        try:
            save_run(self.client, self.rid, root if root.is_absolute() else project_root() / root)
        except Exception as err:  # noqa: BLE001 - a full disk must not fail a finished run
            log.warning("run %s is FINISHED but could not be archived in %s: %s", self.run_id, root,
                        describe(err))

    def fail(self, exc: BaseException, status: str = "FAILED") -> None:
        """End the run with ``status``, recording the error (tag ``gne.error`` = "Type:
        message", artifact ``error.txt`` = the traceback); KILLED runs get ``gne.killed``."""
        if self.run_id is None or self._ended:
            return
        try:
            if status == "KILLED":
                self.client.set_tag(self.run_id, "gne.killed", describe(exc)[:5000])
            else:
                self.client.set_tag(self.run_id, ERROR_TAG, describe(exc)[:5000])
                text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
                self.client.log_text(self.rid, text, ERROR_ARTIFACT)
        except Exception as err:  # noqa: BLE001 - keep the original error the one raised
            log.warning("could not record the error in run %s: %s", self.run_id, describe(err))
        try:
            self.end(status)
        except Exception as err:  # noqa: BLE001
            log.warning("could not mark run %s %s: %s", self.run_id, status, describe(err))
            self._release()

    @contextlib.contextmanager
    def running(self) -> Iterator["Recorder"]:
        """The run's work: a heartbeat thread while it runs; SIGTERM raises KeyboardInterrupt
        (outside submitit, whose own handler requeues the job); on KeyboardInterrupt /
        SystemExit the run ends KILLED (resumable), on any other exception FAILED with the
        error recorded (:meth:`fail`); the exception is re-raised. In a multirun job run by
        a worker (joblib) a SIGTERM is re-raised as :class:`~gne.errors.JobKilled` (an
        ``Exception``) so the sweep records the job and goes on; where the jobs run in this
        process (the basic launcher) the signal stops the sweep: no later seed starts.
        :class:`~gne.errors.OwnerError` leaves the run alone (another process owns it). A
        clean exit ends a still-open run FINISHED."""
        self._in_running = True
        restore = self._install_sigterm()
        if self.run_id is not None and self.owner is not None and not self._ended:
            self._start_heartbeat()
        try:
            yield self
        except OwnerError:
            self._release()
            raise
        except (KeyboardInterrupt, SystemExit) as exc:
            self.fail(exc, "KILLED")
            if isinstance(exc, _Stopped) and _job_of_a_worker_sweep():
                raise JobKilled(f"{exc} (run {self.run_id} marked KILLED; the same command "
                                "resumes it)") from exc
            raise
        except BaseException as exc:
            self.fail(exc, "FAILED")
            raise
        else:
            if self.run_id is not None and not self._ended:
                self.end("FINISHED")
        finally:
            self._release()
            self._in_running = False
            restore()

    @staticmethod
    def _install_sigterm():
        if os.environ.get("SUBMITIT_EXECUTOR") or threading.current_thread() is not threading.main_thread():
            return lambda: None

        def stop(signum, frame):
            raise _Stopped(f"stopped by signal {signum}")

        try:
            previous = signal.signal(signal.SIGTERM, stop)
        except ValueError:
            return lambda: None
        return lambda: signal.signal(signal.SIGTERM, previous)


def last_per_step(client: MlflowClient, run_id: str, key: str) -> dict[int, float]:
    """Metric ``key`` of a run by step, the value logged last where a resumed run logged a
    step twice."""
    by_step: dict[int, float] = {}
    for m in sorted(client.get_metric_history(run_id, key), key=lambda m: (m.step, m.timestamp)):
        by_step[m.step] = m.value
    return by_step


def run_cost(client: MlflowClient, run: Run) -> tuple[float, float]:
    """(wall minutes of the run's work, mean ``decision_ms`` over the learning episodes).

    Both read the last value logged per episode, so an episode a resumed run played again
    counts once. The minutes are the sum of its episodes' ``episode_seconds``, so a run
    interrupted and resumed later does not count the time it lay stopped; a run without them
    (older stores) counts start to end."""
    info = run.info
    per_episode = last_per_step(client, info.run_id, "episode_seconds")
    if per_episode:
        wall = sum(per_episode.values()) / 60
    else:
        wall = (info.end_time - info.start_time) / 60e3 if info.end_time else float("nan")
    ms = [v for step, v in last_per_step(client, info.run_id, "decision_ms").items() if step > 0]
    return wall, (sum(ms) / len(ms) if ms else float("nan"))


def mean_rewards(client: MlflowClient, run_id: str) -> list[float]:
    """The per-episode ``mean_reward`` of a run, τ = 0..N (the last value logged per step)."""
    by_step = last_per_step(client, run_id, "mean_reward")
    return [by_step[k] for k in sorted(by_step)]
