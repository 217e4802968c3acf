"""Logged live tests (Parquet or CSV, one row a step) read into :class:`~gne.traces.Trace` s.

A log has one row per time step: the episode id, the step t, each observable s_t, each
action a_t and optionally the reward r_t = r(s_t, a_t, s_{t+1}); an episode of K rows gives
K observations and K − 1 transitions, so the last row's action and reward may be empty.
The columns a served actor adds to each decision (:data:`DECISION_COLUMNS`, and
``predicted_<observable>``) are read too, into the trace's ``info``: the next live test's log
is read as the plant wrote it.

Everything is validated before any work, and the first problem is raised as one line naming
the file, the row (1-based, as a spreadsheet counts data rows) and the column.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import pandas as pd

from gne.config import LOGGED
from gne.logfiles import DECISION_COLUMNS, PREDICTED, LogError, check_columns, content_hash, log_files
from gne.schemas.system import SystemConfig
from gne.traces import Trace

REWARD_RTOL, REWARD_ATOL = 1e-4, 1e-4


@dataclass
class Logs:
    """The validated logs: one trace per episode, in file then episode order."""

    traces: list[Trace]
    episodes: list[tuple[str, str]]  # (file name, episode id) of each trace
    files: list[str]
    rows: int
    sha256: str  # of the files' names and bytes, in sorted order

    @property
    def transitions(self) -> int:
        return sum(tr.T for tr in self.traces)


def _read(path: str) -> pd.DataFrame:
    try:
        if path.lower().endswith(".parquet"):
            return pd.read_parquet(path)
        return pd.read_csv(path)
    except Exception as err:  # noqa: BLE001 - any reader failure is the file's
        raise LogError(f"{path}: cannot be read: {type(err).__name__}: {str(err).splitlines()[0]}") from err


def _numeric(path: str, df: pd.DataFrame, col: str, rows: np.ndarray, allow_nan: bool = False) -> np.ndarray:
    """The column at ``rows`` as float64; a non-number, NaN or inf is refused at its row."""
    values = pd.to_numeric(df[col].iloc[rows], errors="coerce").to_numpy(dtype=np.float64)
    raw = df[col].iloc[rows]
    bad_type = np.flatnonzero(np.isnan(values) & raw.notna().to_numpy())
    if len(bad_type):
        r = rows[bad_type[0]]
        raise LogError(f"{path} row {r + 1} column {col!r}: {raw.iloc[bad_type[0]]!r} is not a number")
    bad = ~np.isfinite(values) if not allow_nan else np.isinf(values)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise LogError(f"{path} row {rows[i] + 1} column {col!r}: {values[i]} (every value must be finite)")
    return values


def _episode(path: str, df: pd.DataFrame, rows: np.ndarray, ep: str, cfg: SystemConfig,
             reward_fn: Optional[Callable]) -> Trace:
    """One episode's rows (file order) -> its trace, validated."""
    t = _numeric(path, df, cfg.t_column, rows)
    order = np.argsort(t, kind="stable")
    rows, t = rows[order], t[order]
    if len(rows) < 2:
        raise LogError(f"{path} row {rows[0] + 1} column {cfg.episode_column!r}: episode {ep!r} has "
                       f"{len(rows)} step; an episode needs at least 2 (one transition)")
    if t[0] != np.floor(t[0]):
        raise LogError(f"{path} row {rows[0] + 1} column {cfg.t_column!r}: t = {t[0]} is not an integer")
    step = np.diff(t)
    for k in np.flatnonzero(step != 1):
        what = "repeats" if step[k] == 0 else f"jumps from {t[k]:g} to {t[k + 1]:g}"
        raise LogError(f"{path} row {rows[k + 1] + 1} column {cfg.t_column!r}: t {what} in episode {ep!r} "
                       f"(steps must be consecutive)")
    obs = np.stack([_numeric(path, df, n, rows) for n in cfg.obs_names], -1).astype(np.float32)
    for j, o in enumerate(cfg.observations):
        out = np.zeros(len(obs), bool)
        if o.low is not None:
            out |= obs[:, j] < o.low
        if o.high is not None:
            out |= obs[:, j] > o.high
        if out.any():
            i = int(np.flatnonzero(out)[0])
            raise LogError(f"{path} row {rows[i] + 1} column {o.name!r}: {obs[i, j]} is outside the "
                           f"declared bounds [{o.low}, {o.high}]")
    acts = rows[:-1]  # the last row's action has no next observation: it may be empty
    a = cfg.actions
    cols = [_numeric(path, df, name, acts) for name in a.names]
    if a.n is not None:
        act = cols[0]
        bad = (act != np.floor(act)) | (act < 0) | (act >= a.n)
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise LogError(f"{path} row {acts[i] + 1} column {a.names[0]!r}: action {act[i]:g} is outside "
                           f"the declared space {{0, ..., {a.n - 1}}}")
        actions: np.ndarray = act.astype(np.int64)
    else:
        actions = np.stack(cols, -1).astype(np.float32)
        low, high = np.asarray(a.low), np.asarray(a.high)
        bad = (actions < low) | (actions > high)
        if bad.any():
            i, j = (int(v) for v in np.argwhere(bad)[0])
            raise LogError(f"{path} row {acts[i] + 1} column {a.names[j]!r}: action {actions[i, j]:g} is "
                           f"outside the declared box [{a.low[j]}, {a.high[j]}]")
    logged = (_numeric(path, df, cfg.reward_column, acts) if cfg.reward_column in df.columns else None)
    if reward_fn is not None:
        import torch  # the reward's own library: a log's other checks need none of it

        with torch.no_grad():
            r = reward_fn(torch.as_tensor(obs[:-1]), torch.as_tensor(actions), torch.as_tensor(obs[1:]))
        rewards = r.numpy().astype(np.float32)
        if logged is not None:
            off = ~np.isclose(logged, rewards, rtol=REWARD_RTOL, atol=REWARD_ATOL)
            if off.any():
                i = int(np.flatnonzero(off)[0])
                raise LogError(f"{path} row {acts[i] + 1} column {cfg.reward_column!r}: logged reward "
                               f"{logged[i]:.6g} disagrees with system.reward={cfg.reward} ({rewards[i]:.6g})")
    else:
        assert logged is not None, "reward: logged requires the reward column (checked above)"
        rewards = logged.astype(np.float32)
    info = {}
    for c in [*DECISION_COLUMNS, *(PREDICTED + n for n in cfg.obs_names)]:
        if c in df.columns:
            info[c] = _numeric(path, df, c, acts, allow_nan=True)
    return Trace(obs=obs, actions=actions, rewards=rewards, info=info)


