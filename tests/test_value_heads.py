"""guide.q_heads / value.kappa_v: the DQN guide's value uncertainty from bootstrapped Q heads
(gne/guides/heads.py) and the optimistic bootstrap score that reads it, hash-neutral when off."""
import numpy as np
import pytest
import torch

from gne.actors import make_actor
from gne.config import ConfigError, compose, config_hash
from gne.guides import DQNConfig, DQNGuide
from gne.guides.heads import HeadsDQN
from gne.guides.sb3_fast import LeanDQN
from gne.planning.values import Bootstrap, BootstrapConfig
from gne.runners.model_free import ModelFreeRunner
from gne.store.location import project_root
from gne.systems import System, make_system
from gne.traces import Trace
from tests.test_guide_explore import ToyEnv, ToyModel, toy_reward

GE = ("explorer=heating", "value=bootstrap", "model=acrobot", "planner=rs")
SYSTEM = System(env=ToyEnv(), reward=toy_reward, name="toy")
# the model rollouts start from these real states and last 3 steps of ±0.1: they visit [-0.1, 0.7]
SEEN = np.linspace(0.2, 0.4, 21, dtype=np.float32).reshape(-1, 1)
TRACE = Trace(obs=SEEN, actions=np.zeros(20, np.int64), rewards=np.zeros(20, np.float32))


def toy_guide(**knobs) -> DQNGuide:
    cfg = DQNConfig(steps_per_episode=1000, n_envs=4, horizon=3, learning_starts=64, batch_size=32,
                    net_arch=[16], target_update_interval=100, **knobs)
    return DQNGuide(cfg, SYSTEM, seed=0)


def trained(episodes: int = 1, **knobs) -> DQNGuide:
    torch.manual_seed(0)
    guide = toy_guide(**knobs)
    for _ in range(episodes):
        guide.learn(ToyModel(), [TRACE])
    return guide


def test_one_head_is_todays_guide_bit_for_bit():
    x = torch.linspace(-1, 1, 9).reshape(-1, 1)
    base, one = trained(), trained(q_heads=1, head_p=0.5)
    assert type(base.agent) is LeanDQN and type(one.agent) is LeanDQN
    assert torch.equal(base.q_values(x), one.q_values(x))
    mean, std = one.q_stats(x)
    assert torch.equal(mean, one.q_values(x)) and not std.any() and not one.uncertain()
    assert torch.equal(one.optimistic_value(x, 3.0), one.value(x))
    assert not torch.equal(trained(q_heads=2).q_values(x), base.q_values(x))


def test_the_heads_spread_is_small_where_the_model_rollouts_went():
    guide = trained(episodes=2, q_heads=5)
    assert type(guide.agent) is HeadsDQN and guide.uncertain()
    seen, far = guide.q_stats(torch.as_tensor(SEEN))[1], guide.q_stats(torch.tensor([[3.0], [-3.0]]))[1]
    assert (seen > 0).all()
    assert seen.mean() < 0.5 * far.mean()
    x = torch.as_tensor(SEEN)
    mean, std = guide.q_stats(x)
    assert torch.allclose(guide.q_values(x), mean, atol=1e-6)  # the guide's Q: the heads' mean
    assert torch.allclose(guide.optimistic_value(x, 2.0), (mean + 2.0 * std).max(-1).values)
    assert guide.optimistic_value(x, 2.0).ge(guide.value(x)).all()


def test_each_head_learns_from_its_own_fixed_bootstrap_sample():
    agent = trained(q_heads=4, head_p=0.5).agent
    masks = agent.head_masks(1000)
    assert masks.shape == (1000, 4) and 0.4 < masks.mean() < 0.6
    assert not torch.equal(masks[:, 0], masks[:, 1])
    assert torch.equal(agent.head_masks(1000), masks)  # the same slots keep their masks
    full = trained(q_heads=2, head_p=1.0).agent
    assert full.head_masks(100).all()


def test_a_saved_guide_loads_with_its_heads_and_masks():
    guide = trained(q_heads=3)
    x = torch.linspace(-1, 1, 9).reshape(-1, 1)
    back = toy_guide(q_heads=3)
    back.load_state_dict(guide.state_dict())
    assert type(back.agent) is HeadsDQN and back.agent.n_heads == 3
    assert torch.equal(back.q_stats(x)[1], guide.q_stats(x)[1])
    assert torch.equal(back.agent.head_masks(50), guide.agent.head_masks(50))
    back.learn(ToyModel(), [TRACE])  # it trains on after loading


def test_the_optimistic_score_adds_kappa_v_sigma_at_the_last_state():
    guide = trained(q_heads=3)
    rewards, last = torch.ones(5, 4), torch.linspace(-0.5, 0.5, 5).reshape(-1, 1)
    plain = Bootstrap(BootstrapConfig(), guide)(rewards, last)
    assert torch.equal(plain, 4 + guide.value(last))
    hopeful = Bootstrap(BootstrapConfig(kappa_v=1.5), guide)(rewards, last)
    assert torch.allclose(hopeful, 4 + guide.optimistic_value(last, 1.5))
    assert (hopeful > plain).all()


def test_off_is_hash_neutral_and_the_ablation_row_keeps_its_archived_runs():
    h = config_hash(compose(*GE))
    assert config_hash(compose(*GE, "guide.q_heads=1", "guide.head_p=0.5", "value.kappa_v=0")) == h
    assert config_hash(compose(*GE, "guide.q_heads=5")) != h
    assert config_hash(compose(*GE, "guide.q_heads=5", "value.kappa_v=1")) != config_hash(
        compose(*GE, "guide.q_heads=5"))
    from experiments.ablation import EXPERIMENT
    (row,) = [r for r in EXPERIMENT.rows if r.label == "DQN-G&E, DMDN (E=1)"]
    runs = project_root() / "experiments" / "runs"
    for seed in EXPERIMENT.seeds:
        assert (runs / config_hash(compose(*row.overrides, f"seed={seed}"))).is_dir()


@pytest.mark.parametrize("knobs,match", [({"q_heads": 0}, "guide.q_heads must be >= 1"),
                                         ({"q_heads": 3, "head_p": 0.0}, r"guide.head_p must be in \(0, 1\]"),
                                         ({"q_heads": 3, "head_p": 1.5}, r"guide.head_p must be in \(0, 1\]"),
                                         ({"head_p": 0.3}, "needs guide.q_heads >= 2")])
def test_bad_heads_are_refused_naming_the_key(knobs, match):
    with pytest.raises(ConfigError, match=match):
        DQNConfig(**knobs).check()


def test_kappa_v_without_heads_and_heads_without_a_planner_are_refused_when_built():
    cfg = compose(*GE, "value.kappa_v=1")
    with pytest.raises(ConfigError, match=r"value.kappa_v=1.0 .* guide.q_heads >= 2"):
        make_actor(cfg, make_system(cfg.env, cfg.budget.T))
    cfg = compose("runner=model_free", "guide=dqn_paper", "guide.q_heads=2")
    with pytest.raises(ConfigError, match="leave guide.q_heads=1"):
        ModelFreeRunner(cfg, make_system(cfg.env, cfg.budget.T))
