"""model=ensemble: the stacked forward is the members' own, the propagation rules, the
disagreement and its uses (value.kappa, the guide's model env), fit, checkpoints, config."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch

from gne.config import ConfigError, compose, config_hash
from gne.models.ensemble import EnsembleConfig, EnsembleModel
from gne.models.mdn import MDNConfig
from gne.models.model_env import ModelVecEnv
from gne.planning.shooting import RandomShooting, RSConfig, trajopt
from gne.planning.values import Bootstrap, BootstrapConfig, TotalConfig, TotalReward
from tests.helpers import linear_system


def fitted(E=3, propagation="mean", kind="dmdn", K=1, sampling="det", bootstrap=True, seed=0,
           fast_tanh=False):
    cfg = EnsembleConfig(members=E, propagation=propagation, bootstrap=bootstrap,
                         member=MDNConfig(kind=kind, K=K, hidden=[16, 16], max_epochs=4, sampling=sampling,
                                          fast_tanh=fast_tanh))
    model = EnsembleModel.for_dims(cfg, obs_dim=2, act_dim=3, n_actions=3)
    s, a, s2 = linear_system(300)
    torch.manual_seed(seed)
    model.fit(_trace(s, a, s2))
    return model


def _trace(s, a, s2):
    """Traces of one transition each (``transitions`` reads obs [T+1] and actions [T]):
    the linear system's samples are independent, not a chain."""
    from types import SimpleNamespace

    return [SimpleNamespace(obs=np.stack([s[i], s2[i]]), actions=a[i:i + 1]) for i in range(len(s))]


OBS = torch.as_tensor(linear_system(40, seed=1)[0])
ACT = torch.as_tensor(linear_system(40, seed=1)[1])


@pytest.mark.parametrize("kind,K,sampling,fast", [("dmdn", 1, "det", False), ("dmdn", 3, "det", False),
                                                  ("darmdn", 1, "det", False), ("darmdn", 2, "det", False),
                                                  ("darmdn", 1, "det", True)])
def test_one_batched_forward_is_every_members_own_step(kind, K, sampling, fast):
    model = fitted(kind=kind, K=K, sampling=sampling, fast_tanh=fast)
    preds = model.predict(OBS, ACT)
    assert preds.shape == (3, 40, 2)
    for e, member in enumerate(model.members):
        torch.testing.assert_close(preds[e], member.step(OBS, ACT), atol=1e-5, rtol=0)
    assert not torch.allclose(preds[0], preds[1])  # bootstrap and init: members differ
    from gne.models.ensemble import StackedMLP
    from gne.models.mixture import fast_tanh
    tanhs = {m.tanh for m in model.net.modules() if isinstance(m, StackedMLP)}
    assert tanhs == {fast_tanh if fast else torch.tanh}  # the stack keeps the members' tanh


def test_propagation_rules():
    mean = fitted(propagation="mean")
    preds = mean.predict(OBS, ACT)
    torch.testing.assert_close(mean.step(OBS, ACT), preds.mean(0))
    ts1 = fitted(propagation="TS1")
    p = ts1.predict(OBS, ACT)
    torch.manual_seed(0)
    a, b = ts1.step(OBS, ACT), ts1.step(OBS, ACT)
    for x in (a, b):  # every row is one member's prediction
        gap = (p - x).abs().amax(-1).min(0).values
        assert float(gap.max()) < 1e-6
    assert not torch.equal(a, b)  # TS1 redraws the member every step
    tsinf = fitted(propagation="TSinf")
    p = tsinf.predict(OBS, ACT)
    x, y = tsinf.step(OBS, ACT), tsinf.step(OBS, ACT)
    assert torch.equal(x, y)  # TSinf keeps each row's member
    tsinf.disagreement()
    torch.testing.assert_close(tsinf.step(OBS, ACT), x, atol=1e-5, rtol=0)  # also once it is read
    who = (p - x).abs().sum(-1).argmin(0)
    assert torch.bincount(who, minlength=3).tolist() == [14, 13, 13]  # balanced
    torch.manual_seed(1)
    tsinf.fit(_trace(*linear_system(300, seed=2)))  # a new fit draws a new assignment
    p2 = tsinf.predict(OBS, ACT)
    who2 = (p2 - tsinf.step(OBS, ACT)).abs().sum(-1).argmin(0)
    assert not torch.equal(who, who2)


