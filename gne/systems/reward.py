"""How a system's reward is known: a batched torch function, or learned from the traces so far.

``reward: module:function`` names the function; ``reward: logged`` means the system logs its
own reward (a gymnasium env's, a plant's logs) and a reward model learns it, with p̂, from
every trace so far: the loop refits it at each episode before the actor's update, the fit on
the logs. Either way the planner and the guide score imagined transitions by one batched
call ``reward(obs, action, next_obs)`` over all rollouts; the traces keep the logged rewards.

Two reward models (``reward_model.kind``):

- :class:`QuadraticReward`: least squares on the quadratic features of the normalised
  (s, a, s'): one solve, exact for the usual engineered rewards (heights as cos products,
  distances, costs);
- :class:`MLPReward`: an MLP on the normalised (s, a, s'), trained afresh by Adam at each
  fit from a seed of its own: dm_control's tolerances (gaussian bumps, flat-topped bounds,
  linear ramps, and their products) are not quadratic.

Every fit starts afresh and is seeded by the episode, never by the global RNG, so a resumed
run refits the very reward an uninterrupted one had, and the other bricks' draws are those
of a run with a known reward.
"""
from __future__ import annotations

import importlib
import math
from typing import Any, Callable, Optional, Sequence

import gymnasium as gym
import numpy as np
import torch

from gne import bricks
from gne.config import LOGGED, RewardModelConfig
from gne.errors import ConfigError


def load_callable(path: str) -> Callable:
    """Import ``"package.module:name"`` (or ``package.module.name``) and return the object."""
    module_name, sep, attr = path.partition(":")
    if not sep:
        module_name, _, attr = path.rpartition(".")
    try:
        obj = getattr(importlib.import_module(module_name), attr)
    except (ImportError, AttributeError, ValueError) as err:
        raise ConfigError(f"cannot import {path!r} (expected 'module:function'): {err}") from err
    if not callable(obj):
        raise ConfigError(f"{path!r} is not callable")
    return obj


class RewardModel(bricks.LearnedReward):
    """A reward learned from transitions and their logged rewards; called as any reward.

    Its input is z = (s, a, s') with a discrete action one-hot, normalised by the mean and
    spread of the fit's transitions; ``__call__`` follows the rollouts' device.
    """

    def __init__(self, n_actions: Optional[int]):
        self.n_actions = n_actions
        self.mean = self.std = torch.zeros(0)

    def _z(self, obs: torch.Tensor, act: torch.Tensor, nxt: torch.Tensor) -> torch.Tensor:
        lead = nxt.shape[:-1]
        if self.n_actions is not None:
            a = torch.nn.functional.one_hot(act.long().reshape(lead), self.n_actions)
        else:
            a = act.reshape(*lead, -1)
        x = torch.cat([obs.to(torch.float64), a.to(torch.float64), nxt.to(torch.float64)], -1)
        return (x - self.mean) / self.std if len(self.mean) else x

    def _normalise(self, obs: np.ndarray, act: np.ndarray, nxt: np.ndarray) -> torch.Tensor:
        """z of the fit's transitions, the normalisation set from them."""
        self.mean, self.std = torch.zeros(0), torch.zeros(0)
        z = self._z(torch.as_tensor(obs), torch.as_tensor(act), torch.as_tensor(nxt))
        self.mean, self.std = z.mean(0), z.std(0).clamp_min(1e-6)
        return (z - self.mean) / self.std

    def fit(self, obs: np.ndarray, act: np.ndarray, nxt: np.ndarray, r: np.ndarray, seed: int = 0) -> float:
        """Fit afresh to logged transitions.

        Args:
            obs, act, nxt: s_t [N, d_s], a_t [N] or [N, d_a], s_{t+1} [N, d_s].
            r: the logged rewards r_t [N].
            seed: the seed of a stochastic fit (its own generator; the global RNG is untouched).
        Returns:
            the fit's RMS error on those transitions.
        """
        raise NotImplementedError

    def learn(self, traces: Sequence[Any], seed: int = 0) -> dict[str, float]:
        """LEARN for the reward: :meth:`fit` on every transition of the traces so far.

        Args:
            traces: :class:`~gne.traces.Trace` objects (``obs`` [T+1, d_s], ``actions`` [T, ...],
                ``rewards`` [T], the logged ones).
            seed: as for :meth:`fit` (the loop passes the episode's seed).
        Returns:
            ``{"reward_fit_rmse": the fit's RMS error}``.
        """
        s = np.concatenate([tr.obs[:-1] for tr in traces])
        a = np.concatenate([tr.actions for tr in traces])
        s2 = np.concatenate([tr.obs[1:] for tr in traces])
        r = np.concatenate([tr.rewards for tr in traces])
        return {"reward_fit_rmse": self.fit(s, a, s2, r, seed)}

    def state_dict(self) -> dict:
        raise NotImplementedError

    def load_state_dict(self, state: dict) -> None:
        raise NotImplementedError


