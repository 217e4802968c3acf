"""A run's lifecycle: the heartbeat thread while its work runs, and how it ends.

Inside :meth:`RunLifecycle.running` a SIGTERM raises ``KeyboardInterrupt``; an interrupt or
``SystemExit`` ends the run KILLED (resumable by the same command), any other exception
FAILED with the error recorded in the run, a clean exit FINISHED.

A SIGTERM to the process that launched a sweep (:func:`mark_sweep_process`, which
``python -m gne.run`` calls first) stops the sweep where its jobs run in that process (the
basic launcher, joblib with ``n_jobs=1``); one to a worker of the sweep (a loky worker of
joblib with ``n_jobs`` >= 2) stops that worker's job, and the sweep goes on.

Where the jobs run in workers (joblib with ``n_jobs`` >= 2), a SIGTERM to the process that
launched the sweep is passed on through the sweep's folder (:func:`stop_sweep`): each
running job ends KILLED within a second (its heartbeat thread watches for the stop), no
further job starts (:func:`sweep_stopped`), and the sweep exits 128 + the signal.

Under submitit (a Slurm job of ``hydra/launcher=slurm``) the SIGTERM is the one ``scancel``,
``scontrol requeue`` and a preemption send before SIGKILL (``KillWait`` later); submitit's
own handler ignores it. gne marks the run KILLED and lets the interrupt end the process
without a result: a requeued job must look unfinished to the launcher, which waits for its
next incarnation (that one resumes the run); a cancelled job is reported by the launcher
(:mod:`gne.launcher`).
"""
from __future__ import annotations

import contextlib
import logging
import os
import signal
import socket
import sys
import threading
import time
import traceback
from pathlib import Path
from types import FrameType
from typing import Iterator, Optional

from mlflow.tracking import MlflowClient

from gne.errors import JobKilled, OwnerError, describe
from gne.store.location import lost_connection
from gne.store.owners import HEARTBEAT_TAG, Owner, heartbeat_interval

log = logging.getLogger("gne")
ERROR_TAG, ERROR_ARTIFACT = "gne.error", "error.txt"


SWEEP_PROCESS_ENV = "GNE_SWEEP_PROCESS"  # "host:pid" of the process that launches the sweep


def _this_process() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def mark_sweep_process() -> None:
    """Name this process as the one that launches the jobs of a sweep (call it before Hydra
    starts any: a launcher's workers inherit the variable, a reused one keeps it)."""
    os.environ[SWEEP_PROCESS_ENV] = _this_process()


STOP_MARKER = ".gne-stopped"  # in the sweep's folder: its launching process was stopped
_POLL_S = 0.5  # how often a running job looks for that stop


def _multirun_folder() -> Optional[Path]:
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
    folder = folder if folder is not None else _multirun_folder()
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
    Where its jobs run here, a job's own handler (:meth:`RunLifecycle.running`) takes the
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


def _job_of_a_worker_sweep() -> bool:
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


def _under_submitit() -> bool:
    """This process is a submitit job (Slurm, or submitit's local executor)."""
    return bool(os.environ.get("SUBMITIT_EXECUTOR"))


