"""Failures and bad input, at the level of the tracking pieces (real stores, real processes).

Each test builds what it needs directly (a Config of the base schemas, a Recorder, a tiny
Hydra app), so it does not depend on the composition of the project's whole config.
"""
import os
import signal
import socket
import subprocess
import textwrap
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from gne.errors import OwnerError, OwnerLost, ResumeError, RewardError, StoreError
from gne.guards import check_reward
from gne.store import Owner, Recorder, live_owner, location, mean_rewards
from gne.traces import Trace
from tests.helpers import PROCESSES, PY, ROOT, free_port, gne, store_runs

AGENT = "RSActor(n=16,L=4)"


def make_config(uri: str, seed: int = 0, **tracking_kw):
    """The composed smoke config (RSActor on Acrobot) into the store ``uri``."""
    from gne.config import compose

    extra = [f"tracking.{k}={v}" for k, v in tracking_kw.items()]
    return compose("budget=smoke", f"tracking.uri={uri}", f"seed={seed}", *extra)


def trace(T: int = 40, width: int = 6) -> Trace:
    rng = np.random.default_rng(0)
    return Trace(obs=rng.normal(size=(T + 1, width)).astype(np.float32),
                 actions=np.zeros(T, np.int64), rewards=rng.random(T).astype(np.float32))


STATE = {"model": {"w": torch.zeros(2)}, "actor": {}}


def record(rec: Recorder, episodes: int) -> None:
    for tau in range(episodes):
        rec.episode(tau, trace(), {"mean_reward": 0.1 * tau}, STATE)


def the_run(uri: str):
    client, runs = store_runs(uri)
    assert len(runs) == 1, [r.info.run_id for r in runs]
    return client, runs[0]


def child(code: str) -> subprocess.Popen:
    """A real process running ``code`` (with this module's helpers imported)."""
    src = "from tests.test_failures import *\n" + textwrap.dedent(code)
    return subprocess.Popen([PY, "-c", src], cwd=ROOT, stdout=subprocess.PIPE, text=True,
                            env=dict(os.environ, MUJOCO_GL="disable"))


def wait_line(proc: subprocess.Popen, timeout: float = 120) -> str:
    """The first line the child prints (bounded: the child prints it after start())."""
    line = proc.stdout.readline()
    assert line, f"child exited ({proc.wait(timeout)}) before printing"
    return line.strip()


# -- running(): KILLED / FAILED with the error recorded -----------------------------------------
def test_running_records_an_exception_and_ends_failed(store):
    rec = Recorder(make_config(store), AGENT, "seed: 0\n")
    with pytest.raises(ValueError, match="boom"):
        with rec.running():
            rec.start()
            record(rec, 1)
            raise ValueError("boom: the model diverged")
    client, run = the_run(store)
    assert run.info.status == "FAILED"
    assert run.data.tags["gne.error"] == "ValueError: boom: the model diverged"
    text = Path(client.download_artifacts(run.info.run_id, "error.txt")).read_text()
    assert "Traceback" in text and "ValueError: boom" in text


def test_a_non_finite_loss_ends_the_run_failed_naming_episode_and_loss(store):
    from gne.errors import NonFiniteLoss, check_finite

    rec = Recorder(make_config(store), AGENT, "seed: 0\n")
    with pytest.raises(NonFiniteLoss):
        with rec.running():
            rec.start()
            record(rec, 2)
            check_finite(2, "model loss", 0.5)
            check_finite(2, "guide loss", float("nan"))
    _, run = the_run(store)
    assert run.info.status == "FAILED"
    assert run.data.tags["gne.error"] == "NonFiniteLoss: episode 2: guide loss is nan (non-finite); the run stops"


def test_running_ends_killed_on_keyboard_interrupt_and_finished_on_clean_exit(store, new_store):
    rec = Recorder(make_config(store), AGENT, "seed: 0\n")
    with pytest.raises(KeyboardInterrupt):
        with rec.running():
            rec.start()
            raise KeyboardInterrupt("operator")
    client, run = the_run(store)
    assert run.info.status == "KILLED" and "gne.error" not in run.data.tags
    assert run.data.tags["gne.killed"] == "KeyboardInterrupt: operator"

    other = new_store("other.db")
    rec = Recorder(make_config(other), AGENT, "seed: 0\n")
    with rec.running():
        rec.start()
        record(rec, 2)
    assert the_run(other)[1].info.status == "FINISHED"


