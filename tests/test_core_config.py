import re

import pytest
from hydra.errors import ConfigCompositionException

from gne.config import ConfigError, validate
from gne.run import normalize_argv
from tests.helpers import gne


def test_defaults_compose_to_the_paper_acrobot_budget(make_cfg):
    c = validate(make_cfg())
    assert (c.budget.N, c.budget.T, c.budget.n, c.budget.L) == (100, 200, 100, 10)
    assert c.env.id == "Acrobot-v1" and c.guide.kind == "dqn"  # the env's guide, unused by RS
    assert (c.explorer.kind, c.planner.kind, c.value.kind, c.runner.kind) == ("random", "rs", "total", "iterated")
    assert (c.model.kind, c.model.first, c.model.last) == ("dmdn", 2000, 3000)


@pytest.mark.parametrize("key", ["budget.N", "budget.T", "budget.n", "budget.L"])
def test_budget_below_one_names_the_key(make_cfg, key):
    with pytest.raises(ConfigError, match=key.replace(".", r"\.")):
        validate(make_cfg(f"{key}=0"))


def test_wrong_type_names_the_key(make_cfg):
    with pytest.raises(ConfigCompositionException) as err:
        make_cfg("budget.n=many")
    assert "budget.n" in str(err.value.__cause__ or err.value)


def test_unknown_group_option_lists_valid_ones(make_cfg):
    with pytest.raises(ConfigCompositionException, match="acrobot"):
        make_cfg("env=nosuchsystem")


def test_explorer_needing_a_guide_is_refused_without_one(make_cfg):
    # refused by validation, before any work: the actor checks its bricks (check_bricks)
    with pytest.raises(ConfigError, match="value=bootstrap needs a guide, and guide=none: set guide=dqn"):
        validate(make_cfg("guide=none", "value=bootstrap"))


@pytest.mark.parametrize("overrides, message", [
    (("actor=greedy", "explorer=heating", "planner=cem", "value=bootstrap"),
     "actor=greedy plays the guide alone (MBPO(guide)) and would ignore explorer=heating, planner=cem, "
     "value=bootstrap: drop them, or plan with them by actor=planning"),
    (("explorer=none", "planner=rs", "planner.keep_best=true"),
     "would ignore planner=rs (with its knobs set): drop it"),
    (("explorer=none", "actor=planning"),
     "actor=planning plans over the explorer's shooting policies and explorer=none has none: set "
     "explorer=random, heating or epsgreedy, or drop actor=planning"),
])
def test_no_silent_choice(make_cfg, overrides, message):
    """A brick the actor would ignore is refused in one line; the advice names what to do."""
    with pytest.raises(ConfigError, match=re.escape(message)):
        validate(make_cfg(*overrides))
    # what the advice says composes and runs the same agent
    assert validate(make_cfg("actor=greedy")).actor.kind == validate(make_cfg("explorer=none")).actor.kind


def test_unknown_brick_key_is_refused(make_cfg):
    # each brick has its own schema: a heating knob does not exist on the random explorer
    with pytest.raises(ConfigCompositionException):
        make_cfg("explorer=random", "explorer.t_min=0.5")


def test_multirun_flag_moves_first():
    # the seed parser itself is tested in tests/test_seeds.py
    assert normalize_argv(["run.py", "env=acrobot", "-m", "seed=0-4"]) == [
        "run.py", "-m", "env=acrobot", "seed=range(0,5)"]


def test_cli_rejects_bad_budget_before_any_work(tmp_path):
    out = gne("budget.n=0", f"tracking.uri=sqlite:///{tmp_path / 'm.db'}", timeout=120)
    assert out.returncode != 0
    assert "budget.n must be >= 1" in out.stderr


def test_config_hash_ignores_knobs_of_unused_bricks(make_cfg):
    from gne.config import config_hash

    rs = config_hash(validate(make_cfg("budget=smoke")))
    assert rs == config_hash(validate(make_cfg("budget=smoke", "threads=2", "guide.batch_size=7",
                                               "tracking.experiment=x")))
    assert rs != config_hash(validate(make_cfg("budget=smoke", "seed=1")))
    assert rs != config_hash(validate(make_cfg("budget=smoke", "model.K=2")))
    ge = config_hash(validate(make_cfg("budget=smoke", "explorer=heating")))
    assert ge != config_hash(validate(make_cfg("budget=smoke", "explorer=heating", "explorer.t_min=0.002")))
    assert rs != config_hash(validate(make_cfg("budget=smoke", "budget.n=17")))  # RSActor plans
    # MBPO (the greedy guide, explorer=none) rolls nothing out: the planner's budget is not its own
    mbpo = config_hash(validate(make_cfg("budget=smoke", "explorer=none")))
    assert mbpo == config_hash(validate(make_cfg("budget=smoke", "explorer=none", "budget.n=17", "budget.L=9")))
    assert mbpo != config_hash(validate(make_cfg("budget=smoke", "explorer=none", "budget.N=4")))


