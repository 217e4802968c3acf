"""LeanDQN (gne/guides/sb3_fast.py) keeps SB3 DQN's semantics and learns."""
from __future__ import annotations

import io

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.vec_env import DummyVecEnv

from gne.guides.sb3_fast import LeanDQN

N_POS = 5


class Corridor(gym.Env):
    """Positions 0..4 (one-hot), actions 0 = left, 1 = right; reward 1 and termination at
    the right end, truncation after 8 steps (so dones and timeouts both occur)."""

    def __init__(self):
        self.observation_space = gym.spaces.Box(0.0, 1.0, (N_POS,), np.float32)
        self.action_space = gym.spaces.Discrete(2)
        self.pos = 0

    def _obs(self):
        o = np.zeros(N_POS, np.float32)
        o[self.pos] = 1.0
        return o

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.pos = int(self.np_random.integers(0, N_POS - 1))
        return self._obs(), {}

    def step(self, action):
        self.pos = min(max(self.pos + (1 if action == 1 else -1), 0), N_POS - 1)
        done = self.pos == N_POS - 1
        return self._obs(), float(done), done, False, {}


def make_env(n_envs: int = 2):
    return DummyVecEnv([lambda: gym.wrappers.TimeLimit(Corridor(), 8) for _ in range(n_envs)])


KW = dict(learning_rate=1e-3, buffer_size=5000, learning_starts=200, batch_size=32, gamma=0.9,
          target_update_interval=100, exploration_fraction=0.3, train_freq=1, gradient_steps=1,
          policy_kwargs={"net_arch": [32, 32]}, device="cpu", verbose=0)


def agent(cls, seed=0, **extra):
    kw = {**KW, **extra}
    return cls("MlpPolicy", make_env(), seed=seed, **kw)


def params(a) -> list[torch.Tensor]:
    return [p.detach().clone() for p in a.policy.parameters()]


def max_diff(p, q) -> float:
    return max(float((x - y).abs().max()) for x, y in zip(p, q, strict=True))


def filled_pair(**lean_kw):
    """SB3 DQN and LeanDQN from the same seed, after the same 300 steps of collection (no
    training yet: learning_starts is above), so buffers, nets and optimisers match."""
    ref = agent(DQN, learning_starts=10_000)
    ref.learn(300)
    lean = agent(LeanDQN, learning_starts=10_000, **lean_kw)
    lean.learn(300)
    assert np.array_equal(ref.replay_buffer.observations, lean.replay_buffer.observations)
    assert ref.replay_buffer.timeouts.any() and ref.replay_buffer.dones.any()
    assert max_diff(params(ref), params(lean)) == 0.0
    return ref, lean


def test_train_matches_sb3_dqn_with_sb3_adam():
    ref, lean = filled_pair(fused_adam=False)
    assert not lean.policy.optimizer.param_groups[0].get("fused")
    for call in range(3):
        np.random.seed(100 + call)
        ref.train(gradient_steps=4, batch_size=32)
        np.random.seed(100 + call)
        lean.train(gradient_steps=4, batch_size=32)
        assert max_diff(params(ref), params(lean)) <= 1e-5
    assert ref._n_updates == lean._n_updates == 12
    # SB3 logs the mean loss of its last train() call; LeanDQN sums the losses as tensors
    st = lean._lean_state()
    np.random.seed(7)
    ref.train(gradient_steps=5, batch_size=32)
    st["loss_sum"], st["loss_n"] = None, 0
    np.random.seed(7)
    lean.train(gradient_steps=5, batch_size=32)
    assert float(st["loss_sum"]) / st["loss_n"] == pytest.approx(ref.logger.name_to_value["train/loss"], abs=1e-5)
    assert max_diff(params(ref), params(lean)) <= 1e-5


def test_lean_sample_draws_sb3s_transitions():
    ref, lean = filled_pair(fused_adam=False)
    np.random.seed(3)
    s = ref.replay_buffer.sample(64)
    np.random.seed(3)
    obs, actions, next_obs, dones, rewards = lean._lean_sample(64, lean._lean_views())
    for mine, theirs in ((obs, s.observations), (actions, s.actions), (next_obs, s.next_observations),
                         (dones, s.dones), (rewards, s.rewards)):
        assert mine.dtype == theirs.dtype and mine.shape == theirs.shape
        assert torch.equal(mine, theirs)


