"""The learned model as an SB3 ``VecEnv``: all envs stepped by one batched model forward.

Start states are drawn from the states of the real traces; after ``horizon`` model steps an
env is truncated (``TimeLimit.truncated`` with its ``terminal_observation``, so replay
buffers bootstrap through the cut) and auto-reset, as SB3's own VecEnvs do. Rewards come from
the system's batched reward function, never from the model. Given the model's ``spread``
(an ensemble's disagreement), every env's info carries its step's ``disagreement``.
"""
from __future__ import annotations

from typing import Any, Callable, Optional, Sequence

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

from gne.bricks import Reward, Spread


class ModelVecEnv(VecEnv):
    """``num_envs`` imaginary systems: s_{t+1} = p̂(s_t, a_t) for all envs in one call."""

    def __init__(self, step: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
                 reward: Reward,
                 start_states: np.ndarray, num_envs: int, horizon: int,
                 observation_space: gym.Space, action_space: gym.Space, seed: int = 0,
                 device: torch.device | str = "cpu", spread: Optional[Spread] = None):
        self.render_mode = None  # nothing to render; SB3 warns when the attribute is missing
        super().__init__(num_envs, observation_space, action_space)
        if len(start_states) == 0:
            raise ValueError("ModelVecEnv needs at least one start state")
        self.model_step, self.reward_fn, self.spread = step, reward, spread
        self.disagreement: Optional[np.ndarray] = None  # [num_envs] of the last step (spread given)
        self.device = torch.device(device)
        self.starts = torch.as_tensor(np.asarray(start_states, dtype=np.float32), device=self.device)
        self.horizon = horizon
        self.rng = np.random.default_rng(seed)
        self.obs = torch.zeros(num_envs, self.starts.shape[1], device=self.device)
        self.t = np.zeros(num_envs, dtype=np.int64)
        self._actions: Optional[np.ndarray] = None

    def _draw(self, k: int) -> torch.Tensor:
        return self.starts[torch.as_tensor(self.rng.integers(len(self.starts), size=k), device=self.device)]

    def reset(self) -> np.ndarray:
        """Every env at a real start state drawn from the env's RNG; returns obs [num_envs, d_s]."""
        self.obs = self._draw(self.num_envs)
        self.t[:] = 0
        return self.obs.cpu().numpy().copy()

    def step_async(self, actions: np.ndarray) -> None:
        """Keep the actions [num_envs, ...] for :meth:`step_wait`."""
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        """One batched model step of every env: (obs, rewards, dones, infos); an env at the horizon
        is truncated (``TimeLimit.truncated``) and restarts from a real state."""
        act = torch.as_tensor(self._actions, device=self.device)
        with torch.inference_mode():
            nxt = self.model_step(self.obs, act)
            rew = self.reward_fn(self.obs, act, nxt)
        self.t += 1
        done = self.t >= self.horizon
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        d = self.spread() if self.spread is not None else None
        if d is not None:
            self.disagreement = d.cpu().numpy()
            for j, u in enumerate(self.disagreement.tolist()):
                infos[j]["disagreement"] = u
        nxt_np = nxt.cpu().numpy().copy()
        out = nxt.clone()
        if done.any():
            idx = np.flatnonzero(done)
            for i in idx:  # SB3's info protocol is a list of dicts, one per env
                infos[i]["TimeLimit.truncated"] = True
                infos[i]["terminal_observation"] = nxt_np[i]
            out[torch.as_tensor(idx, device=self.device)] = self._draw(len(idx))
            self.t[idx] = 0
        self.obs = out
        return out.cpu().numpy().copy(), rew.cpu().numpy().astype(np.float32), done, infos

    def close(self) -> None:
        """Nothing to release: the envs are rows of tensors."""

    # the rest of the VecEnv API: there are no sub-env objects to reach into
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """This VecEnv's attribute, once per index (there are no sub-envs)."""
        return [getattr(self, attr_name)] * len(list(self._get_indices(indices)))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set the attribute on this VecEnv (there are no sub-envs)."""
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args, indices: VecEnvIndices = None, **kwargs) -> list[Any]:
        """Refused: there are no sub-env objects to call (AttributeError)."""
        raise AttributeError(f"ModelVecEnv has no per-env method {method_name!r}")

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """False for every index: nothing is wrapped."""
        return [False] * len(list(self._get_indices(indices)))

    def seed(self, seed: Optional[int] = None) -> Sequence[None]:
        """Reseed the start-state draws; returns None per env (SB3's VecEnv API)."""
        self.rng = np.random.default_rng(seed)
        return [None] * self.num_envs
