"""The served actor over HTTP (``python -m gne.serve.http``) as a production endpoint: every
bad request one line of gne's reason before any planning, bounded work, SIGTERM obeyed, and
the model's own code packaged with it (served from a folder outside the project)."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_campaign import OBS, SMALL, fit_config, write_random_logs  # noqa: E402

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


@pytest.fixture(scope="module")
def actor(tmp_path_factory):
    """A fitted actor whose reward lives in the user's project folder: (store URI, actor URI,
    the project folder)."""
    from gne.fit import fit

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


@pytest.fixture(scope="module")
def server(actor, tmp_path_factory):
    """``python -m gne.serve.http`` of the actor, started in a folder outside the project with
    only gne importable (as installed): its reward module comes from the model's code/."""
    uri, actor_uri, _ = actor
    elsewhere = tmp_path_factory.mktemp("elsewhere")
    port = _free_port()
    env = {**os.environ, "MLFLOW_TRACKING_URI": uri, "PYTHONPATH": str(ROOT)}
    log = (elsewhere / "serve.log").open("w")
    proc = subprocess.Popen([sys.executable, "-m", "gne.serve.http", "-m", actor_uri, "-p", str(port),
                             "--max-rows", "200", "--max-bytes", "20000", "--time-limit", "0.1"],
                            cwd=elsewhere, env=env, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    for _ in range(240):
        if proc.poll() is not None:
            raise RuntimeError((elsewhere / "serve.log").read_text()[-3000:])
        try:
            urllib.request.urlopen(f"{url}/ping", timeout=2).close()
            break
        except (urllib.error.URLError, ConnectionError):
            time.sleep(0.5)
    yield proc, f"{url}/invocations", elsewhere / "serve.log"
    if proc.poll() is None:
        proc.kill()
        proc.wait()
    log.close()


ONE = [[1.0, 0.0, 1.0, 0.0, 0.0, 0.0]]
# (request, status, the reason's words): each refused in one line, none echoes the request
BAD = [
    (split([[1, 0, 1, 0, 0]], OBS[:5]), 400, "missing observable(s) ['dtheta2']"),
    (split(ONE, ["c1", *OBS[1:]]), 400, "unknown column(s) ['c1']"),
    (split([[*ONE[0], 0]], [*OBS, "extra"]), 400, "unknown column(s) ['extra']"),
    ({"inputs": ONE}, 400, "the observables must be named"),
    ({}, 400, "exactly one of ['dataframe_split', 'dataframe_records'], got none"),
    (split([[1, 0, 1, 0, 0, "0.5"]]), 400, "column 'dtheta2' is '0.5': every observable must be a JSON number"),
    (split([[1, 0, 1, 0, 0, "abc"]]), 400, "column 'dtheta2' is 'abc'"),
    (split([[1, 0, 1, 0, 0, True]]), 400, "column 'dtheta2' is True"),
    (split([[1, 0, 1, 0, 0, None]]), 400, "column 'dtheta2' is None"),
    (split([[3.0, 0, 1, 0, 0, 0]]), 400, "column 'cos1' is 3.0, outside the declared bounds [-1.0, 1.0]"),
    (split([[1, 0, 1, 0, 0]]), 400, "row 0 has 5 value(s) for 6 column(s)"),
    (split([]), 400, "no observation"),
    (split(ONE, deadline_ms=-1), 400, "deadline_ms must be > 0, got -1"),
    (split(ONE, deadline_ms="5"), 400, "deadline_ms must be a number of milliseconds, got '5'"),
    (split(ONE, deadlin_ms=5), 400, "unknown param(s) ['deadlin_ms'] (did you mean 'deadline_ms'?)"),
    (split(ONE, seed=-3), 400, "seed must be in [0, 2**32), got -3"),
    (split(ONE, seed=1.5), 400, "seed must be an integer, got 1.5"),
    (split(ONE * 201), 413, "201 rows: a request holds at most 200 (--max-rows)"),
    ({"dataframe_records": [dict(zip(OBS[:5], ONE[0], strict=False))]}, 400,
     "record 0: missing observable(s) ['dtheta2']"),
    ([1, 2], 400, "the body must be a JSON object"),
]


@pytest.mark.parametrize("i", range(len(BAD)))
def test_each_bad_request_is_one_line_of_gnes_reason(server, i):
    _, url, _ = server
    body, status, why = BAD[i]
    code, answer = post(url, body)
    assert code == status, answer
    assert answer["error_code"] in ("INVALID_PARAMETER_VALUE", "REQUEST_LIMIT_EXCEEDED")
    message = answer["message"]
    assert why in message and "\n" not in message and "Failed to predict" not in message, message
    assert len(message) < 300


@pytest.mark.parametrize("raw, content_type, status, why", [
    (b"", "application/json", 400, "empty body"),
    (b'{"dataframe_split": ', "application/json", 400, "the body is not JSON: Expecting value at line 1"),
    (b'{"dataframe_split": {"columns": ["cos1"], "data": [[NaN]]}}', "application/json", 400, "NaN is not JSON"),
    (b"\xff\xfe junk", "application/json", 400, "not UTF-8 (byte 0)"),
    (b"cos1,sin1\n1,0\n", "text/csv", 415, "Content-Type must be application/json, got 'text/csv'"),
])
def test_a_body_that_is_no_request_is_one_line(server, raw, content_type, status, why):
    _, url, _ = server
    code, answer = post(url, raw, content_type)
    assert code == status and why in answer["message"] and "\n" not in answer["message"], answer


def test_ten_megabytes_are_refused_unread_and_not_echoed(server):
    _, url, _ = server
    junk = b"x" * 10_000_000
    code, answer = post(url, junk)
    assert code == 413 and answer["message"] == "request body of 10000000 bytes: at most 20000 bytes (--max-bytes)"


def test_good_requests_decide_and_a_time_limit_stops_the_work(server):
    _, url, _ = server
    code, answer = post(url, split(ONE, seed=3))
    assert code == 200, answer
    (decision,) = answer["predictions"]
    assert decision["torque"] in (0, 1, 2) and decision["planned_steps"] == 4
    # the same episode start by records: the same decision (seed resets the planner)
    code, again = post(url, {"dataframe_records": [dict(zip(OBS, ONE[0], strict=True))], "params": {"seed": 3}})
    assert code == 200 and again["predictions"][0]["torque"] == decision["torque"]
    # the time limit (0.1 s) stops a 200-row request (≈ 5 ms a decision here) at a row boundary
    t0 = time.perf_counter()
    code, answer = post(url, split(ONE * 200, seed=4))
    assert code == 504 and answer["error_code"] == "DEADLINE_EXCEEDED", answer
    assert answer["message"].startswith("time limit passed after ") and time.perf_counter() - t0 < 2
    assert post(url, split(ONE, seed=3))[1]["predictions"][0]["torque"] == decision["torque"]


def test_sigterm_stops_the_server_within_seconds(server):
    proc, url, log = server
    assert post(url, split(ONE))[0] == 200
    t0 = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=10)
    assert time.monotonic() - t0 < 5, log.read_text()[-2000:]


def test_the_time_limit_stops_between_rows():
    """decide_rows stops at the first row boundary past the limit (the clock is a counter)."""
    import numpy as np

    from gne.serve.requests import RequestError, decide_rows

    ticks = iter(range(100))
    calls = []
    with pytest.raises(RequestError, match="time limit passed after 3 of 10 rows") as err:
        decide_rows(lambda s, d: calls.append(s) or {}, np.zeros((10, 2)), None, 2.5, lambda: next(ticks))
    assert err.value.status == 504 and len(calls) == 3


def test_the_model_carries_the_users_module(actor):
    import mlflow

    uri, actor_uri, project = actor
    local = mlflow.artifacts.download_artifacts(artifact_uri=actor_uri, tracking_uri=uri)
    assert (Path(local) / "code" / "plant_reward.py").read_text() == REWARD
