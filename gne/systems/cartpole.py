"""Cartpole swing-up: dm_control suite ``cartpole``/``swingup`` as a gymnasium env.

Observation [x, ẋ, cos θ, sin θ, θ̇] (float32; θ = 0 is upright), action in [−1, 1]^1
(the motor's control, gear 10), control timestep 0.01 s. The episode length is gne's T:
dm_control's own 10 s time limit is switched off (task kwarg ``time_limit=inf``), the env never
terminates nor truncates by itself. The start state is dm_control's: cart at 0.01·N(0,1),
pole at π + 0.01·N(0,1) (hanging), velocities 0.01·N(0,1); ``reset(seed=s)`` reseeds the
task's random state so a seed fixes the start state.

``reward`` reproduces the suite's smooth swing-up reward (product of tolerances) in torch,
batched, from ``next_obs`` and ``action``: dm_control computes it on the physics state after
the step, the very state the next observation is read from, with the control just applied.

Importing this module registers ``CartpoleSwingup-v0``, so the config id
``gne.systems.cartpole:CartpoleSwingup-v0`` works with ``gymnasium.make`` on its own.
"""
from __future__ import annotations

import math
from typing import Any, Optional

import gymnasium as gym
import numpy as np
import torch

ENV_ID = "CartpoleSwingup-v0"

# dm_control.utils.rewards.tolerance, gaussian sigmoid, its default value_at_margin.
_VALUE_AT_MARGIN = 0.1
_GAUSS_SCALE2 = -2.0 * math.log(_VALUE_AT_MARGIN)  # scale**2 with scale = sqrt(-2 ln 0.1)


def _tolerance_gaussian(x: torch.Tensor, margin: float) -> torch.Tensor:
    """``rewards.tolerance(x, bounds=(0, 0), margin, sigmoid='gaussian')`` (value 0.1 at margin).

    In bounds means x == 0, where the gaussian is 1 too, so no branch is needed.
    """
    d = x / margin
    return torch.exp(-0.5 * _GAUSS_SCALE2 * d * d)


def _tolerance_quadratic0(x: torch.Tensor, margin: float) -> torch.Tensor:
    """``rewards.tolerance(x, bounds=(0, 0), margin, sigmoid='quadratic', value_at_margin=0)``."""
    d = x / margin
    return torch.where(d.abs() < 1, 1 - d * d, torch.zeros_like(d))


def reward(obs: torch.Tensor, action: torch.Tensor, next_obs: torch.Tensor) -> torch.Tensor:
    """dm_control cartpole swing-up (smooth) reward, in [0, 1], batched over leading dims.

    upright = (cos θ + 1)/2, centered = (1 + tol(x, margin 2))/2,
    small_control = (4 + tol_quadratic(u, margin 1, value 0 at margin))/5,
    small_velocity = (1 + tol(θ̇, margin 5))/2; reward = their product, with x, cos θ, θ̇
    from ``next_obs`` [..., 5] and u from ``action`` [..., 1]. ``obs`` is unused.
    """
    x, cos, thetadot = next_obs[..., 0], next_obs[..., 2], next_obs[..., 4]
    u = action[..., 0].to(next_obs.dtype)
    upright = (cos + 1) / 2
    centered = (1 + _tolerance_gaussian(x, 2.0)) / 2
    small_control = (4 + _tolerance_quadratic0(u, 1.0)) / 5
    small_velocity = (1 + _tolerance_gaussian(thetadot, 5.0)) / 2
    return upright * small_control * small_velocity * centered


class CartpoleSwingupEnv(gym.Env):
    """dm_control ``cartpole``/``swingup`` with gymnasium's API (see the module docstring)."""

    metadata = {"render_modes": [], "render_fps": 100}

    def __init__(self, render_mode: Optional[str] = None):
        if render_mode is not None:
            raise ValueError(f"CartpoleSwingupEnv does not render (render_mode={render_mode!r})")
        from dm_control import suite  # imported here: loading MuJoCo is slow-ish

        # time_limit is the suite task's argument (passing it in environment_kwargs clashes)
        self._dm = suite.load("cartpole", "swingup", task_kwargs={"time_limit": float("inf")})
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(5,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)
        self._obs = np.zeros(5, dtype=np.float32)

    @property
    def dm_env(self):
        """The wrapped ``dm_control.rl.control.Environment``."""
        return self._dm

    def _convert(self, observation) -> np.ndarray:
        pos, vel = observation["position"], observation["velocity"]
        o = self._obs
        o[0], o[1], o[2], o[3], o[4] = pos[0], vel[0], pos[1], pos[2], vel[1]
        return o.copy()

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None):
        super().reset(seed=seed)
        if seed is not None:
            self._dm.task.random.seed(seed)
        ts = self._dm.reset()
        return self._convert(ts.observation), {}

    def step(self, action):
        u = np.clip(np.asarray(action, dtype=np.float64).reshape(1), -1.0, 1.0)
        ts = self._dm.step(u)
        return self._convert(ts.observation), float(ts.reward), False, False, {}

    def close(self):
        self._dm.close()


if ENV_ID not in gym.registry:
    gym.register(id=ENV_ID, entry_point=f"{__name__}:CartpoleSwingupEnv")
