import numpy as np
import pytest
import torch

from gne.models import MDNConfig, MDNModel
from gne.planning import bootstrap_value, total_reward, trajopt
from gne.planning.values import ScoreFunction
from tests.helpers import linear_system


@pytest.mark.parametrize("kind,K", [("dmdn", 1), ("dmdn", 3), ("darmdn", 2)])
def test_fit_drives_nll_down_and_predicts(kind, K):
    torch.manual_seed(0)
    s, a, s2 = linear_system(1500)
    cfg = MDNConfig(kind=kind, K=K, hidden=[32, 32], max_epochs=60, patience=60)
    model = MDNModel.for_dims(cfg, obs_dim=2, act_dim=3, n_actions=3)
    short = MDNModel.for_dims(MDNConfig(kind=kind, K=K, hidden=[32, 32], max_epochs=1, patience=1), 2, 3, 3)
    torch.manual_seed(0)
    first = short.fit_transitions(s, a, s2)
    torch.manual_seed(0)
    report = model.fit_transitions(s, a, s2)
    assert report.valid_nll < first.valid_nll - 1.0
    st, at, s2t = linear_system(200, seed=1)
    pred = model.step(torch.as_tensor(st), torch.as_tensor(at))
    assert pred.shape == (200, 2)
    assert torch.mean((pred - torch.as_tensor(s2t)) ** 2) < 0.01


def test_darmdn_fast_det_path_is_the_general_one_bit_for_bit():
    # the planner's DARMDN(1) det path skips _sample_mixture: it must give the same numbers
    from gne.models.mdn import DARMDN
    from gne.models.mixture import _sample_mixture

    torch.manual_seed(0)
    net = DARMDN(7, 5, 1, [32])
    x = torch.randn(300, 7)
    ys = []
    for j in range(5):
        ys.append(_sample_mixture(*net._params_j(j, torch.cat([x, *ys], -1)), det=True))
    assert torch.equal(net.sample(x, det=True), torch.cat(ys, -1))


def test_dmdn_fast_det_path_is_the_general_one_bit_for_bit():
    # DMDN(1) det (Acrobot's planner path) reads μ straight from the net's output
    from gne.models.mdn import DMDN
    from gne.models.mixture import _sample_mixture

    torch.manual_seed(0)
    net = DMDN(7, 5, 1, [32])
    x = torch.randn(300, 7)
    assert torch.equal(net.sample(x, det=True), _sample_mixture(*net.params(x), det=True))
    # K > 1 and stochastic sampling keep the general path
    net3 = DMDN(7, 5, 3, [32])
    assert torch.equal(net3.sample(x, det=True), _sample_mixture(*net3.params(x), det=True))


def test_step_is_batched_and_stochastic_sampling_differs():
    s, a, s2 = linear_system(300)
    torch.manual_seed(0)
    det = MDNModel.for_dims(MDNConfig(hidden=[16], max_epochs=3), 2, 3, 3)
    det.fit_transitions(s, a, s2)
    obs, act = torch.as_tensor(s[:5]), torch.as_tensor(a[:5])
    one = torch.cat([det.step(obs[i:i + 1], act[i:i + 1]) for i in range(5)])
    assert torch.allclose(det.step(obs, act), one, atol=1e-6)
    sto = MDNModel.for_dims(MDNConfig(hidden=[16], max_epochs=3, sampling="stochastic"), 2, 3, 3)
    sto.load_state_dict(det.state_dict())
    assert not torch.allclose(sto.step(obs, act), sto.step(obs, act))


def test_nan_in_training_names_the_cause():
    s, a, s2 = linear_system(100)
    s2[3, 0] = np.nan
    with pytest.raises(FloatingPointError, match="model NLL"):
        MDNModel.for_dims(MDNConfig(hidden=[8], max_epochs=2), 2, 3, 3).fit_transitions(s, a, s2)


@ScoreFunction
def TOTAL(rewards, last):
    return total_reward(rewards)


def policies(obs):
    """Row i always plays action i % 3."""
    return torch.arange(obs.shape[0]) % 3


def toy_step(obs, act):
    """1-d toy model: the action index moves the state by −1, 0 or +1."""
    return obs + (act.reshape(-1, 1).float() - 1.0)


def toy_reward(obs, act, nxt):
    return nxt[:, 0]


def test_trajopt_picks_the_known_best_rollout():
    # row i always plays action i % 3: the rows playing +1 (i = 2, 5, ...) are best; ties -> lowest
    n = 7
    plan = trajopt(torch.zeros(1), toy_step, toy_reward, policies, n=n, L=4, score=TOTAL)
    assert plan.best == 2 and int(plan.action) == 2
    assert plan.values.tolist() == pytest.approx([-10, 0, 10, -10, 0, 10, -10])


def test_trajopt_refuses_a_non_finite_score():
    # a diverged guide's NaN would win torch.argmax and be acted on
    def nan_score(rewards, last_obs):
        v = rewards.sum(-1)
        v[3] = float("nan")
        return v

    with pytest.raises(FloatingPointError, match="non-finite"):
        trajopt(torch.zeros(1), toy_step, toy_reward, policies, n=7, L=4, score=nan_score)


def test_bootstrap_adds_alpha_times_last_value():
    def V(obs):  # prefers rollouts that end low
        return -5.0 * obs[:, 0]

    plain = trajopt(torch.zeros(1), toy_step, toy_reward, policies, n=3, L=2, score=TOTAL)
    boot = trajopt(torch.zeros(1), toy_step, toy_reward, policies, n=3, L=2,
                   score=ScoreFunction(lambda r, last: bootstrap_value(r, V(last), 0.5)))
    last = torch.tensor([-2.0, 0.0, 2.0])
    assert torch.allclose(boot.values, plain.values + 0.5 * V(last.reshape(-1, 1)))
    assert boot.best == 0
    r = torch.tensor([[1.0, 2.0], [3.0, 4.0]])
    assert torch.allclose(bootstrap_value(r, torch.tensor([10.0, 20.0]), 0.1), torch.tensor([4.0, 9.0]))
