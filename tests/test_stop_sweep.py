"""Stopping a sweep: a SIGTERM to the process that launched it stops the whole sweep where
its jobs run in that process (the basic launcher, joblib with ``n_jobs=1``: what ``make
table1 --jobs 1`` starts) and where they run in workers (joblib with ``n_jobs`` >= 2: every
running job ends KILLED, no further one starts); one to a worker of the sweep (a loky worker of joblib with
``n_jobs`` >= 2) stops that job only; one to the report runner goes on to its multirun, and
stops the report (``make table1``: one SIGTERM, or a Ctrl-C). Real processes, real sqlite
stores."""
import contextlib
import os
import shutil
import signal
import subprocess
import textwrap
import time
from typing import Optional

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig

from gne import process
from tests.helpers import PROCESSES, PY, ROOT, store_runs

LONG = ("budget=smoke", "budget.N=40")  # a run far longer than the wait for its first episode
JOBLIB_1 = ("hydra/launcher=joblib", "hydra.launcher.n_jobs=1")  # gne.report.execute's, --jobs 1


def first_running(uri: str, proc: subprocess.Popen, timeout: float = 480, N: Optional[int] = None,
                  experiment: str = "gne"):
    """The first run (of ``budget.N=N`` if given) that is RUNNING with an episode logged (so
    inside ``running()``); the bound is for a busy machine, where workers start slowly."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        client, rs = store_runs(uri, experiment)
        for r in rs:
            if (r.info.status == "RUNNING" and (N is None or r.data.params.get("budget.N") == str(N))
                    and client.get_metric_history(r.info.run_id, "mean_reward")):
                return r
        time.sleep(0.3)
    out, err = proc.communicate(timeout=60) if proc.poll() is not None else ("", "")
    pytest.fail(f"no run got going (exit {proc.poll()}): {(out or '')[-1500:]}{(err or '')[-1500:]}")


def start(*args: str, code: Optional[str] = None) -> subprocess.Popen:
    """``python -m gne.run *args`` (or ``python -c code *args``) in a process group of its own,
    so that :func:`stop_all` also ends the loky workers a failed test would leave behind."""
    cmd = [PY, *(["-c", textwrap.dedent(code)] if code else ["-m", "gne.run"]), *args]
    return subprocess.Popen(cmd, cwd=ROOT, env=dict(os.environ, MUJOCO_GL="disable"), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


def stop_all(proc: subprocess.Popen) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(60)


def seeds_and_status(uri: str, experiment: str = "gne") -> list[tuple[str, str]]:
    return sorted((r.data.tags["gne.seed"], r.info.status) for r in store_runs(uri, experiment)[1])


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


@pytest.fixture
def multirun():
    """A Hydra multirun's config set as the current job's (``HydraConfig``), restored after."""
    from gne.config import register

    register()
    previous = HydraConfig.instance().cfg

    def _set(*overrides: str) -> None:
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            cfg = compose("config", overrides=["hydra.mode=MULTIRUN", *overrides], return_hydra_config=True)
        HydraConfig.instance().set_config(cfg)

    yield _set
    HydraConfig.instance().cfg = previous


def test_a_job_is_a_workers_by_process_identity_not_launcher_name(multirun, monkeypatch):
    """joblib is a worker launcher by name, yet with one worker it runs the jobs in the
    process that launched the sweep: that process's mark decides. Without a mark (a sweep
    not launched by ``gne.run``'s main) the launcher's name does, as before."""
    monkeypatch.delenv(process.SWEEP_PROCESS_ENV, raising=False)
    multirun(*JOBLIB_1)
    assert process.job_of_a_worker_sweep()  # no mark: the launcher's name
    process.mark_sweep_process()
    assert os.environ[process.SWEEP_PROCESS_ENV].endswith(f":{os.getpid()}")
    assert not process.job_of_a_worker_sweep()  # this process launched it: the sweep's
    host = os.environ[process.SWEEP_PROCESS_ENV].rpartition(":")[0]
    monkeypatch.setenv(process.SWEEP_PROCESS_ENV, f"{host}:{os.getppid()}")
    assert process.job_of_a_worker_sweep()  # another process launched it: a worker's
    multirun()  # the basic launcher, without a mark: in-process
    monkeypatch.delenv(process.SWEEP_PROCESS_ENV)
    assert not process.job_of_a_worker_sweep()


@PROCESSES
@pytest.mark.slow
def test_sigterm_stops_a_sweep_of_one_joblib_worker(store, tmp_path):
    """``make table1 --jobs 1``'s multirun: a SIGTERM to it ends the running seed KILLED
    (resumable) and the sweep with it: no later seed starts, exit 143, one line."""
    proc = start(*LONG, f"tracking.uri={store}", *JOBLIB_1, f"hydra.sweep.dir={tmp_path / 'sweep'}",
                 "-m", "seed=0,1,2")
    try:
        run = first_running(store, proc)
        assert run.data.tags["gne.owner"].endswith(f":{proc.pid}")  # the job runs in the sweep's process
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
    finally:
        stop_all(proc)
    assert proc.returncode == 143, err[-3000:]
    assert err.strip().splitlines()[-1] == (f"gne: stopped by signal 15: run {run.info.run_id} marked "
                                            "KILLED (the same command resumes it); no further job starts")
    assert "Traceback" not in err
    assert seeds_and_status(store) == [("0", "KILLED")]
    assert not (tmp_path / "sweep" / "1").exists()  # job #1 never started
    killed = store_runs(store)[1][0]
    assert killed.data.tags["gne.killed"] == "_Stopped: stopped by signal 15"


REPORT = """
import sys
from types import SimpleNamespace
from gne.report.execute import execute
for label in ("first row", "second row"):
    execute(SimpleNamespace(row=SimpleNamespace(label=label), failed=None), sys.argv[1:])
