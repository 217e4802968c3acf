"""The networks of DMDN(K) and DARMDN(K) (gne/models/mdn.py has the model that fits and
steps them): x -> the mixture over the normalised increment y, its NLL and its samples."""
from __future__ import annotations

import torch
from torch import nn

from gne.models.mixture import (
    _LOG_2PI,
    LOG_SIGMA_MAX,
    LOG_SIGMA_MIN,
    Mixture,
    _mlp,
    _sample_mixture,
    beta_weight,
    mixture_nll,
    mixture_var,
)


class DMDN(nn.Module):
    """Deep mixture density network: x -> (logits [B,K], μ [B,K,D], log σ [B,K,D])."""

    def __init__(self, d_in: int, d_out: int, K: int, hidden: list[int], fast_tanh: bool = False):
        super().__init__()
        self.K, self.D = K, d_out
        self.net = _mlp(d_in, hidden, K * (1 + 2 * d_out), fast_tanh)

    def params(self, x: torch.Tensor) -> Mixture:
        """The mixture's parameters for inputs x [B, d_in]: logits [B, K], μ and log σ [B, K, D]."""
        out = self.net(x)
        K, D = self.K, self.D
        logits = out[:, :K]
        mu = out[:, K:K + K * D].reshape(-1, K, D)
        log_sigma = out[:, K + K * D:].reshape(-1, K, D).clamp(LOG_SIGMA_MIN, LOG_SIGMA_MAX)
        return logits, mu, log_sigma

    def nll(self, x: torch.Tensor, y: torch.Tensor, beta: float = 0.0) -> torch.Tensor:
        """Per-sample (β-weighted) NLL; K = 1 weights each dimension, K > 1 each sample by
        its mean mixture variance (a joint mixture does not factor over dimensions)."""
        logits, mu, log_sigma = self.params(x)
        if not beta:
            return mixture_nll(logits, mu, log_sigma, y)
        if self.K == 1:  # one Gaussian: the NLL factors over dimensions, weight each
            ls = log_sigma[:, 0]
            z = (y - mu[:, 0]) * torch.exp(-ls)
            per_dim = 0.5 * (z * z + _LOG_2PI) + ls
            return (per_dim * beta_weight(torch.exp(2 * ls), beta)).sum(-1)
        w = beta_weight(mixture_var(logits, mu, log_sigma).mean(-1), beta)
        return mixture_nll(logits, mu, log_sigma, y) * w

    def sample(self, x: torch.Tensor, det: bool) -> torch.Tensor:
        """y [B, D] for x [B, d_in]: the mixture's mean (``det``) or a draw from the torch RNG."""
        if det and self.K == 1:
            # the planner's hot path: the single component's μ, as _sample_mixture returns
            # it, without the σ clamp and the reshapes; the same numbers, bit for bit
            return self.net(x)[:, 1:1 + self.D]
        return _sample_mixture(*self.params(x), det=det)


class DARMDN(nn.Module):
    """Deep autoregressive MDN: p(y | x) = Π_j p(y_j | x, y_{<j}), each a univariate K-mixture."""

    def __init__(self, d_in: int, d_out: int, K: int, hidden: list[int], fast_tanh: bool = False):
        super().__init__()
        self.K, self.D = K, d_out
        self.nets = nn.ModuleList(_mlp(d_in + j, hidden, 3 * K, fast_tanh) for j in range(d_out))

    def _params_j(self, j: int, xj: torch.Tensor) -> Mixture:
        out = self.nets[j](xj)
        K = self.K
        return (out[:, :K], out[:, K:2 * K].unsqueeze(-1),
                out[:, 2 * K:].unsqueeze(-1).clamp(LOG_SIGMA_MIN, LOG_SIGMA_MAX))

    def nll(self, x: torch.Tensor, y: torch.Tensor, beta: float = 0.0) -> torch.Tensor:
        """Per-sample Σ_j (β-weighted) NLL of y_j; teacher forcing: dimension j sees the true y_{<j}."""
        total = torch.zeros(x.shape[0], device=x.device)
        for j in range(self.D):
            params = self._params_j(j, torch.cat([x, y[:, :j]], -1))
            w = beta_weight(mixture_var(*params)[:, 0], beta)
            total = total + mixture_nll(*params, y[:, j:j + 1]) * w
        return total

    def sample(self, x: torch.Tensor, det: bool) -> torch.Tensor:
        """y [B, D] for x [B, d_in], one output dimension after the other (each net reads the ones
        before): means (``det``) or draws from the torch RNG."""
        ys: list[torch.Tensor] = []
        if det and self.K == 1:
            # the planner's hot path (D sequential nets per model step): y_j is net j's μ
            # output, as _sample_mixture returns it, without the σ clamp, the reshapes and
            # ModuleList indexing (≈ 40 µs a call here); the same arithmetic, bit for bit
            for net in self.nets:  # iterating, not indexing, a ModuleList is cheap
                ys.append(net(torch.cat([x, *ys], -1))[:, 1:2])
            return torch.cat(ys, -1)
        for j in range(self.D):
            ys.append(_sample_mixture(*self._params_j(j, torch.cat([x, *ys], -1)), det=det))
        return torch.cat(ys, -1)
