"""``python -m gne.report``: MAR / MRCP table (and learning curves) over any set of MLflow runs.

    python -m gne.report --experiment gne --filter "tags.`gne.env` = 'acrobot'" \\
        --out experiments/results/acrobot --curves experiments/results/acrobot.png

Runs are grouped by env, ``--group`` (default the ``gne.agent`` tag) and budget; a distinct
config is never pooled with another. Only FINISHED runs count unless ``--include-unfinished``.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Optional, Sequence

from mlflow.exceptions import MlflowException

from gne.report.group import group_runs
from gne.report.plots import learning_curves
from gne.report.read import search
from gne.report.table import markdown, write
from gne.store import resolve_uri


def parse_args(argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m gne.report", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--uri", default=None, help="MLflow tracking URI (default: sqlite mlflow.db at the project root)")
    p.add_argument("--experiment", action="append", default=None,
                   help="MLflow experiment name, with its per-system ones <name>/<system> (repeatable; default: gne)")
    p.add_argument("--filter", default="", help="MLflow search filter, e.g. \"tags.`gne.env` = 'acrobot'\"")
    p.add_argument("--group", default="gne.agent",
                   help="comma-separated tags/params to group by (env and budget are always added)")
    p.add_argument("--rbar", type=float, default=None, help="MRCP threshold (default: each run's env.rbar)")
    p.add_argument("--out", default=None, help="write PREFIX.md and PREFIX.csv")
    p.add_argument("--curves", default=None, help="write learning curves to this PNG")
    p.add_argument("--title", default="", help="table / figure title")
    p.add_argument("--include-unfinished", action="store_true", help="count RUNNING/FAILED/KILLED runs too")
    return p.parse_args(argv)


def main(argv: Optional[Sequence[str]] = None) -> int:
    a = parse_args(argv)
    uri = resolve_uri(a.uri)
    experiments = a.experiment or ["gne"]
    group = [g.strip() for g in a.group.split(",") if g.strip()]
    try:
        df = search(uri, experiments, a.filter, include_unfinished=a.include_unfinished)
    except MlflowException as err:  # e.g. a malformed --filter
        print(f"error: {err.message}", file=sys.stderr)
        return 2
    what = "runs" if a.include_unfinished else "FINISHED runs"
    if df.empty:
        print(f"no {what} in {uri} experiment(s) {', '.join(experiments)}"
              + (f" matching {a.filter!r}" if a.filter else ""), file=sys.stderr)
        return 1
    rows = group_runs(df, uri, group, rbar=a.rbar)
    notes = [f"{len(df)} {what} from {uri}, experiment(s) {', '.join(experiments)}"
             + (f", filter {a.filter!r}" if a.filter else "")]
    print(markdown(rows, a.title, notes, with_paper=False))
    if a.out:
        md, csv = write(rows, Path(a.out), a.title, notes, with_paper=False)
        print(f"wrote {md} and {csv}")
    if a.curves:
        png = learning_curves(rows, Path(a.curves), a.title)
        print(f"wrote {png}" if png else "no learning curves to plot")
    return 0


if __name__ == "__main__":
    sys.exit(main())
