# ruff: noqa: F811 (the served fixtures are imported by name)
"""Generated bad input (hypothesis, derandomized: the same inputs on every run) over the
served actor's HTTP endpoint and the log reader: each refused with one line, never echoed,
nothing written to the store."""
from __future__ import annotations

import hashlib
import json
import math
import sys
from pathlib import Path

import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from served import actor, post, server  # noqa: E402,F401
from test_campaign import OBS, SMALL, fit_config, write_random_logs  # noqa: E402

HTTP_EXAMPLES, LOG_EXAMPLES = 300, 150
GOOD = [1.0, 0.0, 1.0, 0.0, 0.0, 0.0]
SETTINGS = dict(derandomize=True, database=None, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

json_values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False)
                           | st.text(max_size=20), lambda kids: st.lists(kids, max_size=4)
                           | st.dictionaries(st.text(max_size=10), kids, max_size=4), max_leaves=12)
not_a_number = (st.text(max_size=8) | st.booleans() | st.none() | st.lists(st.floats(), max_size=2)
                | st.sampled_from(["0.5", "1", "nan", "inf"]))
out_of_bounds = st.floats(min_value=1.0001, max_value=1e6) | st.floats(min_value=-1e6, max_value=-1.0001)


@st.composite
def bad_requests(draw):
    """A request body that must be refused: (bytes, kind)."""
    kind = draw(st.sampled_from(["json", "value", "bounds", "columns", "width", "params", "bytes", "keys"]))
    row = list(GOOD)
    body: object = {"dataframe_split": {"columns": list(OBS), "data": [row]}}
    if kind == "json":  # any JSON at all, never a request of six named observables
        body = draw(json_values)
    elif kind == "value":
        row[draw(st.integers(0, 5))] = draw(not_a_number)
    elif kind == "bounds":
        row[draw(st.integers(0, 3))] = draw(out_of_bounds)  # cos / sin lie in [-1, 1]
    elif kind == "columns":
        cols = draw(st.lists(st.text(max_size=8) | st.sampled_from(OBS), min_size=0, max_size=8))
        if sorted(cols) == sorted(OBS):
            cols = cols[:-1]
        body["dataframe_split"] = {"columns": cols, "data": [row[:len(cols)]]}
    elif kind == "width":
        n = draw(st.integers(0, 12).filter(lambda k: k != 6))
        body["dataframe_split"]["data"] = [(row * 2)[:n]]
    elif kind == "params":
        key = draw(st.sampled_from(["deadline_ms", "seed"]) | st.text(min_size=1, max_size=12))
        value = draw(json_values)
        if key == "deadline_ms" and isinstance(value, (int, float)) and not isinstance(value, bool) and value > 0:
            value = -abs(value) - 1
        if key == "seed" and isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2**32:
            value = -value - 1
        if key == "deadline_ms" and value is None or key == "seed" and value is None:
            value = "none"
        body["params"] = {key: value}
    elif kind == "keys":
        body[draw(st.text(min_size=1, max_size=12).filter(lambda k: k != "params"))] = draw(json_values)
    if kind == "bytes":
        return draw(st.binary(max_size=200)).replace(b"{", b""), kind  # no JSON object
    return json.dumps(body).encode(), kind


def test_generated_bad_requests_are_each_one_line(server, actor):
    _, url, _ = server
    uri, _, project = actor
    store = project / "mlflow.db"
    before = hashlib.sha256(store.read_bytes()).hexdigest()
    seen: list[str] = []

    @settings(max_examples=HTTP_EXAMPLES, **SETTINGS)
    @given(bad_requests())
    def refused(case):
        raw, kind = case
        code, answer = post(url, raw)
        assert code in (400, 413, 415), (kind, raw[:200], code, answer)
        message = answer["message"]
        assert "\n" not in message and len(message) < 400, (kind, message)
        if len(raw) > 80:
            assert raw.decode("utf-8", "replace") not in message  # never echoed
        seen.append(kind)

    refused()
    assert len(seen) >= HTTP_EXAMPLES and set(seen) >= {"json", "value", "bounds", "columns", "params"}
    assert hashlib.sha256(store.read_bytes()).hexdigest() == before  # serving writes nothing


@pytest.fixture(scope="module")
def good_log(tmp_path_factory):
    folder = tmp_path_factory.mktemp("logs")
    write_random_logs(folder, 2, 12)
    import pandas as pd

    return pd.concat([pd.read_parquet(folder / f"live{e}.parquet") for e in range(2)], ignore_index=True)


@st.composite
def bad_logs(draw, n_rows: int):
    """(mutation, row, column, value) that spoils a good log."""
    kind = draw(st.sampled_from(["value", "action", "drop", "add", "t", "episode"]))
    # not an episode's last row (12, 25): its action is never played, the reader ignores it
    row = draw(st.integers(0, n_rows - 2).filter(lambda r: r % 13 != 12))
    col = draw(st.sampled_from(OBS))
    value = draw(st.sampled_from([math.nan, math.inf, -math.inf, "abc", ""]) | out_of_bounds
                 if kind == "value" else st.sampled_from([3, 7, -1, 1.5, "x"]))
    return kind, row, col, value


def test_generated_bad_logs_are_each_one_line_and_nothing_is_recorded(good_log, tmp_path):
    from gne.fitting import fit
    from gne.logs import LogError

    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    path = tmp_path / "live.csv"
    cfg = fit_config(f"logs={path}", f"tracking.uri={uri}", *SMALL)
    count = []

    @settings(max_examples=LOG_EXAMPLES, **SETTINGS)
    @given(bad_logs(len(good_log)))
    def refused(case):
        kind, row, col, value = case
        df = good_log.copy().astype({c: object for c in OBS + ["torque"]})
        if kind == "value":
            if col in ("cos1", "sin1", "cos2", "sin2") or not isinstance(value, float) or not math.isfinite(value):
                df.loc[row, col] = value
            else:  # dtheta's bounds are ±4π / ±9π: far out of them
                df.loc[row, col] = 1e6
        elif kind == "action":
            df.loc[row, "torque"] = value
        elif kind == "drop":
            df = df.drop(columns=col)
        elif kind == "add":
            df[f"{col}_extra"] = 0.0
        elif kind == "t":
            df.loc[row + 1, "t"] = df.loc[row, "t"]  # a repeat
        else:  # an episode of one step
            df.loc[len(df)] = df.iloc[row]
            df.loc[len(df) - 1, ["episode", "t"]] = ["lonely", 0]
        df.to_csv(path, index=False)
        with pytest.raises(LogError) as err:
            fit(cfg)
        assert "\n" not in str(err.value) and str(err.value).startswith(str(path)), str(err.value)
        count.append(kind)

    refused()
    assert len(count) == LOG_EXAMPLES and not (tmp_path / "mlflow.db").exists()
