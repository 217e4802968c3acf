"""Explorers, the model VecEnv and the DQN guide (paper Figs. 3, 7; App. A)."""
import gymnasium as gym
import numpy as np
import pytest
import torch

from gne.bricks import Guide
from gne.explorers import EpsGreedyExplorer, HeatingExplorer, eps_for, heated_probs, temperatures
from gne.explorers.epsgreedy import PAPER_EPS, EpsGreedyConfig
from gne.explorers.heating import HeatingConfig, sample_categorical
from gne.guides import DQNConfig, DQNGuide
from gne.guides.dqn import q_tilde
from gne.models.model_env import ModelVecEnv
from gne.systems import System
from gne.traces import Trace


class FixedQ(Guide):
    """A guide whose Q-values are given: Q(s, ·) = q for every state (``log_probs``: the
    protocol's default, from ``dist``)."""

    def __init__(self, q):
        self.q = torch.as_tensor(q, dtype=torch.float32)

    def q_values(self, obs):
        return self.q.expand(obs.shape[0], -1)

    def dist(self, obs):
        return torch.distributions.Categorical(logits=q_tilde(self.q_values(obs)))

    def act(self, obs):
        return self.q_values(obs).argmax(-1)


def heating(guide, temps, n_actions=3):
    """A discrete HeatingExplorer at the given temperatures (the schedule bypassed)."""
    ex = HeatingExplorer(HeatingConfig(), gym.spaces.Discrete(n_actions), len(temps), guide)
    ex.params = np.asarray(temps, dtype=np.float64)
    ex.temps = torch.as_tensor(ex.params, dtype=torch.float32)
    return ex


def test_heating_limits():
    q = torch.tensor([[1.0, 2.0, 1.5]]).expand(3, -1)
    p = heated_probs(q_tilde(q), torch.tensor([1e-4, 1.0, 1e4]))
    assert torch.allclose(p[0], torch.tensor([0.0, 1.0, 0.0]), atol=1e-6)  # T -> 0: argmax
    assert torch.allclose(p[2], torch.full((3,), 1 / 3), atol=1e-4)  # T -> inf: uniform
    # T = 1 on Q̃ = Q / max Q = [0.5, 1, 0.75]
    assert torch.allclose(p[1], torch.softmax(torch.tensor([0.5, 1.0, 0.75]), 0), atol=1e-6)
    # all-negative Q keeps the action order
    neg = heated_probs(q_tilde(torch.tensor([[-3.0, -1.0, -2.0]])), torch.tensor([1e-3]))
    assert int(neg.argmax()) == 1


def test_each_row_samples_at_its_own_temperature():
    torch.manual_seed(0)
    n, draws = 2, 4000
    ex = heating(FixedQ([1.0, 2.0, 1.5]), [1e-4, 1e4])
    obs = torch.zeros(n, 1)
    acts = torch.stack([ex(obs) for _ in range(draws)])  # [draws, n]
    assert (acts[:, 0] == 1).all()  # the cold row is greedy
    freq = torch.bincount(acts[:, 1], minlength=3).float() / draws
    assert torch.allclose(freq, torch.full((3,), 1 / 3), atol=0.03)  # the hot row is uniform


@pytest.mark.parametrize("seed", range(5))
def test_sample_categorical_is_multinomial_bit_for_bit(seed):
    # the heating explorer's sampler: the same draws as torch.multinomial(p, 1) and the same
    # generator state after it, on peaked, flat and one-hot rows
    g = torch.Generator().manual_seed(seed)
    logits = torch.randn(500, 3, generator=g) / torch.rand(500, 1, generator=g).clamp_min(1e-4)
    p = torch.softmax(logits, -1)
    p[0] = torch.tensor([0.0, 1.0, 0.0])
    torch.manual_seed(seed)
    ref, after_ref = torch.multinomial(p, 1).squeeze(-1), torch.rand(4)
    torch.manual_seed(seed)
    got, after_got = sample_categorical(p), torch.rand(4)
    assert torch.equal(got, ref) and torch.equal(after_got, after_ref)
    assert int(got[0]) == 1


@pytest.mark.parametrize("schedule", ["linear", "log", "exp", "logistic"])
def test_temperature_schedules_increase_between_bounds(schedule):
    t = temperatures(100, schedule, 1e-4, 10.0)
    assert len(t) == 100 and np.all(np.diff(t) > 0)
    assert t[0] == pytest.approx(1e-4) and t[-1] == pytest.approx(10.0)
    with pytest.raises(ValueError, match="schedule"):
        temperatures(10, "cubic", 1e-4, 1.0)


def test_logistic_has_a_linear_end():
    t = temperatures(101, "logistic", 1e-4, 10.0, knee=0.9, t_knee=0.05)
    assert t[90] == pytest.approx(0.05)
    assert np.allclose(np.diff(t[90:]), np.diff(t[90:])[0])


def test_epsgreedy_frequencies():
    torch.manual_seed(0)
    eps = np.array([0.0, 0.3, 1.0])
    ex = EpsGreedyExplorer(EpsGreedyConfig(eps=list(eps)), gym.spaces.Discrete(3), 3, FixedQ([0.0, 5.0, 1.0]))
    acts = torch.stack([ex(torch.zeros(3, 1)) for _ in range(6000)])
    assert (acts[:, 0] == 1).all()
    # row 1: greedy w.p. 0.7 + 0.3/3, each other action 0.1
    f1 = torch.bincount(acts[:, 1], minlength=3).float() / 6000
    assert torch.allclose(f1, torch.tensor([0.1, 0.8, 0.1]), atol=0.02)
    f2 = torch.bincount(acts[:, 2], minlength=3).float() / 6000
    assert torch.allclose(f2, torch.full((3,), 1 / 3), atol=0.03)