"""


@PROCESSES
@pytest.mark.slow
def test_sigterm_to_the_report_runner_stops_its_multirun_and_no_later_row_starts(store, tmp_path):
    """The report runner (:func:`gne.report.execute.execute`, row after row) passes a SIGTERM
    on to its multirun, waits for it (no orphan), and stops: the second row never starts."""
    cmd = [PY, "-m", "gne.run", "-m", *LONG, f"tracking.uri={store}", *JOBLIB_1,
           f"hydra.sweep.dir={tmp_path / 'sweep'}", "seed=0,1"]
    proc = start(*cmd, code=REPORT)
    try:
        run = first_running(store, proc)
        sweep_pid = int(run.data.tags["gne.owner"].rpartition(":")[2])
        assert sweep_pid != proc.pid
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=120)
    finally:
        stop_all(proc)
    assert proc.returncode == 143, (out + err)[-3000:]
    assert not alive(sweep_pid)  # the runner reaped its multirun before it exited
    assert "  | gne: stopped by signal 15" in out
    assert "!!! first row stopped by signal 15 (exit 143" in out
    assert "second row" not in out
    assert seeds_and_status(store) == [("0", "KILLED")]


@PROCESSES
@pytest.mark.slow
def test_sigterm_to_a_joblib_worker_stops_its_job_only(store, tmp_path):
    """Two workers: the SIGTERM to the one writing the long run ends that job KILLED (a
    ``JobKilled`` of the sweep's summary); the other job finishes; the sweep exits 1."""
    proc = start("budget=smoke", f"tracking.uri={store}", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
                 f"hydra.sweep.dir={tmp_path / 'sweep'}", "-m", "budget.N=40,4")
    try:
        victim = first_running(store, proc, N=40)
        worker = int(victim.data.tags["gne.owner"].rpartition(":")[2])
        assert worker != proc.pid  # a loky worker
        os.kill(worker, signal.SIGTERM)
        out, err = proc.communicate(timeout=300)
    finally:
        stop_all(proc)
    assert proc.returncode == 1, err[-3000:]
    assert "1 of 2 jobs failed" in err and "JobKilled: stopped by signal 15" in err, err[-3000:]
    statuses = {r.info.run_id: r.info.status for r in store_runs(store)[1]}
    assert statuses.pop(victim.info.run_id) == "KILLED"
    assert list(statuses.values()) == ["FINISHED"]


@PROCESSES
@pytest.mark.slow
def test_sigterm_to_a_sweep_of_two_workers_stops_every_job(store, tmp_path):
    """Two workers, three seeds: a SIGTERM to the process that launched the sweep ends both
    running jobs KILLED within seconds and starts no third; exit 143, no traceback."""
    proc = start(*LONG, f"tracking.uri={store}", "hydra/launcher=joblib", "hydra.launcher.n_jobs=2",
                 f"hydra.sweep.dir={tmp_path / 'sweep'}", "-m", "seed=0,1,2")
    try:
        deadline = time.monotonic() + 480
        while time.monotonic() < deadline and proc.poll() is None:
            client, rs = store_runs(store)
            going = [r for r in rs if r.info.status == "RUNNING"
                     and client.get_metric_history(r.info.run_id, "mean_reward")]
            if len(going) == 2:
                break
            time.sleep(0.3)
        assert len(going) == 2, "the two workers never both got going"
        workers = {int(r.data.tags["gne.owner"].rpartition(":")[2]) for r in going}
        assert proc.pid not in workers
        t0 = time.monotonic()
        os.kill(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=300)
        took = time.monotonic() - t0
    finally:
        stop_all(proc)
    assert proc.returncode == 143, err[-3000:]
    assert "Traceback" not in err, err[-3000:]
    assert ("gne: stopped by signal 15: 2 running job(s) marked KILLED, 1 not started; "
            "the same command resumes the sweep") in err, err[-3000:]
    assert sorted(seeds_and_status(store)) == [("0", "KILLED"), ("1", "KILLED")]
    assert took < 120, took  # the jobs stop at their next half-second poll, not at the run's end
    assert not (tmp_path / "sweep" / process.STOP_MARKER).exists()


IMPORTING = """
import sys, time
from tests.test_failures import AGENT, Recorder, make_config
sys.path.insert(0, sys.argv[1])
rec = Recorder(make_config(sys.argv[2]), AGENT, "seed: 0\\n")
try:
    with rec.running():
        rec.start()
        import slowmod  # prints "importing", sleeps, sets DONE
        time.sleep(60)
except KeyboardInterrupt as exc:
    print("stopped:", exc, "| slowmod complete:", getattr(sys.modules.get("slowmod"), "DONE", False))
"""


@PROCESSES
@pytest.mark.slow
def test_a_sigterm_during_an_import_stops_the_run_once_the_import_is_done(store, tmp_path):
    """An interrupt inside an import would leave the module half made in ``sys.modules`` (a
    reused worker's later jobs then fail on it, as on torch's lazy import of sympy): the
    stop waits for the import, then ends the run KILLED."""
    (tmp_path / "slowmod.py").write_text("import time\nprint('importing', flush=True)\ntime.sleep(3)\nDONE = True\n")
    proc = start(str(tmp_path), store, code=IMPORTING)
    try:
        assert proc.stdout.readline().strip() == "importing", proc.communicate(timeout=60)
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        stop_all(proc)
    assert out.strip() == "stopped: stopped by signal 15 | slowmod complete: True", (out, err[-2000:])
    assert seeds_and_status(store) == [("0", "KILLED")]


IN_GC = """
import gc, sys, time
from tests.test_failures import AGENT, Recorder, make_config
state = {"armed": False, "done": False}
def slow(phase, info):  # a gc callback as JAX's, long enough to be interrupted in
    if phase == "start" and state["armed"]:
        state["armed"] = False
        print("collecting", flush=True)
        time.sleep(3)
        state["done"] = True
gc.callbacks.append(slow)
rec = Recorder(make_config(sys.argv[1]), AGENT, "seed: 0\\n")
try:
    with rec.running():
        rec.start()
        state["armed"] = True
        gc.collect()
        time.sleep(60)
except KeyboardInterrupt as exc:
    print("stopped:", type(exc).__name__, "| callback complete:", state["done"])
"""


@PROCESSES
@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_a_stop_during_a_gc_callback_is_not_lost(store, signum):
    """Python drops an exception raised in a garbage collector's callback ("Exception
    ignored"): a SIGTERM or Ctrl-C that comes while one runs stops the run once it is done."""
    proc = start(store, code=IN_GC)
    try:
        assert proc.stdout.readline().strip() == "collecting", proc.communicate(timeout=60)
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=60)
    finally:
        stop_all(proc)
    kind = "_Stopped" if signum == signal.SIGTERM else "KeyboardInterrupt"
    assert out.strip() == f"stopped: {kind} | callback complete: True", (out, err[-2000:])
    assert "Exception ignored" not in err, err[-2000:]
    assert seeds_and_status(store) == [("0", "KILLED")]

