"""The served actor over HTTP (``python -m gne.serve.http``) as a production endpoint: every
bad request one line of gne's reason before any planning, bounded work, SIGTERM obeyed, and
the model's own code packaged with it (served from a folder outside the project)."""
# ruff: noqa: F811 (the served fixtures are imported by name)
from __future__ import annotations

import signal
import sys
import threading
import time
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
from served import REWARD, actor, post, serve_actor, server, split  # noqa: E402,F401
from test_campaign import OBS  # noqa: E402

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


def test_sigterm_stops_the_server_within_seconds_mid_request(actor, tmp_path):
    """SIGTERM while a long request plans (2000 rows, seconds of work under a 60 s limit): the
    request stops at its next row and the server exits within a few seconds."""
    proc, url, log = serve_actor(actor, tmp_path, "--max-rows", "2000", "--max-bytes", "1000000",
                                 "--time-limit", "60")
    try:
        assert post(url, split(ONE))[0] == 200
        answers = []
        client = threading.Thread(target=lambda: answers.append(post(url, split(ONE * 2000, seed=1))))
        client.start()
        time.sleep(1.0)  # the request is planning
        assert not answers
        t0 = time.monotonic()
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=15)
        took = time.monotonic() - t0
        client.join(timeout=15)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert took < 5, log.read_text()[-2000:]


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