@PROCESSES
@pytest.mark.slow
def test_sigterm_marks_the_run_killed(store):
    """A real process killed with SIGTERM (``kill``, a scheduler): its run ends KILLED."""
    proc = child(f"""
        import time
        rec = Recorder(make_config({store!r}), AGENT, "seed: 0\\n")
        with rec.running():
            rec.start(); record(rec, 1)
            print(rec.run_id, flush=True)
            for _ in range(600):
                time.sleep(0.1)
    """)
    try:
        run_id = wait_line(proc)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(60) != 0
    finally:
        proc.kill()
    client, run = the_run(store)
    assert run.info.run_id == run_id and run.info.status == "KILLED"
    assert "signal 15" in run.data.tags["gne.killed"]


def test_provenance_and_owner_tags(store):
    rec = Recorder(make_config(store), AGENT, "seed: 0\n")
    with rec.running():
        rec.start()
        client, run = the_run(store)
        tags = run.data.tags
        assert tags["gne.owner"] == f"{socket.gethostname()}:{os.getpid()}"
        assert float(tags["gne.owner.heartbeat"]) == pytest.approx(time.time(), abs=60)
        assert len(tags["mlflow.source.git.commit"]) == 40
        assert tags["mlflow.source.git.dirty"] in ("true", "false")
        assert tags["mlflow.source.name"].startswith("python")
        for pkg in ("gne", "torch", "stable-baselines3", "gymnasium", "dm-control", "mlflow"):
            assert tags[f"gne.version.{pkg}"] not in ("", "not installed"), pkg
    exp = client.get_experiment_by_name("gne")
    assert exp.tags["mlflow.experimentKind"] == "custom_model_development"


# -- one writer per run -------------------------------------------------------------------------
@PROCESSES
@pytest.mark.slow
def test_a_live_owner_is_refused_and_a_dead_one_taken_over(store):
    owner = child(f"""
        import time
        rec = Recorder(make_config({store!r}), AGENT, "seed: 0\\n")
        with rec.running():
            rec.start(); record(rec, 2)
            print(rec.run_id, flush=True)
            for _ in range(600):
                time.sleep(0.1)
    """)
    try:
        run_id = wait_line(owner)
        rec = Recorder(make_config(store), AGENT, "seed: 0\n")
        finished, resumable = rec.previous()
        assert finished is None and resumable.info.run_id == run_id
        assert rec.owner_of(resumable).pid == owner.pid
        with pytest.raises(OwnerError, match=f"{run_id}.*pid {owner.pid}"):
            rec.load(resumable)
        with pytest.raises(OwnerError, match=run_id):
            rec.start(resume=resumable)
        # a fresh start of the same (config, seed) yields to the live run too
        with pytest.raises(OwnerError, match=run_id):
            rec.start()
        client, run = the_run(store)  # the yielding run was deleted: still one run
        assert run.info.status == "RUNNING"

        owner.kill()  # SIGKILL: no handler runs, the run stays RUNNING with a dead pid
        owner.wait(30)
        run = client.get_run(run_id)
        assert run.info.status == "RUNNING" and live_owner(run) is None
        state, traces = rec.load(run, obs_dim=6)
        assert state["episode"] == 1 and len(traces) == 2
        with rec.running():
            rec.start(resume=run)
            assert rec.run_id == run_id
            record(rec, 3)
        run = client.get_run(run_id)
        assert run.info.status == "FINISHED" and run.data.tags["gne.resumes"] == "1"
        assert run.data.tags["gne.owner"].endswith(f":{os.getpid()}")
    finally:
        owner.kill()
        owner.wait(30)


