"""Beyond one machine, end to end with real processes: sweeps through ``python -m gne.run``
into a real PostgreSQL-backed MLflow server and into sqlite, killed and failed jobs, two
writers on one run, the submitit launchers. Everything binds to 127.0.0.1; every loop is
bounded; every server started here is stopped here. All of it is ``make test-slow``.
"""
import os
import shlex
import signal
import time
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from gne.store import mean_rewards
from tests.helpers import PROCESSES, ROOT, SERVICES, free_port, gne, store_runs

pytestmark = pytest.mark.slow
SMOKE = ("budget=smoke", "planner=rs")  # the plain rollout: no compile in each of many jobs
N = 3  # budget=smoke


def by_seed(rs):
    out = {}
    for r in rs:
        out.setdefault(int(r.data.tags["gne.seed"]), []).append(r)
    return out


def points(client, run_id):
    """Every ``mean_reward`` point logged, duplicates included (two writers show here)."""
    return len(client.get_metric_history(run_id, "mean_reward"))


def artifacts(client, run_id, n):
    names = {a.path for a in client.list_artifacts(run_id)}
    traces = {a.path for a in client.list_artifacts(run_id, "traces")}
    ckpt = {a.path for a in client.list_artifacts(run_id, "checkpoint")}
    assert "config.yaml" in names, names
    assert traces == {f"traces/episode_{t:03d}.npz" for t in range(n + 1)}, traces
    assert ckpt == {"checkpoint/state.pt"}


# -- the tracking server: the `server` fixture of conftest.py -------------------------------------


@PROCESSES
def test_sigterm_stops_an_in_process_sweep(tmp_path):
    """The basic launcher runs the seeds one after another in this process: a SIGTERM to it
    (``kill``, the stop of a ``make table6``) stops the sweep; the running seed ends KILLED
    (resumable) and no later seed starts. (A joblib worker's SIGTERM stops its job only:
    the test below.)"""
    uri = f"sqlite:///{tmp_path / 'm.db'}"
    proc = gne(*SMOKE, "budget.N=30", f"tracking.uri={uri}", f"hydra.sweep.dir={tmp_path / 'sweep'}",
               "-m", "seed=0-2", popen=True)
    try:
        deadline, started = time.monotonic() + 240, None
        while started is None and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.5)
            client, rs = store_runs(uri)
            started = next((r for r in rs if r.info.status == "RUNNING"
                            and points(client, r.info.run_id) >= 2), None)
        assert started is not None, "seed 0 never got going"
        proc.send_signal(signal.SIGTERM)
        proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode != 0
    client, rs = store_runs(uri)
    assert [(r.data.tags["gne.seed"], r.info.status) for r in rs] == [("0", "KILLED")]


@SERVICES
def test_server_sweep_survives_a_killed_job_and_resumes_it(server, tmp_path):
    """4 jobs, 2 at a time, into the server; one worker is killed (SIGTERM) mid-run: its
    run ends KILLED, the other jobs finish, the sweep says so; the same command resumes it.
    Every run and artifact is then in the server (PostgreSQL + --artifacts-destination)."""
    n = 6
    sweep = [*SMOKE, f"budget.N={n}", f"tracking.uri={server.uri}", "tracking.experiment=scale",
             "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
             f"hydra.sweep.dir={tmp_path / 'sweep'}", "-m", "seed=0-3"]
    proc = gne(*sweep, popen=True)
    client = MlflowClient(tracking_uri=server.uri)
    victim = None
    try:
        deadline = time.monotonic() + 240
        while victim is None and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.5)
            for r in store_runs(server.uri, "scale")[1]:
                if (r.data.tags.get("gne.seed") == "1" and r.info.status == "RUNNING"
                        and points(client, r.info.run_id) >= 2):
                    victim = r
                    break
        assert victim is not None, "seed 1 never got going"
        pid = int(victim.data.tags["gne.owner"].rpartition(":")[2])
        os.kill(pid, signal.SIGTERM)  # the worker that writes seed 1
        out, err = proc.communicate(timeout=300)
    finally:
        proc.kill()
    assert proc.returncode == 1, err[-3000:]
    assert "1 of 4 jobs failed" in err and "JobKilled" in err, err[-3000:]
    client, rs = store_runs(server.uri, "scale")
    assert client.get_run(victim.info.run_id).info.status == "KILLED"
    assert sorted(r.info.status for r in rs) == ["FINISHED"] * 3 + ["KILLED"]

    again = gne(*sweep)
    assert again.returncode == 0, again.stderr[-3000:]
    client, rs = store_runs(server.uri, "scale")
    seeds = by_seed(rs)
    assert sorted(seeds) == [0, 1, 2, 3] and all(len(v) == 1 for v in seeds.values())
    assert seeds[1][0].info.run_id == victim.info.run_id
    assert seeds[1][0].data.tags["gne.resumes"] == "1"
    for (r,) in seeds.values():
        assert r.info.status == "FINISHED"
        assert len(mean_rewards(client, r.info.run_id)) == n + 1
        assert r.info.artifact_uri.startswith("mlflow-artifacts:/")  # through the server
        artifacts(client, r.info.run_id, n)
        stored = list((server.artifacts).rglob(f"{r.info.run_id}/artifacts/traces/*.npz"))
        assert len(stored) == n + 1
    assert not (tmp_path / "sweep" / "mlruns").exists() and not (ROOT / "mlruns").exists()


