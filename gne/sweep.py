"""Sweeps that survive failures: what the Hydra callback does in a multirun.

Hydra's sweeper re-raises the first failed job's exception once its batch is back, which
aborts the multirun (later batches never start) and prints one traceback. Instead, at the
end of each job (in the job's own process: a joblib worker, a submitit job) a failed job
is written down in ``<sweep dir>/.gne/jobs/<num>.json``, its traceback goes to the job's
log, and its result is turned into a :class:`FailedJob` value so that the sweep goes on.
When the multirun ends (in the process that started it), :func:`end` prints which (config,
seed) failed, with its error and run, and the command that reruns just those (finished
runs are reused, killed and failed ones resume), writes the same to
``<sweep dir>/failed.txt``, and exits with status 1.

The callback is :class:`PrepareStore` (``hydra.callbacks`` in ``conf/config.yaml``), which
also validates a run's config (a sweep's, where it sweeps the seed alone) before Hydra makes
its folder and before it prepares the store: bad input is one line and leaves nothing
behind (:func:`refuse_bad_config`); single runs are otherwise left to Hydra.
"""
from __future__ import annotations

import copy
import json
import logging
import os
import shlex
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Optional

from hydra.core.utils import JobStatus
from hydra.experimental.callback import Callback
from omegaconf import DictConfig

from gne.cli import exit_with, full_error_wanted, one_line
from gne.errors import GneError, JobKilled, StoreError, describe
from gne.process import clear_sweep_stop, current_run_id, forget_current_run, install_sweep_stop, sweep_stopped

log = logging.getLogger("gne")
RECORDS = Path(".gne") / "jobs"
# hydra overrides that belong to one sweep, not to its rerun
_NOT_RERUN = ("hydra.mode=", "hydra.sweep.dir=", "hydra.sweep.subdir=", "hydra.job.",
              "hydra.run.dir=", "hydra.runtime.")


@dataclass
class FailedJob:
    """What a failed job returns instead of raising: the sweep goes on."""

    num: int
    overrides: list[str]
    error: str
    run_id: Optional[str]
    killed: bool = False

    def __str__(self) -> str:
        return f"job #{self.num} failed: {self.error}"


def _multirun(config: DictConfig) -> bool:
    try:
        return str(config.hydra.mode) in ("MULTIRUN", "RunMode.MULTIRUN")
    except Exception:  # noqa: BLE001 - no hydra node
        return False


def _records(config: DictConfig) -> Path:
    return Path(str(config.hydra.sweep.dir)) / RECORDS


def start(config: DictConfig) -> None:
    """Multirun start (launching process): forget records of an earlier sweep in this folder,
    and make a SIGTERM to this process stop the whole sweep (:func:`install_sweep_stop`)."""
    folder = _records(config)
    if folder.is_dir():
        for f in folder.glob("*.json"):
            f.unlink()
    launcher = config.hydra.launcher
    install_sweep_stop(Path(str(config.hydra.sweep.dir)), str(launcher.get("_target_", "")),
                       launcher.get("n_jobs"))


def job_start(config: DictConfig) -> None:
    """Start of one job (its own process, maybe a reused worker): no run is its own yet."""
    forget_current_run()


def run_end(config: DictConfig, job_return: Any) -> None:
    """End of a single run: bad input (a config error, a :class:`~gne.errors.GneError`) is
    reported here as one line and exits (2 for config errors, else 1), before Hydra prints
    "Error executing job with overrides ..." and a traceback."""
    if job_return is None or job_return.status != JobStatus.FAILED or full_error_wanted():
        return
    exc = job_return._return_value
    if isinstance(exc, GneError) or (isinstance(exc, Exception) and one_line(exc) is not None):
        exit_with(exc)  # SystemExit: Hydra turns a callback's exceptions into warnings


def job_end(config: DictConfig, job_return: Any) -> None:
    """End of one job (its own process): record it; a failed job's result becomes a
    :class:`FailedJob` so that Hydra's sweeper does not abort the sweep."""
    if not _multirun(config):
        return
    num = int(config.hydra.job.num)
    record: dict[str, Any] = {"num": num, "overrides": list(job_return.overrides or []),
                              "status": job_return.status.name}
    if job_return.status == JobStatus.FAILED:
        exc = job_return._return_value
        failed = FailedJob(num, record["overrides"], describe(exc), current_run_id(),
                           isinstance(exc, JobKilled))
        record.update(error=failed.error, run_id=failed.run_id, killed=failed.killed,
                      output_dir=str(config.hydra.runtime.output_dir))
        log.error("job #%d (%s) failed: %s", num, " ".join(record["overrides"]), failed.error,
                  exc_info=(type(exc), exc, exc.__traceback__) if isinstance(exc, BaseException) else None)
        job_return.status = JobStatus.COMPLETED
        job_return.return_value = failed
    else:
        record["run_id"] = current_run_id()
    write(config, record)


