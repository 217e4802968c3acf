"""What a Slurm job of ``hydra/launcher=slurm`` does when the scheduler stops it, without a
scheduler: the SIGTERM under submitit, the owner's Slurm tags, the sweep's records of a
stopped job and of a job without a result. tests/test_slurm.py runs the same through a real
Slurm (slow)."""
import os
import signal
import time

import pytest
from omegaconf import OmegaConf

from gne import sweep
from gne.store import Owner, Recorder, owners
from tests.helpers import store_runs
from tests.test_failures import AGENT, make_config


def test_sigterm_under_submitit_marks_the_run_killed_and_stays_an_interrupt(store, monkeypatch):
    """submitit ignores SIGTERM (its handler only logs it); inside ``running()`` gne's handler
    ends the run KILLED and the interrupt goes on (no JobKilled: submitit must write no
    result, or a requeued job would look finished). submitit's handler is back afterwards."""
    monkeypatch.setenv("SUBMITIT_EXECUTOR", "slurm")

    def bypass(signum, frame):  # what submitit's SignalHandler.bypass does
        pass

    previous = signal.signal(signal.SIGTERM, bypass)
    try:
        rec = Recorder(make_config(store), AGENT, "seed: 0\n")
        with pytest.raises(KeyboardInterrupt) as caught:
            with rec.running():
                rec.start()
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(5)  # the signal arrives long before this ends
        assert type(caught.value).__name__ == "_Stopped", caught.value
        assert signal.getsignal(signal.SIGTERM) is bypass
    finally:
        signal.signal(signal.SIGTERM, previous)
    _, (run,) = store_runs(store)
    assert run.info.status == "KILLED" and run.data.tags["gne.killed"] == "_Stopped: stopped by signal 15"


def test_an_array_task_records_the_name_scancel_takes(store, monkeypatch):
    """Task 1 of array 12 runs as job 13: ``gne.owner.job`` = 13.0 (the restart count decides
    takeovers), ``gne.owner.job.array`` = 12_1 (``scancel 12`` would cancel the whole array),
    and a refused second writer is told which Slurm job holds the run."""
    for k, v in {"SLURM_JOB_ID": "13", "SLURM_RESTART_COUNT": "0", "SLURM_ARRAY_JOB_ID": "12",
                 "SLURM_ARRAY_TASK_ID": "1"}.items():
        monkeypatch.setenv(k, v)
    rec = Recorder(make_config(store), AGENT, "seed: 0\n")
    rec.start()
    _, (run,) = store_runs(store)
    assert run.data.tags["gne.owner.job"] == "13.0" and run.data.tags["gne.owner.job.array"] == "12_1"
    owner = Owner.of(run)
    assert owner is not None and owner.array == "12_1" and "Slurm job 12_1" in str(owner)
    monkeypatch.delenv("SLURM_ARRAY_JOB_ID")
    monkeypatch.delenv("SLURM_ARRAY_TASK_ID")
    assert owners.slurm_tags() == {"gne.owner.job": "13.0"}  # a job outside an array
    monkeypatch.delenv("SLURM_JOB_ID")
    assert owners.slurm_tags() == {}


def sweep_config(folder):
    return OmegaConf.create({"hydra": {"sweep": {"dir": str(folder)},
                                       "overrides": {"hydra": ["hydra/launcher=slurm", "hydra.sweep.dir=x"]}}})


def test_a_cancelled_job_is_one_line_of_the_summary_with_its_killed_run(tmp_path):
    """The job stopped by scancel recorded its run (:func:`gne.sweep.stopped`, in the job);
    the launcher, finding no result, keeps that run in the job's line; a job that died
    before it could record anything has no run. One line each, and the rerun command."""
    config = sweep_config(tmp_path)
    owners.hold("token", "abc123")  # the job's process writes run abc123
    try:
        sweep.stopped(config, 1, ["budget=smoke", "seed=1"], KeyboardInterrupt("stopped by signal 15"))
    finally:
        owners.release("token")
    sweep.write(config, {"num": 0, "overrides": ["budget=smoke", "seed=0"], "status": "COMPLETED"})
    failed = sweep.uncompleted(config, 1, ["budget=smoke", "seed=1"], "Slurm job 12_1 ended CANCELLED by 0, no result")
    assert (failed.run_id, failed.killed) == ("abc123", True)
    lost = sweep.uncompleted(config, 2, ["budget=smoke", "seed=2"], "Slurm job 12_2 ended FAILED, no result")
    assert (lost.run_id, lost.killed) == (None, False)
    text = sweep.summary(config, sweep.read(config))
    assert text is not None
    lines = text.splitlines()
    assert lines[0].startswith("2 of 3 jobs failed")
    assert lines[1] == "  #1 budget=smoke seed=1: Slurm job 12_1 ended CANCELLED by 0, no result [run abc123, KILLED]"
    assert lines[2] == "  #2 budget=smoke seed=2: Slurm job 12_2 ended FAILED, no result"
    assert lines[-1] == "  python -m gne.run -m hydra/launcher=slurm budget=smoke seed=1,2"
