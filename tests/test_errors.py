"""The messages a user reads when a run is refused or stops: a system added by config the
docs/config.md's way ("Config groups": env, budget, model and guide yamls of its own, here in a
folder given by ``hydra.searchpath``), run through ``python -m gne.run`` as a real process.

Each bad input must end with ``error: ...`` on one or two lines naming the yaml, the key
and the fix, exit code 2; a tracking server that goes away mid-run with one line naming the
server and saying the same command resumes the run, exit code 1; and it does resume.
"""
import os
import signal
import subprocess
import textwrap
import time
import urllib.request
from pathlib import Path

import pytest
from mlflow.tracking import MlflowClient

from tests.helpers import PROCESSES, PY, ROOT, free_port

# MountainCar: a gymnasium system the project has no file for; its reward rises with the
# car's position, batched over leading dims as docs/config.md asks
REWARD = '''
import torch

def reward(obs, action, next_obs):
    return (next_obs[..., 0] + 1.2) / 1.8
'''
YAML = {
    "env/mysys.yaml": "name: mysys\nid: MountainCar-v0\nreward: mysys_rewards:reward\nrbar: 0.9\n",
    "budget/mysys.yaml": "N: 2\nT: 30\nn: 8\nL: 3\n",
    "model/mysys.yaml": "defaults:\n  - base_mdn\n  - _self_\nkind: dmdn\nK: 1\nhidden: [32]\n",
    "guide/mysys.yaml": "defaults: [dqn]\n",
}


class System:
    """The config folder of ``mysys`` under ``tmp_path`` and a runner of ``gne.run`` on it."""

    def __init__(self, root: Path):
        self.root = root
        (root / "mysys_rewards.py").write_text(textwrap.dedent(REWARD))
        for name, text in YAML.items():
            self.write(name, text)

    def write(self, name: str, text: str) -> None:
        path = self.root / "conf" / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)

    def args(self, *overrides: str) -> list[str]:
        return [PY, "-m", "gne.run", f"hydra.searchpath=[file://{self.root / 'conf'}]", "env=mysys",
                f"hydra.run.dir={self.root / 'hydra'}", *overrides]

    def env(self, **extra: str) -> dict[str, str]:
        path = os.pathsep.join(p for p in (str(self.root), os.environ.get("PYTHONPATH")) if p)
        return dict(os.environ, MUJOCO_GL="disable", PYTHONPATH=path, **extra)

    def run(self, *overrides: str, timeout: float = 300) -> subprocess.CompletedProcess:
        return subprocess.run(self.args(*overrides), cwd=ROOT, capture_output=True, text=True,
                              timeout=timeout, env=self.env())


@pytest.fixture
def mysys(tmp_path):
    return System(tmp_path)


def store(tmp_path: Path) -> str:
    return f"tracking.uri=sqlite:///{tmp_path / 'mlflow.db'}"


def recorded(tmp_path: Path) -> list:
    """The runs in the store of :func:`store` (none where it was never made)."""
    if not (tmp_path / "mlflow.db").exists():
        return []
    client = MlflowClient(tracking_uri=f"sqlite:///{tmp_path / 'mlflow.db'}")
    return [r for e in client.search_experiments() for r in client.search_runs([e.experiment_id])]


def error_lines(out: subprocess.CompletedProcess) -> list[str]:
    assert "Traceback" not in out.stderr, out.stderr[-3000:]
    return out.stderr.strip().splitlines()


def test_the_system_added_by_config_runs(mysys, tmp_path):
    out = mysys.run(store(tmp_path))
    assert out.returncode == 0, out.stderr[-3000:]
    client = MlflowClient(tracking_uri=store(tmp_path).split("=", 1)[1])
    (run,) = client.search_runs([client.get_experiment_by_name("gne").experiment_id])
    assert run.info.status == "FINISHED" and run.data.tags["gne.env"] == "mysys"
    assert [m.step for m in client.get_metric_history(run.info.run_id, "mean_reward")] == [0, 1, 2]