def write(config: DictConfig, record: dict[str, Any]) -> None:
    """Write (or replace) the record of job ``record["num"]`` of the sweep of ``config``."""
    folder = _records(config)
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{record['num']}.json.tmp"
    tmp.write_text(json.dumps(record))
    os.replace(tmp, folder / f"{record['num']}.json")


def read(config: DictConfig) -> list[dict]:
    folder = _records(config)
    out = []
    for f in sorted(folder.glob("*.json"), key=lambda p: int(p.stem)) if folder.is_dir() else []:
        try:
            out.append(json.loads(f.read_text()))
        except (OSError, ValueError):
            continue
    return out


def stopped(config: DictConfig, num: int, overrides: list[str], exc: BaseException) -> None:
    """A job's process is stopped (a scheduler's SIGTERM, its run marked KILLED): record it
    with its run, in case no later incarnation of the job (a requeue) replaces the record."""
    write(config, {"num": num, "overrides": list(overrides), "status": "FAILED", "killed": True,
                   "error": describe(exc), "run_id": current_run_id()})


def uncompleted(config: DictConfig, num: int, overrides: list[str], why: str) -> FailedJob:
    """A job that ended without a result (``scancel``, a node lost, SIGKILL): its record
    says ``why`` (e.g. "Slurm job 7_1 ended CANCELLED by 0, no result"), keeping the run the
    job itself named when it was stopped; the sweep goes on and lists it at the end."""
    records = {r["num"]: r for r in read(config)}
    mine = records.get(num, {})
    known = mine.get("status") == "FAILED" and mine.get("killed")  # stopped by a signal
    failed = FailedJob(num, list(overrides), why, mine.get("run_id") if known else None, bool(known))
    write(config, {"num": num, "overrides": failed.overrides, "status": "FAILED", "error": why,
                   "run_id": failed.run_id, "killed": failed.killed})
    log.error("job #%d (%s) failed: %s", num, " ".join(map(_plain, failed.overrides)), why)
    return failed


def _plain(override: str) -> str:
    """Hydra escapes ':' in the overrides it generates for jobs (``tracking.uri=http\\://…``);
    a colon needs no escape on a command line."""
    return override.replace("\\:", ":")


def _seed_of(overrides: list[str]) -> tuple[Optional[str], list[str]]:
    seed, rest = None, []
    for o in map(_plain, overrides):
        if o.startswith("seed="):
            seed = o[len("seed="):]
        else:
            rest.append(o)
    return seed, rest


def rerun_commands(config: DictConfig, failed: list[dict]) -> list[str]:
    """One multirun command per distinct set of overrides (seed aside), over the failed
    jobs' seeds, with the sweep's launcher settings."""
    hydra_overrides = [str(o) for o in config.hydra.overrides.hydra
                       if not str(o).startswith(_NOT_RERUN)]
    groups: dict[tuple[str, ...], list[str]] = {}
    singles: list[list[str]] = []
    for rec in failed:
        seed, rest = _seed_of(rec["overrides"])
        if seed is None:
            singles.append(rest)
        else:
            groups.setdefault(tuple(rest), []).append(seed)
    cmds = []
    for group, seeds in groups.items():
        cmds.append(shlex.join(["python", "-m", "gne.run", "-m", *hydra_overrides, *group,
                                f"seed={','.join(seeds)}"]))
    for rest in singles:
        cmds.append(shlex.join(["python", "-m", "gne.run", "-m", *hydra_overrides, *rest]))
    return cmds


def summary(config: DictConfig, records: list[dict]) -> Optional[str]:
    """The report of the failed jobs, or None when every job succeeded."""
    failed = [r for r in records if r.get("status") == "FAILED"]
    if not failed:
        return None
    sweep_dir = Path(str(config.hydra.sweep.dir))
    lines = [f"{len(failed)} of {len(records)} jobs failed (each job's log: {sweep_dir}/<num>/):"]
    for r in failed:
        run = f" [run {r['run_id']}, {'KILLED' if r.get('killed') else 'FAILED'}]" if r.get("run_id") else ""
        lines.append(f"  #{r['num']} {' '.join(map(_plain, r['overrides']))}: {r.get('error', '?')}{run}")
    lines.append("rerun just those (finished runs are reused; killed and failed runs resume):")
    lines += [f"  {c}" for c in rerun_commands(config, failed)]
    return "\n".join(lines)


