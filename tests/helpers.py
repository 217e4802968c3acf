"""What several test modules share: a free loopback port, ``python -m gne.run`` (or another
script) as a real process, the runs of an MLflow store, and the pytest-xdist groups of the
tests that cannot share the machine."""
from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path
from typing import Optional

import numpy as np
import pytest
from mlflow.tracking import MlflowClient

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable

# `make test` / `make test-slow` run a pytest-xdist worker per core with --dist loadgroup: the
# tests of one group run on one worker, one after another, never beside each other. One group
# a test (two marks would make a third group of their own).
# PostgreSQL and Slurm, installed by apt (one dpkg at a time) when missing; one Slurm a host
SERVICES = pytest.mark.xdist_group("services")
# processes killed or stopped mid-run and sweeps of several workers: waits bounded in time, and
# a server restarted on the port it had
PROCESSES = pytest.mark.xdist_group("processes")
# the repository's own folders: report sweeps under multirun/report/<second>/<table>-<row>
# (two in one second would share one), experiments/results read whole or written
REPO = pytest.mark.xdist_group("repo")


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on (the OS picks it).

    Returns:
        The port number.
    """
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def gne(*args: str, script: Optional[Path] = None, env: Optional[dict] = None, timeout: float = 300,
        popen: bool = False):
    """``python -m gne.run *args`` (or ``python script *args``) from the project root, headless.

    Args:
        args: the command line's overrides and flags (``-m`` for a multirun).
        script: a Hydra app to run instead of ``gne.run`` (e.g. tests/sweep_app/app.py).
        env: variables added to this process's environment.
        timeout: seconds before the finished-process form gives up (not used with ``popen``).
        popen: start it and return at once, its stdout and stderr piped.

    Returns:
        The ``subprocess.CompletedProcess`` (text output captured), or the running
        ``subprocess.Popen`` with ``popen``.
    """
    cmd = [PY, *([str(script)] if script else ["-m", "gne.run"]), *args]
    env = dict(os.environ, MUJOCO_GL="disable", **(env or {}))
    if popen:
        return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)


def store_runs(uri: str, experiment: str = "gne"):
    """Every run of ``experiment`` in the store at ``uri``.

    Args:
        uri: the MLflow tracking URI.
        experiment: the experiment's name.

    Returns:
        ``(client, runs)``: an MlflowClient on ``uri`` and the runs (empty when the
        experiment does not exist).
    """
    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    return client, ([] if exp is None else client.search_runs([exp.experiment_id], max_results=1000))


def linear_system(n, seed=0):
    """s' = A s + B onehot(a) + small noise: a known system for the model to learn."""
    rng = np.random.default_rng(seed)
    A = np.array([[0.9, 0.1], [-0.2, 0.95]], dtype=np.float32)
    B = np.array([[0.0, 0.5], [-0.5, 0.0], [0.3, 0.3]], dtype=np.float32)
    s = rng.normal(size=(n, 2)).astype(np.float32)
    a = rng.integers(3, size=n)
    s2 = s @ A.T + B[a] + 0.01 * rng.normal(size=(n, 2)).astype(np.float32)
    return s, a, s2
