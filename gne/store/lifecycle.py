"""A run's lifecycle: the heartbeat thread while its work runs, and how it ends.

Inside :meth:`RunLifecycle.running` a SIGTERM raises ``KeyboardInterrupt``; an interrupt or
``SystemExit`` ends the run KILLED (resumable by the same command), any other exception
FAILED with the error recorded in the run, a clean exit FINISHED.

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
import threading
import time
import traceback
from typing import Iterator, Optional

from mlflow.tracking import MlflowClient

from gne.errors import JobKilled, OwnerError, describe
from gne.store.location import lost_connection
from gne.store.owners import HEARTBEAT_TAG, Owner, heartbeat_interval

log = logging.getLogger("gne")
ERROR_TAG, ERROR_ARTIFACT = "gne.error", "error.txt"


def _job_of_a_worker_sweep() -> bool:
    """A multirun job run by a worker of its launcher (joblib, submitit): a SIGTERM is aimed at
    this job, and the sweep goes on. Where the jobs run one after another in this process
    (Hydra's basic launcher) a SIGTERM is aimed at the sweep."""
    try:
        from hydra.core.hydra_config import HydraConfig

        hc = HydraConfig.get()
        multirun = hc.mode is not None and hc.mode.name == "MULTIRUN"
        target = str(hc.launcher.get("_target_", ""))
    except (ImportError, ValueError, AttributeError):
        return False
    return multirun and not target.endswith("BasicLauncher")


def _under_submitit() -> bool:
    """This process is a submitit job (Slurm, or submitit's local executor)."""
    return bool(os.environ.get("SUBMITIT_EXECUTOR"))


class _Stopped(KeyboardInterrupt):
    """SIGTERM (``kill``, a scheduler stopping the job), raised in the main thread."""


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

        def beat() -> None:
            while not stop.wait(interval):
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
        KeyboardInterrupt (later ones, and any while the run is ending, are ignored); on
        KeyboardInterrupt / SystemExit the run ends KILLED (resumable), on any other
        exception FAILED with the error recorded (:meth:`fail`); the exception is re-raised.
        In a multirun job run by a worker (joblib) a SIGTERM is re-raised as
        :class:`~gne.errors.JobKilled` (an ``Exception``) so the sweep records the job and
        goes on; under submitit it stays a KeyboardInterrupt, so that submitit writes no
        result (see the module's doc); where the jobs run in this process (the basic
        launcher) the signal stops the sweep: no later seed starts.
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

        def stop(signum, frame):
            if self._stopping:
                log.warning("signal %d ignored: run %s is ending", signum, self.run_id)
                return
            self._stopping = True
            raise _Stopped(f"stopped by signal {signum}")

        try:
            previous = signal.signal(signal.SIGTERM, stop)
        except ValueError:
            return lambda: None
        return lambda: signal.signal(signal.SIGTERM, previous)