class _Stopped(KeyboardInterrupt):
    """SIGTERM (``kill``, a scheduler stopping the job), raised in the main thread."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by signal {signum}")
        self.signum = signum

    def __reduce__(self):  # a pickled copy (a worker's traceback) rebuilds from the signal
        return type(self), (self.signum,)


_DEFER_S, _MAX_DEFERRALS = 0.1, 300  # a stop waits at most 30 s for an import to finish


def _importing(frame: Optional[FrameType]) -> bool:
    """A module is being imported in ``frame``'s stack: an interrupt now would leave it half
    made in ``sys.modules``, and a reused worker's later jobs would fail on it (torch imports
    sympy lazily, seconds long, in the first model fit).

    Args:
        frame: the frame a signal interrupted (the handler's second argument).

    Returns:
        True while any frame of the stack is the import machinery's.
    """
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib._bootstrap"):
            return True
        frame = frame.f_back
    return False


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


class RunLifecycle:
    """What a run's writer does around its work (:class:`~gne.store.Recorder` is one):
    heartbeats while it runs, KILLED / FAILED / FINISHED at the end."""

    client: MlflowClient
    run_id: Optional[str]
    owner: Optional[Owner]
    _ended: bool
    _in_running: bool
    _stopping: bool = False  # the run is ending: a (second) SIGTERM must not cut that short
    _beat_stop: Optional[threading.Event]
    _beat_thread: Optional[threading.Thread]

    @property
    def rid(self) -> str:
        """The id of the run being written (after ``start``)."""
        assert self.run_id is not None, "Recorder.start() has not been called"
        return self.run_id

    def end(self, status: str = "FINISHED") -> None:
        """Mark the run ``status`` (FINISHED, KILLED, FAILED) and release its claim."""
        raise NotImplementedError

    def _release(self) -> None:
        raise NotImplementedError

    def heartbeat(self) -> None:
        """Refresh this process's heartbeat on its run."""
        if self.run_id is not None and self.owner is not None and not self._ended:
            self.client.set_tag(self.run_id, HEARTBEAT_TAG, f"{time.time():.3f}")

    def _start_heartbeat(self) -> None:
        if self._beat_thread is not None:
            return
        stop = threading.Event()
        interval = heartbeat_interval()

        # a joblib worker's job watches for its sweep's stop; a Slurm job is scancel's
        folder = _multirun_folder() if _job_of_a_worker_sweep() and not _under_submitit() else None
        marker = folder / STOP_MARKER if folder is not None else None

        def beat() -> None:
            watch, last = marker, time.monotonic()
            while not stop.wait(_POLL_S if watch is not None else interval):
                if watch is not None:
                    if watch.exists():  # the sweep was stopped: so is this job
                        watch = None
                        os.kill(os.getpid(), signal.SIGTERM)
                    elif time.monotonic() - last < interval:
                        continue
                last = time.monotonic()
                try:
                    self.heartbeat()
                except Exception as err:  # noqa: BLE001 - a store blip must not kill the run
                    log.warning("heartbeat of run %s failed: %s", self.run_id, describe(err))

        self._beat_stop = stop
        self._beat_thread = threading.Thread(target=beat, name="gne-heartbeat", daemon=True)
        self._beat_thread.start()

    def _stop_heartbeat(self) -> None:
        if self._beat_thread is not None:
            assert self._beat_stop is not None
            self._beat_stop.set()
            self._beat_thread.join(timeout=5)
            self._beat_thread, self._beat_stop = None, None

    def fail(self, exc: BaseException, status: str = "FAILED") -> None:
        """End the run with ``status``, recording the error (tag ``gne.error`` = "Type:
        message", artifact ``error.txt`` = the traceback); KILLED runs get ``gne.killed``."""
        if self.run_id is None or self._ended:
            return
        if lost_connection(exc) is not None:  # each write would wait out the client's retries again
            log.warning("run %s is left %s: the tracking server stopped answering", self.run_id,
                        "RUNNING (resumable by the same command)")
            self._release()
            return
        try:
            if status == "KILLED":
                self.client.set_tag(self.run_id, "gne.killed", describe(exc)[:5000])
            else:
                self.client.set_tag(self.run_id, ERROR_TAG, describe(exc)[:5000])
                text = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
                self.client.log_text(self.rid, text, ERROR_ARTIFACT)
        except Exception as err:  # noqa: BLE001 - keep the original error the one raised
            log.warning("could not record the error in run %s: %s", self.run_id, describe(err))
        try:
            self.end(status)
        except Exception as err:  # noqa: BLE001
            log.warning("could not mark run %s %s: %s", self.run_id, status, describe(err))
            self._release()

    @contextlib.contextmanager
    def running(self) -> Iterator["RunLifecycle"]:
        """The run's work: a heartbeat thread while it runs; the first SIGTERM raises
        KeyboardInterrupt (later ones, and any while the run is ending, are ignored; one that
        comes during an import is raised once the import is done: :func:`_importing`); on
        KeyboardInterrupt / SystemExit the run ends KILLED (resumable), on any other
        exception FAILED with the error recorded (:meth:`fail`); the exception is re-raised.
        In a multirun job run by a worker (a loky worker of joblib, ``n_jobs`` >= 2) a
        SIGTERM is re-raised as :class:`~gne.errors.JobKilled` (an ``Exception``) so the
        sweep records the job and goes on; under submitit it stays a KeyboardInterrupt, so
        that submitit writes no result (see the module's doc); where the jobs run in the
        process that launched the sweep (the basic launcher, joblib with ``n_jobs=1``) the
        signal stops the sweep: no later seed starts (:func:`_job_of_a_worker_sweep`).
        :class:`~gne.errors.OwnerError` leaves the run alone (another process owns it). A
        clean exit ends a still-open run FINISHED."""
        self._in_running, self._stopping = True, False
        restore = self._install_sigterm()
        if self.run_id is not None and self.owner is not None and not self._ended:
            self._start_heartbeat()
        try:
            yield self
        except OwnerError:
            self._release()
            raise
        except (KeyboardInterrupt, SystemExit) as exc:
            # e.g. submitit's SIGUSR2 handler requeues the job and exits: the requeue's
            # SIGTERM follows at once
            self._stopping = True
            self.fail(exc, "KILLED")
            if isinstance(exc, _Stopped) and not _under_submitit() and _job_of_a_worker_sweep():
                raise JobKilled(f"{exc} (run {self.run_id} marked KILLED; the same command "
                                "resumes it)") from exc
            raise
        except BaseException as exc:
            self._stopping = True
            self.fail(exc, "FAILED")
            raise
        else:
            self._stopping = True
            if self.run_id is not None and not self._ended:
                self.end("FINISHED")
        finally:
            self._release()
            self._in_running = False
            restore()

    def _install_sigterm(self):
        if threading.current_thread() is not threading.main_thread():
            return lambda: None

        deferred = [0]

        def again(signum: int) -> None:
            if self._in_running and not self._stopping:
                os.kill(os.getpid(), signum)

        def stop(signum, frame):
            if self._stopping:
                log.warning("signal %d ignored: run %s is ending", signum, self.run_id)
                return
            if _importing(frame) and deferred[0] < _MAX_DEFERRALS:
                deferred[0] += 1  # the stop comes once the import is done
                timer = threading.Timer(_DEFER_S, again, (signum,))
                timer.daemon = True
                timer.start()
                return
            self._stopping = True
            raise _Stopped(signum)

        try:
            previous = signal.signal(signal.SIGTERM, stop)
        except ValueError:
            return lambda: None
        return lambda: signal.signal(signal.SIGTERM, previous)