@pytest.mark.skipif(__import__("torch").cuda.is_available(), reason="this machine has CUDA")
def test_device_cuda_without_cuda_fails_before_any_work(make_cfg):
    with pytest.raises(ConfigError, match="CUDA is not available"):
        validate(make_cfg("device=cuda"))
    from gne.device import resolve_device

    assert resolve_device(validate(make_cfg("device=auto")).device).type == "cpu"


def test_config_hash_ignores_the_device(make_cfg):
    from gne.config import config_hash

    assert config_hash(validate(make_cfg("budget=smoke"))) == config_hash(
        validate(make_cfg("budget=smoke", "device=auto")))


def test_a_neutral_knob_at_its_default_leaves_the_hash_alone(make_cfg):
    # a knob added after runs were stored (metadata NEUTRAL) must not orphan them at its
    # default, and must count as soon as it is set
    from gne.config import config_hash, relevant

    base = validate(make_cfg("env=cartpole", "budget=smoke"))
    assert base.model.epoch_steps is None
    assert not any(k.startswith("model.epoch_steps") or k == "model.min_batch" for k in relevant(base))
    assert config_hash(base) != config_hash(validate(make_cfg("env=cartpole", "budget=smoke",
                                                              "model.epoch_steps=30")))
    acrobot = validate(make_cfg("budget=smoke"))
    assert relevant(acrobot)["model.epoch_steps"] == 30  # the Acrobot preset sets it


def test_model_epoch_steps_sets_the_minibatch(make_cfg):
    from gne.models.mdn import MDNModel

    c = validate(make_cfg("budget=smoke"))  # epoch_steps 30, batch 32..256
    model = MDNModel.for_dims(c.model, 6, 3, 3)
    assert [model.batch_size(n) for n in (200, 1200, 3000, 5000, 20000)] == [32, 40, 100, 167, 256]
    with pytest.raises(ConfigError, match="model.epoch_steps"):
        validate(make_cfg("model.epoch_steps=0"))


@pytest.mark.parametrize("env, guide_gamma, bootstrap_gamma", [
    ("acrobot", 0.99, 0.95),   # DQN: the paper's bootstrap discount (App. A.2)
    ("cartpole", 0.99, None),  # SAC: its own gamma
])
def test_value_bootstrap_sets_the_guides_discount(make_cfg, env, guide_gamma, bootstrap_gamma):
    from gne.config import relevant, trained_guide

    total = validate(make_cfg(f"env={env}", "budget=smoke", "explorer=heating"))
    boot = validate(make_cfg(f"env={env}", "budget=smoke", "explorer=heating", "value=bootstrap"))
    assert total.guide.gamma == guide_gamma and boot.guide.bootstrap_gamma == bootstrap_gamma
    # the value changes no other group's config: the guide reads the discount when it is built
    assert boot.guide.gamma == guide_gamma
    trained = guide_gamma if bootstrap_gamma is None else bootstrap_gamma
    assert trained_guide(boot).gamma == trained and trained_guide(total).gamma == guide_gamma
    # the applied discount is hashed through guide.gamma, the knob itself never
    assert relevant(boot)["guide.gamma"] == trained
    assert not any(k.endswith("bootstrap_gamma") for k in relevant(boot))
    own = validate(make_cfg(f"env={env}", "budget=smoke", "explorer=heating", "value=bootstrap",
                            "guide.bootstrap_gamma=0.9"))
    assert trained_guide(own).gamma == 0.9 and relevant(own)["guide.gamma"] == 0.9
    from gne.actors import make_actor
    from gne.systems import make_system

    built = make_actor(own, make_system(own.env, own.budget.T)).guide
    assert built is not None and built.cfg.gamma == 0.9  # type: ignore[attr-defined]
    with pytest.raises(ConfigError, match="guide.bootstrap_gamma"):
        validate(make_cfg(f"env={env}", "budget=smoke", "value=bootstrap", "guide.bootstrap_gamma=2"))
    with pytest.raises(ConfigError, match="guide.bootstrap_gamma"):  # also where not applied
        validate(make_cfg(f"env={env}", "budget=smoke", "explorer=heating", "value=total",
                          "guide.bootstrap_gamma=-1"))