def test_heartbeat_decides_across_hosts(store, monkeypatch):
    rec = Recorder(make_config(store), AGENT, "seed: 0\n")
    rec.start()
    rec._release()  # as if another process held it: not this process's any more
    client = rec.client
    client.set_tag(rec.run_id, "gne.owner", "another-node:4242")
    client.set_tag(rec.run_id, "gne.owner.token", "their-token")
    client.set_tag(rec.run_id, "gne.owner.heartbeat", f"{time.time():.3f}")
    run = client.get_run(rec.run_id)
    assert live_owner(run) == Owner("another-node", 4242, "their-token", pytest.approx(time.time(), abs=60))
    monkeypatch.setenv("GNE_OWNER_TIMEOUT", "30")
    client.set_tag(rec.run_id, "gne.owner.heartbeat", f"{time.time() - 31:.3f}")
    assert live_owner(client.get_run(rec.run_id)) is None  # stale: may be taken over


def test_a_requeued_slurm_job_takes_over_its_earlier_incarnation(store, monkeypatch):
    """Slurm runs one incarnation of a job at a time: after a requeue (the same job id, a
    higher SLURM_RESTART_COUNT) the old owner is gone, whatever its heartbeat says."""
    monkeypatch.setenv("SLURM_JOB_ID", "4711")
    monkeypatch.setenv("SLURM_RESTART_COUNT", "0")
    rec = Recorder(make_config(store), AGENT, "seed: 0\n")
    rec.start()
    rec._release()
    rec.client.set_tag(rec.run_id, "gne.owner", "node-a:99")  # on another node, fresh
    run = rec.client.get_run(rec.run_id)
    assert run.data.tags["gne.owner.job"] == "4711.0" and live_owner(run) is not None
    monkeypatch.setenv("SLURM_JOB_ID", "4712")  # another job of the sweep: still refused
    assert live_owner(run) is not None
    monkeypatch.setenv("SLURM_JOB_ID", "4711")
    monkeypatch.setenv("SLURM_RESTART_COUNT", "1")  # this job, requeued
    assert live_owner(run) is None


def test_a_process_that_lost_its_run_stops_without_writing(store):
    rec = Recorder(make_config(store), AGENT, "seed: 0\n")
    rec.start()
    record(rec, 1)
    rec.client.set_tag(rec.run_id, "gne.owner.token", "someone-else")  # a takeover
    run_id = rec.run_id
    with pytest.raises(OwnerLost, match=run_id):
        rec.episode(1, trace(), {"mean_reward": 1.0}, STATE)
    assert mean_rewards(rec.client, run_id) == [0.0]


def test_a_run_left_running_by_this_reused_worker_can_be_resumed(store):
    """A loky worker runs job after job: a run it left RUNNING (no end()) is not live."""
    rec = Recorder(make_config(store), AGENT, "seed: 0\n")
    rec.start()
    record(rec, 1)
    rec._release()
    again = Recorder(make_config(store), AGENT, "seed: 0\n")
    _, resumable = again.previous()
    assert resumable.info.run_id == rec.run_id and again.owner_of(resumable) is None
    again.start(resume=resumable)
    assert again.run_id == rec.run_id


# -- bad stores fail fast -----------------------------------------------------------------------
@pytest.mark.parametrize("uri,words", [
    ("sqlite:////proc/x.db", "cannot write the sqlite store /proc/x.db"),
    ("http://127.0.0.1:{port}", "no MLflow server answers"),
    ("postgresql+psycopg2://gne:pw@127.0.0.1:{port}/mlflow", "refuses the connection"),
])
def test_an_unwritable_or_unreachable_store_fails_within_seconds(uri, words):
    if uri.startswith("postgresql"):
        pytest.importorskip("psycopg2", reason="psycopg2 (pip install -e '.[cluster]')")
    uri = uri.format(port=free_port())
    t0 = time.perf_counter()
    with pytest.raises(StoreError, match=words) as err:
        Recorder(make_config(uri), AGENT, "seed: 0\n")
    assert time.perf_counter() - t0 < 10
    assert ":pw@" not in str(err.value)  # no password in messages


