"""Cartpole swing-up system: dm_control env behind gymnasium, and its batched torch reward."""
from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "disable")

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml

from gne.config import EnvConfig
from gne.systems import make_system
from gne.systems.cartpole import CartpoleSwingupEnv, reward

ENV_YAML = Path(__file__).resolve().parents[1] / "conf" / "env" / "cartpole.yaml"


@pytest.fixture(scope="module")
def env():
    e = CartpoleSwingupEnv()
    yield e
    e.close()


def _torch_reward(obs, acts, next_obs):
    with torch.no_grad():
        return reward(torch.as_tensor(obs), torch.as_tensor(acts), torch.as_tensor(next_obs)).numpy()


def test_reward_matches_dm_control_on_random_steps(env):
    rng = np.random.default_rng(0)
    obs = [env.reset(seed=3)[0]]
    acts, rewards = [], []
    for _ in range(300):
        # Some actions outside [-1, 1]: the env clips them, the reward must agree.
        a = rng.uniform(-1.2, 1.2, size=1).astype(np.float32)
        o, r, terminated, truncated, info = env.step(a)
        assert (terminated, truncated, info) == (False, False, {})
        obs.append(o), acts.append(a), rewards.append(r)
    obs, acts = np.stack(obs), np.stack(acts)
    got = _torch_reward(obs[:-1], acts, obs[1:])
    assert got.shape == (300,)
    np.testing.assert_allclose(got, np.array(rewards), atol=1e-5, rtol=0)


def test_reward_matches_dm_control_over_the_state_space(env):
    """Random physics states (upright or not, cart near the margin, fast pole) exercise every factor."""
    rng = np.random.default_rng(1)
    dm = env.dm_env
    env.reset(seed=0)
    obs, acts, next_obs, rewards = [], [], [], []
    for _ in range(200):
        with dm.physics.reset_context():
            dm.physics.data.qpos[:] = [rng.uniform(-1.8, 1.8), rng.uniform(-np.pi, np.pi)]
            dm.physics.data.qvel[:] = [rng.normal(0, 2), rng.normal(0, 6)]
        o = env._convert(dm.task.get_observation(dm.physics))
        a = rng.uniform(-1.0, 1.0, size=1).astype(np.float32)
        o2, r, *_ = env.step(a)
        obs.append(o), acts.append(a), next_obs.append(o2), rewards.append(r)
    rewards = np.array(rewards)
    assert rewards.max() > 0.5  # the upright, centered, slow region was visited
    got = _torch_reward(np.stack(obs), np.stack(acts), np.stack(next_obs))
    np.testing.assert_allclose(got, rewards, atol=1e-5, rtol=0)


def test_reward_is_batched_over_leading_dims():
    g = torch.Generator().manual_seed(0)
    next_obs = torch.randn(4, 7, 5, generator=g, dtype=torch.float64)
    next_obs[..., 2:4] = torch.nn.functional.normalize(next_obs[..., 2:4], dim=-1)
    act = torch.rand(4, 7, 1, generator=g, dtype=torch.float64) * 2 - 1
    r = reward(next_obs, act, next_obs)
    assert r.shape == (4, 7) and r.dtype == torch.float64
    flat = reward(next_obs.reshape(28, 5), act.reshape(28, 1), next_obs.reshape(28, 5))
    torch.testing.assert_close(r.reshape(28), flat)
    assert bool(((r >= 0) & (r <= 1)).all())
    # The maximum: upright, centered, at rest, no control.
    best = torch.tensor([[0.0, 0.0, 1.0, 0.0, 0.0]])
    assert float(reward(best, torch.zeros(1, 1), best)) == pytest.approx(1.0)


def test_observation_layout_and_spaces(env):
    assert env.observation_space.shape == (5,) and env.observation_space.dtype == np.float32
    assert env.action_space.shape == (1,) and env.action_space.dtype == np.float32
    np.testing.assert_array_equal(env.action_space.low, [-1.0])
    np.testing.assert_array_equal(env.action_space.high, [1.0])
    obs, info = env.reset(seed=0)
    assert info == {} and obs.shape == (5,) and obs.dtype == np.float32
    for _ in range(20):
        obs, r, *_ = env.step(np.array([0.7], dtype=np.float32))
    assert obs.shape == (5,) and obs.dtype == np.float32 and isinstance(r, float)
    phys = env.dm_env.physics
    x, theta = phys.data.qpos
    xdot, thetadot = phys.data.qvel
    np.testing.assert_allclose(obs, [x, xdot, np.cos(theta), np.sin(theta), thetadot],
                               rtol=1e-6, atol=1e-6)


def test_swingup_start_state_is_hanging(env):
    obs, _ = env.reset(seed=5)
    assert abs(obs[0]) < 0.1 and obs[2] < -0.99  # cart near 0, pole down
    assert np.abs(obs[[1, 4]]).max() < 0.1


def test_reset_seed_is_deterministic(env):
    def episode(seed):
        o, _ = env.reset(seed=seed)
        out = [o]
        for t in range(10):
            out.append(env.step(np.array([np.sin(t)], dtype=np.float32))[0])
        return np.stack(out)

    a, b, c = episode(7), episode(7), episode(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], c[0])
    # A fresh env gives the same numbers for the same seed.
    other = CartpoleSwingupEnv()
    try:
        np.testing.assert_array_equal(other.reset(seed=7)[0], a[0])
    finally:
        other.close()
    # reset() without a seed continues the stream instead of repeating the start state.
    env.reset(seed=7)
    assert not np.array_equal(env.reset()[0], a[0])


def test_dm_control_time_limit_never_ends_the_episode(env):
    env.reset(seed=0)
    for _ in range(1005):  # past dm_control's default 1000-step limit
        *_, terminated, truncated, _ = env.step(np.zeros(1, dtype=np.float32))
        assert not terminated and not truncated
    assert env.dm_env.physics.data.time == pytest.approx(10.05)


def test_make_system_from_config():
    fields = yaml.safe_load(ENV_YAML.read_text())
    fields.pop("defaults", None)  # the env's choice of other groups' options (Hydra's)
    cfg = EnvConfig(**fields)
    assert cfg.name == "cartpole" and cfg.rbar == 0.5 and cfg.ignore_termination
    system = make_system(cfg, T=1000)
    try:
        assert not system.discrete and system.obs_dim == 5 and system.act_dim == 1
        assert system.reward is reward
        obs = system.reset(seed=0)
        assert obs.shape == (5,) and obs.dtype == np.float32
        a = np.array([0.5], dtype=np.float32)
        nxt, logged, terminated = system.step(a)
        assert not terminated
        r = system.reward_np(obs[None], a[None], nxt[None])
        assert r.shape == (1,) and 0.0 <= float(r[0]) <= 1.0
        assert float(r[0]) == pytest.approx(logged, abs=1e-5)  # the env's own reward: the suite's
        assert system.learned is None  # a known reward: the traces are scored by it
        fresh = CartpoleSwingupEnv()
        np.testing.assert_array_equal(obs, fresh.reset(seed=0)[0])
        fresh.close()
    finally:
        system.env.close()


def test_gym_make_imports_the_module_from_the_id():
    e = gym.make("gne.systems.cartpole:CartpoleSwingup-v0")
    try:
        assert isinstance(e.unwrapped, CartpoleSwingupEnv)
    finally:
        e.close()
