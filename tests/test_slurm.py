"""``hydra/launcher=slurm`` through a real Slurm 22.05 (tests/slurm.py: one node, this host)
into a real PostgreSQL-backed MLflow server: a sweep, a job requeued mid-run, a job cancelled
mid-run and the same command again, a job requeued at its time limit, a job that fails.
Skips where Slurm cannot be installed or started, or another Slurm runs on this host. All of it is ``make test-slow``.
"""
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import pytest

from gne.store import mean_rewards
from tests.helpers import SERVICES, gne, store_runs
from tests.slurm import LocalSlurm, SlurmError

pytestmark = [pytest.mark.slow, SERVICES]  # one Slurm a host, PostgreSQL
SMOKE = ("budget=smoke", "planner=rs")  # the plain rollout: no compile in each of many jobs
# one core and 1 GB per job (the node has 2 CPUs): the sweep runs 2 jobs at a time
LAUNCH = ("hydra/launcher=slurm", "hydra.launcher.mem_gb=1")


def started_or_skip() -> tuple[Path, LocalSlurm]:
    """A started LocalSlurm in a fresh folder (pytest's tmp_path is closed to munge), or a skip
    saying why Slurm cannot run here."""
    folder = Path(tempfile.mkdtemp(prefix="gne-slurm-"))
    cluster = LocalSlurm(folder)
    try:
        cluster.start()
    except SlurmError as err:
        shutil.rmtree(folder, ignore_errors=True)
        pytest.skip(f"no Slurm cluster here: {err}")
    return folder, cluster


@pytest.fixture(scope="module")
def slurm():
    """A real single-node Slurm cluster of its own (munged, MariaDB, slurmdbd, slurmctld, slurmd)."""
    pytest.importorskip("hydra_plugins.hydra_submitit_launcher",
                        reason="hydra-submitit-launcher missing: pip install -e '.[cluster]'")
    folder, cluster = started_or_skip()
    try:
        yield cluster
    finally:
        cluster.stop()
        shutil.rmtree(folder, ignore_errors=True)


def sweep_cmd(server, slurm, experiment, sweep_dir, *overrides, timeout_min=30):
    return [*SMOKE, *overrides, f"tracking.uri={server.uri}", f"tracking.experiment={experiment}", *LAUNCH,
            f"hydra.launcher.timeout_min={timeout_min}", f"hydra.sweep.dir={sweep_dir}"]


def accounting(slurm, array_id: str) -> dict[str, tuple[str, str]]:
    """sacct's view of one array: ``{raw job id: (array task "<id>_<i>", state)}``."""
    out = slurm.cmd("sacct", "-X", "-n", "-P", "-D", "-o", "JobID,JobIDRaw,State", "-j", array_id)
    rows = [ln.split("|") for ln in out.strip().splitlines()]
    return {raw: (jid, state) for jid, raw, state in rows}


def array_ids(sweep_dir: Path) -> list[str]:
    """The Slurm array ids a sweep submitted (submitit's folders ``<array>_<task>``)."""
    tasks = [p.name.split("_") for p in (sweep_dir / ".submitit").iterdir()]
    return sorted({t[0] for t in tasks if len(t) == 2 and t[0].isdigit() and t[1].isdigit()})


def queue_empties(slurm, timeout: float = 90) -> str:
    """Waits (MinJobAge=10) until squeue lists nothing; returns its last output."""
    deadline = time.monotonic() + timeout
    while True:
        out = slurm.cmd("squeue", "-h")
        if not out.strip() or time.monotonic() > deadline:
            return out
        time.sleep(2)


def show(slurm, *array: str) -> None:
    """sinfo / squeue / sacct as a user sees them (pytest -s prints it)."""
    for cmd in (["sinfo"], ["squeue"],
                ["sacct", "-X", "-D", "-o", "JobID,JobIDRaw,State,ExitCode,Elapsed,NodeList", "-j", ",".join(array)]):
        print(f"$ {' '.join(cmd)}\n{slurm.cmd(*cmd)}")


