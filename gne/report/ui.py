"""``make ui`` (``python -m gne.report.ui``): the MLflow UI over the default store, with the
run archive restored into it first, so a fresh clone opens on the runs behind the tables.

The archived runs the store lacks are restored (:func:`gne.store.archive.restore`; none
twice), the UI's address for each system's experiment is printed, then ``mlflow ui``
serves the store on 127.0.0.1 only (no authentication: anyone on this machine can read
and write the store through it; ``--host 0.0.0.0`` exposes it to the network). Ctrl-C stops it.

    python -m gne.report.ui                      # http://127.0.0.1:5000
    python -m gne.report.ui --port 5001 --no-archive
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Optional, Sequence
from urllib.parse import quote

from gne.store import archive as run_archive
from gne.store import resolve_uri, safe_uri, store_client

# the runs table sorted by MAR, best first (its column shows after Columns → mar)
RUNS_VIEW = "runs?orderByKey=" + quote("metrics.`mar`") + "&orderByAsc=false"


def experiment_urls(uri: str, base: str) -> list[tuple[str, str]]:
    """(experiment name, the UI's address of its runs table) for each experiment of the
    store, by name; ``base`` is the UI's root address (``http://127.0.0.1:5000``)."""
    client = store_client(uri)
    exps = sorted((e for e in client.search_experiments() if e.name != "Default"), key=lambda e: e.name)
    return [(e.name, f"{base}/#/experiments/{e.experiment_id}/{RUNS_VIEW}") for e in exps]


def mlflow_ui(uri: str, host: str, port: int) -> list[str]:
    """The ``mlflow ui`` command line that serves the store at ``uri``."""
    exe = Path(sys.executable).with_name("mlflow")
    head = [str(exe)] if exe.exists() else [sys.executable, "-m", "mlflow"]
    return [*head, "ui", "--backend-store-uri", uri, "--host", host, "--port", str(port)]


def prepare(uri: str, archive: Optional[Path], base: str) -> list[tuple[str, str]]:
    """Restore the archive's runs the store lacks (unless ``archive`` is None) and return
    :func:`experiment_urls`; prints what it did."""
    if archive is not None:
        n = run_archive.restore(uri, archive)
        print(f"restored {n} run(s) from the archive {archive}" if n else
              f"the store already holds the archive's runs ({archive})", flush=True)
    urls = experiment_urls(uri, base)
    for name, url in urls:
        print(f"  {name}: {url}")
    return urls


def parse_args(argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m gne.report.ui", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--uri", default=None, help="MLflow tracking URI (default: sqlite mlflow.db at the project root)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1: this machine only)")
    p.add_argument("--port", type=int, default=5000, help="port (default 5000)")
    p.add_argument("--archive", type=Path, default=None, help="the run archive (default experiments/runs)")
    p.add_argument("--no-archive", action="store_true", help="serve the store as it is, restore nothing")
    p.add_argument("--no-serve", action="store_true", help="restore and print the addresses; start no UI")
    return p.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    a = parse_args(argv)
    uri = resolve_uri(a.uri)
    base = f"http://{a.host}:{a.port}"
    print(f"store {safe_uri(uri)}", flush=True)
    prepare(uri, None if a.no_archive else (a.archive or run_archive.default_dir()), base)
    if a.no_serve:
        return 0
    cmd = mlflow_ui(uri, a.host, a.port)
    print(f"serving {base} (stop with Ctrl-C): {' '.join(cmd[1:])}", flush=True)
    os.execv(cmd[0], cmd)  # the UI in this process: Ctrl-C and a kill by pid stop it
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