@pytest.mark.parametrize("name, text, lines", [
    # the case: a model yaml without `defaults:` composes against the plain base
    ("model/mysys.yaml", "kind: dmdn\nK: 1\nhidden: [32]\n", [
        "error: model/mysys: Key 'K' not in 'ModelConfig': without a `defaults:` list the yaml "
        "gets only the keys every model has (kind)",
        "start model/mysys.yaml with `defaults: [base_mdn]` (the model base with 'K'; the model "
        "bases: base_ensemble, base_mdn, base_oracle)"]),
    # a guide knob two bases have: both named, the first suggested
    ("guide/mysys.yaml", "steps_per_episode: 500\n", [
        "error: guide/mysys: Key 'steps_per_episode' not in 'GuideConfig': without a `defaults:` "
        "list the yaml gets only the keys every guide has (kind, gamma, bootstrap_gamma)",
        "start guide/mysys.yaml with `defaults: [base_dqn]` (guide bases with 'steps_per_episode': "
        "base_dqn, base_sac, base_sac_sbx; the guide bases: base_dqn, base_none, base_sac, base_sac_sbx)"]),
    # a typo in a proper yaml: the yaml, the key, the schema, the likely key
    ("model/mysys.yaml", "defaults: [base_mdn]\nkind: dmdn\nhiden: [32]\n", [
        "error: model/mysys: Key 'hiden' not in 'MDNConfig' (did you mean 'hidden'? valid keys: "
        "kind, K, hidden, sampling, lr, beta, batch_size, epoch_steps, min_batch, fused_adam, "
        "max_epochs, patience, lr_drops, lr_factor, valid_frac, valid_split, first, last, warm_start, "
            "max_steps, min_delta, warm_lr, warm_patience, warm_lr_drops, warm_optimizer, warm_from, fast_tanh)"]),
    ("env/mysys.yaml", "name: mysys\nid: MountainCar-v0\nrewrd: mysys_rewards:reward\n", [
        "error: env/mysys: Key 'rewrd' not in 'EnvConfig' (did you mean 'reward'? valid keys: "
        "name, reward, rbar, reward_model, id, kwargs, task, ignore_termination, dynamics)"]),
    ("budget/mysys.yaml", "N: 2\nT: 30\nn: few\nL: 3\n", [
        "error: budget/mysys: budget.n: Value 'few' of type 'str' could not be converted to Integer"]),
], ids=["model-no-defaults", "guide-no-defaults", "model-typo", "env-typo", "budget-type"])
def test_a_bad_yaml_names_the_yaml_the_key_and_the_fix(mysys, tmp_path, name, text, lines):
    mysys.write(name, text)
    out = mysys.run(store(tmp_path))
    assert out.returncode == 2, out.stderr[-3000:]
    assert [ln.strip() for ln in error_lines(out)] == lines
    assert recorded(tmp_path) == []  # refused before any work


@pytest.mark.parametrize("overrides, line", [
    (("model=nosuch",),
     "error: model=nosuch: no such option (choose from: acrobot, acrobot_fast, cartpole, cartpole_fast, darmdn, dmc, "
     "dmdn, ensemble, gym, mysys, oracle)"),
    (("budget.n=0",), "error: budget.n must be >= 1, got 0"),
    (("model.hiden=3",),
     "error: Could not override 'model.hiden': Key 'hiden' not in 'MDNConfig' (did you mean "
     "'hidden'? valid keys: kind, K, hidden, sampling, lr, beta, batch_size, epoch_steps, "
     "min_batch, fused_adam, max_epochs, patience, lr_drops, lr_factor, valid_frac, valid_split, "
     "first, last, warm_start, max_steps, min_delta, warm_lr, warm_patience, warm_lr_drops, warm_optimizer, "
     "warm_from, fast_tanh)"),
], ids=["unknown-option", "bad-value", "unknown-override"])
def test_bad_overrides_are_one_line(mysys, tmp_path, overrides, line):
    out = mysys.run(store(tmp_path), *overrides)
    assert out.returncode == 2, out.stderr[-3000:]
    assert error_lines(out) == [line]


# -- a tracking server lost mid-run ------------------------------------------------------------
class Server:
    """A real ``mlflow server`` on loopback (sqlite backend, artifacts through the server)
    that can be stopped and started again on the same port and data."""

    def __init__(self, folder: Path):
        self.folder, self.port = folder, free_port()
        self.uri = f"http://127.0.0.1:{self.port}"
        self.proc = None

    def start(self, wait: float = 240) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        cmd = [str(Path(PY).parent / "mlflow"), "server", "--host", "127.0.0.1",
               "--port", str(self.port), "--workers", "1",
               "--backend-store-uri", f"sqlite:///{self.folder / 'mlflow.db'}",
               "--artifacts-destination", str(self.folder / "artifacts")]
        with open(self.folder / "server.log", "ab") as log:
            self.proc = subprocess.Popen(cmd, cwd=self.folder, stdout=log, stderr=subprocess.STDOUT,
                                         start_new_session=True,  # its workers stop with it
                                         env=dict(os.environ, MLFLOW_SERVER_ENABLE_JOB_EXECUTION="false"))
        deadline = time.monotonic() + wait
        while True:
            try:
                with urllib.request.urlopen(self.uri + "/health", timeout=2) as resp:
                    if resp.status == 200:
                        return
            except OSError:
                pass
            assert self.proc.poll() is None, (self.folder / "server.log").read_text()[-3000:]
            assert time.monotonic() < deadline, "mlflow server did not start"
            time.sleep(0.5)

    def stop(self) -> None:
        if self.proc is None or self.proc.poll() is not None:
            return
        os.killpg(self.proc.pid, signal.SIGTERM)
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait(30)


