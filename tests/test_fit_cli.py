"""``python -m gne.fit``'s command line: a refusal is one line, no Hydra folder is left
behind, keys added with ``+`` are checked, the guide follows the action space."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_a_refused_log_is_one_line_and_leaves_no_folder(tmp_path):
    (tmp_path / "bad.csv").write_text("episode,t,cos1\n0,0,1\n0,1,1\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MUJOCO_GL": "disable"}
    r = subprocess.run([sys.executable, "-m", "gne.fit", "logs=bad.csv"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 1 and r.stdout == ""
    assert r.stderr == ("error: bad.csv: missing column 'sin1' (the columns are ['episode', 't', 'cos1'])\n"), r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.csv"]  # no outputs/, no .hydra, no log file


@pytest.mark.parametrize("override", ["model.hiden=3", "+model.hiden=3", "+guide.lrr=1"])
def test_an_unknown_key_is_refused_also_when_added(override):
    from gne.errors import ConfigError
    from gne.fit import compose

    key = override.lstrip("+").split("=")[0]
    with pytest.raises(Exception, match=f"{key.split('.')[-1]}") as err:
        compose("logs=x", override)
    if override.startswith("+"):
        assert isinstance(err.value, ConfigError) and str(err.value).startswith(f"{key}: no such key (")


def test_the_guide_follows_the_action_space():
    from gne.fit import compose, with_guide

    assert with_guide(["system=cartpole", "logs=x"]) == ["system=cartpole", "logs=x", "guide=sac"]
    assert with_guide(["logs=x"]) == ["logs=x"]  # acrobot: discrete, DQN
    assert with_guide(["system=cartpole", "guide=dqn"]) == ["system=cartpole", "guide=dqn"]  # told
    assert type(compose("system=cartpole", "model=cartpole", "logs=x").guide).__name__ == "SACConfig"


def test_the_model_report_defaults_to_an_ignored_folder():
    from gne.report.model import DEFAULT_OUT

    r = subprocess.run(["git", "check-ignore", "-q", f"{DEFAULT_OUT}/model_x.md"], cwd=ROOT)
    assert r.returncode == 0


def test_the_validation_split_is_fixed_per_transition_across_warm_fits():
    """A transition held out for validation stays held out when later fits see more data,
    in any order; gne.fit fixes it, the loop keeps its drawn split."""
    import numpy as np

    from gne.fit import compose
    from gne.models.split import fixed_validation

    rng = np.random.default_rng(0)
    s, a, s2 = rng.normal(size=(1000, 6)), rng.integers(0, 3, 1000), rng.normal(size=(1000, 6))
    first = fixed_validation(s[:400], a[:400], s2[:400], 0.1)
    later = fixed_validation(s, a, s2, 0.1)
    assert (later[:400] == first).all() and 0.05 < later.mean() < 0.15
    order = rng.permutation(1000)
    assert (fixed_validation(s[order], a[order], s2[order], 0.1) == later[order]).all()
    assert fixed_validation(s[:2], a[:2], s2[:2], 0.1).sum() == 1  # one of each side
    assert compose("logs=x").model.valid_split == "fixed"
    assert compose("logs=x", "model.valid_split=draw").model.valid_split == "draw"
    assert compose("logs=x", "model=ensemble", "model@model.member=acrobot").model.member.valid_split == "fixed"


def test_a_fit_with_the_fixed_split_trains_on_the_rest():
    import numpy as np

    from gne.bricks import MODELS
    from gne.fit import compose
    from gne.systems.spec import spec_system

    c = compose("logs=x", "model.max_epochs=2")
    model = MODELS.make(c.model, spec_system(c.system))
    rng = np.random.default_rng(1)
    s = rng.uniform(-1, 1, size=(300, 6)).astype(np.float32)
    r = model.fit_transitions(s, rng.integers(0, 3, 300), s + 0.01)
    assert r.epochs == 2 and np.isfinite(r.valid_nll)


def test_a_write_the_tracking_server_refuses_is_one_line(monkeypatch):
    from mlflow.exceptions import RestException

    from gne.cli import exit_code, one_line

    monkeypatch.setenv("MLFLOW_TRACKING_USERNAME", "reader")
    err = RestException({"error_code": "PERMISSION_DENIED", "message": "Permission denied for create_run.\nmore"})
    assert one_line(err) == ("the tracking server refused user 'reader': PERMISSION_DENIED: Permission denied for "
                             "create_run. (a user "
                             "needs EDIT on the experiment to write into it: ask the server's admin)")
    assert exit_code(err) == 1