def wait_for(uri, experiment, pred, proc, timeout=300):
    """The first run for which ``pred(client, run)`` holds, polled while ``proc`` runs."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        time.sleep(1)
        client, rs = store_runs(uri, experiment)
        hit = next((r for r in rs if pred(client, r)), None)
        if hit is not None:
            return hit
    return None


def points(client, run_id):
    """Every ``mean_reward`` point logged, duplicates included (two writers show here)."""
    return len(client.get_metric_history(run_id, "mean_reward"))


def test_nothing_of_the_cluster_outlives_it():
    """The stop ends every daemon the cluster started and leaves no Slurm daemon behind; a
    second start while one runs is refused (another cluster is never touched). First in the
    module: the module's cluster is not up yet."""
    folder, cluster = started_or_skip()
    try:
        pids = cluster.pids()
        assert set(pids) == {"munged", "mariadbd", "slurmdbd", "slurmctld", "slurmd"}
        with pytest.raises(SlurmError, match="already run"):
            LocalSlurm(folder / "other").start()
        out = subprocess.run(["sinfo", "-h", "-o", "%P %T %c"], env=dict(**cluster.env, PATH="/usr/bin:/bin"),
                             capture_output=True, text=True, timeout=30).stdout.split()
        assert out == ["debug*", "idle", str(cluster.cpus)]
    finally:
        cluster.stop()
        shutil.rmtree(folder, ignore_errors=True)
    assert cluster.pids() == {}
    for pid in pids.values():
        assert not Path(f"/proc/{pid}").exists() or Path(f"/proc/{pid}/comm").read_text().strip() not in pids


def test_a_sweep_through_slurm(slurm, server, tmp_path):
    """4 jobs through sbatch: each FINISHED, its run tagged with its own Slurm job id, sacct
    COMPLETED for every array task, the queue empty at the end."""
    sweep = tmp_path / "sweep"
    proc = gne(*sweep_cmd(server, slurm, "slurm", sweep), "-m", "seed=0-3", env=slurm.env, popen=True)
    try:
        running = ""
        while proc.poll() is None and " R " not in running:
            time.sleep(2)
            running = slurm.cmd("squeue")
        print(f"$ squeue  # while the sweep runs\n{running}")
        out, err = proc.communicate(timeout=900)
    finally:
        proc.kill()
    assert proc.returncode == 0, err[-3000:]
    assert "sweep done: 4 jobs, none failed" in out, out[-2000:]
    (array,) = array_ids(sweep)
    assert queue_empties(slurm) == ""
    show(slurm, array)
    acct = accounting(slurm, array)
    assert sorted(jid for jid, _ in acct.values()) == [f"{array}_{i}" for i in range(4)]
    assert {state for _, state in acct.values()} == {"COMPLETED"}
    client, rs = store_runs(server.uri, "slurm")
    assert sorted(int(r.data.tags["gne.seed"]) for r in rs) == [0, 1, 2, 3]
    for r in rs:
        assert r.info.status == "FINISHED" and points(client, r.info.run_id) == 4  # N + 1, budget=smoke
    # "<SLURM_JOB_ID>.<SLURM_RESTART_COUNT>": each array task's own job id, none restarted
    assert sorted(r.data.tags["gne.owner.job"] for r in rs) == sorted(f"{raw}.0" for raw in acct)
    # and "<array>_<task>", the name squeue and scancel know it by, of that very job
    assert {r.data.tags["gne.owner.job"].split(".")[0]: r.data.tags["gne.owner.job.array"] for r in rs} \
        == {raw: jid for raw, (jid, _) in acct.items()}
    for r in sorted(rs, key=lambda r: r.data.tags["gne.seed"]):
        print(f"seed {r.data.tags['gne.seed']}: run {r.info.run_id} {r.info.status}, gne.owner.job="
              f"{r.data.tags['gne.owner.job']}, gne.owner.job.array={r.data.tags['gne.owner.job.array']}")


