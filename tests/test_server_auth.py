"""``make server AUTH=1``: the tracking server behind MLflow's basic-auth app. No
credentials: 401; a read-only user cannot write; ``gne.fit`` and the loop write with the
credentials of their environment; a wrong password is one line. Real PostgreSQL and
``mlflow server`` on free loopback ports."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest
import requests

from tests.helpers import ROOT, free_port

pytestmark = pytest.mark.slow
ADMIN, ADMIN_PW = "admin", "admin-pw-0123"


@pytest.fixture(scope="module")
def auth_server():
    pytest.importorskip("psycopg2", reason="psycopg2 missing: pip install -e '.[cluster]'")
    from gne.server import LocalServer, ServerError, ensure_postgres

    try:
        ensure_postgres(install=True)
    except ServerError as err:
        pytest.skip(f"PostgreSQL cannot be installed here: {err}")
    folder = Path(tempfile.mkdtemp(prefix="gne-test-auth-"))
    srv = LocalServer(folder, port=free_port(), pg_port=free_port(), workers=1, auth=True)
    os.environ.pop("MLFLOW_AUTH_ADMIN_PASSWORD", None)
    with pytest.raises(ServerError, match="AUTH=1 needs the admin's password in MLFLOW_AUTH_ADMIN_PASSWORD"):
        srv.start_mlflow()
    os.environ["MLFLOW_AUTH_ADMIN_PASSWORD"] = ADMIN_PW
    try:
        srv.start()
        yield srv
    finally:
        os.environ.pop("MLFLOW_AUTH_ADMIN_PASSWORD", None)
        srv.stop()
        shutil.rmtree(folder, ignore_errors=True)


def _env(user: str, password: str) -> dict[str, str]:
    return {**os.environ, "MLFLOW_TRACKING_USERNAME": user, "MLFLOW_TRACKING_PASSWORD": password,
            "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}


def test_no_credentials_401_a_reader_cannot_write_and_gne_writes_with_env_credentials(auth_server, tmp_path):
    uri = auth_server.uri
    search = f"{uri}/api/2.0/mlflow/experiments/search"
    assert requests.post(search, json={"max_results": 1}, timeout=30).status_code == 401
    assert requests.get(f"{uri}/health", timeout=30).status_code == 200  # open: gne checks the server with it
    made = requests.post(f"{uri}/api/2.0/mlflow/users/create",
                         json={"username": "reader", "password": "reader-password-1"},
                         auth=(ADMIN, ADMIN_PW), timeout=30)
    assert made.status_code == 200, made.text

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_campaign import SMALL, write_random_logs

    write_random_logs(tmp_path, 2, 20)
    fit = [sys.executable, "-m", "gne.fit", f"logs={tmp_path}/live*.parquet", f"tracking.uri={uri}", *SMALL]
    ok = subprocess.run(fit, env=_env(ADMIN, ADMIN_PW), cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert ok.returncode == 0, ok.stderr[-3000:]
    run = subprocess.run([sys.executable, "-m", "gne.run", "budget=smoke", "budget.N=1", f"tracking.uri={uri}"],
                         env=_env(ADMIN, ADMIN_PW), cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]

    import mlflow
    from mlflow.exceptions import MlflowException

    os.environ.update(MLFLOW_TRACKING_USERNAME="reader", MLFLOW_TRACKING_PASSWORD="reader-password-1")
    try:
        client = mlflow.MlflowClient(tracking_uri=uri)
        exp = client.get_experiment_by_name("campaign")  # reads what the admin wrote
        assert exp is not None and client.search_runs([exp.experiment_id])
        with pytest.raises(MlflowException) as err:
            client.create_run(exp.experiment_id)
        assert err.value.error_code == "PERMISSION_DENIED"
    finally:
        os.environ.pop("MLFLOW_TRACKING_USERNAME")
        os.environ.pop("MLFLOW_TRACKING_PASSWORD")

    wrong = subprocess.run(fit, env=_env(ADMIN, "wrong"), cwd=tmp_path, capture_output=True, text=True, timeout=900)
    assert wrong.returncode == 1 and wrong.stderr == (
        f"error: tracking.uri={uri}: the server wants a user and password (user 'admin': wrong password or no such "
        "user); set MLFLOW_TRACKING_USERNAME and MLFLOW_TRACKING_PASSWORD\n"), wrong.stderr[-2000:]
