"""Whether two checkouts give every agent of Tables 1 and 6 the same numbers: each row of
``experiments/table1.py`` and ``experiments/table6.py`` (as the checkout itself defines it)
run at ``budget=smoke seed=0`` by that checkout's ``python -m gne.run``, one process at a
time, and its per-episode ``mean_reward`` sequence compared row by row.

usage:
    nice -n 5 .venv/bin/python bench/check_same_numbers.py run <checkout> --out base.json
    nice -n 5 .venv/bin/python bench/check_same_numbers.py run . --out head.json
    .venv/bin/python bench/check_same_numbers.py compare base.json head.json

``run`` writes, per row (``<table>/<label>``): its overrides, config hash, agent name, status,
seconds and the ``mean_reward`` of episodes 0..N; a run past ``--timeout`` seconds is stopped
and recorded as slow. ``--extra`` appends the same overrides to every row of both checkouts
(e.g. ``guide.steps_per_episode=2000`` for the guides' schedules, which a smoke budget keeps).
Each checkout runs with its own ``.venv`` (or ``--python``) and the sqlite store of a
temporary folder, so nothing of the project's store is touched.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

TABLES = ("table1", "table6")
ROWS_SCRIPT = """
import json
from importlib import import_module
out = []
for table in {tables!r}:
    for row in import_module(f"experiments.{{table}}").EXPERIMENT.rows:
        out.append({{"table": table, "label": row.label, "env": row.env,
                     "overrides": list(row.overrides), "gpu": bool(getattr(row, "gpu", False))}})
