"""model=oracle: plan on the system's true dynamics (the paper's Figs. 9-10, Appendix C).

Nothing is learned: ``LEARNS = False`` tells the loop to skip LEARN, so every episode is an
independent test episode of the planner on the real transition function. The dynamics are
the system's own batched function, named by ``env.dynamics`` ("module:function",
``(obs [B, d_s], act [B] | [B, d_a]) -> next_obs [B, d_s]``): gymnasium's equations for
Acrobot, MuJoCo's physics for Cartpole.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Optional

import numpy as np
import torch

from gne.bricks import MODELS, Model
from gne.config import ConfigError, ModelConfig
from gne.systems.base import load_callable


@dataclass
class OracleConfig(ModelConfig):
    kind: str = "oracle"


@MODELS.register(OracleConfig, name="oracle")
class OracleModel(Model):
    """p̂ = p_real: ``step`` is the system's true batched dynamics."""

    LEARNS = False  # the loop skips LEARN: nothing to fit, no traces needed

    def __init__(self, cfg: OracleConfig, system: Any, device: torch.device | str = "cpu"):
        self.cfg, self.device = cfg, torch.device(device)
        path = system.dynamics
        if path is None:
            raise ConfigError(f"model=oracle needs the system's true dynamics, but env "
                              f"{system.name!r} has none: set env.dynamics='module:function'")
        try:
            self._dynamics: Callable[[torch.Tensor, torch.Tensor], torch.Tensor] = (
                path if callable(path) else load_callable(path))
        except ValueError as err:
            raise ConfigError(f"env.dynamics: {err}") from err
        self.path = path if isinstance(path, str) else getattr(path, "__qualname__", repr(path))
        self._check_shapes(system)

    def _check_shapes(self, system: Any) -> None:
        """One transition of the system's spaces through the dynamics, so a wrong
        ``env.dynamics`` fails when the model is built, not mid-episode."""
        env = system.env
        obs_space, act_space = env.observation_space, env.action_space
        obs = torch.zeros((1, *obs_space.shape), dtype=torch.float32)
        sample = np.asarray(act_space.sample())
        act = torch.as_tensor(sample).reshape(1, *sample.shape)
        nxt = self.step(obs, act)
        if tuple(nxt.shape) != tuple(obs.shape):
            raise ConfigError(f"env.dynamics={self.path!r} maps obs {tuple(obs.shape)} to "
                              f"{tuple(nxt.shape)}; it must return the next observation")

    def fit(self, traces: list) -> dict[str, float]:
        """LEARN is a no-op: the true dynamics need no data."""
        return {}

    @torch.inference_mode()
    def step(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """s_{t+1} = p_real(s_t, a_t) for a batch: obs [B, d_s], act [B] or [B, d_a]."""
        return self._dynamics(obs, act)

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: Optional[dict]) -> None:
        if state:
            raise ValueError(f"the oracle model has no state, got keys {sorted(state)}")
