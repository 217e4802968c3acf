"""Running what a plan is missing: one Hydra multirun of ``gne.run`` per row, its output
streamed through; a row that fails is remembered (``RowPlan.failed``) and the others go on.

Every job gets one torch thread unless ``--threads`` says how many: on a machine shared
with other jobs more threads than free cores thrash (two threads on 2 busy cores run ~10×
slower than one); on an idle many-core machine ``--threads`` with workers × threads ≤ cores
uses the spare cores.

A stop reaches the sweep: a SIGTERM to this process is passed on to the running multirun
(its running seed ends KILLED, it starts no further job: :mod:`gne.process`), a
Ctrl-C reaches it with the terminal's process group; a multirun stopped so (by either
route) stops this process too, after it exited: no later row starts, and the same command
goes on from there.
"""
from __future__ import annotations

import collections
import contextlib
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Iterator, Optional, Sequence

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


STOPS = (signal.SIGTERM, signal.SIGINT)  # what stops a multirun and the report with it


def stop_signal(rc: int) -> Optional[int]:
    """The signal that stopped a multirun from its exit status: ``gne.run``'s own stop exits
    128 + the signal, a process the signal killed (between two jobs) -signal; else None."""
    return next((int(s) for s in STOPS if rc in (128 + s, -s)), None)


def _send(proc: subprocess.Popen, signum: int) -> None:
    with contextlib.suppress(ProcessLookupError):
        proc.send_signal(signum)


@contextlib.contextmanager
def _passing_sigterm(proc: subprocess.Popen, received: list[int]) -> Iterator[None]:
    """While ``proc`` runs, a SIGTERM to this process goes on to it (noted in ``received``);
    this process reads on until ``proc`` has ended its run and exited."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def forward(signum: int, frame: object) -> None:
        received.append(signum)
        _send(proc, signum)

    previous = signal.signal(signal.SIGTERM, forward)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def execute(rp: RowPlan, cmd: list[str]) -> bool:
    """Run one row's multirun, streaming its output; on failure remember the error.

    Raises:
        SystemExit: 128 + the signal, when the multirun or this process was stopped
            (SIGTERM, Ctrl-C): after the multirun exited, with one line.
    """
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
    received: list[int] = []
    with _passing_sigterm(proc, received):
        try:
            for line in proc.stdout:
                tail.append(line.rstrip("\n"))
                print(f"  | {line}", end="", flush=True)
        except KeyboardInterrupt:  # a Ctrl-C reached the multirun too; a kill -INT of this one
            received.append(signal.SIGINT)  # alone did not: the SIGTERM stops it (a run that
            _send(proc, signal.SIGTERM)  # is ending ignores it)
            for line in proc.stdout:
                print(f"  | {line}", end="", flush=True)
        rc = proc.wait()
    elapsed = time.perf_counter() - start
    stop = received[0] if received else stop_signal(rc)
    if stop is not None:
        print(f"!!! {rp.row.label} stopped by signal {stop} (exit {rc}, {elapsed:.0f}s): a seed it was "
              "running is KILLED; no later row starts; the same command goes on from there", flush=True)
        raise SystemExit(128 + stop)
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