print(json.dumps(out))
"""


def rows_of(checkout: Path, python: str, tables: tuple[str, ...]) -> list[dict[str, Any]]:
    """The rows of ``tables`` as the checkout defines them (its own experiments/ and gne/).

    Args:
        checkout: the checkout's root.
        python: the interpreter to read them with.
        tables: the experiment modules' names.
    Returns:
        one dict per row: table, label, env, overrides, gpu.
    """
    out = subprocess.run([python, "-c", ROWS_SCRIPT.format(tables=tables)], cwd=checkout,
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def read_run(uri: str, experiment: str) -> dict[str, Any]:
    """The one run of ``experiment`` in the store: status, tags that name it, mean_reward per episode."""
    from mlflow.tracking import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name(experiment)
    runs = [] if exp is None else client.search_runs([exp.experiment_id])
    if len(runs) != 1:
        return {"status": f"{len(runs)} runs recorded"}
    run = runs[0]
    last: dict[int, float] = {}
    for m in sorted(client.get_metric_history(run.info.run_id, "mean_reward"), key=lambda m: m.timestamp):
        last[m.step] = m.value  # the last value logged at each episode
    return {"status": run.info.status, "agent": run.data.tags.get("gne.agent"),
            "config_hash": run.data.tags.get("gne.config_hash"),
            "mean_reward": [last[k] for k in sorted(last)]}


def run_rows(checkout: Path, python: str, tables: tuple[str, ...], timeout: float,
             extra: list[str], only: list[str] | None = None) -> dict[str, Any]:
    """Every row of ``tables`` run by the checkout, one process at a time.

    Args:
        checkout: the checkout's root.
        python: its interpreter.
        tables: the experiment modules' names.
        timeout: seconds a row may run before it is stopped (recorded ``slow``).
        extra: overrides appended to every row's.
        only: the rows to run (``<table>/<label>``; None: all).
    Returns:
        ``{"checkout", "commit", "extra", "rows": {"<table>/<label>": result}}``.
    """
    commit = subprocess.run(["git", "-C", str(checkout), "rev-parse", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    results: dict[str, Any] = {}
    env = dict(os.environ, MUJOCO_GL="disable")
    with tempfile.TemporaryDirectory(prefix="gne-same-numbers-") as tmp:
        uri = f"sqlite:///{Path(tmp) / 'mlflow.db'}"
        for i, row in enumerate(rows_of(checkout, python, tables)):
            key = f"{row['table']}/{row['label']}"
            if only is not None and key not in only:
                continue
            if row["gpu"]:
                results[key] = {"status": "skipped: a GPU row (its n is 100 000 rollouts a decision)",
                                "overrides": row["overrides"]}
                print(f"{key}: skipped (GPU row)", flush=True)
                continue
            experiment = f"row{i}"
            cmd = [python, "-m", "gne.run", f"env={row['env']}", *row["overrides"], "budget=smoke",
                   "seed=0", f"tracking.uri={uri}", f"tracking.experiment={experiment}",
                   "progress=false", *extra]
            t0 = time.perf_counter()
            try:
                proc = subprocess.run(cmd, cwd=checkout, env=env, capture_output=True, text=True,
                                      timeout=timeout)
                res = read_run(uri, experiment)
                if proc.returncode != 0:
                    res["status"] = f"exit {proc.returncode}: {proc.stderr.strip().splitlines()[-1:]}"
            except subprocess.TimeoutExpired:
                res = {"status": f"slow: stopped after {timeout:.0f} s"}
            res.update(overrides=row["overrides"], seconds=round(time.perf_counter() - t0, 1))
            results[key] = res
            print(f"{key}: {res['status']} in {res['seconds']} s {res.get('mean_reward', '')}", flush=True)
    return {"checkout": str(checkout), "commit": commit, "extra": extra, "rows": results}


def compare(a: dict[str, Any], b: dict[str, Any]) -> int:
    """Print each row: identical, differing (both sequences), or not compared (why).

    Returns:
        the number of rows that differ.
    """
    print(f"A: {a['commit'][:7]} {a['extra']}  B: {b['commit'][:7]} {b['extra']}")
    differ = same = 0
    for key in list(dict.fromkeys([*a["rows"], *b["rows"]])):
        ra, rb = a["rows"].get(key, {}), b["rows"].get(key, {})
        sa, sb = ra.get("mean_reward"), rb.get("mean_reward")
        if ra.get("status") != "FINISHED" or rb.get("status") != "FINISHED" or sa is None or sb is None:
            print(f"not compared  {key}: A {ra.get('status', 'absent')}; B {rb.get('status', 'absent')}")
            continue
        hashes = "same config hash" if ra.get("config_hash") == rb.get("config_hash") else \
            f"config hash {ra.get('config_hash')} -> {rb.get('config_hash')}"
        if sa == sb:
            same += 1
            print(f"identical     {key} ({len(sa)} episodes, {hashes})")
        else:
            differ += 1
            print(f"DIFFERENT     {key} ({hashes})\n  A {sa}\n  B {sb}")
    print(f"{same} identical, {differ} different")
    return differ


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring); returns the exit status."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run every row in a checkout")
    r.add_argument("checkout", type=Path)
    r.add_argument("--out", type=Path, required=True)
    r.add_argument("--python", default=None, help="interpreter (default: <checkout>/.venv/bin/python)")
    r.add_argument("--tables", default=",".join(TABLES))
    r.add_argument("--timeout", type=float, default=180.0, help="seconds a row may run")
    r.add_argument("--extra", nargs="*", default=[], help="overrides appended to every row")
    r.add_argument("--only", nargs="*", default=None, help="run only these rows (<table>/<label>)")
    c = sub.add_parser("compare", help="compare two run outputs row by row")
    c.add_argument("a", type=Path)
    c.add_argument("b", type=Path)
    args = p.parse_args(argv)
    if args.cmd == "run":
        checkout = args.checkout.resolve()
        python = args.python or str(checkout / ".venv" / "bin" / "python")
        out = run_rows(checkout, python, tuple(args.tables.split(",")), args.timeout, args.extra, args.only)
        args.out.write_text(json.dumps(out, indent=1))
        return 0
    return 1 if compare(json.loads(args.a.read_text()), json.loads(args.b.read_text())) else 0


if __name__ == "__main__":
    sys.exit(main())