# -- a 20-job sweep with an injected failure ----------------------------------------------------
@PROCESSES
def test_twenty_jobs_one_failure_then_only_what_is_missing(tmp_path):
    """20 smoke jobs, 2 workers, on a fresh sqlite store; the reward raises mid-run for
    seed 7 (tests/faulty.py): 19 FINISHED, 1 FAILED with its error, exit 1 with the command
    that reruns seed 7; that command then runs only seed 7, the whole sweep nothing."""
    uri = f"sqlite:///{tmp_path / 'm.db'}"
    sweep = [*SMOKE, "env.reward=tests.faulty:reward", f"tracking.uri={uri}",
             "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
             f"hydra.sweep.dir={tmp_path / 'sweep'}", "-m", "seed=0-19"]
    t0 = time.perf_counter()
    out = gne(*sweep, env={"GNE_FAULT_SEED": "7"}, timeout=600)
    wall = time.perf_counter() - t0
    assert out.returncode == 1, out.stderr[-3000:]
    err = out.stderr
    assert "1 of 20 jobs failed" in err and "RuntimeError: injected fault" in err, err[-3000:]
    client, rs = store_runs(uri)
    seeds = by_seed(rs)
    assert len(rs) == 20 and sorted(seeds) == list(range(20))
    failed = seeds[7][0]
    assert failed.info.status == "FAILED"
    assert failed.data.tags["gne.error"] == "RuntimeError: injected fault (GNE_FAULT_SEED=7)"
    assert "Traceback" in Path(client.download_artifacts(failed.info.run_id, "error.txt")).read_text()
    assert all(v[0].info.status == "FINISHED" for s, v in seeds.items() if s != 7)
    ends = {r.info.run_id: r.info.end_time for r in rs}
    print(f"20-job sweep on sqlite: {wall:.0f} s")

    cmds = [ln.strip() for ln in err.splitlines() if ln.strip().startswith("python -m gne.run")]
    assert len(cmds) == 1 and cmds[0].endswith("seed=7"), cmds
    rerun = gne(*shlex.split(cmds[0])[3:])  # the printed `python -m gne.run ...`, as it is
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    client, rs = store_runs(uri)
    assert len(rs) == 20 and all(r.info.status == "FINISHED" for r in rs)
    for r in rs:
        if r.info.run_id != failed.info.run_id:
            assert r.info.end_time == ends[r.info.run_id]  # reused, not rerun
    resumed = client.get_run(failed.info.run_id)  # it had a checkpoint: resumed in place
    assert resumed.data.tags["gne.resumes"] == "1" and "gne.error" not in resumed.data.tags
    assert len(mean_rewards(client, failed.info.run_id)) == N + 1

    whole = gne(*sweep, timeout=600)
    assert whole.returncode == 0, whole.stderr[-3000:]
    client, rs = store_runs(uri)
    assert {r.info.run_id: r.info.end_time for r in rs} == {
        **ends, failed.info.run_id: resumed.info.end_time}


# -- one writer per run -------------------------------------------------------------------------
@PROCESSES
def test_two_processes_on_one_config_make_one_run(tmp_path):
    """The same command started twice at once: one process writes the run, the other stops
    with a message naming the run and its owner; the run has exactly N + 1 points."""
    uri = f"sqlite:///{tmp_path / 'm.db'}"
    n = 6
    args = (*SMOKE, f"budget.N={n}", "seed=11", f"tracking.uri={uri}")
    a, b = gne(*args, popen=True), gne(*args, popen=True)
    try:
        outs = [p.communicate(timeout=300) for p in (a, b)]
    finally:
        a.kill()
        b.kill()
    codes = sorted([a.returncode, b.returncode])
    client, rs = store_runs(uri)
    assert len(rs) == 1, [r.info.run_id for r in rs]
    run = rs[0]
    assert run.info.status == "FINISHED" and points(client, run.info.run_id) == n + 1
    loser = [o for p, o in zip((a, b), outs, strict=True) if p.returncode != 0]
    if codes == [0, 0]:  # the second only looked after the first had finished: reused
        assert any("reusing FINISHED run" in o[1] for o in outs)
    else:
        assert codes == [0, 1], outs
        (_, err), = loser
        assert f"run {run.info.run_id}" in err and "is RUNNING, written by pid" in err, err[-2000:]
        assert "Traceback" not in err


