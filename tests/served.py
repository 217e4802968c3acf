"""A served actor for the HTTP tests (tests/test_serve_http.py, tests/test_fuzz.py): fitted
once per session, its reward a module of the user's project, served by ``gne.serve.http``
from a folder outside the project with only gne importable, as installed."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_campaign import OBS, SMALL, fit_config, write_random_logs  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
REWARD = '''
def reward(obs, action, next_obs):
    """the plant's reward, a module of the user's project (not gne's)"""
    c1, s1, c2, s2 = next_obs[..., 0], next_obs[..., 1], next_obs[..., 2], next_obs[..., 3]
    return 2.0 - c1 - (c1 * c2 - s1 * s2)
'''


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def post(url: str, body, content_type: str = "application/json", timeout: float = 60.0):
    """(status, parsed JSON or text) of one POST."""
    data = body if isinstance(body, bytes) else json.dumps(body).encode()
    req = urllib.request.Request(url, data=data, method="POST", headers={"Content-Type": content_type})
    try:
        with urllib.request.urlopen(req, timeout=timeout) as resp:
            status, text = resp.status, resp.read().decode()
    except urllib.error.HTTPError as err:
        status, text = err.code, err.read().decode()
    try:
        return status, json.loads(text)
    except json.JSONDecodeError:
        return status, text


def split(rows, columns=OBS, **params):
    body = {"dataframe_split": {"columns": columns, "data": rows}}
    if params:
        body["params"] = params
    return body


@pytest.fixture(scope="session")
def actor(tmp_path_factory):
    """A fitted actor whose reward lives in the user's project folder: (store URI, actor URI,
    the project folder)."""
    from gne.fitting import fit

    project = tmp_path_factory.mktemp("project")
    (project / "plant_reward.py").write_text(REWARD)
    write_random_logs(project, 2, 30)
    sys.path.insert(0, str(project))  # gne.fit runs in the project folder: its modules importable
    try:
        uri = f"sqlite:///{project / 'mlflow.db'}"
        res = fit(fit_config("system.reward=plant_reward:reward", f"logs={project}/live*.parquet",
                             f"tracking.uri={uri}", *SMALL))
    finally:
        sys.path.remove(str(project))
        sys.modules.pop("plant_reward", None)
    return uri, res.actor_uri, project


def serve_actor(actor, folder: Path, *options: str):
    """``python -m gne.serve.http`` of the fitted actor, started in ``folder``: its reward
    module comes from the model's code/. Returns (process, /invocations URL, log file)."""
    uri, actor_uri, _ = actor
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = int(s.getsockname()[1])
    env = {**os.environ, "MLFLOW_TRACKING_URI": uri, "PYTHONPATH": str(ROOT)}
    log = folder / "serve.log"
    with log.open("w") as out:
        proc = subprocess.Popen([sys.executable, "-m", "gne.serve.http", "-m", actor_uri, "-p", str(port),
                                 *options], cwd=folder, env=env, stdout=out, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    for _ in range(480):
        if proc.poll() is not None:
            raise RuntimeError(log.read_text()[-3000:])
        try:
            urllib.request.urlopen(f"{url}/ping", timeout=2).close()
            return proc, f"{url}/invocations", log
        except (urllib.error.URLError, ConnectionError):
            time.sleep(0.5)
    proc.kill()
    raise RuntimeError(log.read_text()[-3000:])


@pytest.fixture(scope="session")
def server(actor, tmp_path_factory):
    """The actor served with small limits: 200 rows, 20 000 bytes, 0.1 s a request."""
    proc, url, log = serve_actor(actor, tmp_path_factory.mktemp("elsewhere"), "--max-rows", "200",
                                 "--max-bytes", "20000", "--time-limit", "0.1")
    yield proc, url, log
    if proc.poll() is None:
        proc.kill()
        proc.wait()
