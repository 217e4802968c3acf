"""gne.run's defaults are the levers (conf/env/<env>.yaml), the artifacts pin the paper's
configuration (experiments/common.py), and an archived run made before keeps its hash."""
import pytest

from gne.config import ConfigError, compose, config_hash
from gne.pins import paper_choices
from gne.store.archive import archived
from gne.store.location import project_root
from gne.store.rehash import Rehasher, stale

GE = ("explorer=heating", "value=bootstrap")


def test_the_defaults_are_the_measured_levers():
    assert config_hash(compose(*GE)) == config_hash(compose(*GE, "model=acrobot_fast", "planner=rs"))
    assert config_hash(compose("env=cartpole", *GE)) == config_hash(
        compose("env=cartpole", *GE, "model=cartpole", "model.fast_tanh=true"))
    # an option named on the command line wins over the system's
    assert compose("model=ensemble").model.kind == "ensemble" and compose("planner=cem").planner.kind == "cem"
    assert compose("model=acrobot", "planner=rs").model.max_steps == 0


def test_the_paper_choices_pin_only_the_groups_a_row_leaves_to_the_defaults():
    assert paper_choices(["explorer=heating"], "cartpole") == ["model=cartpole", "planner=rs"]
    assert paper_choices(["model=ensemble", "model.members=3"], "acrobot") == ["planner=rs"]
    assert paper_choices(["planner=cem", "planner.iterations=2"], "acrobot") == ["model=acrobot"]
    from experiments.common import made_with
    from experiments.table1 import table1_row
    (row,) = made_with([table1_row("DQN(n=100,L=10)-Guide&Explore")])
    assert row.overrides == ("model=acrobot", "planner=rs", "explorer=heating", "value=bootstrap")
    assert made_with([row]) == (row,)  # twice is once


def test_the_compiled_rollout_refuses_a_disagreement_score_before_any_work():
    with pytest.raises(ConfigError, match="value.kappa .*planner=rs"):
        compose("model=ensemble", "value.kappa=1", "planner=rs_compiled")
    assert compose("model=ensemble", "value.kappa=1", "planner=rs").value.kappa == 1


def test_an_archived_run_of_the_old_defaults_keeps_its_hash():
    # Table 1's RSActor seed 0: recorded before the levers were knobs (its config.yaml has no
    # model.max_steps or planner.compile) and run as `env=acrobot explorer=random`
    folder = project_root() / "experiments" / "runs" / "0015a1dc70c47e7b"
    text = (folder / "config.yaml").read_text()
    assert "max_steps" not in text and "compile" not in text
    (rec,) = [r for r in archived(folder.parent) if r["folder"].name == folder.name]
    with Rehasher() as rehash:
        assert rehash(rec) == folder.name and stale(rehash, rec) is None