SPEC = '''
from gne.report.spec import Experiment, Row
EXPERIMENT = Experiment("{name}", "a sweep to stop", rows=[Row("RS", ["budget=smoke", "budget.N=40"])],
                        seeds=(0, 1, 2))
'''


@PROCESSES
@pytest.mark.slow
@pytest.mark.parametrize("how", ["sigterm", "ctrl-c"])
def test_one_signal_to_a_report_stops_its_sweep(store, tmp_path, monkeypatch, how):
    """``make table1``'s process (``python -m gne.report.make``, whose multirun of ``gne.run``
    runs the seeds one after another) given one SIGTERM, or a terminal's Ctrl-C (SIGINT to its
    whole process group): the running seed ends KILLED and resumable, no next seed starts,
    the multirun is reaped, and the report exits 128 + the signal without a traceback."""
    from gne.report.plan import plan
    from gne.report.spec import SPECS_ENV, load_experiment

    name = f"stop_{how.replace('-', '_')}"  # a sweep folder of its own, removed after
    specs = tmp_path / "specs"
    specs.mkdir()
    (specs / f"{name}.py").write_text(SPEC.format(name=name))
    monkeypatch.setenv(SPECS_ENV, str(specs))
    cmd = [PY, "-m", "gne.report.make", name, "--uri", store, "--no-archive", "--out", str(tmp_path / "out")]
    proc = subprocess.Popen(cmd, cwd=ROOT, env=dict(os.environ, MUJOCO_GL="disable"), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)
    signum = signal.SIGTERM if how == "sigterm" else signal.SIGINT
    sweep = None
    try:
        run = first_running(store, proc, experiment="gne/acrobot")
        sweep = ROOT / run.data.tags["gne.sweep"]  # multirun/report/<second>/<name>-00
        sweep_pid = int(run.data.tags["gne.owner"].rpartition(":")[2])
        assert sweep_pid != proc.pid  # the multirun, a child of the report
        t0 = time.monotonic()
        if how == "sigterm":
            proc.send_signal(signal.SIGTERM)  # one signal, to the report alone
        else:
            os.killpg(proc.pid, signal.SIGINT)  # what a terminal sends its foreground group
        out, err = proc.communicate(timeout=300)
        took = time.monotonic() - t0
    finally:
        stop_all(proc)
        if sweep is not None:
            shutil.rmtree(sweep, ignore_errors=True)
            with contextlib.suppress(OSError):  # its second's folder, unless another report shares it
                sweep.parent.rmdir()
    assert proc.returncode == 128 + signum, (out + err)[-3000:]
    assert "Traceback" not in out + err, (out + err)[-3000:]
    assert not alive(sweep_pid)  # reaped before the report exited
    assert f"!!! RS stopped by signal {signum}" in out, out[-3000:]
    assert seeds_and_status(store, "gne/acrobot") == [("0", "KILLED")]  # no next seed started
    (row,) = plan(load_experiment(name), store, "gne")
    assert [(s.seed, s.action) for s in row.seeds] == [(0, "resume"), (1, "new"), (2, "new")]
    assert took < 120, took  # the run stops at once, not at its end (40 episodes)
