"""guide.imitate_steps: dual policy iteration, the DQN guide pulled towards the planner's
chosen actions on the real states (gne/guides/dual.py), hash-neutral when off."""
import numpy as np
import pytest
import torch

from gne.config import ConfigError, compose, config_hash
from gne.guides import DQNConfig, DQNGuide
from gne.guides.dual import margin_loss, planner_choices
from gne.systems import System
from gne.traces import Trace
from tests.test_guide_explore import ToyEnv, ToyModel, toy_reward

GE = ("explorer=heating", "value=bootstrap", "model=acrobot", "planner=rs")


def test_margin_loss_is_zero_once_the_expert_action_leads_by_the_margin():
    q = torch.tensor([[1.0, 0.0, 0.0], [1.0, 0.9, 0.0]])
    a = torch.tensor([0, 0])
    # row 0 leads by 1 >= m = 0.8: 0; row 1 by 0.1: 0.9 + 0.8 - 1 = 0.7
    assert margin_loss(q, a, 0.8).item() == pytest.approx(0.35)
    assert margin_loss(q, torch.tensor([2, 1]), 0.0).item() == pytest.approx((1.0 + 0.1) / 2)


def test_planner_choices_leave_out_the_random_episode():
    def tr(v):
        return Trace(obs=np.full((4, 1), v, np.float32), actions=np.full(3, v, np.int64),
                     rewards=np.zeros(3, np.float32))
    obs, acts = planner_choices([tr(0), tr(1), tr(2)])
    assert obs[:, 0].tolist() == [1, 1, 1, 2, 2, 2] and acts.tolist() == [1, 1, 1, 2, 2, 2]
    assert planner_choices([tr(0)])[0].shape == (0, 1)


def test_off_is_hash_neutral_and_bad_values_are_refused():
    h = config_hash(compose(*GE))
    assert config_hash(compose(*GE, "guide.imitate_steps=0", "guide.imitate_margin=0.8")) == h
    assert config_hash(compose(*GE, "guide.imitate_steps=200")) != h
    with pytest.raises(ConfigError, match="guide.imitate_steps"):
        DQNConfig(imitate_steps=-1).check()
    with pytest.raises(ConfigError, match="guide.imitate_margin"):
        DQNConfig(imitate_margin=-0.1).check()


def test_the_guide_learns_the_planners_choices_on_the_real_states():
    torch.manual_seed(0)
    system = System(env=ToyEnv(), reward=toy_reward, name="toy")
    obs = np.linspace(-1, 1, 41, dtype=np.float32).reshape(-1, 1)
    # the planner's choice: action 1 everywhere (not the toy's optimum, which the guide's
    # Dyna training alone would learn); episode 0 (random) plays 0 and is not imitated
    chosen = Trace(obs=obs, actions=np.ones(40, np.int64), rewards=np.zeros(40, np.float32))
    random = Trace(obs=obs, actions=np.zeros(40, np.int64), rewards=np.zeros(40, np.float32))
    cfg = DQNConfig(steps_per_episode=0, n_envs=4, horizon=5, net_arch=[16], imitate_steps=300,
                    batch_size=32, learning_rate=1e-2)
    guide = DQNGuide(cfg, system, seed=0)
    stats = guide.learn(ToyModel(), [random, chosen])
    assert stats["guide_imitation_loss"] < 0.05
    assert (guide.act(torch.as_tensor(obs[:-1])) == 1).all()
    # after the random episode alone (a run's episode 1) nothing is the planner's: no loss, not
    # a nan that stops the run
    first = DQNGuide(cfg, system, seed=0)
    assert "guide_imitation_loss" not in first.learn(ToyModel(), [random])
    # off: nothing imitated, no loss reported
    off = DQNGuide(DQNConfig(steps_per_episode=0, n_envs=4, net_arch=[16]), system, seed=0)
    assert "guide_imitation_loss" not in off.learn(ToyModel(), [random, chosen])
