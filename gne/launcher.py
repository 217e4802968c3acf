"""``hydra/launcher=slurm``: Hydra's submitit Slurm launcher, with a sweep that survives jobs
ending without a result.

Hydra's launcher waits for the jobs' results in order and raises submitit's
``UncompletedJobError`` at the first job that has none (``scancel``, a node lost, a SIGKILL
past the time limit): the sweep stops waiting, prints a traceback, and the jobs after it are
never reported. :class:`SlurmLauncher` waits for every job, turns a job without a result into
a failed job of the sweep (:func:`gne.sweep.uncompleted`: one line in the failed-jobs summary,
with the command that reruns it, exit 1), and in the job's own process records the run a
stopped job marked KILLED (:func:`gne.sweep.stopped`). Needs ``pip install -e '.[cluster]'``.
"""
from __future__ import annotations

import contextlib
import io
import logging
import os
import subprocess
import time
from pathlib import Path
from typing import Any, Sequence

from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, filter_overrides
from hydra_plugins.hydra_submitit_launcher.config import BaseQueueConf
from hydra_plugins.hydra_submitit_launcher.submitit_launcher import SlurmLauncher as _HydraSlurmLauncher
from omegaconf import OmegaConf

from gne import sweep
from gne.errors import GneError

log = logging.getLogger("gne")


class SlurmLauncher(_HydraSlurmLauncher):
    """Hydra's ``SlurmLauncher``; a job without a result is a failed job of the sweep."""

    def __call__(self, sweep_overrides: list[str], job_dir_key: str, job_num: int, job_id: str,
                 singleton_state: dict[type, Singleton]) -> JobReturn:
        """The job, in its Slurm job's process. A job stopped by a signal (its run is
        KILLED; the interrupt goes on, so that submitit writes no result and a requeued job
        stays unfinished) is recorded with its run first."""
        try:
            return super().__call__(sweep_overrides, job_dir_key, job_num, job_id, singleton_state)
        except (KeyboardInterrupt, SystemExit) as exc:
            assert self.config is not None
            try:
                sweep.stopped(self.config, job_num, sweep_overrides, exc)
            except OSError as err:  # the record is a courtesy; the stop goes on
                log.warning("could not record the stopped job #%d: %s", job_num, err)
            raise

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        """Submit the jobs as one Slurm array (as hydra-submitit-launcher 1.2 does) and wait
        for all of them; each job without a result becomes a :class:`~gne.sweep.FailedJob`.

        Returns:
            one :class:`JobReturn` per job, in the order of ``job_overrides``.
        """
        import submitit  # the launcher's own lazy import: plugin discovery stays fast

        assert self.config is not None and len(job_overrides) > 0
        specific = {"max_num_timeout"}
        try:
            executor = submitit.AutoExecutor(
                cluster=self._EXECUTOR, folder=self.params["submitit_folder"],
                **{f"{self._EXECUTOR}_{k}": v for k, v in self.params.items() if k in specific})
        except RuntimeError as err:  # submitit's 'Could not detect "srun"': no Slurm here
            raise GneError(f"hydra/launcher=slurm: {str(err).strip()} (Slurm's commands are not on PATH)") from None
        base = set(OmegaConf.structured(BaseQueueConf).keys())
        executor.update_parameters(**{k if k in base else f"{self._EXECUTOR}_{k}": v
                                      for k, v in self.params.items()
                                      if k not in specific | {"submitit_folder"}})
        log.info(f"Submitit '{self._EXECUTOR}' sweep output dir : {self.config.hydra.sweep.dir}")
        sweep_dir = Path(str(self.config.hydra.sweep.dir))
        sweep_dir.mkdir(parents=True, exist_ok=True)
        if "mode" in self.config.hydra.sweep:
            os.chmod(sweep_dir, mode=int(str(self.config.hydra.sweep.mode), 8))
        params = []
        for idx, overrides in enumerate(job_overrides, start=initial_job_idx):
            log.info(f"\t#{idx} : {' '.join(filter_overrides(overrides))}")
            params.append((list(overrides), "hydra.sweep.dir", idx, f"job_id_for_{idx}", Singleton.get_state()))
        try:  # sbatch's own output comes in the one line below, not before it
            with contextlib.redirect_stderr(io.StringIO()):
                jobs = executor.map_array(self, *zip(*params, strict=True))
        except (submitit.core.utils.FailedJobError, OSError) as err:  # sbatch refused the array
            lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
            raise GneError(f"hydra/launcher=slurm: sbatch failed, no job was submitted: "
                           f"{lines[-1] if lines else type(err).__name__}") from None
        returns = []
        for (overrides, _, idx, _, _), job in zip(params, jobs, strict=True):
            try:
                returns.append(_result(job))
                continue
            except submitit.core.utils.UncompletedJobError:
                why = f"Slurm job {job.job_id} ended {slurm_state(job.job_id) or job.state}, no result"
            except submitit.core.utils.FailedJobError as err:  # raised outside Hydra's job
                lines = [ln.strip() for ln in str(err).splitlines() if ln.strip()]
                why = f"Slurm job {job.job_id} raised {lines[-1] if lines else '?'}"
            log_file = os.path.relpath(job.paths.stderr)
            log_file = str(job.paths.stderr) if log_file.startswith("..") else log_file
            failed = sweep.uncompleted(self.config, idx, overrides, f"{why} (its log: {log_file})")
            returns.append(JobReturn(overrides=overrides, status=JobStatus.COMPLETED, _return_value=failed))
        return returns


# Slurm states of a job that will still run (sacct's names); submitit's own list lacks a few
ALIVE = ("PENDING", "RUNNING", "REQUEUED", "REQUEUE_HOLD", "REQUEUE_FED", "COMPLETING", "CONFIGURING",
         "SUSPENDED", "PREEMPTED", "RESIZING", "SIGNALING", "STAGE_OUT")


def slurm_state(job_id: str) -> str:
    """The state of the latest incarnation of Slurm job ``job_id`` (``sacct``), "" if unknown."""
    try:
        out = subprocess.run(["sacct", "-X", "-n", "-P", "-o", "State", "-j", job_id], capture_output=True,
                             text=True, timeout=60).stdout.split("\n")
    except (OSError, subprocess.SubprocessError):
        return ""
    states = [ln.strip() for ln in out if ln.strip()]
    return states[-1] if states else ""


def _result(job: Any, poll_s: float = 10.0) -> JobReturn:
    """The job's result. submitit keeps the first finished state it sees of a job and then
    raises ``UncompletedJobError`` for a job without a result; a requeued job was seen so
    (done to submitit while Slurm had it PENDING again). While Slurm says the job will still
    run, wait for it instead."""
    import submitit

    while True:
        try:
            return job.results()[0]
        except submitit.core.utils.UncompletedJobError:
            state = slurm_state(job.job_id)
            if state.split(" ")[0] not in ALIVE:
                raise
            log.info("Slurm job %s is %s (submitit saw %s): waiting for it", job.job_id, state, job.state)
            while not job.paths.result_pickle.exists() and slurm_state(job.job_id).split(" ")[0] in ALIVE:
                time.sleep(poll_s)
