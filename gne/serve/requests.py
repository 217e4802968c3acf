"""The served actor's requests, checked before any planning: one line of reason per refusal.

A request is MLflow's JSON scoring protocol restricted to what the actor takes: the
observations by name (``dataframe_split``: ``{"columns": [...], "data": [[...], ...]}``,
or ``dataframe_records``: ``[{name: value, ...}, ...]``) and optional ``params``
(``deadline_ms``, ``seed``). Every observable exactly once, no other column, every value a
JSON number (a numeric string such as ``"0.5"`` is refused, as are booleans), finite and
within the system file's bounds; ``deadline_ms`` a positive number, ``seed`` an integer in
[0, 2**32). A refusal names what was wrong and never echoes the request: a value or a
name it quotes is cut to :data:`QUOTE` characters.

This module imports neither torch nor MLflow: it checks a request in microseconds.
"""
from __future__ import annotations

import dataclasses
import difflib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Optional

import numpy as np

from gne.errors import GneError

QUOTE = 40  # characters of a request's value or name a refusal quotes at most
PARAMS = ("deadline_ms", "seed")
INPUT_KEYS = ("dataframe_split", "dataframe_records")
SEED_END = 2**32  # numpy's seed range


class RequestError(GneError):
    """A request refused before any planning; ``status`` is its HTTP status."""

    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


@dataclass(frozen=True)
class Limits:
    """What one request may ask of the served actor (defaults: one plant, one request a step).

    Attributes:
        max_rows: observations per request.
        max_bytes: the request body's size.
        time_limit_s: seconds from a request's arrival to its last decision; the work stops
            at the first decision boundary past it.
    """

    max_rows: int = 100
    max_bytes: int = 1 << 20
    time_limit_s: float = 10.0

    def check(self) -> None:
        """Refuse limits that admit nothing."""
        for name, value in dataclasses.asdict(self).items():
            if not value > 0:
                raise RequestError(f"{name} must be > 0, got {value}")


def quote(value: Any) -> str:
    """``repr(value)``, cut to :data:`QUOTE` characters (a refusal never echoes a request)."""
    text = repr(value)
    return text if len(text) <= QUOTE else text[:QUOTE - 3] + "..."


def _names(values: Sequence[Any], at_most: int = 5) -> str:
    shown = [quote(v) for v in list(values)[:at_most]]
    more = f" and {len(values) - at_most} more" if len(values) > at_most else ""
    return f"[{', '.join(shown)}]{more}"


def _is_number(v: Any) -> bool:
    return isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))


def check_params(params: Any) -> dict[str, Any]:
    """The request's params, each checked.

    Args:
        params: the request's ``params`` (None: none).
    Returns:
        {"deadline_ms": float or None, "seed": int or None}.
    """
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise RequestError(f"params must be an object {{\"deadline_ms\": ..., \"seed\": ...}}, got a "
                           f"{type(params).__name__}")
    unknown = [k for k in params if k not in PARAMS]
    if unknown:
        close = difflib.get_close_matches(str(unknown[0]), PARAMS, n=1)
        mean = f" (did you mean {close[0]!r}?)" if close else ""
        raise RequestError(f"unknown param(s) {_names(unknown)}{mean}: the actor takes {list(PARAMS)}")
    out: dict[str, Any] = {"deadline_ms": None, "seed": None}
    deadline = params.get("deadline_ms")
    if deadline is not None:
        if not _is_number(deadline):
            raise RequestError(f"deadline_ms must be a number of milliseconds, got {quote(deadline)}")
        if not (math.isfinite(deadline) and deadline > 0):
            raise RequestError(f"deadline_ms must be > 0, got {quote(deadline)}")
        out["deadline_ms"] = float(deadline)
    seed = params.get("seed")
    if seed is not None:
        if isinstance(seed, float) and seed.is_integer():
            seed = int(seed)
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool):
            raise RequestError(f"seed must be an integer, got {quote(seed)}")
        if not 0 <= seed < SEED_END:
            raise RequestError(f"seed must be in [0, 2**32), got {quote(seed)}")
        out["seed"] = int(seed)
    return out


