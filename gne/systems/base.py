"""The real system p_real: fixed-length episodes of a gymnasium env plus how its reward is known."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import gymnasium as gym
import numpy as np
import torch

from gne.bricks import LearnedReward, Reward
from gne.config import EnvConfig
from gne.errors import ConfigError
from gne.systems.reward import make_reward


@dataclass
class System:
    """A gymnasium env run for exactly T steps, and its batched ``reward(obs, a, next_obs)``.

    A known reward is computed from observations (not taken from the env), so that the
    planner scores imagined rollouts with the very same function the traces are scored by.
    A learned one (:attr:`learned`, ``reward: logged``) scores the imagined rollouts while
    the traces keep the rewards the env logs (:meth:`trace_rewards`).
    """

    env: gym.Env
    reward: Reward
    name: str
    ignore_termination: bool = True
    dynamics: Optional[str] = None  # "module:function" of the true batched dynamics (model=oracle)

    @property
    def discrete(self) -> bool:
        return isinstance(self.env.action_space, gym.spaces.Discrete)

    @property
    def n_actions(self) -> int:
        space = self.env.action_space
        if not isinstance(space, gym.spaces.Discrete):  # == not self.discrete
            raise AttributeError("continuous system has no finite action set")
        return int(space.n)

    @property
    def obs_dim(self) -> int:
        shape = self.env.observation_space.shape
        assert shape is not None, "the observation space has no shape"
        return int(np.prod(shape))

    @property
    def act_dim(self) -> int:
        """Width of the action as the model sees it (one-hot for discrete actions)."""
        if self.discrete:
            return self.n_actions
        shape = self.env.action_space.shape
        assert shape is not None, "the action space has no shape"
        return int(np.prod(shape))

    @property
    def learned(self) -> Optional[LearnedReward]:
        """The reward model where the reward is learned from the traces so far, else None."""
        return self.reward if isinstance(self.reward, LearnedReward) else None

    def reset(self, seed: int) -> np.ndarray:
        obs, _ = self.env.reset(seed=seed)
        return np.asarray(obs, dtype=np.float32)

    def step(self, action) -> tuple[np.ndarray, float, bool]:
        """Advance one step; returns (next_obs, the env's own reward, terminated-by-the-env)."""
        obs, r, terminated, _, _ = self.env.step(action)
        return np.asarray(obs, dtype=np.float32), float(r), bool(terminated)

    def trace_rewards(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray,
                      logged: np.ndarray) -> np.ndarray:
        """r_t of a live test.

        Args:
            obs, actions, next_obs: s_t [T, d_s], a_t [T, ...], s_{t+1} [T, d_s].
            logged: the env's own rewards [T].
        Returns:
            [T] float32: the logged rewards where the reward is learned, else the system's reward.
        """
        if self.learned is not None:
            return np.asarray(logged, dtype=np.float32)
        return self.reward_np(obs, actions, next_obs)

    def reward_np(self, obs: np.ndarray, actions: np.ndarray, next_obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            r = self.reward(torch.as_tensor(obs), torch.as_tensor(actions), torch.as_tensor(next_obs))
        return r.numpy().astype(np.float32)


def make_system(cfg: EnvConfig, T: int) -> System:
    """The system the loop steps.

    Args:
        cfg: the env: a gymnasium id (with ``kwargs``, and ``task`` passed as its ``task``
            argument) and how its reward is known.
        T: the episode length (the env's own time limit is set past it).
    Returns:
        the system; a ``logged`` reward is a :class:`LearnedReward` the loop fits.
    """
    if not cfg.reward:
        raise ConfigError(f"env {cfg.name!r} has no reward: set env.reward='module:function' or 'logged'")
    kwargs = dict(cfg.kwargs) if cfg.task is None else {**cfg.kwargs, "task": cfg.task}
    try:
        env = gym.make(cfg.id, max_episode_steps=max(T, 1) + 1, **kwargs)
    except gym.error.Error as err:
        raise ConfigError(f"env.id={cfg.id!r}: {err}") from err
    reward = make_reward(cfg.reward, cfg.reward_model, env.observation_space, env.action_space)
    return System(env=env, reward=reward, name=cfg.name,
                  ignore_termination=cfg.ignore_termination, dynamics=cfg.dynamics)
