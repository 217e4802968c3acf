"""Where the MLflow store is, whether it can be written, and preparing it for a run.

The default store is the sqlite file ``mlflow.db`` at the project root (an absolute URI, so
Hydra's job folders don't scatter it) with artifacts in ``mlartifacts/`` beside it. Many
writers (a Slurm sweep, several machines) use an MLflow tracking server on PostgreSQL
instead (``make server``; ``tracking.uri=http://HOST:PORT``), whose artifacts go through
the server (``mlflow server --artifacts-destination``), never to a job's own disk.

**Fail fast.** :func:`check_store` tries the store before anything is written: an
unwritable sqlite file, a server that does not answer, a database that refuses the
connection each give a :class:`~gne.errors.StoreError` within seconds (MLflow itself
retries for minutes). MLflow's http client is bounded to ride out a server restart
(about 30 s) and no more; values already in the environment win.
"""
from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import sqlite3
import tempfile
from pathlib import Path
from typing import Iterator, Optional
from urllib.parse import urlparse

import mlflow
from mlflow.tracking import MlflowClient

from gne.errors import StoreError

log = logging.getLogger("gne")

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
    here = Path(__file__).resolve().parents[2]
    return here if (here / "pyproject.toml").exists() else Path.cwd()


def resolve_uri(uri: Optional[str]) -> str:
    """``uri``, or the default store: sqlite ``mlflow.db`` at the project root."""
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
    _check_credentials(uri, timeout)


def _check_credentials(uri: str, timeout: float) -> None:
    """A server behind MLflow's basic-auth app answers 401 to missing or wrong credentials
    (MLFLOW_TRACKING_USERNAME / MLFLOW_TRACKING_PASSWORD, which MLflow's client sends)."""
    import requests

    user, password = os.environ.get("MLFLOW_TRACKING_USERNAME"), os.environ.get("MLFLOW_TRACKING_PASSWORD")
    try:
        resp = requests.get(uri.rstrip("/") + "/api/2.0/mlflow/experiments/get", params={"experiment_id": "0"},
                            auth=(user, password or "") if user else None, timeout=timeout)
    except requests.RequestException:
        return  # it answered /health: the run's own requests say what is wrong
    if resp.status_code == 401:
        given = f"user {user!r}: wrong password or no such user" if user else "no credentials given"
        raise StoreError(f"tracking.uri={safe_uri(uri)}: the server wants a user and password ({given}); "
                         "set MLFLOW_TRACKING_USERNAME and MLFLOW_TRACKING_PASSWORD")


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


def store_client(uri: Optional[str]) -> MlflowClient:
    """An MLflow client of the store; a fresh sqlite store's tables are made under
    :func:`_schema_lock` (MLflow creates them as the client is built, and two report
    processes started together failed on "duplicate column name")."""
    uri = resolve_uri(uri)
    with _schema_lock(uri):
        return MlflowClient(tracking_uri=uri)


def prepare_store(uri: Optional[str], experiment: str) -> str:
    """Check the store (:func:`check_store`), create its schema and the experiment (a
    model-training experiment, tag ``mlflow.experimentKind``) if missing; return its id."""
    uri = resolve_uri(uri)
    check_store(uri)
    with _schema_lock(uri):
        return _prepare(uri, experiment)


def _prepare(uri: str, experiment: str) -> str:
    client = MlflowClient(tracking_uri=uri)  # under _schema_lock already (flock: not reentrant)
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


# -- a server lost mid-run ---------------------------------------------------------------------
def _chain(exc: BaseException, depth: int = 12) -> Iterator[BaseException]:
    """``exc`` and its causes (explicit or implicit: MLflow raises without ``from``)."""
    seen = set()
    link: Optional[BaseException] = exc
    while link is not None and id(link) not in seen and depth > 0:
        seen.add(id(link))
        yield link
        link = link.__cause__ or link.__context__
        depth -= 1


def lost_connection(exc: BaseException) -> Optional[BaseException]:
    """The refused connection or time-out behind an MLflow client error, after the client's
    own retries (:data:`HTTP_ENV`): the tracking server stopped answering. None for any
    other error."""
    import requests
    from mlflow.exceptions import MlflowException

    if not isinstance(exc, (MlflowException, requests.RequestException)):
        return None
    return next((e for e in _chain(exc) if isinstance(e, (requests.ConnectionError, requests.Timeout))), None)