def _columns(columns: Any, names: list[str]) -> list[int]:
    """Each observable's position among the request's columns."""
    if not isinstance(columns, list) or not all(isinstance(c, str) for c in columns):
        raise RequestError(f"dataframe_split.columns must be a list of the observables' names {names}")
    unknown = [c for c in columns if c not in names]
    if unknown:
        raise RequestError(f"unknown column(s) {_names(unknown)}: the observables are {names}")
    repeated = sorted({c for c in columns if columns.count(c) > 1})
    if repeated:
        raise RequestError(f"column(s) {repeated} given twice")
    missing = [n for n in names if n not in columns]
    if missing:
        raise RequestError(f"missing observable(s) {missing} (every observable of {names}, by name)")
    return [columns.index(n) for n in names]


def _rows_split(split: Any, names: list[str], limits: Limits) -> list[list[Any]]:
    if not isinstance(split, dict):
        raise RequestError("dataframe_split must be an object {\"columns\": [...], \"data\": [[...], ...]}")
    unknown = [k for k in split if k not in ("columns", "data", "index")]
    if unknown:
        raise RequestError(f"unknown key(s) {_names(unknown)} in dataframe_split: it takes columns, data")
    order = _columns(split.get("columns"), names)
    data = split.get("data")
    if not isinstance(data, list):
        raise RequestError("dataframe_split.data must be a list of rows, one list of numbers per observation")
    _count(len(data), limits)
    rows = []
    for i, row in enumerate(data):
        if not isinstance(row, list):
            raise RequestError(f"row {i} must be a list of {len(names)} numbers, got a {type(row).__name__}")
        if len(row) != len(names):
            raise RequestError(f"row {i} has {len(row)} value(s) for {len(names)} column(s)")
        rows.append([row[j] for j in order])
    return rows


def _rows_records(records: Any, names: list[str], limits: Limits) -> list[list[Any]]:
    if not isinstance(records, list):
        raise RequestError("dataframe_records must be a list of objects {observable: value}")
    _count(len(records), limits)
    rows = []
    for i, rec in enumerate(records):
        if not isinstance(rec, dict):
            raise RequestError(f"record {i} must be an object {{observable: value}}, got a {type(rec).__name__}")
        unknown = [k for k in rec if k not in names]
        if unknown:
            raise RequestError(f"record {i}: unknown column(s) {_names(unknown)}: the observables are {names}")
        missing = [n for n in names if n not in rec]
        if missing:
            raise RequestError(f"record {i}: missing observable(s) {missing}")
        rows.append([rec[n] for n in names])
    return rows


def _count(rows: int, limits: Limits) -> None:
    if rows == 0:
        raise RequestError("no observation: a request holds at least one row")
    if rows > limits.max_rows:
        raise RequestError(f"{rows} rows: a request holds at most {limits.max_rows} (--max-rows)", status=413)


def check_observations(obs: np.ndarray, system: Any) -> np.ndarray:
    """Every value finite and within the system file's bounds.

    Args:
        obs: [rows, d_s] observations, in the system's order.
        system: the :class:`~gne.systems.spec.SystemConfig` (names and bounds).
    Returns:
        ``obs`` as float32 [rows, d_s].
    """
    names = system.obs_names
    bad = ~np.isfinite(obs)
    if bad.any():
        i, j = (int(v) for v in np.argwhere(bad)[0])
        raise RequestError(f"observation row {i} column {names[j]!r} is {obs[i, j]}: every observable "
                           "must be a finite number")
    for j, o in enumerate(system.observations):
        col = obs[:, j]
        out = np.zeros(len(col), bool)
        if o.low is not None:
            out |= col < o.low
        if o.high is not None:
            out |= col > o.high
        if out.any():
            i = int(np.flatnonzero(out)[0])
            raise RequestError(f"observation row {i} column {o.name!r} is {col[i]}, outside the declared "
                               f"bounds [{o.low}, {o.high}]")
    return obs.astype(np.float32)


