"""The mixture arithmetic of DMDN / DARMDN (gne/models/mdn.py): NLL, variance, β-NLL weight,
sampling, and the MLP body both nets use."""
from __future__ import annotations

import math

import torch
from torch import nn
from torch.nn import functional as F

LOG_SIGMA_MIN, LOG_SIGMA_MAX = -7.0, 2.0
# a mixture's (logits [B, K], μ [B, K, D], log σ [B, K, D])
Mixture = tuple[torch.Tensor, torch.Tensor, torch.Tensor]
_LOG_2PI = math.log(2 * math.pi)


def mixture_nll(logits: torch.Tensor, mu: torch.Tensor, log_sigma: torch.Tensor,
                y: torch.Tensor) -> torch.Tensor:
    """Per-sample −log Σ_k π_k Π_j N(y_j; μ_kj, σ_kj), with π = softmax(logits).

    Shapes: logits [B, K], mu / log_sigma [B, K, D], y [B, D] -> [B].
    """
    z = (y.unsqueeze(1) - mu) * torch.exp(-log_sigma)
    log_comp = -0.5 * (z * z + _LOG_2PI) - log_sigma  # [B, K, D]
    return -torch.logsumexp(F.log_softmax(logits, dim=-1) + log_comp.sum(-1), dim=-1)


def mixture_var(logits: torch.Tensor, mu: torch.Tensor, log_sigma: torch.Tensor) -> torch.Tensor:
    """Per-dimension variance of the mixture, Σ_k π_k (σ_k² + μ_k²) − (Σ_k π_k μ_k)² -> [B, D]."""
    pi = torch.softmax(logits, -1).unsqueeze(-1)
    mean = (pi * mu).sum(1)
    return (pi * (torch.exp(2 * log_sigma) + mu * mu)).sum(1) - mean * mean


def beta_weight(var: torch.Tensor, beta: float) -> torch.Tensor:
    """β-NLL weight sg(σ²)^β (Seitzer et al. 2022): β = 0 is the plain NLL; β > 0 stops the
    learned variance from excusing badly fitted means (a deterministic system has none)."""
    return var.detach().clamp_min(1e-12) ** beta if beta else torch.ones_like(var)


def fast_tanh(x: torch.Tensor) -> torch.Tensor:
    """tanh(x) as 2·σ(2x) − 1: the same function to float32 rounding (|Δ| < 2.5e-7), in about half
    of torch.tanh's CPU time (torch 2.13's float tanh costs ≈ 3.5× its sigmoid on this AVX2 CPU;
    bench/bench_fast_tanh.py)."""
    return torch.sigmoid(x * 2.0).mul(2.0).sub_(1.0)  # in place on mul's output: autograd-safe


class FastTanh(nn.Module):
    """``nn.Tanh`` through :func:`fast_tanh` (``model.fast_tanh``)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """fast_tanh(x), elementwise (any shape)."""
        return fast_tanh(x)


def _mlp(d_in: int, hidden: list[int], d_out: int, fast: bool = False) -> nn.Sequential:
    layers: list[nn.Module] = []
    for h in hidden:
        layers += [nn.Linear(d_in, h), FastTanh() if fast else nn.Tanh()]
        d_in = h
    layers.append(nn.Linear(d_in, d_out))
    return nn.Sequential(*layers)


def _sample_mixture(logits: torch.Tensor, mu: torch.Tensor, log_sigma: torch.Tensor,
                    det: bool) -> torch.Tensor:
    """Mixture mean (det) or one draw; logits [B, K], mu / log_sigma [B, K, D] -> [B, D]."""
    if mu.shape[1] == 1:  # K = 1: the mean is the single component's
        if det:
            return mu[:, 0]
        return mu[:, 0] + torch.exp(log_sigma[:, 0]) * torch.randn_like(mu[:, 0])
    if det:
        return torch.einsum("bk,bkd->bd", torch.softmax(logits, -1), mu)
    k = torch.multinomial(torch.softmax(logits, -1), 1).squeeze(-1)
    rows = torch.arange(mu.shape[0], device=mu.device)
    return mu[rows, k] + torch.exp(log_sigma[rows, k]) * torch.randn_like(mu[rows, k])