# -- submitit -----------------------------------------------------------------------------------
@PROCESSES
def test_submitit_local_sweep(tmp_path):
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher",
                        reason="hydra-submitit-launcher missing: pip install -e '.[cluster]'")
    uri = f"sqlite:///{tmp_path / 'm.db'}"
    out = gne(*SMOKE, f"tracking.uri={uri}", "hydra/launcher=submitit_local",
              "hydra.launcher.timeout_min=10", "hydra.launcher.cpus_per_task=1",
              "threads=${hydra:launcher.cpus_per_task}",
              f"hydra.sweep.dir={tmp_path / 'sweep'}", "-m", "seed=0-3")
    assert out.returncode == 0, out.stderr[-3000:]
    client, rs = store_runs(uri)
    assert sorted(int(r.data.tags["gne.seed"]) for r in rs) == [0, 1, 2, 3]
    for r in rs:
        assert r.info.status == "FINISHED" and r.data.params["threads"] == "1"
        assert len(mean_rewards(client, r.info.run_id)) == N + 1
        assert r.data.tags["mlflow.source.name"].startswith("python -m gne.run")


def test_slurm_preset_submits_what_it_says(tmp_path):
    """``hydra/launcher=slurm`` as sbatch sees it (a stand-in sbatch keeps the script and
    refuses the job: there is no Slurm here)."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher",
                        reason="hydra-submitit-launcher missing: pip install -e '.[cluster]'")
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "sbatch").write_text(f"#!/bin/sh\ncp \"$1\" {tmp_path}/job.sh\n"
                                 "echo 'sbatch: error: no Slurm here' >&2\nexit 1\n")
    (fake / "srun").write_text("#!/bin/sh\nexit 1\n")
    for f in fake.iterdir():
        f.chmod(0o755)
    uri = f"sqlite:///{tmp_path / 'm.db'}"
    out = gne(*SMOKE, f"tracking.uri={uri}", "hydra/launcher=slurm",
              "hydra.launcher.partition=cpu", "threads=${hydra:launcher.cpus_per_task}",
              f"hydra.sweep.dir={tmp_path / 'sweep'}", "-m", "seed=0-3",
              env={"PATH": f"{fake}:{os.environ['PATH']}"})
    assert out.returncode != 0
    script = (tmp_path / "job.sh").read_text()
    for line in ("--array=0-3%4", "--cpus-per-task=1", "--partition=cpu", "--signal=USR2@120",
                 "--time=240", "--mem=4GB"):
        assert f"#SBATCH {line}" in script, script
    assert store_runs(uri)[1] == []  # no job ran


# -- bad input on the command line --------------------------------------------------------------
def test_bad_input_is_one_line_and_fast(tmp_path):
    uri = f"sqlite:///{tmp_path / 'm.db'}"
    out = gne("explorer=nope", f"tracking.uri={uri}")
    assert out.returncode == 2
    assert out.stderr.strip().startswith("error: explorer=nope: no such option (choose from: ")
    assert "heating" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    out = gne("budget.n=0", f"tracking.uri={uri}")
    assert out.returncode == 2 and out.stderr.strip() == "error: budget.n must be >= 1, got 0"
    assert store_runs(uri)[1] == []  # nothing recorded

    # a single run, and a sweep (stopped before any job starts)
    for bad, words, multirun in (
            ("sqlite:////proc/x.db", "cannot write the sqlite store /proc/x.db", ()),
            (f"http://127.0.0.1:{free_port()}", "no MLflow server answers", ("-m", "seed=0,1"))):
        t0 = time.perf_counter()
        out = gne(*SMOKE, f"tracking.uri={bad}", *multirun, timeout=120)
        assert time.perf_counter() - t0 < 60, "took minutes: MLflow's own retries"
        assert out.returncode == 1 and words in out.stderr, out.stderr[-2000:]
        lines = [ln for ln in out.stderr.strip().splitlines() if ln.startswith("error:")]
        assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr[-2000:]