@pytest.mark.parametrize("kind,K", [("dmdn", 1), ("darmdn", 2)])
def test_routed_rows_are_their_members_predictions(kind, K):
    model = fitted(kind=kind, K=K, propagation="TS1")
    who = torch.arange(40) % 3
    who = who[torch.randperm(40, generator=torch.Generator().manual_seed(0))]
    full = model.predict(OBS, ACT)
    got = model.routed(OBS, ACT, model._route(40, who))
    torch.testing.assert_close(got, full[who, torch.arange(40)], atol=1e-5, rtol=0)
    # the disagreement is computed when read, from every member at the step's inputs
    model.step(OBS, ACT)
    assert model._spread is None
    torch.testing.assert_close(model.disagreement(), model._spread_of(full))
    model.step(OBS, ACT)  # read once: the next steps run every member on the way
    torch.testing.assert_close(model._means, full)
    torch.testing.assert_close(model.disagreement(), model._spread_of(full))


def test_mean_propagation_reduces_the_disagreement_only_when_read():
    model = fitted(kind="dmdn", K=1, propagation="mean")
    model.step(OBS, ACT)
    assert model._spread is None and model._means is not None  # most scores never read it
    torch.testing.assert_close(model.disagreement(), model._spread_of(model.predict(OBS, ACT, det=True)))


def test_disagreement_is_the_members_std_in_increment_units():
    model = fitted(E=3)
    assert model.disagreement() is None  # no step yet
    model.step(OBS, ACT)
    preds = model.predict(OBS, ACT)
    scale = torch.stack([m.d_std for m in model.members]).mean(0)
    want = (preds.std(0, unbiased=False) / scale).mean(-1)
    torch.testing.assert_close(model.disagreement(), want)
    assert bool((want > 0).all())
    # members that are one model agree everywhere
    state = model.members[0].state_dict()
    model.load_state_dict({"members": [state] * 3})
    model.step(OBS, ACT)
    torch.testing.assert_close(model.disagreement(), torch.zeros(40), atol=1e-6, rtol=0)
    one = fitted(E=1)
    one.step(OBS, ACT)
    assert torch.equal(one.disagreement(), torch.zeros(40))


def test_fit_is_deterministic_and_bootstrap_changes_the_data():
    a, b = fitted(seed=5), fitted(seed=5)
    for ma, mb in zip(a.members, b.members, strict=True):
        for (k, x), y in zip(ma.net.state_dict().items(), mb.net.state_dict().values(), strict=True):
            assert torch.equal(x, y), k
    # without bootstrap every member sees the same data: the normalisers coincide
    plain = fitted(bootstrap=False)
    assert torch.equal(plain.members[0].s_mean, plain.members[1].s_mean)
    assert not torch.equal(a.members[0].s_mean, a.members[1].s_mean)
    assert not torch.allclose(plain.predict(OBS, ACT)[0], plain.predict(OBS, ACT)[1])  # inits differ


def test_checkpoint_roundtrip_and_a_wrong_member_count():
    model = fitted(propagation="mean")
    fresh = EnsembleModel.for_dims(model.cfg, 2, 3, 3)
    fresh.load_state_dict(model.state_dict())
    assert torch.equal(fresh.step(OBS, ACT), model.step(OBS, ACT))
    two = EnsembleModel.for_dims(EnsembleConfig(members=2, member=model.cfg.member), 2, 3, 3)
    with pytest.raises(ValueError, match="3 ensemble members, model.members=2"):
        two.load_state_dict(model.state_dict())


def test_config_names_the_bad_key_and_follows_the_env():
    with pytest.raises(ConfigError, match="model.propagation='TS2'"):
        EnsembleConfig(propagation="TS2").check()
    with pytest.raises(ConfigError, match="model.members must be >= 1"):
        EnsembleConfig(members=0).check()
    acro, cart = compose("model=ensemble"), compose("env=cartpole", "model=ensemble")
    # the system's own (the paper's) model, knob for knob, not the default's levers
    assert acro.model.member == compose("model=acrobot").model
    assert cart.model.member == compose("env=cartpole", "model=cartpole").model
    assert config_hash(acro) != config_hash(compose("model=ensemble", "model.members=3"))


def test_neutral_knobs_leave_the_hashes_alone():
    for base in [("planner=rs",), ("explorer=heating", "value=bootstrap", "planner=rs"), ("planner=cem",)]:
        h = config_hash(compose(*base))
        assert config_hash(compose(*base, "value.kappa=0")) == h
        assert config_hash(compose(*base, "value.kappa=0.5")) != h


