"""The model fit's cost levers (MDNConfig max_steps, min_delta, warm_*): each does what it
says, a warm fit resumes exactly from a checkpoint, and at their defaults they leave the
config hash alone."""
import io

import pytest
import torch

from gne.config import ConfigError, compose, config_hash
from gne.models import MDNConfig, MDNModel
from tests.helpers import linear_system


def model(**kw):
    return MDNModel.for_dims(MDNConfig(hidden=[16], **kw), 2, 3, 3)


def test_max_steps_caps_the_gradient_steps_mid_epoch():
    s, a, s2 = linear_system(400)
    torch.manual_seed(0)
    # minibatch 400 * 0.9 / 4 = 90: four steps an epoch, so 7 steps end inside epoch 2
    r = model(batch_size=90, max_epochs=50, patience=50, max_steps=7).fit_transitions(s, a, s2)
    assert (r.steps, r.epochs) == (7, 2)
    torch.manual_seed(0)
    free = model(batch_size=90, max_epochs=5, patience=50).fit_transitions(s, a, s2)
    assert (free.steps, free.epochs) == (20, 5)  # no cap: max_epochs alone bounds it


def test_early_stopping_stops_after_patience_and_warm_patience_applies_to_warm_fits():
    s, a, s2 = linear_system(300)
    torch.manual_seed(0)
    # min_delta this large: only the first epoch improves on +inf, then `patience` bad epochs
    m = model(max_epochs=100, patience=4, min_delta=1e9, warm_patience=2)
    cold = m.fit_transitions(s, a, s2)
    warm = m.fit_transitions(s, a, s2)
    assert (cold.warm, cold.epochs) == (False, 1 + 4)
    assert (warm.warm, warm.epochs) == (True, 1 + 2)
    torch.manual_seed(0)
    drops = model(max_epochs=100, patience=3, min_delta=1e9, lr_drops=2).fit_transitions(s, a, s2)
    assert drops.epochs == 1 + 3 * 3  # each lr drop buys another `patience` epochs


def test_a_fit_on_fewer_transitions_than_warm_from_runs_the_full_schedule():
    s, a, s2 = linear_system(300)
    for warm_from, levers in ((300, True), (301, False)):
        torch.manual_seed(0)
        m = model(max_epochs=100, patience=4, min_delta=1e9, warm_patience=2, max_steps=2,
                  warm_from=warm_from)
        cold, warm = m.fit_transitions(s, a, s2), m.fit_transitions(s, a, s2)
        if levers:  # the cap ends both fits after 2 steps (one epoch of 270 at batch 256)
            assert (cold.steps, warm.steps, cold.epochs, warm.epochs) == (2, 2, 1, 1)
        else:  # no cap, and the warm fit waits the cold patience, not warm_patience
            assert (cold.epochs, warm.epochs) == (1 + 4, 1 + 4) and warm.warm
            assert cold.steps == warm.steps == 2 * 5


@pytest.mark.parametrize("warm_optimizer", [False, True])
def test_warm_fit_from_a_checkpoint_is_the_uninterrupted_one(warm_optimizer):
    s, a, s2 = linear_system(600)
    kw = dict(max_epochs=30, patience=5, max_steps=60, warm_lr=3e-4, warm_patience=3,
              warm_optimizer=warm_optimizer)
    torch.manual_seed(0)
    straight = model(**kw)
    straight.fit_transitions(s[:300], a[:300], s2[:300])
    buf = io.BytesIO()
    torch.save(straight.state_dict(), buf)  # the loop's checkpoint after that episode
    torch.manual_seed(1)
    r1 = straight.fit_transitions(s, a, s2)
    resumed = model(**kw)
    buf.seek(0)
    resumed.load_state_dict(torch.load(buf, weights_only=False))
    torch.manual_seed(1)
    r2 = resumed.fit_transitions(s, a, s2)
    assert r1.warm and r2.warm and (r1.steps, r1.valid_nll) == (r2.steps, r2.valid_nll)
    for key, value in straight.state_dict()["net"].items():
        assert torch.equal(value, resumed.state_dict()["net"][key]), key
    assert ("opt" in straight.state_dict()) == warm_optimizer


