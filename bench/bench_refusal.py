"""How long a refused command takes, and what it leaves: ``python -m gne.run`` and
``python -m gne.fit`` given bad input, each in a fresh empty folder.

    .venv/bin/python bench/bench_refusal.py [--repeat 3] [--only gne.run] [--root <checkout> ...]

For every case and checkout (``--root``, repeated to compare commits: their runs alternate,
so both see the same load): the wall time (the minimum over ``--repeat`` runs; on a shared
machine the minimum is the least disturbed), the exit status, the lines on stderr (the first
one shown) and whether an ``outputs/`` or ``multirun/`` folder (or a store: ``mlflow.db``)
appeared in the folder it ran in. Nothing here builds a model: each is refused by the config
and the files it names (a checkout that does not refuse one runs it: stopped after
``--timeout`` seconds).
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Optional

ROOT = Path(__file__).resolve().parents[1]
BAD_LOG = "episode,t,cos1\n0,0,1\n0,1,1\n"  # no sin1 column, as tests/test_fit_cli.py has it

CASES: list[tuple[str, list[str]]] = [
    ("gne.run", ["model.hiden=3"]),
    ("gne.run", ["+model.hiden=3"]),
    ("gne.run", ["budget.N=-1"]),
    ("gne.run", ["env=nosuch"]),
    ("gne.run", ["explorer=nosuch"]),
    ("gne.run", ["actor=greedy", "explorer=heating"]),
    ("gne.run", ["-m", "seed=4-1"]),
    ("gne.run", ["seed=-1"]),
    ("gne.fit", ["logs=x.csv", "model.hiden=3"]),
    ("gne.fit", ["logs=x.csv", "+model.hiden=3"]),
    ("gne.fit", ["logs=x.csv", "budget.n=0"]),
    ("gne.fit", ["logs=x.csv", "system=nosuch"]),
    ("gne.fit", ["logs=x.csv", "explorer=nosuch"]),
    ("gne.fit", ["logs=x.csv", "actor=greedy", "explorer=heating"]),
    ("gne.fit", ["logs=x.csv", "seed=-1"]),
    ("gne.fit", ["logs=nosuch.csv"]),
    ("gne.fit", ["logs=bad.csv"]),
]


def once(module: str, args: list[str], root: Path,
         timeout: float) -> tuple[float, Optional[int], list[str], list[str]]:
    """One refused command in a fresh folder (holding ``bad.csv``), its store in that folder.

    Returns:
        wall seconds, exit status (None: still running after ``timeout`` s, then stopped by
        SIGTERM: a run, not a refusal, or a slow one), stderr's lines, what it left: Hydra's folders (outputs/,
        multirun/), a store (mlflow.db).
    """
    env = {**os.environ, "PYTHONPATH": str(root), "MUJOCO_GL": "disable"}
    env.pop("HYDRA_FULL_ERROR", None)
    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "bad.csv").write_text(BAD_LOG)
        # a store of its own: a command that is not refused must not write the project's
        store = f"tracking.uri=sqlite:///{tmp}/mlflow.db"
        t0 = time.perf_counter()
        proc = subprocess.Popen([sys.executable, "-m", module, *args, store], cwd=tmp, env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            _, err = proc.communicate(timeout=timeout)
            code = proc.returncode
        except subprocess.TimeoutExpired:  # not refused in time (maybe not at all): stopped as a user would
            proc.send_signal(signal.SIGTERM)
            _, err = proc.communicate(timeout=120)
            code = None
        wall = time.perf_counter() - t0
        left = sorted(p.name for p in Path(tmp).iterdir() if p.name in ("outputs", "multirun", "mlflow.db"))
    return wall, code, err.splitlines(), left


def cell(runs: list, timeout: float) -> str:
    """One checkout's figures for a case: min wall s, exit, stderr lines, what it left."""
    wall = min(r[0] for r in runs)
    _, code, lines, left = runs[-1]
    shown = f"{wall:.2f}" if code is not None else f"> {timeout:g} (stopped)"
    return f"{shown} | {code if code is not None else '-'} | {len(lines)} | {', '.join(left) or '-'}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of each case; the minimum wall time is shown")
    ap.add_argument("--only", choices=["gne.run", "gne.fit"], help="one command's cases")
    ap.add_argument("--timeout", type=float, default=60,
                    help="seconds after which a command counts as not refused (it is running) and is stopped")
    ap.add_argument("--root", type=Path, action="append",
                    help="a checkout whose gne is timed (default: this one); repeat it to compare "
                         "commits, their runs alternated case by case under the same load")
    args = ap.parse_args()
    roots = [r.resolve() for r in (args.root or [ROOT])]
    load = os.getloadavg()
    print(f"{os.cpu_count()} cores, load average {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}; "
          f"min of {args.repeat}; " + "; ".join(f"checkout {i + 1}: {r.name}" for i, r in enumerate(roots)))
    head = " | ".join(f"{i + 1}: wall s | exit | stderr lines | left" for i in range(len(roots)))
    print(f"| command | arguments | {head} | first line (last checkout) |")
    print("|---|---|" + "---|" * (4 * len(roots) + 1))
    for module, argv in CASES:
        if args.only and module != args.only:
            continue
        runs: list[list] = [[] for _ in roots]
        for _ in range(args.repeat):
            for i, root in enumerate(roots):
                if runs[i] and runs[i][-1][1] is None:  # no answer in time: once is enough
                    continue
                runs[i].append(once(module, argv, root, args.timeout))
        lines = runs[-1][-1][2]
        first = (lines[0] if lines else "")[:90].replace("|", "\\|")
        cells = " | ".join(cell(r, args.timeout) for r in runs)
        print(f"| {module} | `{' '.join(argv)}` | {cells} | {first} |", flush=True)
    load = os.getloadavg()
    print(f"load average at the end {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f}")


if __name__ == "__main__":
    main()