def test_a_requeued_job_resumes_its_own_run(slurm, server, tmp_path, store):
    """``scontrol requeue`` in the third episode: Slurm stops the job (SIGTERM: gne marks the
    run KILLED and the job ends without a result, so the launcher waits on) and starts it
    again under the same job id; it resumes its run (restart count 1), writes each episode
    once and ends with the numbers of an uninterrupted run of the same seed."""
    n, sweep = 6, tmp_path / "sweep"
    cmd = sweep_cmd(server, slurm, "requeue", sweep, f"budget.N={n}")
    proc = gne(*cmd, "-m", "seed=0", env=slurm.env, popen=True)
    try:
        victim = wait_for(server.uri, "requeue", lambda c, r: r.info.status == "RUNNING"
                          and points(c, r.info.run_id) >= 2, proc)
        assert victim is not None, "the job never got going"
        job = victim.data.tags["gne.owner.job"].split(".")[0]
        at = points(store_runs(server.uri, "requeue")[0], victim.info.run_id)
        slurm.cmd("scontrol", "requeue", job)
        out, err = proc.communicate(timeout=900)
    finally:
        proc.kill()
    assert proc.returncode == 0, err[-3000:]
    assert "sweep done: 1 jobs, none failed" in out, out[-2000:]  # the requeue's record replaced
    assert queue_empties(slurm) == ""
    show(slurm, job)
    assert slurm.cmd("sacct", "-X", "-n", "-P", "-D", "-o", "State", "-j", job).split() == ["REQUEUED", "COMPLETED"]
    client, rs = store_runs(server.uri, "requeue")
    assert [r.info.run_id for r in rs] == [victim.info.run_id]  # its own run, no second one
    run = rs[0]
    assert run.info.status == "FINISHED" and run.data.tags["gne.owner.job"] == f"{job}.1"
    assert run.data.tags.get("gne.resumes") == "1", run.data.tags
    assert run.data.tags.get("gne.killed") == "_Stopped: stopped by signal 15", run.data.tags
    assert points(client, run.info.run_id) == n + 1  # no episode written twice
    print(f"requeued job {job} after {at} points: run {run.info.run_id} "
          f"resumed by {run.data.tags['gne.owner.job']} ({run.data.tags.get('gne.resumed.by')}), "
          f"{run.info.status}, {n + 1} points")
    ref = gne(*SMOKE, f"budget.N={n}", "seed=0", f"tracking.uri={store}")
    assert ref.returncode == 0, ref.stderr[-2000:]
    ref_client, (ref_run,) = store_runs(store)
    assert mean_rewards(client, run.info.run_id) == mean_rewards(ref_client, ref_run.info.run_id)


def test_a_cancelled_job_is_resumed_by_the_same_command(slurm, server, tmp_path):
    """``scancel <array>_<task>`` (the run's ``gne.owner.job.array``) mid-run: its run ends
    KILLED, its sibling finishes, the sweep lists the cancelled job in one line with the
    command that reruns it (exit 1, no traceback); the same sweep command again reuses the
    finished run and completes the cancelled one in place."""
    n, sweep = 6, tmp_path / "sweep"
    cmd = [*sweep_cmd(server, slurm, "cancel", sweep, f"budget.N={n}"), "-m", "seed=0,1"]
    proc = gne(*cmd, env=slurm.env, popen=True)
    try:
        victim = wait_for(server.uri, "cancel", lambda c, r: r.data.tags.get("gne.seed") == "1"
                          and r.info.status == "RUNNING" and points(c, r.info.run_id) >= 2, proc)
        assert victim is not None, "seed 1 never got going"
        task = victim.data.tags["gne.owner.job.array"]
        slurm.cmd("scancel", task)
        out, err = proc.communicate(timeout=900)
    finally:
        proc.kill()
    assert proc.returncode == 1, err[-3000:]
    assert "Traceback" not in err and "UncompletedJobError" not in err, err[-3000:]
    (array,) = array_ids(sweep)
    assert task.startswith(f"{array}_")
    line = next((ln for ln in err.splitlines() if ln.strip().startswith("#1 ")), "")
    assert f"Slurm job {task} ended CANCELLED" in line and f"[run {victim.info.run_id}, KILLED]" in line, err[-3000:]
    assert "1 of 2 jobs failed" in err and line.strip() in (sweep / "failed.txt").read_text()
    rerun = [ln.strip() for ln in err.splitlines() if ln.strip().startswith("python -m gne.run")]
    assert len(rerun) == 1 and rerun[0].endswith("seed=1"), rerun
    assert queue_empties(slurm) == ""
    show(slurm, array)
    states = {jid: state for jid, state in accounting(slurm, array).values()}
    assert states == {f"{array}_0": "COMPLETED", task: "CANCELLED by 0"}, states
    client, rs = store_runs(server.uri, "cancel")
    status = {r.data.tags["gne.seed"]: r.info.status for r in rs}
    assert status == {"0": "FINISHED", "1": "KILLED"}, status
    left = points(client, victim.info.run_id)
    assert 2 <= left < n + 1
    print(f"$ scancel {task}\n{err[err.index('gne: '):].strip()}")

    again = gne(*cmd, env=slurm.env, timeout=900)
    assert again.returncode == 0, again.stderr[-3000:]
    client, rs = store_runs(server.uri, "cancel")
    assert len(rs) == 2 and {r.info.status for r in rs} == {"FINISHED"}
    run = next(r for r in rs if r.data.tags["gne.seed"] == "1")
    assert run.info.run_id == victim.info.run_id and run.data.tags.get("gne.resumes") == "1"
    assert points(client, run.info.run_id) == n + 1
    assert queue_empties(slurm) == ""
    print(f"cancelled {task} with {left} of {n + 1} points; the same command again: "
          f"{again.stdout.splitlines()[-1]}; run {run.info.run_id} FINISHED, {n + 1} points")


