"""Model-free DQN on the real system (Table 1's baseline): SB3 DQN, episodes of exactly T.

Each episode of DQN's own interaction is one "live test" for the metrics: its mean reward is
reported as MR(τ), τ = 0, 1, ..., so MRCP is counted in real system steps as for the agents.
"""
from __future__ import annotations

from typing import Callable, Optional

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import DQN
from stable_baselines3.common.callbacks import BaseCallback

from gne.config import GuideConfig
from gne.guides.dqn import make_dqn
from gne.systems import System
from gne.traces import Trace


class FixedLengthEpisodes(gym.Wrapper):
    """The real system as the agents see it: the system's reward, T steps, no termination."""

    def __init__(self, system: System, T: int):
        super().__init__(system.env)
        self.system, self.T, self.t = system, T, 0
        self.obs: list[np.ndarray] = []
        self.actions: list = []
        self.rewards: list[float] = []
        self.finished: Optional[Trace] = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self.t, self.obs, self.actions, self.rewards = 0, [np.asarray(obs, dtype=np.float32)], [], []
        return obs, info

    def step(self, action):
        obs, _, terminated, _, info = self.env.step(action)
        obs = np.asarray(obs, dtype=np.float32)
        r = float(self.system.reward_np(self.obs[-1][None], np.asarray([action]), obs[None])[0])
        self.t += 1
        self.obs.append(obs)
        self.actions.append(action)
        self.rewards.append(r)
        if terminated and not self.system.ignore_termination:
            raise RuntimeError(f"{self.system.name} terminated before T")
        if self.t >= self.T:  # the VecEnv resets us before callbacks run: keep the episode
            self.finished = Trace(np.stack(self.obs), np.asarray(self.actions),
                                  np.asarray(self.rewards, dtype=np.float32))
        return obs, r, False, self.t >= self.T, info


class _EpisodeEnd(BaseCallback):
    def __init__(self, wrapper: FixedLengthEpisodes, on_episode: Callable[[int, Trace], None]):
        super().__init__()
        self.wrapper, self.on_episode, self.tau = wrapper, on_episode, 0

    def _on_step(self) -> bool:
        if self.locals["dones"][0]:
            self.on_episode(self.tau, self.wrapper.finished)
            self.tau += 1
        return True


def train_on_real(cfg: GuideConfig, system: System, T: int, episodes: int, seed: int,
                  on_episode: Callable[[int, Trace], None]) -> DQN:
    """Train SB3 DQN for ``episodes`` episodes of T real steps; report each episode's MR."""
    if not system.discrete:
        raise ValueError(f"guide=dqn_real needs discrete actions; {system.name} is continuous")
    env = FixedLengthEpisodes(system, T)
    env.reset(seed=seed)
    agent = make_dqn(cfg, env, seed)
    torch.manual_seed(seed)
    agent.learn(episodes * T, callback=_EpisodeEnd(env, on_episode), progress_bar=False)
    return agent
