"""Planning ideas from the field as planner knobs (``planner.aggregate``, ``planner.keep_best``).

* MPPI aggregation (Williams et al. 2017; TD-MPC2): instead of a_1 of the single best
  rollout, every rollout's first action weighted by w_i ∝ exp((V_i − max_j V_j) / λ): for
  continuous actions the weighted mean, for discrete ones a weighted vote (the action with
  the largest total weight). λ → 0 is the argmax (the default rule, aggregate=best), λ → ∞ the plain mean/vote.
* iCEM's warm start (Pinneri et al. 2020): the previous decision's best sequence, shifted
  by one step, is played by one of the n rows (the last), so a good plan is kept unless a
  better one is found.
"""
from __future__ import annotations

from typing import Optional

import torch
from torch.nn import functional as F


def mppi_weights(values: torch.Tensor, lam: float) -> torch.Tensor:
    """w_i = exp((V_i − max V) / λ) / Σ_j exp(...); values [n] -> [n] (−inf scores get 0)."""
    return torch.softmax((values - values.max()) / lam, 0)


def mppi_action(first: torch.Tensor, values: torch.Tensor, lam: float,
                n_actions: Optional[int]) -> tuple[torch.Tensor, float]:
    """The MPPI action and the weights' effective sample size 1 / Σ w².

    Args:
        first: [n] discrete or [n, d_a] continuous first actions.
        values: [n] the rollouts' scores.
        lam: the temperature λ > 0.
        n_actions: |A| for discrete actions (a weighted vote); None: the weighted mean.
    Returns:
        the action ([] long, or [d_a] of ``first``'s dtype) and the effective sample size.
    """
    w = mppi_weights(values.to(torch.float64), lam)
    ess = float(1.0 / (w * w).sum())
    if n_actions is not None:
        votes = (F.one_hot(first.long(), n_actions).to(w.dtype) * w.unsqueeze(-1)).sum(0)
        return torch.argmax(votes).to(first.dtype), ess  # ties: the lowest action
    mean = (w.reshape(-1, *([1] * (first.dim() - 1))) * first.to(w.dtype)).sum(0)
    return mean.to(first.dtype), ess


def shifted(seq: Optional[torch.Tensor]) -> Optional[torch.Tensor]:
    """The previous best sequence [L, ...] shifted by one step: [L − 1, ...] (None: none yet,
    or nothing left)."""
    if seq is None or len(seq) < 2:
        return None
    return seq[1:]
