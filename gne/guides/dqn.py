"""DQN guide (stable-baselines3) trained Dyna-style on the learned model.

The same SB3 DQN (network, replay buffer, step counter) is continued every episode for
``steps_per_episode`` model steps on a ``ModelVecEnv`` around the newest model. The guide
exposes its Q-values (the action distribution the explorers heat) and V(s) = max_a Q(s, a).
"""
from __future__ import annotations

import copy
import io
import time
from typing import Optional

import numpy as np
import torch
from stable_baselines3 import DQN

from gne.config import GuideConfig
from gne.models.model_env import ModelVecEnv
from gne.systems import System


def make_dqn(c: GuideConfig, env, seed: int) -> DQN:
    """SB3 DQN with every knob from the guide config (Table 3 names)."""
    return DQN("MlpPolicy", env, learning_rate=c.learning_rate, buffer_size=c.buffer_size,
               learning_starts=c.learning_starts, batch_size=c.batch_size, tau=c.tau,
               gamma=c.gamma, train_freq=c.train_freq, gradient_steps=c.gradient_steps,
               target_update_interval=c.target_update_interval,
               exploration_fraction=c.exploration_fraction,
               exploration_final_eps=c.exploration_final_eps,
               policy_kwargs={"net_arch": list(c.net_arch)}, seed=seed, device="cpu", verbose=0)


class DQNGuide:
    def __init__(self, cfg: GuideConfig, system: System, seed: int):
        if not system.discrete:
            raise ValueError(f"guide=dqn needs discrete actions; {system.name} is continuous")
        self.cfg, self.system, self.seed = cfg, system, seed
        self.agent: Optional[DQN] = None
        self.train_seconds = 0.0

    def _env(self, model, traces, seed: int) -> ModelVecEnv:
        starts = np.concatenate([tr.obs for tr in traces])
        sp = self.system.env
        # copies: the agent must not share (and reseed) the real system's action space
        return ModelVecEnv(model.step, self.system.reward, starts, self.cfg.n_envs,
                           self.cfg.horizon, copy.deepcopy(sp.observation_space),
                           copy.deepcopy(sp.action_space), seed=seed)

    def learn(self, model, traces) -> None:
        """MFRL(ξ_prev, p̂, 𝒯): continue training on the newest model for one episode's steps."""
        t0 = time.perf_counter()
        env = self._env(model, traces, seed=int(torch.randint(2**31 - 1, ()).item()))
        if self.agent is None:
            self.agent = make_dqn(self.cfg, env, self.seed)
            reset = True
        else:
            self.agent.set_env(env)  # force_reset: the old env's last obs are not reused
            reset = False
        # the exploration draws come from the agent's own action space: reseed it from the
        # episode's RNG so that a resumed run matches an uninterrupted one
        self.agent.action_space.seed(int(torch.randint(2**31 - 1, ()).item()))
        self.agent.learn(self.cfg.steps_per_episode, reset_num_timesteps=reset, progress_bar=False)
        self.train_seconds = time.perf_counter() - t0

    @torch.inference_mode()
    def q_values(self, obs: torch.Tensor) -> torch.Tensor:
        """Q(s, ·) for a batch: [n, d_s] -> [n, |A|], one forward."""
        return self.agent.q_net(obs)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        """V(s) = max_a Q(s, a), for BOOTSTRAP."""
        return self.q_values(obs).max(-1).values

    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """The greedy guide: argmax_a Q(s, a)."""
        return self.q_values(obs).argmax(-1)

    # -- checkpoints: the SB3 zip (weights, optimiser, counters) and the replay buffer --------
    def state_dict(self) -> Optional[dict]:
        if self.agent is None:
            return None
        model, buf = io.BytesIO(), io.BytesIO()
        self.agent.save(model)
        self.agent.save_replay_buffer(buf)
        return {"sb3": model.getvalue(), "buffer": buf.getvalue()}

    def load_state_dict(self, state: Optional[dict]) -> None:
        if state is None:
            return
        self.agent = DQN.load(io.BytesIO(state["sb3"]), device="cpu")
        self.agent.load_replay_buffer(io.BytesIO(state["buffer"]))