def read_logs(pattern: str, cfg: SystemConfig, reward_fn: Optional[Callable] = None) -> Logs:
    """Read and validate every log of a system.

    Args:
        pattern: a file or a glob.
        cfg: the system file: the columns, the action space, the bounds.
        reward_fn: the system's reward (None when it is ``logged``): it gives each trace's
            rewards and, where the log has a reward column, must agree with it.
    Returns:
        the validated :class:`Logs`; :class:`LogError` names the file, row and column of
        the first problem.
    """
    if cfg.reward != LOGGED and reward_fn is None:
        raise ValueError(f"system {cfg.name!r} has a reward function: pass it as reward_fn")
    files = log_files(pattern)
    traces: list[Trace] = []
    episodes: list[tuple[str, str]] = []
    rows = 0
    for path in files:
        df = _read(path)
        check_columns(path, [str(c) for c in df.columns], cfg)
        if df.empty:
            raise LogError(f"{path}: no rows")
        rows += len(df)
        ids = df[cfg.episode_column]
        missing = np.flatnonzero(ids.isna().to_numpy())
        if len(missing):
            raise LogError(f"{path} row {missing[0] + 1} column {cfg.episode_column!r}: empty episode id")
        keys = ids.astype(str).to_numpy()
        for ep in dict.fromkeys(keys):  # first-appearance order
            traces.append(_episode(path, df, np.flatnonzero(keys == ep), ep, cfg, reward_fn))
            episodes.append((Path(path).name, ep))
    return Logs(traces=traces, episodes=episodes, files=files, rows=rows, sha256=content_hash(files))


def write_log(path: str, trace: Trace, cfg: SystemConfig, episode: str = "0") -> None:
    """A trace as a log file, the inverse of :func:`read_logs`.

    Args:
        path: the file (``.parquet`` or ``.csv``).
        trace: the episode.
        cfg: the system file (column names).
        episode: the episode id written in every row.
    """
    T = trace.T
    data: dict[str, object] = {cfg.episode_column: [episode] * (T + 1), cfg.t_column: np.arange(T + 1)}
    for j, n in enumerate(cfg.obs_names):
        data[n] = trace.obs[:, j]
    acts = np.asarray(trace.actions, dtype=np.float64).reshape(T, -1)
    for j, n in enumerate(cfg.actions.names):
        data[n] = np.r_[acts[:, j], np.nan]
    data[cfg.reward_column] = np.r_[trace.rewards.astype(np.float64), np.nan]
    df = pd.DataFrame(data)
    if path.lower().endswith(".parquet"):
        df.to_parquet(path, index=False)
    else:
        df.to_csv(path, index=False)


__all__ = ["DECISION_COLUMNS", "LogError", "Logs", "PREDICTED", "content_hash", "log_files", "read_logs",
           "write_log"]