def test_fused_adam_is_close_not_identical():
    ref, lean = filled_pair()
    assert lean.policy.optimizer.param_groups[0]["fused"] is True
    np.random.seed(5)
    ref.train(gradient_steps=5, batch_size=32)
    np.random.seed(5)
    lean.train(gradient_steps=5, batch_size=32)
    assert max_diff(params(ref), params(lean)) <= 1e-5


def test_learn_is_sb3s_learn_with_sb3_adam():
    """Collection (predict, store, _on_step) and training together: the same run."""
    # SB3 seeds the global RNGs at construction: build and run one agent after the other
    ref = agent(DQN, seed=1)
    ref.learn(1200)
    lean = agent(LeanDQN, seed=1, fused_adam=False)
    lean.learn(1200)
    assert ref._n_updates == lean._n_updates > 0
    assert np.array_equal(ref.replay_buffer.actions, lean.replay_buffer.actions)
    assert max_diff(params(ref), params(lean)) <= 1e-5
    # the lean mode switch leaves every module in SB3's mode, after collection and training
    assert type(lean.policy).__name__ == "LeanMlpPolicy"
    for mode in (True, False):
        ref.policy.set_training_mode(mode)
        lean.policy.set_training_mode(mode)
        assert [m.training for m in ref.policy.modules()] == [m.training for m in lean.policy.modules()]
        assert all(m.training is mode for m in lean.q_net.modules())
        assert not any(m.training for m in lean.q_net_target.modules())  # SB3: target in eval


@pytest.mark.parametrize("seed", [0, 1])
def test_lean_dqn_learns_the_corridor(seed):
    lean = agent(LeanDQN, seed=seed)
    lean.learn(4000)
    obs = torch.eye(N_POS)[: N_POS - 1]
    with torch.no_grad():
        q = lean.q_net(obs)
    assert torch.all(q.argmax(1) == 1), q  # always go right
    # V(s) = γ^(steps to the end - 1): Q(s, right) ≈ 0.9^(3 - s)
    assert torch.allclose(q[:, 1], torch.tensor([0.9**3, 0.9**2, 0.9, 1.0]), atol=0.15), q


def test_logs_save_load_and_continue(tmp_path):
    lean = agent(LeanDQN)
    lean.learn(600)
    buf = io.BytesIO()
    lean.save(tmp_path / "lean.zip")
    lean.save_replay_buffer(buf)
    buf.seek(0)
    back = LeanDQN.load(tmp_path / "lean.zip", env=make_env(), device="cpu")
    back.load_replay_buffer(buf)
    assert back.policy.optimizer.param_groups[0]["fused"] is True
    assert max_diff(params(back), params(lean)) == 0.0
    # a resumed run trains as the uninterrupted one (fused Adam state saved and restored)
    for a in (lean, back):
        np.random.seed(11)
        a.train(gradient_steps=5, batch_size=32)
    assert max_diff(params(back), params(lean)) == 0.0
    back.learn(300, reset_num_timesteps=False)  # the lean views follow the loaded buffer
    assert back._n_updates > lean._n_updates
    assert back._lean_state()["src"][0] is back.replay_buffer


def test_dump_records_loss_mean():
    lean = agent(LeanDQN)
    lean.learn(400)
    st = lean._lean_state()
    assert st["loss_n"] > 0
    expected = float(st["loss_sum"]) / st["loss_n"]
    recorded = {}
    lean.logger.dump = lambda step=0: recorded.update(lean.logger.name_to_value)
    lean.dump_logs()
    assert recorded["train/loss"] == pytest.approx(expected)
    assert recorded["train/n_updates"] == lean._n_updates
    assert "rollout/exploration_rate" in recorded and st["loss_n"] == 0


def test_falls_back_to_sb3_for_other_buffers():
    kw = dict(learning_starts=10_000, optimize_memory_usage=True,
              replay_buffer_kwargs={"handle_timeout_termination": False})
    ref = agent(DQN, **kw)
    ref.learn(300)
    lean = agent(LeanDQN, fused_adam=False, **kw)
    lean.learn(300)
    assert lean._lean_views() is None
    np.random.seed(1)
    ref.train(gradient_steps=3, batch_size=32)
    np.random.seed(1)
    lean.train(gradient_steps=3, batch_size=32)
    assert max_diff(params(ref), params(lean)) <= 1e-5