def parse_request(body: Any, system: Any, limits: Limits = Limits()) -> tuple[np.ndarray, dict[str, Any]]:
    """A request's observations and params, or the one-line reason it is refused.

    Args:
        body: the decoded JSON body.
        system: the served actor's :class:`~gne.systems.spec.SystemConfig`.
        limits: the row limit.
    Returns:
        (observations float32 [rows, d_s] in the system's order, :func:`check_params`'s dict).
    Raises:
        RequestError: the reason, without the request's content.
    """
    names = system.obs_names
    if not isinstance(body, dict):
        raise RequestError(f"the body must be a JSON object {{\"dataframe_split\": ..., \"params\": ...}}, "
                           f"got a {type(body).__name__}")
    unknown = [k for k in body if k not in (*INPUT_KEYS, "params")]
    if unknown:
        named = " (the observables must be named: use dataframe_split)" if set(unknown) & {"inputs",
                                                                                          "instances"} else ""
        raise RequestError(f"unknown key(s) {_names(unknown)}{named}: a request takes one of "
                           f"{list(INPUT_KEYS)} and optionally params")
    given = [k for k in INPUT_KEYS if k in body]
    if len(given) != 1:
        raise RequestError(f"a request takes exactly one of {list(INPUT_KEYS)}, got {given or 'none'}")
    params = check_params(body.get("params"))
    if given[0] == "dataframe_split":
        rows = _rows_split(body["dataframe_split"], names, limits)
    else:
        rows = _rows_records(body["dataframe_records"], names, limits)
    for i, row in enumerate(rows):
        for j, v in enumerate(row):
            if not _is_number(v):
                raise RequestError(f"observation row {i} column {names[j]!r} is {quote(v)}: every observable "
                                   "must be a JSON number")
    try:
        obs = np.asarray(rows, dtype=np.float64)
    except OverflowError as err:  # an integer beyond float range
        raise RequestError(f"an observation is too large for a float: {err}") from None
    return check_observations(obs, system), params


def decode(raw: bytes, content_type: Optional[str]) -> Any:
    """The JSON body of a request.

    Args:
        raw: the body's bytes.
        content_type: its Content-Type header.
    Returns:
        the decoded JSON value; RequestError (415 for another media type) otherwise.
    """
    media, _, rest = (content_type or "").partition(";")
    if media.strip().lower() != "application/json":
        raise RequestError(f"Content-Type must be application/json, got {quote(media.strip())}", status=415)
    charset = rest.strip().lower()
    if charset and charset.replace(" ", "") not in ("charset=utf-8", "charset=\"utf-8\""):
        raise RequestError(f"the body must be UTF-8 JSON, got {quote(rest.strip())}", status=415)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise RequestError(f"the body is not UTF-8 (byte {err.start})") from None
    if not text.strip():
        raise RequestError("empty body: a request is a JSON object {\"dataframe_split\": ...}")
    try:
        return json.loads(text, parse_constant=_constant)
    except json.JSONDecodeError as err:
        raise RequestError(f"the body is not JSON: {err.msg} at line {err.lineno} column {err.colno}") from None
    except RecursionError:
        raise RequestError("the body is not JSON this actor reads: nested too deep") from None


def decide_rows(decide: Any, obs: np.ndarray, deadline: Optional[float], stop_at: Optional[float],
                clock: Any = None) -> list[dict[str, Any]]:
    """One decision per row, in order, stopped at the first row boundary past ``stop_at``.

    Args:
        decide: ``decide(s [d_s], deadline) -> dict`` (the Decider's).
        obs: [rows, d_s] observations.
        deadline: the planner's deadline (``time.perf_counter`` seconds) or None.
        stop_at: the request's time limit (``time.perf_counter`` seconds) or None.
        clock: the clock (``time.perf_counter``).
    Returns:
        the decisions; RequestError (504) when the limit passed before the last row.
    """
    import time

    clock = clock or time.perf_counter
    out = []
    for i, s in enumerate(obs):
        if stop_at is not None and clock() > stop_at:
            raise RequestError(f"time limit passed after {i} of {len(obs)} rows (--time-limit): the request is "
                               "stopped; the episode's planner has advanced by those rows", status=504)
        out.append(decide(s, deadline))
    return out


def _constant(name: str) -> float:
    # JSON has no NaN or Infinity; Python's reader takes them unless told
    raise RequestError(f"{name} is not JSON (every observable must be a finite number)")


__all__ = ["INPUT_KEYS", "Limits", "PARAMS", "RequestError", "check_observations", "check_params", "decide_rows",
           "decode", "parse_request", "quote"]
