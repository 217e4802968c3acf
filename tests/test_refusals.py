"""A refused command line is one line on stderr and leaves nothing behind: ``python -m gne.run``
and ``python -m gne.fit`` given bad input, each as a real process in an empty folder. No
Hydra job line, no "Error executing job", no ``outputs/`` or ``multirun/`` folder, no store;
the exit status says bad input (2) or a known cause (1). How long a refusal takes is
bench/bench_refusal.py's (docs/benchmarks.md), not a test's."""
from __future__ import annotations

import os
import subprocess

import pytest

from tests.helpers import PY, ROOT

BAD_LOG = "episode,t,cos1\n0,0,1\n0,1,1\n"

MDN_KEYS = ("valid keys: kind, K, hidden, sampling, lr, beta, batch_size, epoch_steps, min_batch, "
            "fused_adam, max_epochs, patience, lr_drops, lr_factor, valid_frac, valid_split, first, last, "
            "warm_start, max_steps, min_delta, warm_lr, warm_patience, warm_lr_drops, warm_optimizer, "
            "warm_from, fast_tanh)")
RUN = [
    (["model.hiden=3"], 2, "error: Could not override 'model.hiden': Key 'hiden' not in 'MDNConfig' "
                           f"(did you mean 'hidden'? {MDN_KEYS}"),
    (["+model.hiden=3"], 2, f"error: model.hiden: no such key (did you mean 'hidden'? {MDN_KEYS}"),
    (["budget.N=-1"], 2, "error: budget.N must be >= 1, got -1"),
    (["env=nosuch"], 2, "error: env=nosuch: no such option (choose from: acrobot, cartpole, dmc, gym)"),
    (["explorer=nosuch"], 2, "error: explorer=nosuch: no such option (choose from: epsgreedy, heating, "
                             "none, random)"),
    (["actor=greedy", "explorer=heating"], 2, "error: actor=greedy plays the guide alone (MBPO(guide)) and "
                                              "would ignore explorer=heating: drop it, or plan with them by "
                                              "actor=planning"),
    (["-m", "seed=4-1"], 1, "error: seed range 4-1 is empty (write low-high)"),
    (["seed=-1"], 2, "error: seed must be >= 0, got -1"),
    # a sweep of seeds alone: its config is every job's, refused before any job starts
    (["-m", "seed=0-1", "budget.N=-1"], 2, "error: budget.N must be >= 1, got -1"),
]
FIT = [
    (["logs=x.csv", "+model.hiden=3"], 2, f"error: model.hiden: no such key (did you mean 'hidden'? {MDN_KEYS}"),
    (["logs=x.csv", "seed=-1"], 2, "error: seed must be >= 0, got -1"),
    (["logs=nosuch.csv"], 1, "error: logs='nosuch.csv': no file matches"),
    (["logs=bad.csv"], 1, "error: bad.csv: missing column 'sin1' (the columns are ['episode', 't', 'cos1'])"),
]


def refused(tmp_path, module: str, args: list[str]) -> subprocess.CompletedProcess:
    """``python -m <module> <args>`` in ``tmp_path`` (holding ``bad.csv``), its store there too."""
    (tmp_path / "bad.csv").write_text(BAD_LOG)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}
    env.pop("HYDRA_FULL_ERROR", None)
    store = f"tracking.uri=sqlite:///{tmp_path / 'mlflow.db'}"
    return subprocess.run([PY, "-m", module, *args, store], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("module, args, code, line",
                         [("gne.run", *case) for case in RUN] + [("gne.fit", *case) for case in FIT],
                         ids=[f"run {' '.join(c[0])}" for c in RUN] + [f"fit {' '.join(c[0])}" for c in FIT])
def test_a_refusal_is_one_line_and_leaves_nothing(tmp_path, module, args, code, line):
    out = refused(tmp_path, module, args)
    assert out.stderr.splitlines() == [line], out.stderr[-3000:]  # no [HYDRA] line, no "Error executing job"
    assert out.returncode == code and out.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]  # no outputs/, multirun/, mlflow.db