def test_eps_lists():
    assert len(PAPER_EPS) == 100 and PAPER_EPS[0] == 0.001 and PAPER_EPS[-1] == 0.99
    assert np.array_equal(eps_for(100), PAPER_EPS)
    assert np.all(eps_for(7, epsilon=0.4) == 0.4)
    e = eps_for(10)
    assert len(e) == 10 and e[0] == 0.001 and e[-1] == 0.99


# -- a toy system: x' = clip(x + 0.1 (a − 1)); reward −|x'|; the optimal action drives x to 0
class ToyEnv(gym.Env):
    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    action_space = gym.spaces.Discrete(3)


def toy_step(obs, act):
    return (obs + 0.1 * (act.reshape(-1, 1).float() - 1.0)).clamp(-1.0, 1.0)


def toy_reward(obs, act, nxt):
    return -nxt[:, 0].abs()


class ToyModel:
    step = staticmethod(toy_step)


def test_vecenv_truncates_and_autoresets_with_terminal_observation():
    starts = np.array([[0.5], [-0.5]], dtype=np.float32)
    env = ModelVecEnv(toy_step, toy_reward, starts, num_envs=4, horizon=3,
                      observation_space=ToyEnv.observation_space,
                      action_space=ToyEnv.action_space, seed=0)
    obs = env.reset()
    assert obs.shape == (4, 1) and set(obs[:, 0]) <= {0.5, -0.5}
    for t in range(3):
        before = obs.copy()
        obs, rew, done, infos = env.step(np.full(4, 2))
        if t < 2:
            assert not done.any() and np.allclose(obs, before + 0.1)
            assert np.allclose(rew, -np.abs(before[:, 0] + 0.1))
    assert done.all()
    for i, info in enumerate(infos):
        assert info["TimeLimit.truncated"] is True
        assert info["terminal_observation"] == pytest.approx(before[i] + 0.1)
    assert set(np.round(obs[:, 0], 5)) <= {0.5, -0.5}  # auto-reset to start states


def test_dqn_guide_learns_the_known_optimal_action():
    torch.manual_seed(0)
    system = System(env=ToyEnv(), reward=toy_reward, name="toy")
    starts = np.linspace(-1, 1, 41, dtype=np.float32).reshape(-1, 1)
    traces = [Trace(obs=starts, actions=np.zeros(40, dtype=np.int64), rewards=np.zeros(40, np.float32))]
    cfg = DQNConfig(steps_per_episode=12000, n_envs=8, horizon=20, learning_starts=500,
                      train_freq=1, gradient_steps=1, gamma=0.9, target_update_interval=200,
                      exploration_fraction=0.3, net_arch=[32, 32], batch_size=64)
    guide = DQNGuide(cfg, system, seed=0)
    guide.learn(ToyModel(), traces)
    # SB3's DQN through LeanDQN; SB3's own Adam (bit for bit SB3) unless guide.fused_adam
    from gne.guides.sb3_fast import LeanDQN
    assert isinstance(guide.agent, LeanDQN)
    assert not guide.agent.policy.optimizer.defaults.get("fused")
    probe = torch.tensor([[-0.6], [-0.3], [0.3], [0.6]])
    assert guide.act(probe).tolist() == [2, 2, 0, 0]
    v = guide.value(probe)
    assert torch.allclose(v, guide.q_values(probe).max(-1).values)
    # the planner's fast paths are the general ones, bit for bit: Q through SB3's QNetwork,
    # log-probabilities through the Categorical the explorers heat
    assert torch.equal(guide.q_values(probe), guide.agent.q_net(probe))
    assert torch.equal(guide.log_probs(probe), guide.dist(probe).logits)
    # continued training keeps the same agent (Dyna across episodes) and its step counter
    steps = guide.agent.num_timesteps
    cfg.steps_per_episode = 800
    guide.learn(ToyModel(), traces)
    assert guide.agent.num_timesteps == steps + 800


def test_dqn_guide_puts_the_real_transitions_in_its_buffer():
    torch.manual_seed(0)
    system = System(env=ToyEnv(), reward=toy_reward, name="toy")
    obs = np.linspace(-1, 1, 41, dtype=np.float32).reshape(-1, 1)
    acts = np.tile([0, 1, 2, 2], 10)
    traces = [Trace(obs=obs, actions=acts, rewards=np.zeros(40, np.float32))]
    cfg = DQNConfig(steps_per_episode=0, n_envs=4, horizon=5, real_transitions=True, net_arch=[8])
    guide = DQNGuide(cfg, system, seed=0)
    stats = guide.learn(ToyModel(), traces)
    assert stats["guide_real_transitions"] == 40  # 10 rows of 4 envs, no padding
    rb = guide.agent.replay_buffer
    assert rb.pos == 10
    assert np.array_equal(rb.observations[:10].reshape(-1, 1), obs[:-1])
    assert np.array_equal(rb.actions[:10].reshape(-1), acts)
    assert np.allclose(rb.rewards[:10].reshape(-1), -np.abs(obs[1:, 0]))
    assert "guide_real_transitions" not in DQNGuide(DQNConfig(steps_per_episode=0, n_envs=4, net_arch=[8]),
                                                    system, seed=0).learn(ToyModel(), traces)
