"""A run's lifecycle: the heartbeat thread while its work runs, and how it ends.

Inside :meth:`RunLifecycle.running` a SIGTERM raises ``KeyboardInterrupt``; an interrupt or
``SystemExit`` ends the run KILLED (resumable by the same command), any other exception
FAILED with the error recorded in the run, a clean exit FINISHED.

How a SIGTERM to a sweep reaches its running job is :mod:`gne.process`'s: where the jobs
run in workers, each running job's heartbeat thread watches for the sweep's stop.

Under submitit (a Slurm job of ``hydra/launcher=slurm``) the SIGTERM is the one ``scancel``,
``scontrol requeue`` and a preemption send before SIGKILL (``KillWait`` later); submitit's
own handler ignores it. gne marks the run KILLED and lets the interrupt end the process
without a result: a requeued job must look unfinished to the launcher, which waits for its
next incarnation (that one resumes the run); a cancelled job is reported by the launcher
(:mod:`gne.launcher`).
"""
from __future__ import annotations

import contextlib
import gc
import logging
import os
import signal
import threading
import time
import traceback
from types import FrameType
from typing import Iterator, Optional

from mlflow.tracking import MlflowClient

from gne.errors import JobKilled, OwnerError, describe
from gne.process import STOP_MARKER, _Stopped, job_of_a_worker_sweep, multirun_folder, under_submitit
from gne.store.location import lost_connection
from gne.store.owners import HEARTBEAT_TAG, Owner, heartbeat_interval

log = logging.getLogger("gne")
ERROR_TAG, ERROR_ARTIFACT = "gne.error", "error.txt"
_POLL_S = 0.5  # how often a running job looks for its sweep's stop
_DEFER_S, _MAX_DEFERRALS = 0.1, 300  # a stop waits at most 30 s for an import to finish


def _unsafe_to_interrupt(frame: Optional[FrameType]) -> bool:
    """An interrupt raised in ``frame``'s stack now would do harm or be lost: inside an import
    it would leave the module half made in ``sys.modules`` (a reused worker's later jobs fail
    on it: torch imports sympy lazily, seconds long, in the first model fit); inside a
    garbage collector's callback or a finalizer Python drops it with "Exception ignored"
    (JAX's callback runs at every collection), and the run would go on.

    Args:
        frame: the frame a signal interrupted (the handler's second argument).

    Returns:
        True while any frame of the stack is the import machinery's, a ``gc.callbacks``
        entry's or a ``__del__``.
    """
    callbacks = {getattr(getattr(cb, "__func__", cb), "__code__", None) for cb in gc.callbacks}
    while frame is not None:
        code = frame.f_code
        importing = code.co_filename.startswith("<frozen importlib._bootstrap")
        if importing or code in callbacks or code.co_name == "__del__":
            return True
        frame = frame.f_back
    return False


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
        folder = multirun_folder() if job_of_a_worker_sweep() and not under_submitit() else None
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
        """The run's work: a heartbeat thread while it runs; the first SIGTERM or Ctrl-C (SIGINT)
        raises KeyboardInterrupt (later ones, and any while the run is ending, are ignored; one
        that comes during an import, a gc callback or a finalizer is raised once that is done:
        :func:`_unsafe_to_interrupt`); on
        KeyboardInterrupt / SystemExit the run ends KILLED (resumable), on any other
        exception FAILED with the error recorded (:meth:`fail`); the exception is re-raised.
        In a multirun job run by a worker (a loky worker of joblib, ``n_jobs`` >= 2) a
        SIGTERM is re-raised as :class:`~gne.errors.JobKilled` (an ``Exception``) so the
        sweep records the job and goes on; under submitit it stays a KeyboardInterrupt, so
        that submitit writes no result (see the module's doc); where the jobs run in the
        process that launched the sweep (the basic launcher, joblib with ``n_jobs=1``) the
        signal stops the sweep: no later seed starts (:func:`job_of_a_worker_sweep`).
        :class:`~gne.errors.OwnerError` leaves the run alone (another process owns it). A
        clean exit ends a still-open run FINISHED."""
        self._in_running, self._stopping = True, False
        restore = self._install_stops()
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
            if isinstance(exc, _Stopped) and not under_submitit() and job_of_a_worker_sweep():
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

    def _install_stops(self):
        """SIGTERM and (where Python's own handler has it) SIGINT stop the run; returns what
        puts the handlers back."""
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
            if _unsafe_to_interrupt(frame) and deferred[0] < _MAX_DEFERRALS:
                deferred[0] += 1  # the stop comes once the import (the callback) is done
                timer = threading.Timer(_DEFER_S, again, (signum,))
                timer.daemon = True
                timer.start()
                return
            self._stopping = True
            if signum == signal.SIGINT:
                raise KeyboardInterrupt  # Ctrl-C, as Python's own handler raises it
            raise _Stopped(signum)

        # a SIGINT that is ignored (a joblib worker's) or handled by someone else stays theirs
        wanted = [signal.SIGTERM] + ([signal.SIGINT] if signal.getsignal(signal.SIGINT) is signal.default_int_handler
                                     else [])
        previous = {}
        try:
            for signum in wanted:
                previous[signum] = signal.signal(signum, stop)
        except ValueError:
            pass

        def restore() -> None:
            for signum, handler in previous.items():
                signal.signal(signum, handler)

        return restore
