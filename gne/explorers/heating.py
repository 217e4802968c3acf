"""HEATINGEXPLORE (paper Fig. 3, App. A.3): the guide's distribution at n temperatures.

Discrete guides (Categorical over Q̃): ρ_i = softmax(Q̃/T_i). Continuous guides (a Gaussian
policy): ρ_i = N(μ(s), T_i²·h²) clipped to the action box, h the half-range of the box,
i.e. T_i is the standard deviation in units of the half-range. One guide forward serves
all n rows.
"""
from __future__ import annotations

from typing import Optional, cast

import gymnasium as gym
import numpy as np
import torch

from gne.bricks import EXPLORERS, Explorer
from gne.schemas.explorer import SCHEDULES, HeatingConfig


def temperatures(n: int, schedule: str, t_min: float, t_max: float,
                 knee: float = 0.9, t_knee: float = 0.05) -> np.ndarray:
    """T_1 < ... < T_n (n = 1: [t_min]). With u_i = i/(n−1):

    * linear:   T = t_min + (t_max − t_min)·u
    * log:      T = t_min + (t_max − t_min)·log(1 + 99u)/log(100)   (most rollouts hot)
    * exp:      T = t_min·(t_max/t_min)^u                           (geometric: most cold)
    * logistic: for u ≤ knee, log T follows a logistic from log t_min to log t_knee; the
      rollouts after the knee ramp linearly from t_knee to t_max (the "linear end"; with the
      default t_max they are nearly uniform, i.e. random shooting).
    """
    if schedule not in SCHEDULES:
        raise ValueError(f"temperature schedule {schedule!r} is not one of {', '.join(SCHEDULES)}")
    if n == 1:
        return np.array([t_min])
    u = np.linspace(0.0, 1.0, n)
    if schedule == "linear":
        return t_min + (t_max - t_min) * u
    if schedule == "log":
        return t_min + (t_max - t_min) * np.log1p(99 * u) / np.log(100)
    if schedule == "exp":
        return t_min * (t_max / t_min) ** u
    if not t_min < t_knee < t_max:
        raise ValueError(f"logistic schedule needs t_min < t_knee < t_max, got {t_min}, {t_knee}, {t_max}")
    k = max(1, int(round(knee * (n - 1))))  # rows 0..k on the logistic, k..n-1 linear
    v = np.linspace(0.0, 1.0, k + 1)
    sig = 1 / (1 + np.exp(-10 * (v - 0.5)))
    sig = (sig - sig[0]) / (sig[-1] - sig[0])
    head = np.exp(np.log(t_min) + (np.log(t_knee) - np.log(t_min)) * sig)
    tail = np.linspace(t_knee, t_max, n - k)[1:]
    return np.concatenate([head, tail])


def heated_probs(logits: torch.Tensor, temps: torch.Tensor) -> torch.Tensor:
    """ρ_i(a|s) = softmax_a(logits_i(a)/T_i); logits [n, A] (Q̃ for DQN), temps [n]."""
    return torch.softmax(logits / temps.unsqueeze(-1), dim=-1)


def sample_categorical(probs: torch.Tensor) -> torch.Tensor:
    """One draw per row of ``probs`` [n, A] -> [n]: ``torch.multinomial(probs, 1)``, bit for
    bit (the same draws from the same generator state; tests/test_guide_explore.py), without its
    per-call validity checks (four reductions and two host syncs: half its time at n=100).
    torch's own one-sample path is argmax(p / q), q ~ Exp(1) (Gumbel-max, exponentiated).
    Rows with NaN are not refused here; the scores they lead to are, once per decision, by
    ``trajopt``."""
    q = torch.empty_like(probs).exponential_(1)
    return torch.argmax(probs / q, dim=-1)


@EXPLORERS.register(HeatingConfig)
class HeatingExplorer(Explorer):
    """Row i of the n rollouts samples from the guide's distribution at temperature T_i."""

    def __init__(self, cfg: HeatingConfig, action_space: gym.Space, n: int, guide):
        self.guide = guide
        self.discrete = isinstance(action_space, gym.spaces.Discrete)
        c = cfg
        if self.discrete:
            temps = temperatures(n, c.schedule, c.t_min, c.t_max, c.knee, c.t_knee)
        else:
            temps = temperatures(n, c.schedule, c.gauss_t_min, c.gauss_t_max, c.knee, c.gauss_t_knee)
            box = cast(gym.spaces.Box, action_space)  # not Discrete: a Box (low/high)
            self.low = torch.as_tensor(box.low, dtype=torch.float32)
            self.high = torch.as_tensor(box.high, dtype=torch.float32)
            self.half = (self.high - self.low) / 2
        self.params = np.asarray(temps, dtype=np.float64)  # recorded: which T won
        self.temps = torch.as_tensor(self.params, dtype=torch.float32)

    @classmethod
    def label(cls, cfg: HeatingConfig) -> Optional[str]:
        return "Guide&Explore"

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        if self.temps.device != obs.device:  # once: the explorer follows the rollouts' device
            self.temps = self.temps.to(obs.device)
            if not self.discrete:
                self.low, self.high, self.half = (t.to(obs.device) for t in (self.low, self.high, self.half))
        if self.discrete:
            return sample_categorical(heated_probs(self.guide.log_probs(obs), self.temps))
        mu = self.guide.act(obs)  # = dist(obs).mean, without building the distribution
        std = self.temps.unsqueeze(-1) * self.half
        return torch.maximum(torch.minimum(mu + std * torch.randn_like(mu), self.high), self.low)