def test_a_remote_experiment_with_local_artifacts_is_refused():
    exp = SimpleNamespace(name="gne", artifact_location="./mlruns/1")
    with pytest.raises(StoreError, match="each job's own disk"):
        location._check_artifacts("http://127.0.0.1:5050", exp)
    location._check_artifacts("http://127.0.0.1:5050", SimpleNamespace(
        name="gne", artifact_location="mlflow-artifacts:/1"))
    location._check_artifacts("sqlite:////tmp/m.db", exp)  # one machine: fine


# -- resuming a damaged run ---------------------------------------------------------------------
def _killed_run(store):
    rec = Recorder(make_config(store, seed=3), AGENT, "seed: 3\n")
    with pytest.raises(KeyboardInterrupt):
        with rec.running():
            rec.start()
            record(rec, 2)
            raise KeyboardInterrupt
    client, run = the_run(store)
    local = Path(run.info.artifact_uri.replace("file://", ""))
    return client, run, local


@pytest.mark.parametrize("damage,artifact", [
    ("corrupt", "checkpoint/state.pt"), ("missing", "checkpoint/state.pt"),
    ("corrupt", "traces/episode_001.npz"), ("missing", "traces/episode_000.npz"),
])
def test_a_damaged_checkpoint_or_trace_names_the_run_and_leaves_it(store, damage, artifact):
    client, run, local = _killed_run(store)
    path = local / artifact
    if damage == "corrupt":
        path.write_bytes(b"not what was saved")
    else:
        path.unlink()
    rec = Recorder(make_config(store, seed=3), AGENT, "seed: 3\n")
    _, resumable = rec.previous()
    if damage == "missing" and artifact == "checkpoint/state.pt":
        assert resumable is None  # nothing to resume: a new run starts
        return
    with pytest.raises(ResumeError) as err:
        rec.load(resumable)
    msg = str(err.value)
    assert run.info.run_id in msg and artifact in msg and damage in msg
    assert "seed=3" in msg and "tracking.rerun=true" in msg and "left as it was (KILLED)" in msg
    after = client.get_run(run.info.run_id)
    assert after.info.status == "KILLED" and after.data.tags == run.data.tags
    assert mean_rewards(client, run.info.run_id) == pytest.approx([0.0, 0.1])


def test_a_process_killed_between_checkpoint_and_metrics_loses_no_point(store):
    """Killed after episode 2's checkpoint was uploaded and before its metrics were logged:
    the resume logs episode 2's metrics from the checkpoint, once, and goes on at 3."""
    rec = Recorder(make_config(store, seed=3), AGENT, "seed: 3\n")
    with pytest.raises(KeyboardInterrupt):
        with rec.running():
            rec.start()
            record(rec, 2)
            client = rec.client
            real = client.log_batch

            def dies_at_metrics(run_id, metrics=(), **kw):
                if metrics:  # the episode's metrics, after its checkpoint
                    raise KeyboardInterrupt
                return real(run_id, metrics=metrics, **kw)

            client.log_batch = dies_at_metrics
            try:
                rec.episode(2, trace(), {"mean_reward": 0.2, "fit_seconds": 1.5}, STATE)
            finally:
                client.log_batch = real
    client, run = the_run(store)
    assert mean_rewards(client, run.info.run_id) == pytest.approx([0.0, 0.1])
    rec = Recorder(make_config(store, seed=3), AGENT, "seed: 3\n")
    _, resumable = rec.previous()
    state, traces = rec.load(resumable)
    assert state["episode"] == 2 and len(traces) == 3
    rec.start(resume=resumable)
    assert rec.run_id == run.info.run_id
    rec.episode(3, trace(), {"mean_reward": 0.3}, STATE)
    assert mean_rewards(client, run.info.run_id) == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert [m.step for m in client.get_metric_history(run.info.run_id, "fit_seconds")] == [2]
    rec.end()
    # a second take-over (nothing missing now) adds nothing
    again = Recorder(make_config(store, seed=3), AGENT, "seed: 3\n")
    again.client.update_run(run.info.run_id, status="KILLED")
    _, resumable = again.previous()
    again.load(resumable)
    again.start(resume=resumable)
    assert len(client.get_metric_history(run.info.run_id, "mean_reward")) == 4