@pytest.fixture
def server(tmp_path):
    srv = Server(tmp_path / "server")
    srv.start()
    yield srv
    srv.stop()


def _steps(client: MlflowClient, run_id: str) -> list[int]:
    return sorted(m.step for m in client.get_metric_history(run_id, "mean_reward"))


@PROCESSES
@pytest.mark.slow
def test_a_server_lost_mid_run_ends_in_one_line_and_the_same_command_resumes(mysys, server):
    n = 5
    overrides = (f"tracking.uri={server.uri}", f"budget.N={n}", "tracking.experiment=lost")
    # the client's retries bounded (gne.store's HTTP_ENV rides out a 30 s restart): the test
    # asks for the message, not for the wait
    quick = {"MLFLOW_HTTP_REQUEST_MAX_RETRIES": "1", "MLFLOW_HTTP_REQUEST_BACKOFF_FACTOR": "1",
             "MLFLOW_HTTP_REQUEST_TIMEOUT": "10"}
    proc = subprocess.Popen(mysys.args(*overrides), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, env=mysys.env(**quick))
    client = MlflowClient(tracking_uri=server.uri)
    try:
        deadline = time.monotonic() + 240
        run_id = None
        while run_id is None or _steps(client, run_id) < [0, 1]:  # the first learned episode
            assert proc.poll() is None, proc.stderr.read()[-3000:]
            assert time.monotonic() < deadline, "the run did not record its first episodes"
            time.sleep(0.5)
            exp = client.get_experiment_by_name("lost")
            runs = client.search_runs([exp.experiment_id]) if exp is not None else []
            run_id = runs[0].info.run_id if runs else None
        server.stop()
        err = proc.communicate(timeout=180)[1]
    finally:
        proc.kill()
        proc.wait(30)
    assert proc.returncode == 1, err[-3000:]
    assert "Traceback" not in err
    assert err.strip().splitlines() == [
        f"error: tracking.uri={server.uri}: the MLflow server stopped answering (connection "
        f"refused); run {run_id} is left unfinished: start the server again and the same "
        "command resumes it from its last recorded episode"]

    server.start()
    done = len(_steps(client, run_id))
    assert client.get_run(run_id).info.status == "RUNNING" and 2 <= done <= n
    out = subprocess.run(mysys.args(*overrides), cwd=ROOT, capture_output=True, text=True,
                         timeout=600, env=mysys.env())
    assert out.returncode == 0, out.stderr[-3000:]
    run = client.get_run(run_id)
    assert run.info.status == "FINISHED" and run.data.tags["gne.resumes"] == "1"
    assert sorted(set(_steps(client, run_id))) == list(range(n + 1))
    assert len(client.search_runs([client.get_experiment_by_name("lost").experiment_id])) == 1


@pytest.mark.parametrize("uri, shown", [
    ("http://127.0.0.1:{port}", "http://127.0.0.1:{port}"),
    ("http://gne:pw@127.0.0.1:{port}/mlflow", "http://gne:***@127.0.0.1:{port}/mlflow"),  # no password
])
def test_a_store_that_does_not_answer_is_told_apart_from_other_errors(monkeypatch, uri, shown):
    from gne.cli import exit_code, one_line, store_lost
    from gne.errors import ConfigError
    from gne.process import forget_current_run

    monkeypatch.setenv("MLFLOW_HTTP_REQUEST_MAX_RETRIES", "0")
    port = free_port()
    forget_current_run()  # no run started in this process: none to resume
    with pytest.raises(Exception) as err:
        MlflowClient(tracking_uri=uri.format(port=port)).get_experiment_by_name("gne")
    line = (f"tracking.uri={shown.format(port=port)}: the MLflow server stopped answering "
            "(connection refused); start the server again and rerun the same command")
    assert store_lost(err.value) == line and one_line(err.value) == line
    assert exit_code(err.value) == 1
    for other in (ValueError("boom"), ConfigError("budget.n must be >= 1, got 0")):
        assert store_lost(other) is None
    assert exit_code(ConfigError("budget.n must be >= 1, got 0")) == 2
