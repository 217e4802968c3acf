"""Running what a plan is missing: one Hydra multirun of ``gne.run`` per row, its output
streamed through; a row that fails is remembered (``RowPlan.failed``) and the others go on.

Every job gets one torch thread unless ``--threads`` says how many: on a machine shared
with other jobs more threads than free cores thrash (two threads on 2 busy cores run ~10×
slower than one); on an idle many-core machine ``--threads`` with workers × threads ≤ cores
uses the spare cores.
"""
from __future__ import annotations

import collections
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Optional, Sequence

from gne.report.plan import RowPlan, reason, seedlist
from gne.store import project_root


def hydra_value(value: object) -> str:
    """``value`` as a Hydra override's value: as it is when it is a plain path or URI, else
    single-quoted (a path with spaces, ``=``, ``,`` or brackets would not parse), with the
    quotes escaped and the backslashes Hydra would read as escapes (before a quote or the end)."""
    text = str(value)
    if re.fullmatch(r"[A-Za-z0-9_/.:+@%-]+", text):  # what the grammar reads unquoted
        return text
    return "'" + re.sub(r"(\\+)(?='|$)", lambda m: m.group(1) * 2, text).replace("'", "\\'") + "'"


def command(rp: RowPlan, uri: str, experiment: str, jobs: int, sweep_dir: Path,
            threads: Optional[int] = None, archive: Optional[Path] = None,
            seeds: Optional[Sequence[int]] = None) -> list[str]:
    """The Hydra multirun that runs this row's missing ``seeds`` (default all) in
    ``experiment`` (each saving itself to the run ``archive`` as it finishes, when there
    is one)."""
    seeds = [s.seed for s in rp.to_run] if seeds is None else list(seeds)
    n_jobs = max(1, min(jobs, len(seeds)))
    threads = threads or 1
    return [sys.executable, "-m", "gne.run", "-m", *rp.overrides,
            f"tracking.uri={hydra_value(uri)}", f"tracking.experiment={hydra_value(experiment)}",
            f"threads={threads}",
            *([f"tracking.archive={hydra_value(archive.resolve())}"] if archive is not None else []),
            "hydra/launcher=joblib", f"hydra.launcher.n_jobs={n_jobs}",
            f"hydra.sweep.dir={hydra_value(sweep_dir)}", f"seed={seedlist(seeds)}"]


def _error_line(tail: Sequence[str]) -> str:
    for line in reversed(tail):
        if any(k in line for k in ("Error", "Exception", "error:")):
            return line.strip()
    return tail[-1].strip() if tail else "no output"


def execute(rp: RowPlan, cmd: list[str]) -> bool:
    """Run one row's multirun, streaming its output; on failure remember the error."""
    print(f"\n>>> {rp.row.label}: " + " ".join(cmd[1:]), flush=True)
    tail: collections.deque[str] = collections.deque(maxlen=40)
    start = time.perf_counter()
    try:
        proc = subprocess.Popen(cmd, cwd=project_root(), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, bufsize=1)
    except OSError as err:
        rp.failed = reason(err)
        print(f"!!! {rp.row.label} failed to start: {rp.failed}", flush=True)
        return False
    assert proc.stdout is not None  # stdout=PIPE
    for line in proc.stdout:
        tail.append(line.rstrip("\n"))
        print(f"  | {line}", end="", flush=True)
    rc = proc.wait()
    elapsed = time.perf_counter() - start
    if rc != 0:
        rp.failed = _error_line(tail)
        print(f"!!! {rp.row.label} failed (exit {rc}, {elapsed:.0f}s): {rp.failed}", flush=True)
        return False
    print(f"<<< {rp.row.label} done in {elapsed:.0f}s", flush=True)
    return True


def run_missing(plans: Sequence[RowPlan], name: str, uri: str, experiment: str, jobs: int,
                threads: Optional[int] = None, archive: Optional[Path] = None) -> None:
    """Run the missing seeds of every selected, available, non-skipped row, one after another
    (sweep folders under ``multirun/report/<time>/<name>-<row>``)."""
    stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
    for i, rp in enumerate(plans):
        if rp.unavailable or rp.gpu_skipped or not rp.to_run or not rp.selected:
            continue
        # new runs go to the row's system experiment; a run to resume stays where it is
        where: dict[str, list[int]] = {}
        for sp in rp.to_run:
            where.setdefault(sp.experiment or experiment, []).append(sp.seed)
        for k, (target, seeds) in enumerate(sorted(where.items())):
            sweep = project_root() / "multirun" / "report" / stamp / (f"{name}-{i:02d}" + (f"-{k}" if k else ""))
            execute(rp, command(rp, uri, target, jobs, sweep, threads, archive, seeds))
