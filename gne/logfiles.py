"""The files of ``logs=`` and their columns: found and checked with the standard library
alone, so that ``gne.fit`` refuses a missing file or column before pandas, torch or MLflow
load (:func:`check_logs`); reading the rows is :mod:`gne.logs`'.
"""
from __future__ import annotations

import csv
import glob
import hashlib
import os
from pathlib import Path

from gne.config import LOGGED
from gne.errors import GneError
from gne.schemas.system import SystemConfig

# what a served actor returns for each decision (gne.serve), logged by the plant beside it
DECISION_COLUMNS = ("winner_param", "predicted_return", "deadline_hit", "planned_steps", "decision_ms")
PREDICTED = "predicted_"  # + observable name: the model's predicted next observation


class LogError(GneError, ValueError):
    """A log file that cannot be used, named with its row and column."""


def log_files(pattern: str) -> list[str]:
    """The files of ``logs=``.

    Args:
        pattern: a file or a glob (``**`` recursive).
    Returns:
        the files, sorted; LogError when none matches or one is not .parquet / .csv.
    """
    files = sorted(glob.glob(os.path.expanduser(pattern), recursive=True)) or (
        [pattern] if Path(pattern).is_file() else [])
    if not files:
        raise LogError(f"logs={pattern!r}: no file matches")
    for f in files:
        if Path(f).suffix.lower() not in (".parquet", ".csv"):
            raise LogError(f"{f}: not a .parquet or .csv file")
    return files


def content_hash(files: list[str]) -> str:
    """The logs' identity in the run (tag ``gne.logs_sha256``).

    Args:
        files: the log files.
    Returns:
        the hex SHA-256 of their names and bytes, in sorted order.
    """
    h = hashlib.sha256()
    for f in sorted(files):
        h.update(Path(f).name.encode() + b"\0")
        h.update(Path(f).read_bytes())
    return h.hexdigest()


def check_columns(path: str, cols: list[str], cfg: SystemConfig) -> None:
    """Refuse a log whose columns are not the system's.

    Args:
        path: the file, for the message.
        cols: its columns, in order.
        cfg: the system file.
    Raises:
        LogError: the first column missing, or one that no system's log has.
    """
    needed = [cfg.episode_column, cfg.t_column, *cfg.obs_names, *cfg.actions.names]
    if cfg.reward == LOGGED:
        needed.append(cfg.reward_column)
    for c in needed:
        if c not in cols:
            raise LogError(f"{path}: missing column {c!r} (the columns are {cols})")
    known = {*needed, cfg.reward_column, *DECISION_COLUMNS, *(PREDICTED + n for n in cfg.obs_names)}
    for c in cols:
        if c not in known:
            raise LogError(f"{path}: unknown column {c!r} (system {cfg.name!r} logs {needed}, "
                           f"optionally {cfg.reward_column!r} and the decision columns)")


def _csv_header(path: str) -> list[str]:
    """A CSV's first row, as pandas reads its column names (a UTF-8 byte-order mark dropped)."""
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            return next(csv.reader(f), [])
    except (OSError, UnicodeDecodeError, csv.Error) as err:
        raise LogError(f"{path}: cannot be read: {type(err).__name__}: {str(err).splitlines()[0]}") from err


def check_logs(pattern: str, cfg: SystemConfig) -> None:
    """What can be refused of the logs before the libraries that read their rows load: the
    files, and each CSV's columns (a Parquet file's are checked as it is read; so are all of
    them again, rows included, by :func:`gne.logs.read_logs`).

    Args:
        pattern: a file or a glob.
        cfg: the system file.
    Raises:
        LogError: naming the file and the column.
    """
    for path in log_files(pattern):
        if path.lower().endswith(".csv"):
            check_columns(path, _csv_header(path), cfg)
