import os
import shutil
from pathlib import Path

import pytest
import torch
from hydra import compose, initialize_config_dir
from mlflow.tracking import MlflowClient

os.environ.setdefault("MUJOCO_GL", "disable")
ROOT = Path(__file__).resolve().parents[1]
# one torch thread per test: `make test` runs a pytest-xdist worker per core, and each worker
# imports this file, so this holds in every worker as in a serial run
torch.set_num_threads(1)


@pytest.fixture(autouse=True)
def _one_torch_thread():
    """Back to one torch thread before each test: a run in this process sets its own
    ``threads`` (gne.run), and a worker's next test must not inherit it."""
    torch.set_num_threads(1)


@pytest.fixture
def make_cfg():
    """Compose the project's Hydra config with overrides (as `python -m gne.run` would)."""
    from gne.config import register

    register()

    def _make(*overrides: str):
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            return compose("config", overrides=list(overrides))

    return _make


@pytest.fixture(scope="session")
def _empty_store(tmp_path_factory):
    """An sqlite store with MLflow's schema made once: its migrations take seconds, a copy
    of the file none (artifacts go beside wherever the copy lies: gne.store.location)."""
    path = tmp_path_factory.mktemp("template") / "mlflow.db"
    MlflowClient(tracking_uri=f"sqlite:///{path}").search_experiments()
    return path


@pytest.fixture
def new_store(tmp_path, _empty_store):
    """Fresh, empty sqlite stores in this test's folder: ``new_store("ref.db")`` is a URI."""

    def _new(name: str = "mlflow.db") -> str:
        shutil.copy(_empty_store, tmp_path / name)
        return f"sqlite:///{tmp_path / name}"

    return _new


@pytest.fixture
def store(new_store):
    """A fresh, empty sqlite store (``tmp_path / 'mlflow.db'``): its URI."""
    return new_store()


@pytest.fixture(scope="module")
def server():
    """A real PostgreSQL cluster and ``mlflow server`` on free loopback ports (``make server``'s
    parts), for the tests of many writers; skipped where PostgreSQL cannot be installed."""
    import tempfile

    from tests.helpers import free_port

    pytest.importorskip("psycopg2", reason="psycopg2 missing: pip install -e '.[cluster]'")
    from gne.server import LocalServer, ServerError, ensure_postgres

    try:
        ensure_postgres(install=True)
    except ServerError as err:
        pytest.skip(f"PostgreSQL cannot be installed here: {err}")
    folder = Path(tempfile.mkdtemp(prefix="gne-test-server-"))
    srv = LocalServer(folder, port=free_port(), pg_port=free_port(), workers=1)
    try:
        srv.start()
        yield srv
    finally:
        srv.stop()
        shutil.rmtree(folder, ignore_errors=True)


def pytest_collection_modifyitems(config, items):
    """Each test in one xdist group at most (tests/helpers.py): two marks would make a group
    of their own, run beside both. Under --dist loadgroup a grouped test is named
    ``<nodeid>@<group>``, which the scheduler reads: pytest-xdist 3.8 names it through
    ``Node._nodeid``, which pytest 9.2 no longer reads (``nodeid`` is ``str(Node._id)``), so
    every group would run spread over the workers; it is named here."""
    loadgroup = getattr(config.option, "loadgroup", False)  # set in xdist's workers
    for item in items:
        groups = {str(m.args[0] if m.args else m.kwargs.get("name", "default"))
                  for m in item.iter_markers("xdist_group")}
        if len(groups) > 1:
            raise pytest.UsageError(f"{item.nodeid}: in xdist groups {sorted(groups)}: one at most")
        if groups and loadgroup and not item.nodeid.endswith(f"@{next(iter(groups))}"):
            item._id = type(item._id).parse(f"{item.nodeid}@{next(iter(groups))}")
