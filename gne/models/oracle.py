"""model=oracle: plan on the system's true dynamics (the paper's Figs. 9-10, Appendix C).

Nothing is learned: ``LEARNS = False`` tells the loop to skip LEARN, so every episode is an
independent test episode of the planner on the real transition function. The dynamics are
the system's own batched function, named by ``env.dynamics`` ("module:function",
``(obs [B, d_s], act [B] | [B, d_a]) -> next_obs [B, d_s]``): gymnasium's equations for
Acrobot, MuJoCo's physics for Cartpole.

The oracle follows ``device`` only where its dynamics can: Acrobot's equations are plain
torch and run wherever their inputs are, MuJoCo steps on the CPU, so ``device=cuda`` (or
``device=auto`` on a GPU machine) with Cartpole's oracle is refused when the model is built
(:func:`check_device`), rather than copying every rollout step to the CPU and back.
"""
from __future__ import annotations

from typing import Any, Callable, Optional

import numpy as np
import torch

from gne.bricks import MODELS, Model
from gne.config import ConfigError
from gne.schemas.model import OracleConfig
from gne.systems.reward import load_callable


def runs_anywhere(dynamics: Callable[[torch.Tensor, torch.Tensor], torch.Tensor],
                  obs: torch.Tensor, act: torch.Tensor) -> bool:
    """Whether ``dynamics`` keeps a transition on the device it gets it on, tried on torch's
    ``meta`` device (shapes, no data: nothing is computed and no GPU is needed). Plain torch
    (Acrobot's equations) runs there; dynamics that go through numpy (MuJoCo's physics)
    cannot read a meta tensor's data and fail.

    Args:
        dynamics: ``(obs [B, d_s], act [B] | [B, d_a]) -> next obs [B, d_s]``.
        obs, act: one example transition's inputs, on any device.
    Returns:
        True where the next observation comes back on the meta device.
    """
    try:
        out = dynamics(obs.to("meta"), act.to("meta"))
    except (NotImplementedError, RuntimeError):  # "Cannot copy out of meta tensor; no data!"
        return False
    return isinstance(out, torch.Tensor) and out.device.type == "meta"


def check_device(device: torch.device, anywhere: bool, path: str) -> None:
    """Refuse a device other than the CPU for dynamics that run on the CPU only.

    Args:
        device: the run's resolved device (``torch.device("cuda")`` needs no GPU to build).
        anywhere: :func:`runs_anywhere` of the dynamics.
        path: ``env.dynamics``, for the message.
    Raises:
        ConfigError: one line naming ``device``.
    """
    if device.type != "cpu" and not anywhere:
        raise ConfigError(f"device={device} with model=oracle: env.dynamics={path!r} runs on the CPU only "
                          f"(through numpy, e.g. MuJoCo's physics), so the rollouts cannot stay on "
                          f"{device.type}: set device=cpu (device=auto picks CUDA where there is one)")


@MODELS.register(OracleConfig)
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
        obs = torch.zeros((1, *obs_space.shape), dtype=torch.float32, device=self.device)
        sample = np.asarray(act_space.sample())
        act = torch.as_tensor(sample, device=self.device).reshape(1, *sample.shape)
        if self.device.type != "cpu":  # the CPU takes any dynamics: no probe, nothing changed there
            check_device(self.device, runs_anywhere(self._dynamics, obs, act), self.path)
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
        """Nothing: the true dynamics have no state."""
        return {}

    def load_state_dict(self, state: Optional[dict]) -> None:
        """Accept the empty checkpoint; one with keys is refused (ValueError)."""
        if state:
            raise ValueError(f"the oracle model has no state, got keys {sorted(state)}")
