"""What a gne process knows of itself, importable before torch or MLflow (a refused command
line is reported without them): the run it writes now, whether it launched a sweep, and
how a SIGTERM stops that sweep.

A SIGTERM to the process that launched a sweep (:func:`mark_sweep_process`, which
``python -m gne.run`` calls first) stops the sweep where its jobs run in that process (the
basic launcher, joblib with ``n_jobs=1``); one to a worker of the sweep (a loky worker of
joblib with ``n_jobs`` >= 2) stops that worker's job, and the sweep goes on.

Where the jobs run in workers (joblib with ``n_jobs`` >= 2), a SIGTERM to the process that
launched the sweep is passed on through the sweep's folder (:func:`stop_sweep`): each
running job ends KILLED within a second (its heartbeat thread watches for the stop), no
further job starts (:func:`sweep_stopped`), and the sweep exits 128 + the signal. The run's
side of it (KILLED, resumable) is :mod:`gne.store.lifecycle`'s.
"""
from __future__ import annotations

import contextlib
import os
import signal
import socket
import sys
import threading
from pathlib import Path
from typing import Optional

_CURRENT: dict[str, Optional[str]] = {"run_id": None}  # the run of the current job


def set_current_run(run_id: str) -> None:
    """This process now writes ``run_id`` (the run of the current job)."""
    _CURRENT["run_id"] = run_id


def current_run_id() -> Optional[str]:
    """The run started by the latest :meth:`~gne.store.Recorder.start` in this process (the
    sweep callback names it beside a failed job)."""
    return _CURRENT["run_id"]


def forget_current_run() -> None:
    """A new job starts in this (reused) worker: no run is its own yet."""
    _CURRENT["run_id"] = None


SWEEP_PROCESS_ENV = "GNE_SWEEP_PROCESS"  # "host:pid" of the process that launches the sweep


def _this_process() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def mark_sweep_process() -> None:
    """Name this process as the one that launches the jobs of a sweep (call it before Hydra
    starts any: a launcher's workers inherit the variable, a reused one keeps it)."""
    os.environ[SWEEP_PROCESS_ENV] = _this_process()


STOP_MARKER = ".gne-stopped"  # in the sweep's folder: its launching process was stopped


def multirun_folder() -> Optional[Path]:
    """The sweep folder of this multirun (job or launching process), None outside one."""
    try:
        from hydra.core.hydra_config import HydraConfig

        hc = HydraConfig.get()
        if hc.mode is None or hc.mode.name != "MULTIRUN":
            return None
        return Path(str(hc.sweep.dir))
    except (ImportError, ValueError, AttributeError):
        return None


def sweep_stopped(folder: Optional[Path] = None) -> Optional[int]:
    """The signal that stopped the sweep in ``folder`` (default: this multirun job's), or None."""
    folder = folder if folder is not None else multirun_folder()
    try:
        return int((folder / STOP_MARKER).read_text()) if folder is not None else None
    except (OSError, ValueError):
        return None


def jobs_run_here(launcher_target: str, n_jobs: Optional[int]) -> bool:
    """Whether a sweep's jobs run in the process that launched it: Hydra's basic launcher,
    or joblib with one worker (it runs the jobs in-process then)."""
    return launcher_target.endswith("BasicLauncher") or ("Joblib" in launcher_target and n_jobs == 1)


def stop_sweep(folder: Path, signum: int) -> None:
    """Stop a sweep whose jobs run in workers: the marker its running jobs watch for (they
    end KILLED) and its later jobs read before starting (they do not)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / STOP_MARKER).write_text(str(signum))
    print(f"gne: signal {signum}: stopping the sweep (its running jobs end KILLED, no further "
          "job starts)", file=sys.stderr, flush=True)


def clear_sweep_stop(folder: Path) -> None:
    """Remove the stop marker of the sweep in ``folder`` (its end, or an earlier sweep's)."""
    with contextlib.suppress(FileNotFoundError):
        (folder / STOP_MARKER).unlink()


def install_sweep_stop(folder: Path, launcher_target: str, n_jobs: Optional[int]) -> None:
    """In the process that launches a sweep (before any job): a SIGTERM stops the whole sweep.
    Where its jobs run here, a job's own handler (:meth:`gne.store.lifecycle.RunLifecycle.running`) takes the
    signal; between two jobs this one raises the stop. Where they run in workers it passes
    the stop on (:func:`stop_sweep`) and lets the sweep drain. A Slurm sweep's jobs are the
    scheduler's: stop those with ``scancel`` (this process is left to the signal)."""
    clear_sweep_stop(folder)  # an earlier sweep's, in the same folder
    here = jobs_run_here(launcher_target, n_jobs)
    local_workers = "Joblib" in launcher_target  # this process's own children
    if not (here or local_workers) or threading.current_thread() is not threading.main_thread():
        return  # a scheduler's jobs (Slurm): theirs to stop

    def stop(signum, frame):
        if here:
            raise _Stopped(signum)
        if not (folder / STOP_MARKER).exists():
            stop_sweep(folder, signum)

    signal.signal(signal.SIGTERM, stop)


def job_of_a_worker_sweep() -> bool:
    """A multirun job run by a worker of its launcher (a loky worker of joblib with
    ``n_jobs`` >= 2, a submitit job): a SIGTERM is aimed at this job, and the sweep goes on.
    Where the jobs run one after another in the process that launched the sweep (Hydra's
    basic launcher, joblib with ``n_jobs=1``) a SIGTERM is aimed at the sweep.

    Decided by process identity (:func:`mark_sweep_process`), not by the launcher's name:
    joblib runs the jobs in-process when it has one worker. A sweep launched without the
    mark (not through ``python -m gne.run``) falls back to the launcher: any but the basic
    one runs its jobs in workers."""
    try:
        from hydra.core.hydra_config import HydraConfig

        hc = HydraConfig.get()
        multirun = hc.mode is not None and hc.mode.name == "MULTIRUN"
        target = str(hc.launcher.get("_target_", ""))
    except (ImportError, ValueError, AttributeError):
        return False
    if not multirun:
        return False
    launcher = os.environ.get(SWEEP_PROCESS_ENV)
    if launcher:
        return launcher != _this_process()
    return not target.endswith("BasicLauncher")


def under_submitit() -> bool:
    """This process is a submitit job (Slurm, or submitit's local executor)."""
    return bool(os.environ.get("SUBMITIT_EXECUTOR"))


class _Stopped(KeyboardInterrupt):
    """SIGTERM (``kill``, a scheduler stopping the job), raised in the main thread."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by signal {signum}")
        self.signum = signum

    def __reduce__(self):  # a pickled copy (a worker's traceback) rebuilds from the signal
        return type(self), (self.signum,)


def stopped(exc: KeyboardInterrupt, run_id: Optional[str]) -> tuple[str, int]:
    """What a process stopped by ``exc`` (a SIGTERM in a run, or Ctrl-C) prints, and its exit
    status (128 + the signal, as a shell reports a process the signal killed).

    Args:
        exc: the interrupt that ended the process.
        run_id: the run it was writing (ended KILLED), or None.

    Returns:
        ``(line, status)``: one line for stderr and the exit status (143 for SIGTERM, 130
        for SIGINT).
    """
    signum = exc.signum if isinstance(exc, _Stopped) else signal.SIGINT
    what = f"signal {signum}" if isinstance(exc, _Stopped) else "Ctrl-C"
    run = (f"run {run_id} marked KILLED (the same command resumes it)" if run_id is not None
           else "no run was started")
    return f"gne: stopped by {what}: {run}; no further job starts", 128 + int(signum)
