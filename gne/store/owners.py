"""One writer per run: who owns a RUNNING run, and whether that owner is still alive.

A RUNNING run has an owner: tags ``gne.owner`` (``host:pid``), ``gne.owner.token`` and
``gne.owner.heartbeat`` (unix seconds, refreshed every episode and, while the run's work
runs, every :func:`heartbeat_interval` seconds by a thread). Another process takes the run
over only when the owner is gone: its pid is dead on the same host, or its heartbeat is
older than :func:`owner_timeout` (``GNE_OWNER_TIMEOUT`` seconds, default 600). Otherwise it
stops with :class:`~gne.errors.OwnerError` naming the run and its owner.
"""
from __future__ import annotations

import os
import socket
import time
from dataclasses import dataclass
from typing import Optional

from mlflow.entities import Run

from gne.process import set_current_run

OWNER_TAG, TOKEN_TAG, HEARTBEAT_TAG = "gne.owner", "gne.owner.token", "gne.owner.heartbeat"
JOB_TAG = "gne.owner.job"  # "<SLURM_JOB_ID>.<SLURM_RESTART_COUNT>" under Slurm
# "<SLURM_ARRAY_JOB_ID>_<SLURM_ARRAY_TASK_ID>" in an array job (every job of a submitit
# sweep): the name squeue shows. `scancel <SLURM_JOB_ID>` of the array's last task is the
# array's own id and cancels every task; `scancel <array>_<task>` cancels this one.
ARRAY_TAG = "gne.owner.job.array"
CLAIM_TAGS = (OWNER_TAG, TOKEN_TAG, HEARTBEAT_TAG, JOB_TAG, ARRAY_TAG)  # a writer's claim


def owner_timeout() -> float:
    """Seconds after which a RUNNING run's heartbeat counts as stale, so that another host
    may take it over (``GNE_OWNER_TIMEOUT``, default 600). On the same host a dead pid frees
    the run at once."""
    return float(os.environ.get("GNE_OWNER_TIMEOUT", "600"))


def heartbeat_interval() -> float:
    """Seconds between heartbeats of a running run (``GNE_HEARTBEAT_INTERVAL``, default
    min(60, timeout / 5))."""
    return float(os.environ.get("GNE_HEARTBEAT_INTERVAL", min(60.0, owner_timeout() / 5)))


_HELD: set[str] = set()  # owner tokens of the runs this process is writing now


def hold(token: str, run_id: str) -> None:
    """This process now writes ``run_id`` under ``token`` (the run of the current job)."""
    _HELD.add(token)
    set_current_run(run_id)


def release(token: str) -> None:
    """This process no longer writes the run it claimed with ``token``."""
    _HELD.discard(token)


@dataclass(frozen=True)
class Owner:
    """Who writes a RUNNING run: ``host``, ``pid``, the claim's ``token``, its last heartbeat."""

    host: str
    pid: int
    token: str
    heartbeat: float
    job: str = ""  # the Slurm job and its restart count, "" outside Slurm
    array: str = ""  # the array task "<array>_<task>" that job is, "" outside arrays

    @classmethod
    def of(cls, run: Run) -> Optional["Owner"]:
        """The owner a run's tags name, or None where it has none (or a malformed one)."""
        tags = run.data.tags
        try:
            host, _, pid = tags[OWNER_TAG].rpartition(":")
            return cls(host, int(pid), tags.get(TOKEN_TAG, ""), float(tags[HEARTBEAT_TAG]),
                       tags.get(JOB_TAG, ""), tags.get(ARRAY_TAG, ""))
        except (KeyError, ValueError):
            return None

    def earlier_incarnation(self) -> bool:
        """Owned by this very Slurm job before it was requeued (same job id, a lower restart
        count): Slurm runs one incarnation of a job at a time, so that owner is gone."""
        mine = slurm_job()
        if not (self.job and mine):
            return False
        (their_id, _, their_n), (my_id, _, my_n) = self.job.partition("."), mine.partition(".")
        try:
            return their_id == my_id and int(their_n or 0) < int(my_n or 0)
        except ValueError:
            return False

    def age(self) -> float:
        """Seconds since the owner's last heartbeat (>= 0)."""
        return max(0.0, time.time() - self.heartbeat)

    def __str__(self) -> str:
        job = self.array or self.job.partition(".")[0]
        slurm = f", Slurm job {job}" if job else ""
        return f"pid {self.pid} on {self.host}{slurm} (last heartbeat {self.age():.0f} s ago)"


def slurm_job() -> str:
    """``"<SLURM_JOB_ID>.<SLURM_RESTART_COUNT>"`` inside a Slurm job, else ""."""
    job = os.environ.get("SLURM_JOB_ID", "")
    return f"{job}.{os.environ.get('SLURM_RESTART_COUNT', '0')}" if job else ""


def slurm_array_task() -> str:
    """``"<SLURM_ARRAY_JOB_ID>_<SLURM_ARRAY_TASK_ID>"`` inside a task of a Slurm array job
    (what ``squeue`` and ``scancel`` call it), else ""."""
    array, task = os.environ.get("SLURM_ARRAY_JOB_ID", ""), os.environ.get("SLURM_ARRAY_TASK_ID", "")
    return f"{array}_{task}" if array and task and slurm_job() else ""


def slurm_tags() -> dict[str, str]:
    """The owner's Slurm tags (:data:`JOB_TAG`, :data:`ARRAY_TAG`) for this process, those
    that apply."""
    tags = {JOB_TAG: slurm_job(), ARRAY_TAG: slurm_array_task()}
    return {k: v for k, v in tags.items() if v}


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie (dead, not yet reaped) answers kill(pid, 0)
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[-1].split()[0] != "Z"
    except OSError:
        return True


def live_owner(run: Run) -> Optional[Owner]:
    """The owner of ``run`` if it is RUNNING and its owner is alive, else None (the run may
    be taken over). Alive: held by this process now; else, on this host, its pid lives and
    its heartbeat is fresh; on another host, its heartbeat is younger than
    :func:`owner_timeout`. Gone at once: an earlier incarnation of this requeued Slurm job
    (:meth:`Owner.earlier_incarnation`). A RUNNING run without owner tags (older gne)
    counts as gone."""
    if run.info.status != "RUNNING":
        return None
    owner = Owner.of(run)
    if owner is None:
        return None
    if owner.token and owner.token in _HELD:
        return owner
    if owner.age() > owner_timeout() or owner.earlier_incarnation():
        return None
    if owner.host == socket.gethostname():
        if owner.pid == os.getpid():  # left over from an earlier job of this (reused) worker
            return None
        return owner if _pid_alive(owner.pid) else None
    return owner
