"""``make ui`` (``python -m gne.report.ui``): the MLflow UI over the default store, with the
run archive restored into it first and each paper artifact's rows as summary runs, so a
fresh clone opens on the tables.

The archived runs the store lacks are restored (:func:`gne.store.archive.restore`; none
twice, a progress line every 25), each committed artifact's rows are written as summary
runs in ``gne/<artifact>`` (:func:`gne.report.summary.publish_all`), the UI's address of
every experiment is printed, Table 1's last (the landing: its runs table in MLflow's model
training view), then ``mlflow ui`` serves the store on 127.0.0.1 only (no authentication:
anyone on this machine can read and write the store through it; ``--host 0.0.0.0`` exposes
it to the network). Ctrl-C stops it.

    python -m gne.report.ui                      # http://127.0.0.1:5000
    python -m gne.report.ui --port 5001 --no-archive
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path
from typing import Optional, Sequence
from urllib.parse import quote

from gne.report import summary
from gne.store import archive as run_archive
from gne.store import resolve_uri, safe_uri, store_client
from gne.store.display import ARTIFACT_KIND, BASE_EXPERIMENT, KIND_TAG

# MLflow 3 opens an experiment in its GenAI view unless the address asks for model training
ML_VIEW = "workflowType=machine_learning"
# the runs table sorted by MAR, best first (its column shows after Columns → mar)
RUNS_VIEW = "runs?" + ML_VIEW + "&orderByKey=" + quote("metrics.`mar`") + "&orderByAsc=false"


def experiment_urls(uri: str, base: str) -> list[tuple[str, str]]:
    """(experiment name, the UI's address of its runs table) for each experiment of the
    store, by name; an artifact's experiment (:mod:`gne.report.summary`) opens its shared
    view (every row, sorted by MAR, the chart view filtered to the learning curves).

    Args:
        uri: the store.
        base: the UI's root address (``http://127.0.0.1:5000``).

    Returns:
        The pairs, per-system experiments and artifacts alike, by name.
    """
    client = store_client(uri)
    exps = sorted((e for e in client.search_experiments() if e.name != "Default"), key=lambda e: e.name)
    out = []
    for e in exps:
        view = (f"runs?{ML_VIEW}&viewStateShareKey={summary.VIEW_KEY}" if e.tags.get(KIND_TAG) == ARTIFACT_KIND
                else RUNS_VIEW)
        out.append((e.name, f"{base}/#/experiments/{e.experiment_id}/{view}"))
    return out


def landing(urls: Sequence[tuple[str, str]], experiment: str = BASE_EXPERIMENT) -> Optional[str]:
    """The address the UI opens on: Table 1's experiment of summary runs, else the first."""
    wanted = summary.experiment_name(experiment, summary.FIRST)
    return next((u for name, u in urls if name == wanted), urls[0][1] if urls else None)


def mlflow_ui(uri: str, host: str, port: int) -> list[str]:
    """The ``mlflow ui`` command line that serves the store at ``uri``."""
    exe = Path(sys.executable).with_name("mlflow")
    head = [str(exe)] if exe.exists() else [sys.executable, "-m", "mlflow"]
    return [*head, "ui", "--backend-store-uri", uri, "--host", host, "--port", str(port)]


def prepare(uri: str, archive: Optional[Path], base: str) -> list[tuple[str, str]]:
    """Restore the archive's runs the store lacks (unless ``archive`` is None), write the
    committed artifacts' summary runs and return :func:`experiment_urls`; prints what it
    did, the landing address last."""
    if archive is not None:
        t0 = time.perf_counter()
        print(f"restoring the run archive {archive} (a fresh store: a few minutes)", flush=True)
        n = run_archive.restore(uri, archive, lambda line: print(line, flush=True))
        print(f"restored {n} run(s) from the archive ({time.perf_counter() - t0:.0f} s)" if n else
              f"the store already holds the archive's runs ({archive})", flush=True)
        summary.publish_all(uri, archive.parent / "results", BASE_EXPERIMENT, lambda line: print(line, flush=True))
    urls = experiment_urls(uri, base)
    for name, url in urls:
        print(f"  {name}: {url}")
    if (first := landing(urls)) is not None:
        print(f"open {first}", flush=True)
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