def test_rerun_starts_afresh(store):
    client, run, _ = _killed_run(store)
    rec = Recorder(make_config(store, seed=3, rerun=True), AGENT, "seed: 3\n")
    assert rec.previous() == (None, None)
    rec.start()
    assert rec.run_id != run.info.run_id


def test_a_checkpoint_of_another_observation_width_is_refused(store):
    client, run, _ = _killed_run(store)
    rec = Recorder(make_config(store, seed=3), AGENT, "seed: 3\n")
    with pytest.raises(ResumeError, match=f"{run.info.run_id}.*width 6.*width 7"):
        rec.load(run, obs_dim=7)


# -- rewards ------------------------------------------------------------------------------------
def test_the_reward_guard():
    from gne.systems.acrobot import reward

    check_reward("gne.systems.acrobot:reward", reward, 6, np.int64(1))
    bad = {
        "shape": (lambda o, a, n: reward(o, a, n)[..., None], r"shape \(5, 3, 1\)"),
        "dtype": (lambda o, a, n: (reward(o, a, n) > 1).long(), "dtype torch.int64"),
        "numpy": (lambda o, a, n: reward(o, a, n).numpy(), "returns ndarray"),
        "raises": (lambda o, a, n: o[..., 9], "raises on a batch"),
    }
    for name, (fn, words) in bad.items():
        with pytest.raises(RewardError, match=f"env.reward=tests.bad:{name}.*{words}"):
            check_reward(f"tests.bad:{name}", fn, 6, np.int64(1))


# -- sweeps and the CLI, through a tiny real Hydra app -------------------------------------------
APP = ROOT / "tests" / "sweep_app" / "app.py"


def app(tmp_path, *args, env=None):
    return gne(*args, f"out={tmp_path / 'out'}", f"tracking.uri=sqlite:///{tmp_path / 'm.db'}",
               script=APP, env=env, timeout=240)


@PROCESSES
@pytest.mark.slow
def test_a_failed_job_does_not_stop_the_sweep_and_is_reported(tmp_path):
    out = app(tmp_path, "-m", "seed=0,1,2", "mode=a,b", "hydra/launcher=joblib",
              "hydra.launcher.n_jobs=2", f"hydra.sweep.dir={tmp_path / 'sweep'}",
              env={"FAIL_SEEDS": "0,2"})
    assert out.returncode == 1, out.stderr[-3000:]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["seed0", "seed1", "seed2"]
    err = out.stderr
    assert "4 of 6 jobs failed" in err and "RuntimeError: injected failure for seed 2" in err
    # one rerun command per config, over just the failed seeds
    cmds = [ln.strip() for ln in err.splitlines() if ln.strip().startswith("python -m gne.run")]
    assert len(cmds) == 2 and all(c.endswith("seed=0,2") for c in cmds), cmds
    assert any("mode=a" in c for c in cmds) and any("mode=b" in c for c in cmds)
    assert "hydra/launcher=joblib" in cmds[0] and "hydra.sweep.dir" not in cmds[0]
    assert (tmp_path / "sweep" / "failed.txt").read_text().count("injected failure") == 4

    ok = app(tmp_path, "-m", "seed=1", f"hydra.sweep.dir={tmp_path / 'sweep'}",
             env={"FAIL_SEEDS": "0,2"})
    assert ok.returncode == 0, ok.stderr[-3000:]
    assert "jobs failed" not in ok.stderr


@pytest.mark.slow
def test_config_errors_are_one_line(tmp_path):
    out = app(tmp_path, "mode=c")
    assert out.returncode == 2
    assert out.stderr.strip() == "error: mode=c: no such option (choose from: a, b)"
    out = app(tmp_path, "nope=1")
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1
    assert "nope" in out.stderr and "Traceback" not in out.stderr
    out = app(tmp_path, "n=0")
    assert out.returncode == 2 and out.stderr.strip() == "error: n must be >= 1, got 0"
    full = app(tmp_path, "n=0", env={"HYDRA_FULL_ERROR": "1"})
    assert full.returncode == 1 and "Traceback" in full.stderr and "ConfigError" in full.stderr
