"""LeanSAC (gne/guides/sb3_lean_sac.py) trains bit for bit like SB3's SAC."""
from __future__ import annotations

import io

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import SAC
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import DummyVecEnv

from gne.guides.sb3_lean_sac import LeanSAC

# 100 uniform steps, then gradient_steps every train_freq steps: 160 gradient steps in 500
KW = dict(learning_rate=1e-3, buffer_size=2000, learning_starts=100, batch_size=32, tau=0.1,
          gamma=0.99, train_freq=5, gradient_steps=2, target_update_interval=1,
          policy_kwargs={"net_arch": [16, 16]}, device="cpu", verbose=0)
STEPS = 500


def make(cls, n_envs: int = 1, seed: int = 0, **extra):
    """An agent on Pendulum-v1 with a short time limit (so timeouts occur in the buffer)."""
    env = DummyVecEnv([lambda: gym.wrappers.TimeLimit(gym.make("Pendulum-v1").unwrapped, 60)
                       for _ in range(n_envs)])
    return cls("MlpPolicy", env, seed=seed, **{**KW, **extra})


def params(a) -> list[torch.Tensor]:
    out = [p.detach().clone() for p in a.policy.parameters()]
    if a.log_ent_coef is not None:
        out.append(a.log_ent_coef.detach().clone())
    return out


def same(p, q) -> bool:
    return all(torch.equal(x, y) for x, y in zip(p, q, strict=True))


def adam_states(a) -> list[torch.Tensor]:
    opts = [a.actor.optimizer, a.critic.optimizer] + ([a.ent_coef_optimizer] if a.ent_coef_optimizer else [])
    return [t for o in opts for s in o.state.values() for t in s.values()]


def lean_learn(monkeypatch, **extra) -> LeanSAC:
    """LeanSAC's learn, failing if any train() call falls back to SB3's."""
    def fallback(*_a, **_k):
        raise AssertionError("LeanSAC fell back to SB3's SAC.train")
    with monkeypatch.context() as m:
        m.setattr(SAC, "train", fallback)
        lean = make(LeanSAC, **extra)
        lean.learn(STEPS)
    return lean


@pytest.mark.parametrize("extra", [
    {},                                                      # α learned ("auto"), Polyak every step
    {"ent_coef": 0.2},                                       # fixed α
    {"ent_coef": "auto_0.5", "target_update_interval": 2},  # Polyak every 2nd step of a call
    {"gradient_steps": 4, "target_update_interval": 3, "n_envs": 2},
], ids=["auto", "fixed", "auto_0.5-interval2", "steps4-interval3-2envs"])
def test_learn_is_sb3s_bit_for_bit(monkeypatch, extra):
    # SB3 seeds the global RNGs at construction: build and run one agent after the other
    ref = make(SAC, **extra)
    ref.learn(STEPS)
    lean = lean_learn(monkeypatch, **extra)
    assert ref._n_updates == lean._n_updates >= 160
    assert ref.replay_buffer.timeouts.any()
    assert np.array_equal(ref.replay_buffer.actions, lean.replay_buffer.actions)  # same behaviour
    assert same(params(ref), params(lean))
    assert same(adam_states(ref), adam_states(lean))
    obs = torch.as_tensor(ref.replay_buffer.observations[:50, 0])
    assert torch.equal(ref.actor(obs, deterministic=True), lean.actor(obs, deterministic=True))


def test_the_comparison_sees_a_wrong_target(monkeypatch):
    """The equality above is not vacuous: a target one ulp off (γ) is caught."""
    ref = make(SAC)
    ref.learn(STEPS)
    lean = make(LeanSAC)
    lean.gamma = float(np.nextafter(np.float32(KW["gamma"]), np.float32(0)))
    lean.learn(STEPS)
    assert ref._n_updates == lean._n_updates
    assert not same(params(ref), params(lean))


def test_train_records_sb3s_means():
    """One train() call from identical states: SB3's logged means, from tensors."""
    ref = make(SAC)
    ref.set_logger(Logger(None, []))
    ref.learn(150)
    lean = make(LeanSAC)
    lean.set_logger(Logger(None, []))
    lean.learn(150)
    lean.record_train_means()  # drop what learn() summed
    ref.logger.name_to_value.clear()
    lean.logger.name_to_value.clear()
    for a in (ref, lean):
        np.random.seed(1)
        torch.manual_seed(1)
        a.train(gradient_steps=6, batch_size=32)
    lean.record_train_means()
    for key in ("ent_coef", "ent_coef_loss", "actor_loss", "critic_loss"):
        assert lean.logger.name_to_value[f"train/{key}"] == pytest.approx(
            ref.logger.name_to_value[f"train/{key}"], rel=1e-5, abs=1e-7), key
    assert lean.logger.name_to_value["train/n_updates"] == ref.logger.name_to_value["train/n_updates"]


def test_checkpoint_resumes_exactly():
    """A LeanSAC saved and loaded (LeanSAC.load, buffer too) goes on as the original; an SB3
    SAC zip loads into LeanSAC and trains on its lean path."""
    a = make(LeanSAC)
    a.learn(200)
    zipped, buf = io.BytesIO(), io.BytesIO()
    a.save(zipped)
    a.save_replay_buffer(buf)
    b = LeanSAC.load(io.BytesIO(zipped.getvalue()), device="cpu")
    b.load_replay_buffer(io.BytesIO(buf.getvalue()))
    b.set_logger(a.logger)  # learn() would set it; train() alone records into it
    assert type(b.policy).__name__ == "LeanMlpPolicy" and b.actor.optimizer.param_groups[0]["foreach"]
    for x in (a, b):
        np.random.seed(2)
        torch.manual_seed(2)
        x.train(gradient_steps=10, batch_size=32)
    assert same(params(a), params(b))

    ref = make(SAC)
    ref.learn(200)
    zipped = io.BytesIO()
    ref.save(zipped)
    c = LeanSAC.load(io.BytesIO(zipped.getvalue()), device="cpu")
    c.replay_buffer = ref.replay_buffer
    c.set_logger(ref.logger)
    for x in (ref, c):
        np.random.seed(3)
        torch.manual_seed(3)
        x.train(gradient_steps=10, batch_size=32)
    assert c._lean_state()["nets"]["fns"] is not None  # the lean path ran
    assert same(params(ref), params(c))


def test_fused_adam_is_a_close_knob():
    ref = make(SAC)
    ref.learn(120)  # 20 steps past learning_starts: 8 gradient steps
    lean = make(LeanSAC, fused_adam=True)
    lean.learn(120)
    assert lean.actor.optimizer.param_groups[0]["fused"] and lean.critic.optimizer.param_groups[0]["fused"]
    for x in (ref, lean):
        np.random.seed(4)
        torch.manual_seed(4)
        x.train(gradient_steps=5, batch_size=32)
    diff = max(float((x - y).abs().max()) for x, y in zip(params(ref), params(lean), strict=True))
    assert diff <= 1e-4