class QuadraticReward(RewardModel):
    """Least squares on the quadratic features of z (see the module docstring); one solve,
    deterministic (``seed`` is unused)."""

    def __init__(self, n_actions: Optional[int], ridge: float = 1e-6):
        super().__init__(n_actions)
        self.ridge = ridge
        self.coef = torch.zeros(0)

    def _features(self, z: torch.Tensor) -> torch.Tensor:
        iu = torch.triu_indices(z.shape[-1], z.shape[-1], device=z.device)
        quad = (z.unsqueeze(-1) * z.unsqueeze(-2))[..., iu[0], iu[1]]
        return torch.cat([torch.ones_like(z[..., :1]), z, quad], -1)

    def fit(self, obs: np.ndarray, act: np.ndarray, nxt: np.ndarray, r: np.ndarray, seed: int = 0) -> float:
        phi = self._features(self._normalise(obs, act, nxt))
        y = torch.as_tensor(r, dtype=torch.float64)
        gram = phi.T @ phi + self.ridge * len(phi) * torch.eye(phi.shape[1], dtype=torch.float64)
        self.coef = torch.linalg.solve(gram, phi.T @ y)
        return float(torch.sqrt(((phi @ self.coef - y) ** 2).mean()))

    def __call__(self, obs: torch.Tensor, act: torch.Tensor, nxt: torch.Tensor) -> torch.Tensor:
        if self.coef.device != obs.device:  # once: the fit follows the rollouts' device
            self.mean, self.std, self.coef = (t.to(obs.device) for t in (self.mean, self.std, self.coef))
        z = self._z(obs, act, nxt)
        return (self._features(z) @ self.coef).to(torch.float32)

    def state_dict(self) -> dict:
        return {"mean": self.mean.cpu(), "std": self.std.cpu(), "coef": self.coef.cpu()}  # loadable anywhere

    def load_state_dict(self, state: dict) -> None:
        self.mean, self.std, self.coef = state["mean"], state["std"], state["coef"]


