"""An actor served on this machine, for a try before the live test.

``python -m gne.serve.http -m runs:/<id>/actor`` (every request checked by gne, its work
bounded), or MLflow's own ``mlflow models serve -m runs:/<id>/actor --env-manager local``
(``server="mlflow"``), on 127.0.0.1 (nothing else can reach it; neither server has
authentication), started in its own process group so that :func:`stop` ends it and its
workers together.
"""
from __future__ import annotations

import os
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from typing import Optional

HOST = "127.0.0.1"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return int(s.getsockname()[1])


def serve(actor_uri: str, tracking_uri: str, log: Path, port: Optional[int] = None,
          timeout: float = 240.0, server: str = "gne", extra: tuple[str, ...] = ()) -> tuple[subprocess.Popen, str]:
    """Start a server of ``actor_uri`` and wait until it answers ``/ping``.

    Args:
        actor_uri: ``runs:/<run_id>/actor`` (or a registered ``models:/<name>/<version>``).
        tracking_uri: the store that holds it.
        log: the server's output goes there.
        port: on 127.0.0.1; None: a free one.
        timeout: seconds to wait for the first answer.
        server: ``gne`` (:mod:`gne.serve.http`) or ``mlflow`` (``mlflow models serve``).
        extra: more options of the server (``--max-rows 10`` ...).
    Returns:
        (the server's process, its ``/invocations`` URL).
    Raises:
        RuntimeError: the server exited or did not answer within ``timeout`` (with its log's tail).
    """
    port = port or _free_port()
    env = {**os.environ, "MLFLOW_TRACKING_URI": tracking_uri,  # mlflow's own CLI finds the venv's python
           "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    with log.open("w") as out:
        cmd = ([sys.executable, "-m", "gne.serve.http", "-m", actor_uri] if server == "gne" else
               [sys.executable, "-m", "mlflow", "models", "serve", "-m", actor_uri, "--env-manager", "local",
                "-w", "1"])
        proc = subprocess.Popen([*cmd, "-h", HOST, "-p", str(port), *extra],
                                env=env, stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"{cmd[2]} exited ({proc.returncode}): {log.read_text()[-2000:]}")
        try:
            urllib.request.urlopen(f"http://{HOST}:{port}/ping", timeout=2).close()
            return proc, f"http://{HOST}:{port}/invocations"
        except (urllib.error.URLError, ConnectionError, TimeoutError):
            time.sleep(1)
    stop(proc)
    raise RuntimeError(f"{cmd[2]} did not answer in {timeout:.0f} s: {log.read_text()[-2000:]}")


def stop(proc: subprocess.Popen) -> None:
    """End the server and its workers (SIGTERM, then SIGKILL after 20 s)."""
    if proc.poll() is None:
        os.killpg(proc.pid, 15)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, 9)
            proc.wait()