# -- the disagreement used ------------------------------------------------------------------------

def test_kappa_adds_the_summed_disagreement():
    r, spread = torch.tensor([[1.0, 2.0], [0.0, 0.0]]), torch.tensor([[0.5, 0.5], [2.0, 1.0]])
    opt, pes = TotalReward(TotalConfig(kappa=2.0)), TotalReward(TotalConfig(kappa=-1.0))
    assert opt.wants_spread and not TotalReward(TotalConfig()).wants_spread
    assert opt(r, None, spread).tolist() == [5.0, 6.0]
    assert pes(r, None, spread).tolist() == [2.0, -3.0]
    assert opt(r, None, None).tolist() == [3.0, 0.0]  # a model without members: the plain score
    guide = type("G", (), {"value": staticmethod(lambda obs: obs[:, 0])})()
    boot = Bootstrap(BootstrapConfig(alpha=0.5, kappa=1.0), guide)
    last = torch.tensor([[2.0], [4.0]])
    assert boot(r, last, spread).tolist() == [5.0, 5.0]


def test_optimistic_planner_seeks_the_rows_where_members_disagree():
    # zero reward: the score is κ·Σ_t u_t alone, so the winner is the row of largest
    # summed disagreement, as the planner read it after each model step
    model = fitted(E=3, propagation="mean")
    n, L = 24, 3
    acts = torch.arange(n) % 3

    def policies(obs):
        return acts

    spreads = []

    def spread():
        spreads.append(model.disagreement())
        return spreads[-1]

    s = OBS[0]
    planner = RandomShooting(RSConfig(), n, L, policies_explorer(policies), gym.spaces.Discrete(3))
    plan = planner.plan(s, model.step, lambda o, a, x: torch.zeros(o.shape[0]),
                        TotalReward(TotalConfig(kappa=1.0)), spread=spread)
    want = torch.stack(spreads, -1).sum(-1)
    assert len(spreads) == L and plan.info["winner"] == int(torch.argmax(want))
    assert plan.info["winner_spread"] == pytest.approx(float(want.max()))
    assert plan.info["mean_spread"] == pytest.approx(float(want.mean()))
    # κ = 0: the spread is never read
    spreads.clear()
    trajopt(s, model.step, lambda o, a, x: o[:, 0], policies, n, L, TotalReward(TotalConfig()), spread=spread)
    assert spreads == []


def policies_explorer(fn):
    """An explorer of fixed shooting policies (rows do not differ in a parameter)."""
    return type("Fixed", (), {"params": None, "__call__": staticmethod(fn)})()


def test_the_guides_model_env_reports_the_disagreement():
    model = fitted(E=3, propagation="TSinf")
    space = gym.spaces.Box(-10, 10, shape=(2,), dtype=np.float32)
    env = ModelVecEnv(model.step, lambda o, a, x: x[:, 0], OBS.numpy(), 5, 4, space,
                      gym.spaces.Discrete(3), seed=0, spread=model.disagreement)
    env.reset()
    _, _, _, infos = env.step(np.array([0, 1, 2, 0, 1]))
    got = [info["disagreement"] for info in infos]
    assert got == pytest.approx(model.disagreement().tolist()) and min(got) > 0
    plain = ModelVecEnv(model.step, lambda o, a, x: x[:, 0], OBS.numpy(), 5, 4, space,
                        gym.spaces.Discrete(3), seed=0)
    plain.reset()
    assert all("disagreement" not in i for i in plain.step(np.zeros(5, dtype=np.int64))[3])


def test_cem_reads_the_spread_for_an_optimistic_score():
    # a stand-in disagreement |a_t| of the step just taken, zero reward: κ > 0 drives CEM to
    # the bounds, and the winner's summed spread is the best score
    from gne.planning.cem import CEMConfig, CEMPlanner

    last = {}

    def step(obs, act):
        last["a"] = act[:, 0].abs()
        return obs + 1

    cem = CEMPlanner(CEMConfig(iterations=3), 64, 4, None, gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32))
    torch.manual_seed(0)
    plan = cem.plan(torch.zeros(1), step, lambda o, a, x: torch.zeros(o.shape[0]),
                    TotalReward(TotalConfig(kappa=1.0)), spread=lambda: last["a"])
    assert abs(float(plan.action[0])) > 0.8
    assert plan.info["winner_spread"] == pytest.approx(plan.info["best_score"])
    assert plan.info["mean_spread"] < plan.info["winner_spread"]