class MLPReward(RewardModel):
    """An MLP r̂(z) (float32, SiLU hidden layers, a linear output on the standardised reward), trained
    afresh by Adam on minibatches at each fit; one forward for a whole batch of rollouts.

    Args:
        n_actions: the number of discrete actions (None: a box).
        in_dim: the width of z, d_s + d_a + d_s (d_a = n_actions for discrete actions).
        cfg: the ``mlp`` knobs of :class:`~gne.config.RewardModelConfig`.
    """

    def __init__(self, n_actions: Optional[int], in_dim: int, cfg: RewardModelConfig):
        super().__init__(n_actions)
        self.cfg = cfg
        self.net = self._net(in_dim)
        self.y_mean = self.y_std = torch.zeros(())

    def _net(self, in_dim: int) -> torch.nn.Sequential:
        c, layers, width = self.cfg, [], in_dim
        for _ in range(c.layers):
            layers += [torch.nn.Linear(width, c.hidden), torch.nn.SiLU()]
            width = c.hidden
        layers.append(torch.nn.Linear(width, 1))
        return torch.nn.Sequential(*layers).requires_grad_(False)

    def fit(self, obs: np.ndarray, act: np.ndarray, nxt: np.ndarray, r: np.ndarray, seed: int = 0) -> float:
        z = self._normalise(obs, act, nxt).to(torch.float32)  # z in float64, the net in float32
        y = torch.as_tensor(r, dtype=torch.float32)
        self.y_mean, self.y_std = y.mean(), y.std().clamp_min(1e-6) if len(y) > 1 else torch.ones(())
        target = (y - self.y_mean) / self.y_std
        c, n = self.cfg, len(z)
        with torch.random.fork_rng(devices=[]):  # the init draws from the global RNG: keep it
            torch.manual_seed(seed)
            self.net = self._net(z.shape[1]).requires_grad_(True)
        gen = torch.Generator().manual_seed(seed)
        opt = torch.optim.Adam(self.net.parameters(), lr=c.lr)
        # cosine decay: the last steps settle on the plateaus' edges instead of jittering
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda k: 0.5 * (1 + math.cos(math.pi * k / c.steps)))
        for _ in range(c.steps):
            idx = torch.randint(n, (c.batch,), generator=gen) if n > c.batch else slice(None)
            loss = ((self.net(z[idx]).squeeze(-1) - target[idx]) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
        self.net.requires_grad_(False)
        pred = self.net(z).squeeze(-1) * self.y_std + self.y_mean
        return float(torch.sqrt(((pred - y) ** 2).mean()))

    def __call__(self, obs: torch.Tensor, act: torch.Tensor, nxt: torch.Tensor) -> torch.Tensor:
        if self.mean.device != obs.device:  # once: the fit follows the rollouts' device
            self.mean, self.std = self.mean.to(obs.device), self.std.to(obs.device)
            self.y_mean, self.y_std = self.y_mean.to(obs.device), self.y_std.to(obs.device)
            self.net.to(obs.device)
        return self.net(self._z(obs, act, nxt).to(torch.float32)).squeeze(-1) * self.y_std + self.y_mean

    def state_dict(self) -> dict:
        return {"mean": self.mean.cpu(), "std": self.std.cpu(), "y_mean": self.y_mean.cpu(),
                "y_std": self.y_std.cpu(), "net": {k: v.cpu() for k, v in self.net.state_dict().items()}}

    def load_state_dict(self, state: dict) -> None:
        self.mean, self.std = state["mean"], state["std"]
        self.y_mean, self.y_std = state["y_mean"], state["y_std"]
        self.net.to("cpu").load_state_dict(state["net"])


def make_reward(reward: str, model: Optional[RewardModelConfig], obs_space: gym.Space,
                action_space: gym.Space, prefix: str = "env") -> Any:
    """A system's reward as its description says.

    Args:
        reward: ``module:function`` or ``logged``.
        model: the reward model of a logged reward (None: ``quadratic``).
        obs_space, action_space: the system's spaces (the reward model's input widths).
        prefix: the config key's prefix, for the errors (``env``, ``system``).
    Returns:
        the imported function, or a :class:`RewardModel` still to be fitted.
    """
    if reward != LOGGED:
        try:
            return load_callable(reward)
        except ConfigError as err:
            raise ConfigError(f"{prefix}.reward: {err}") from err
    n_actions = int(action_space.n) if isinstance(action_space, gym.spaces.Discrete) else None
    cfg = model or RewardModelConfig(kind="quadratic")
    if cfg.kind == "quadratic":
        return QuadraticReward(n_actions, cfg.ridge)
    d_s = int(np.prod(obs_space.shape or ()))
    d_a = n_actions if n_actions is not None else int(np.prod(action_space.shape or ()))
    return MLPReward(n_actions, 2 * d_s + d_a, cfg)


__all__ = ["LOGGED", "MLPReward", "QuadraticReward", "RewardModel", "load_callable", "make_reward"]
