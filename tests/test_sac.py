"""The SAC guide (paper Sec. 4.3, App. A.2) and real transitions in SB3 replay buffers.

The toy system is x' = clip(x + 0.1·a, −1, 1) with reward −|x'| and an asymmetric action
Box [−1, 2] (so that rescaling mistakes show); its exact dynamics serve as the model.
"""
import importlib.util
import random
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces
from stable_baselines3.common.buffers import ReplayBuffer

from gne.bricks import GUIDES
from gne.config import ConfigError, EnvConfig
from gne.guides.replay import add_real_transitions, buffer_actions
from gne.guides.sac import SACConfig, SACGuide
from gne.guides.sb3_lean_sac import LeanSAC
from gne.systems import System, make_system
from gne.traces import Trace, rollout

LOW, HIGH = -1.0, 2.0


def toy_step(obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    return (obs + 0.1 * act.reshape(obs.shape).to(obs.dtype)).clamp(-1.0, 1.0)


def toy_reward(obs, act, next_obs):
    return -next_obs[..., 0].abs()


class ToyEnv(gym.Env):
    def __init__(self):
        self.observation_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Box(LOW, HIGH, shape=(1,), dtype=np.float32)
        self.x = np.zeros(1, dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.uniform(-1, 1, size=1).astype(np.float32)
        return self.x.copy(), {}

    def step(self, action):
        nxt = toy_step(torch.as_tensor(self.x)[None], torch.as_tensor(action)[None])[0]
        self.x = nxt.numpy()
        return self.x.copy(), 0.0, False, False, {}


class ToyModel:
    """p̂ = the toy's exact dynamics (what a perfectly fitted model would be)."""

    def step(self, obs, act):
        return toy_step(obs, act)


def reseed(s: int) -> None:
    """What the loop does at the start of every episode."""
    torch.manual_seed(s)
    np.random.seed(s)
    random.seed(s)


@pytest.fixture(scope="module")
def toy():
    system = System(env=ToyEnv(), reward=toy_reward, name="toy")
    rng = np.random.default_rng(0)
    traces = [rollout(lambda s: (rng.uniform(LOW, HIGH, size=1).astype(np.float32), {}), system, 40, seed=k)
              for k in range(3)]
    return system, traces


def small(schema: type = SACConfig, **over) -> Any:
    """A quick config of either SAC guide (``schema``: SACConfig or SBXSACConfig)."""
    base = dict(steps_per_episode=1200, n_envs=8, horizon=20, learning_starts=200,
                buffer_size=20_000, train_freq=1, gradient_steps=2, batch_size=64,
                net_arch=[32, 32], learning_rate=3e-3, gamma=0.9, tau=0.05,
                target_update_interval=1, from_scratch=False)
    if schema is not SACConfig:  # conf/guide/sac_sbx.yaml's pool: one XLA pool size a process
        base["xla_threads"] = 1
    return schema(**{**base, **over})


GRID = torch.tensor([[-0.8], [-0.4], [-0.2], [0.2], [0.4], [0.8]])


def model_return(guide, starts: torch.Tensor, steps: int = 20) -> float:
    """Mean reward of the greedy guide on the model from ``starts``."""
    x, total = starts, 0.0
    for _ in range(steps):
        nxt = toy_step(x, guide.act(x))
        total += float(toy_reward(x, None, nxt).mean())
        x = nxt
    return total / steps


def test_sac_learns_the_toy_on_the_model(toy):
    system, traces = toy
    reseed(0)
    guide = SACGuide(small(steps_per_episode=2400), system, seed=0)
    stats = guide.learn(ToyModel(), traces)
    assert stats["guide_seconds"] > 0
    assert stats["guide_real_transitions"] >= 120  # 3 traces of 40 (padded to rows of 8)
    assert stats["guide_model_steps"] >= 2400 and stats["guide_gradient_steps"] > 0
    a = guide.act(GRID)
    assert a.shape == (6, 1)
    # the greedy guide drives x to 0: a < 0 for x > 0 and a > 0 for x < 0
    assert torch.all(torch.sign(a[:, 0]) == -torch.sign(GRID[:, 0])), a[:, 0]
    # and it beats doing nothing (a = 0 leaves |x| where it is) on the model
    starts = torch.linspace(-1, 1, 41)[:, None]
    zero = -starts.abs().mean().item()
    assert model_return(guide, starts) > zero + 0.1


def test_act_dist_value_shapes_and_bounds(toy):
    system, traces = toy
    reseed(1)
    guide = SACGuide(small(steps_per_episode=400), system, seed=0)
    guide.learn(ToyModel(), traces)
    obs = torch.rand(17, 1) * 2 - 1
    a, d, v = guide.act(obs), guide.dist(obs), guide.value(obs)
    assert isinstance(d, torch.distributions.Normal)
    assert torch.equal(d.mean, a)
    assert torch.equal(guide._mean(obs), guide.agent.actor.get_action_dist_params(obs)[0])
    assert torch.all((a >= LOW) & (a <= HIGH)) and torch.all(d.stddev > 0)
    assert v.shape == (17,) and torch.all(torch.isfinite(v))
    # μ is SB3's own deterministic action (tanh-squashed, rescaled to the Box)
    sb3_a, _ = guide.agent.predict(obs.numpy(), deterministic=True)
    assert np.allclose(a.numpy(), sb3_a, atol=1e-6)
    # V(s) = min of the twin critics at μ(s), as SB3's critic sees it (actions in [-1, 1])
    with torch.no_grad():
        q = torch.cat(guide.agent.critic(obs, torch.as_tensor(guide.agent.policy.scale_action(sb3_a))), 1)
    assert torch.allclose(v, q.min(1).values, atol=1e-5)


# both SAC guides resume exactly (sac_sbx: the optional extra, tests/test_sbx_guide.py)
GUIDE_OPTIONS = ["sac", pytest.param("sac_sbx", marks=pytest.mark.skipif(
    importlib.util.find_spec("sbx") is None, reason="the sbx extra is not installed"))]


@pytest.mark.parametrize("option", GUIDE_OPTIONS)
@pytest.mark.parametrize("from_scratch", [False, True])
def test_state_dict_round_trip_and_exact_resume(toy, from_scratch, option):
    system, traces = toy
    schema = next(s for s in GUIDES.schemas() if GUIDES.names.get(s) == option)
    guide_cls = GUIDES.get(schema())
    cfg = small(schema, steps_per_episode=500, from_scratch=from_scratch)
    model = ToyModel()
    uninterrupted = guide_cls(cfg, system, seed=0)
    reseed(10)
    uninterrupted.learn(model, traces[:2])
    state = uninterrupted.state_dict()
    assert (state["buffer"] is None) == from_scratch  # a fresh SAC each episode keeps none

    restored = guide_cls(cfg, system, seed=0)
    restored.load_state_dict(state)
    obs = torch.rand(9, 1) * 2 - 1
    assert torch.equal(restored.act(obs), uninterrupted.act(obs))
    assert torch.equal(restored.value(obs), uninterrupted.value(obs))
    assert restored.ent_coef == uninterrupted.ent_coef

    for guide in (uninterrupted, restored):  # the next episode, from the same RNG state
        reseed(11)
        guide.learn(model, traces)
    assert torch.equal(restored.act(obs), uninterrupted.act(obs))
    assert torch.equal(restored.value(obs), uninterrupted.value(obs))
    assert restored.agent.num_timesteps == uninterrupted.agent.num_timesteps
    # the continued SAC really continued; the paper's restarts every episode
    assert (uninterrupted.agent.num_timesteps >= 1000) == (not from_scratch)

    reseed(11)  # and a different episode RNG state gives a different guide
    other = guide_cls(cfg, system, seed=0)
    other.load_state_dict(state)
    reseed(12)
    other.learn(model, traces)
    assert not torch.equal(other.act(obs), uninterrupted.act(obs))


def test_load_state_dict_leaves_the_global_rngs_alone(toy):
    system, traces = toy
    reseed(3)
    guide = SACGuide(small(steps_per_episode=300), system, seed=0)
    guide.learn(ToyModel(), traces)
    state = guide.state_dict()
    reseed(4)
    expect = torch.rand(3), np.random.rand(3), random.random()
    reseed(4)
    SACGuide(small(), system, seed=0).load_state_dict(state)
    assert torch.equal(torch.rand(3), expect[0]) and np.array_equal(np.random.rand(3), expect[1])
    assert random.random() == expect[2]


def test_unlearned_guide_says_so(toy):
    guide = SACGuide(small(), toy[0], seed=0)
    assert guide.state_dict() is None
    with pytest.raises(RuntimeError, match="has not learned yet"):
        guide.act(torch.zeros(1, 1))


def test_sac_refuses_a_discrete_system():
    env = EnvConfig(name="acrobot", id="Acrobot-v1", reward="gne.systems.acrobot:reward")
    system = make_system(env, 200)
    with pytest.raises(ConfigError, match="guide=sac needs continuous actions; acrobot is "
                                          "discrete: use guide=dqn"):
        SACGuide(SACConfig(), system, seed=0)


def test_registered_under_its_schema():
    assert GUIDES.get(SACConfig()) is SACGuide
    assert SACGuide.NAME == "SAC" and SACGuide.ACTIONS == ("continuous",)


@pytest.mark.parametrize("over, key", [
    (dict(horizon=0), "guide.horizon must be >= 1, got 0"),
    (dict(n_envs=0), "guide.n_envs must be >= 1"),
    (dict(steps_per_episode=0), "guide.steps_per_episode must be >= 1"),
    (dict(learning_starts=-1), "guide.learning_starts must be >= 0"),
    (dict(tau=0.0), r"guide.tau must be in \(0, 1\]"),
    (dict(gamma=1.5), r"guide.gamma must be in \[0, 1\]"),
    (dict(net_arch=[]), "guide.net_arch"),
    (dict(ent_coef="often"), "guide.ent_coef must be 'auto'"),
    (dict(ent_coef="auto_-1"), "guide.ent_coef"),
])
def test_config_ranges_name_the_key(over, key):
    with pytest.raises(ConfigError, match=key):
        SACConfig(**over).check()


def test_config_defaults_are_table_5_and_sb3_gets_every_knob(toy):
    c = SACConfig()
    assert (c.gamma, c.tau, c.learning_rate, c.buffer_size, c.train_freq, c.batch_size,
            c.target_update_interval, list(c.net_arch), c.gradient_steps) == \
        (1.0, 0.1, 5e-4, 1_000_000, 10, 128, 1000, [256, 256], 20)
    assert (c.steps_per_episode, c.horizon, c.from_scratch, c.ent_coef) == (250_000, 100, True, "auto")
    c.check()
    cfg = small(ent_coef="0.2", buffer_size=1000)
    agent = SACGuide.sb3(cfg, toy[0].env, seed=0)
    assert (agent.gamma, agent.tau, agent.batch_size, agent.gradient_steps, agent.learning_starts,
            agent.target_update_interval, agent.buffer_size) == (0.9, 0.05, 64, 2, 200, 1, 1000)
    assert agent.train_freq.frequency == 1 and agent.learning_rate == 3e-3
    assert agent.ent_coef_tensor.item() == pytest.approx(0.2) and agent.log_ent_coef is None
    assert agent.policy.actor.net_arch == [32, 32]
    # SB3's SAC through LeanSAC; SB3's Adam arithmetic (bit for bit SB3) unless guide.fused_adam
    assert type(agent) is SACGuide.SB3 is LeanSAC and not c.fused_adam
    assert not agent.actor.optimizer.param_groups[0].get("fused")


# -- real transitions in the replay buffer ---------------------------------------------------

def test_add_real_transitions_box_actions_rewards_and_padding(toy):
    system, traces = toy
    sp = system.env
    rb = ReplayBuffer(1000, sp.observation_space, sp.action_space, n_envs=3)
    written = add_real_transitions(rb, traces, toy_reward)
    k = sum(tr.T for tr in traces)  # 120 = 40 rows of 3: no padding
    assert written == k and rb.pos == 40 and not rb.full
    s = np.concatenate([tr.obs[:-1] for tr in traces])
    s2 = np.concatenate([tr.obs[1:] for tr in traces])
    a = np.concatenate([tr.actions for tr in traces])
    def flat(x):
        return x[:40].reshape(k, *x.shape[2:])

    assert np.array_equal(flat(rb.observations), s) and np.array_equal(flat(rb.next_observations), s2)
    assert np.allclose(flat(rb.rewards), -np.abs(s2[:, 0]))
    assert np.allclose(flat(rb.rewards), np.concatenate([tr.rewards for tr in traces]))
    # stored as SB3 stores a Box action: rescaled to [-1, 1]
    assert np.allclose(flat(rb.actions), 2 * (a - LOW) / (HIGH - LOW) - 1, atol=1e-6)
    assert not rb.dones[:40].any() and not rb.timeouts[:40].any()
    # a second write pads its last row by cycling: 121 transitions -> 41 rows of 3
    one = Trace(traces[0].obs[:2], traces[0].actions[:1], traces[0].rewards[:1])
    before = rb.pos
    assert add_real_transitions(rb, traces + [one], toy_reward) == 123
    assert rb.pos == before + 41
    assert np.allclose(rb.rewards[before + 40], [-abs(one.obs[1, 0]), -abs(s2[0, 0]), -abs(s2[1, 0])])
    # sampling sees only real data
    sample = rb.sample(256)
    assert torch.allclose(sample.rewards[:, 0], -sample.next_observations[:, 0].abs())


def test_add_real_transitions_keeps_the_most_recent_and_wraps(toy):
    system, traces = toy
    sp = system.env
    rb = ReplayBuffer(50, sp.observation_space, sp.action_space, n_envs=1)
    rb.pos = 30
    assert add_real_transitions(rb, traces, toy_reward) == 50
    assert rb.full and rb.pos == 30
    last50 = np.concatenate([tr.obs[1:] for tr in traces])[-50:]
    order = (30 + np.arange(50)) % 50
    assert np.array_equal(rb.next_observations[order, 0], last50)


def test_add_real_transitions_discrete_actions_for_dqn():
    env = EnvConfig(name="acrobot", id="Acrobot-v1", reward="gne.systems.acrobot:reward")
    system = make_system(env, 30)
    rng = np.random.default_rng(0)
    traces = [rollout(lambda s: (int(rng.integers(3)), {}), system, 30, seed=0)]
    sp = system.env
    rb = ReplayBuffer(100, sp.observation_space, sp.action_space, n_envs=1)
    assert add_real_transitions(rb, traces, system.reward) == 30
    assert np.array_equal(rb.actions[:30, 0, 0], traces[0].actions)
    assert np.allclose(rb.rewards[:30, 0], traces[0].rewards, atol=1e-6)
    assert np.array_equal(buffer_actions(sp.action_space, np.array([2, 0])), [2, 0])
