"""HEATINGEXPLORE (paper Fig. 3, App. A.3): the guide's Q-softmax at n temperatures."""
from __future__ import annotations

import numpy as np
import torch

_SCHEDULES = ("linear", "log", "exp", "logistic")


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
    if schedule not in _SCHEDULES:
        raise ValueError(f"temperature schedule {schedule!r} is not one of {', '.join(_SCHEDULES)}")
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


def heated_probs(q: torch.Tensor, temps: torch.Tensor) -> torch.Tensor:
    """ρ_i(a|s) = softmax_a(Q̃(s_i, a)/T_i), Q̃ = Q/|max_a' Q| (App. A.3); q [n, A], temps [n].

    The paper divides by max Q; dividing by its absolute value keeps the order of the
    actions when all Q-values are negative.
    """
    qmax = q.max(-1, keepdim=True).values.abs().clamp_min(1e-8)
    return torch.softmax(q / qmax / temps.unsqueeze(-1), dim=-1)


class HeatingExplorer:
    """Row i of the n rollouts samples from the guide's Q-softmax at temperature T_i."""

    def __init__(self, guide, temps: np.ndarray):
        self.guide = guide
        self.params = np.asarray(temps, dtype=np.float64)  # recorded: which T won
        self.temps = torch.as_tensor(self.params, dtype=torch.float32)

    def __call__(self, obs: torch.Tensor) -> torch.Tensor:
        probs = heated_probs(self.guide.q_values(obs), self.temps)
        return torch.multinomial(probs, 1).squeeze(-1)