def end(config: DictConfig) -> None:
    """Multirun end (launching process): report failed jobs and exit 1 if there were any;
    a sweep stopped by a signal (:func:`stop_sweep`) exits 128 + the signal, in one line."""
    records = read(config)
    sweep_dir = Path(str(config.hydra.sweep.dir))
    signum = sweep_stopped(sweep_dir)
    if signum is not None:
        killed = sum(1 for r in records if r.get("killed") and r.get("run_id"))
        left = sum(1 for r in records if r.get("killed") and not r.get("run_id"))
        clear_sweep_stop(sweep_dir)
        sys.stderr.write(f"gne: stopped by signal {signum}: {killed} running job(s) marked KILLED, "
                         f"{left} not started; the same command resumes the sweep\n")
        sys.stderr.flush()
        raise SystemExit(128 + signum)
    text = summary(config, records)
    if text is None:
        if records:
            log.info("sweep done: %d jobs, none failed", len(records))
        return
    try:
        (sweep_dir / "failed.txt").write_text(text + "\n")
    except OSError:
        pass
    sys.stderr.write(f"\ngne: {text}\n")
    sys.stderr.flush()
    raise SystemExit(1)


def refuse_bad_config(config: DictConfig) -> None:
    """Validate a run's composed config (:func:`gne.config.validate`) before Hydra makes the
    run's folder (``outputs/...``) and before the store is touched: bad input is one line,
    exit 2, and leaves nothing behind.

    Args:
        config: the config Hydra composed, its ``hydra`` node included.
    """
    from omegaconf import open_dict, read_write

    from gne.config import validate

    job = copy.deepcopy(config)
    with read_write(job), open_dict(job):
        del job["hydra"]  # as Hydra hands the config to the job
    try:
        validate(job)
    except Exception as exc:  # noqa: BLE001 - bad input exits here; anything else is the job's to raise
        if full_error_wanted() or one_line(exc) is None:
            return
        exit_with(exc)  # SystemExit: Hydra turns a callback's exceptions into warnings


def seeds_alone(config: DictConfig) -> bool:
    """Whether a multirun sweeps the seed alone (``-m seed=0-4``, or nothing): then the config
    composed for the sweep is every job's but for its seed, and is validated before any job
    starts. Other sweeps' jobs are validated each in its own job (a bad one is a failed job of
    the sweep's summary).

    Args:
        config: the multirun's config.
    Returns:
        True where every sweep override is ``seed=``.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parsed = OverridesParser.create().parse_overrides([str(o) for o in config.hydra.overrides.task])
    swept = [o for o in parsed if o.is_sweep_override()]
    return all(o.key_or_group == "seed" for o in swept)


class PrepareStore(Callback):
    """Hydra callback (``hydra.callbacks`` in ``conf/config.yaml``): make the store and
    experiment before the (parallel) jobs start (a store that cannot be written stops the
    sweep here, before any job); in a multirun, collect the jobs that failed, let the others
    go on, and at the end print which (config, seed) failed with the command that reruns
    just those, and exit non-zero."""

    def _prepare(self, config: DictConfig) -> None:
        from gne.store import prepare_store  # MLflow: once the config is valid

        try:
            prepare_store(config.tracking.uri, config.tracking.experiment)
        except StoreError as err:  # Hydra would turn it into a warning and start the jobs
            exit_with(err)

    def on_run_start(self, config: DictConfig, **kwargs: Any) -> None:
        refuse_bad_config(config)
        self._prepare(config)

    def on_run_end(self, config: DictConfig, job_return: Any = None, **kwargs: Any) -> None:
        run_end(config, job_return)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        if seeds_alone(config):  # every job is this config at another seed
            refuse_bad_config(config)
        self._prepare(config)
        start(config)

    def on_job_start(self, config: DictConfig, **kwargs: Any) -> None:
        job_start(config)

    def on_job_end(self, config: DictConfig, job_return: Any, **kwargs: Any) -> None:
        job_end(config, job_return)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        end(config)