def test_a_job_at_its_time_limit_is_requeued_and_resumes(slurm, server, tmp_path):
    """The time limit's SIGUSR2 (sent here with ``scancel --signal=USR2``, as Slurm does
    ``signal_delay_s`` before ``timeout_min``): submitit's handler requeues the job
    (``scontrol requeue``) and exits, gne marks the run KILLED on the way out, the next
    incarnation resumes it: one run, FINISHED, N+1 points; the sweep exits 0. (Slurm's own
    timing is not waited for: slurmctld looks every 30 s, so the signal comes up to 30 s
    early, and at once with ``--time=1``; the sbatch line is test_scale's.)"""
    n, sweep = 6, tmp_path / "sweep"
    cmd = sweep_cmd(server, slurm, "timeout", sweep, f"budget.N={n}", timeout_min=5)
    proc = gne(*cmd, "-m", "seed=0", env=slurm.env, popen=True)
    try:
        victim = wait_for(server.uri, "timeout", lambda c, r: r.info.status == "RUNNING"
                          and points(c, r.info.run_id) >= 2, proc)
        assert victim is not None, "the job never got going"
        job = victim.data.tags["gne.owner.job"].split(".")[0]
        slurm.cmd("scancel", "--signal=USR2", job)
        out, err = proc.communicate(timeout=900)
    finally:
        proc.kill()
    assert proc.returncode == 0, err[-3000:]
    assert "sweep done: 1 jobs, none failed" in out, out[-2000:]
    assert queue_empties(slurm) == ""
    show(slurm, job)
    assert slurm.cmd("sacct", "-X", "-n", "-P", "-D", "-o", "State", "-j", job).split() == ["REQUEUED", "COMPLETED"]
    logs = "".join(f.read_text() for f in (sweep / ".submitit" / job).glob("*_log.*"))
    assert "Caught signal SIGUSR2" in logs and "this job is timed-out" in logs, logs[-3000:]
    client, rs = store_runs(server.uri, "timeout")
    assert [r.info.run_id for r in rs] == [victim.info.run_id]
    run = rs[0]
    assert run.info.status == "FINISHED" and run.data.tags["gne.owner.job"] == f"{job}.1"
    assert run.data.tags.get("gne.resumes") == "1" and "gne.killed" in run.data.tags, run.data.tags
    assert points(client, run.info.run_id) == n + 1
    print(f"time limit's SIGUSR2 to job {job}: requeued by submitit, run {run.info.run_id} resumed by "
          f"{run.data.tags['gne.owner.job']} (killed on the way: {run.data.tags['gne.killed']}), FINISHED, "
          f"{n + 1} points")


def test_a_failed_job_is_failed_while_its_siblings_finish(slurm, server, tmp_path):
    """A reward that raises in seed 1's job: that run ends FAILED with its error, seed 0's
    FINISHED; the sweep lists the failure and the command that reruns just it, exit 1."""
    sweep = tmp_path / "sweep"
    cmd = [*sweep_cmd(server, slurm, "fail", sweep, "env.reward=tests.faulty:reward"), "-m", "seed=0,1"]
    out = gne(*cmd, env={**slurm.env, "GNE_FAULT_SEED": "1", "GNE_FAULT_AFTER": "300"}, timeout=900)
    assert out.returncode == 1, out.stderr[-3000:]
    assert "1 of 2 jobs failed" in out.stderr and "injected fault" in out.stderr, out.stderr[-3000:]
    rerun = [ln.strip() for ln in out.stderr.splitlines() if ln.strip().startswith("python -m gne.run")]
    assert len(rerun) == 1 and "hydra/launcher=slurm" in rerun[0] and rerun[0].endswith("seed=1"), rerun
    assert "injected fault" in (sweep / "failed.txt").read_text()
    (array,) = array_ids(sweep)
    assert queue_empties(slurm) == ""
    show(slurm, array)
    # the job itself ends well: Hydra keeps the error in the job's return, gne in the run
    assert {state for _, state in accounting(slurm, array).values()} == {"COMPLETED"}
    client, rs = store_runs(server.uri, "fail")
    runs = {r.data.tags["gne.seed"]: r for r in rs}
    assert runs["0"].info.status == "FINISHED" and runs["1"].info.status == "FAILED"
    assert runs["1"].data.tags["gne.error"].startswith("RuntimeError: injected fault"), runs["1"].data.tags
    assert "error.txt" in {a.path for a in client.list_artifacts(runs["1"].info.run_id)}
