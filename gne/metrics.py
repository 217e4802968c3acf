"""MAR, MRCP(r̄) and 90 % Gaussian confidence intervals over seeds (paper §3.5).

Conventions (``mr`` is the per-episode mean reward of one seed, index τ = 0..N, τ = 0 the
random episode):

* MAR = mean of MR(τ) over the second half of the N learning episodes, τ = N − ⌊N/2⌋ + 1..N
  (the last ⌊N/2⌋ episodes; τ = 51..100 for N = 100). The random episode is never included.
* MRCP(r̄) = T·(τ* + 1), τ* the first τ whose centred 5-episode moving average
  (1/5)Σ_{τ'=τ−2}^{τ+2} MR(τ') exceeds r̄; only full windows count (τ = 2..N−2). The +1
  counts the random episode, so MRCP is the number of system-access steps spent up to and
  including episode τ*. ``inf`` when never reached.
* Over seeds nothing is pooled across episodes: each seed gives one MAR and one MRCP; the
  table shows their mean over seeds ± 1.645·s/√m (s the sample std, ddof = 1, m seeds).
  With one seed the CI is undefined (NaN); any infinite MRCP makes the mean and CI inf.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

Z90 = 1.6448536269514722  # two-sided 90 % normal quantile


def mar(mr: Sequence[float]) -> float:
    """Mean asymptotic reward of one seed: mean MR over the last ⌊N/2⌋ episodes."""
    mr = np.asarray(mr, dtype=float)
    N = len(mr) - 1
    if N < 1:
        raise ValueError("MAR needs the random episode plus at least one learning episode")
    half = max(N // 2, 1)
    return float(mr[N - half + 1:].mean())


def mrcp(mr: Sequence[float], rbar: float, T: int, window: int = 5) -> float:
    """Mean reward convergence pace: system-access steps to a centred moving average > r̄."""
    mr = np.asarray(mr, dtype=float)
    if len(mr) < window:
        return math.inf
    smooth = np.convolve(mr, np.ones(window) / window, mode="valid")  # centred at τ = k + w//2
    above = np.flatnonzero(smooth > rbar)
    if len(above) == 0:
        return math.inf
    tau = int(above[0]) + window // 2
    return float(T * (tau + 1))


def mean_ci90(values: Sequence[float]) -> tuple[float, float]:
    """(mean, 1.645·s/√m) over seeds; inf if any value is inf; CI NaN for one seed."""
    v = np.asarray(values, dtype=float)
    if len(v) == 0:
        return math.nan, math.nan
    if np.isinf(v).any():
        return math.inf, math.inf
    if len(v) == 1:
        return float(v[0]), math.nan
    return float(v.mean()), float(Z90 * v.std(ddof=1) / math.sqrt(len(v)))