def test_a_warm_fit_continues_the_previous_weights_a_cold_one_does_not():
    s, a, s2 = linear_system(600)
    torch.manual_seed(0)
    m = model(max_epochs=40, patience=40)
    first = m.fit_transitions(s, a, s2)
    torch.manual_seed(0)
    short = model(max_epochs=40, patience=40, max_steps=3)
    short.fit_transitions(s, a, s2)  # a barely trained net: the cold start
    m.cfg = short.cfg  # the same 3-step refit, warm from the well-fitted weights
    torch.manual_seed(1)
    assert m.fit_transitions(s, a, s2).valid_nll < first.valid_nll + 0.5
    torch.manual_seed(1)
    cold = model(max_epochs=40, patience=40, max_steps=3, warm_start=False)
    cold.fitted = True
    assert cold.fit_transitions(s, a, s2).valid_nll > first.valid_nll + 1.0
    assert m.nll(s, a, s2) < cold.nll(s, a, s2)


def test_the_levers_at_their_defaults_leave_the_config_hash_alone():
    base = config_hash(compose("env=acrobot", "model=acrobot"))
    assert config_hash(compose("env=acrobot", "model=acrobot", "model.max_steps=0", "model.min_delta=0.0001",
                               "model.warm_optimizer=false", "model.warm_from=0")) == base
    assert config_hash(compose("env=acrobot", "model=acrobot", "model.max_steps=1500")) != base
    assert config_hash(compose("env=acrobot", "model=acrobot", "model.warm_patience=10")) != base


@pytest.mark.parametrize("key,value", [("max_steps", -1), ("min_delta", -1.0), ("warm_lr", 0.0),
                                       ("warm_patience", 0), ("warm_lr_drops", -1),
                                       ("warm_from", -1)])
def test_bad_lever_values_are_refused_naming_the_key(key, value):
    with pytest.raises(ConfigError, match=f"model.{key}"):
        MDNConfig(**{key: value}).check()


def test_model_acrobot_fast_is_the_measured_lever_config():
    # docs/benchmarks.md's five RSActor seeds ran with these knobs: the preset must be them
    knobs = ("model.max_steps=1500", "model.warm_patience=10", "model.warm_lr_drops=1",
             "model.warm_from=2400")
    fast = config_hash(compose("env=acrobot", "model=acrobot_fast"))
    assert fast == config_hash(compose("env=acrobot", "model=acrobot", *knobs))
    assert fast != config_hash(compose("env=acrobot", "model=acrobot"))


# -- model.fast_tanh: the hidden layers' tanh as 2·σ(2x) − 1 ----------------------------------

def test_fast_tanh_is_tanh_to_float_rounding_with_its_gradient():
    from gne.models.mixture import fast_tanh
    x = torch.cat([torch.linspace(-30, 30, 20001), torch.randn(20000) * 3]).requires_grad_()
    y = fast_tanh(x)
    assert (y - torch.tanh(x)).abs().max() < 2.5e-7 and not torch.equal(y, torch.tanh(x))
    (g,) = torch.autograd.grad(y.sum(), x)
    assert (g - (1 - torch.tanh(x) ** 2)).abs().max() < 1e-6


@pytest.mark.parametrize("kind", ["dmdn", "darmdn"])
def test_fast_tanh_builds_the_same_net_with_the_other_tanh(kind):
    from gne.models.mixture import FastTanh
    nets = {}
    for fast in (False, True):
        torch.manual_seed(0)
        m = MDNModel.for_dims(MDNConfig(kind=kind, hidden=[16, 16], fast_tanh=fast), obs_dim=2,
                              act_dim=3, n_actions=3)
        nets[fast] = m
        acts = {type(mod) for mod in m.net.modules() if isinstance(mod, (torch.nn.Tanh, FastTanh))}
        assert acts == {FastTanh if fast else torch.nn.Tanh}
    s, a, _ = linear_system(50)
    s, a = torch.as_tensor(s), torch.as_tensor(a)
    slow, fast = nets[False].step(s, a), nets[True].step(s, a)  # the same initial weights
    assert (slow - fast).abs().max() < 1e-5


def test_fast_tanh_is_in_the_hash_only_when_on():
    base = config_hash(compose("env=cartpole", "model=cartpole"))
    assert config_hash(compose("env=cartpole", "model=cartpole", "model.fast_tanh=false")) == base
    assert config_hash(compose("env=cartpole", "model=cartpole", "model.fast_tanh=true")) != base
