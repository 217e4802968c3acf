"""MAR, MRCP(r̄) and 90 % Gaussian confidence intervals over seeds (paper §3.5).

Conventions (``mr`` is the per-episode mean reward of one seed, index τ = 0..N, τ = 0 the
random episode):

* MAR = mean of MR(τ) over the second half of the N learning episodes, τ = N − ⌊N/2⌋ + 1..N
  (the last ⌊N/2⌋ episodes; τ = 51..100 for N = 100). The random episode is never included.
* MRCP(r̄) = T·τ*, τ* = argmin_τ [(1/5)·Σ_{τ'=τ−2}^{τ+2} MR(τ') > r̄], the paper's formula:
  the first episode whose centred 5-episode mean exceeds r̄, so MRCP is the number of
  system-access steps spent *before* that episode (episodes 0..τ*−1, the random one
  included). ``inf`` when never reached. See :func:`mrcp` for how this follows the reference
  implementation and where it departs from it (edge windows).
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
    x = np.asarray(mr, dtype=float)
    N = len(x) - 1
    if N < 1:
        raise ValueError("MAR needs the random episode plus at least one learning episode")
    half = max(N // 2, 1)
    return float(x[N - half + 1:].mean())


def test_mean(mr: Sequence[float]) -> float:
    """The score of a run that learns nothing (planning on the true dynamics): every τ >= 1
    is an independent test episode, so their mean (MRCP does not apply)."""
    values = np.asarray(mr, dtype=float)
    if len(values) < 2:
        raise ValueError("a test score needs the random episode plus at least one test episode")
    return float(values[1:].mean())


def mrcp(mr: Sequence[float], rbar: float, T: int, window: int = 5) -> float:
    """Mean reward convergence pace: T·τ*, τ* the first episode (τ = 0 the random one) whose
    centred ``window``-episode mean of MR exceeds r̄ (strictly); ``inf`` if none does.

    The reference implementation (Kégl et al. 2021, ``mbrltools/leaderboard.py:mrcp_score``
    in ramp-kits/rl_simulator) indexes epochs from 0, the random-policy epoch, centres the
    window on τ (``np.convolve(..., mode='same')``), takes the first τ above the threshold
    and returns the summed length of the epochs before it, ``epoch_lengths[:τ*].sum()``:
    T·τ* for episodes of T steps, which is what this returns.

    One departure: only full windows count (centres τ = 2..N−2), because the paper's sum is
    undefined outside them. The reference's ``mode='same'`` zero-pads instead, scoring the
    partial windows at τ = 0, 1, N−1, N as if the missing episodes had reward 0, which
    depends on where the reward's zero is (and with negative rewards inflates them). For
    MR ≥ 0 (every system here) a zero-padded edge window is never above the full window at
    τ = 2 (start) or τ = N−2 (end), so the two agree except when the reference finds τ* ≤ 1:
    it returns 0 or T, this 2T.
    """
    x = np.asarray(mr, dtype=float)
    if len(x) < window:
        return math.inf
    smooth = np.convolve(x, np.ones(window) / window, mode="valid")  # smooth[k]: centre k + w//2
    above = np.flatnonzero(smooth > rbar)
    if len(above) == 0:
        return math.inf
    tau = int(above[0]) + window // 2
    return float(T * tau)


def mean_ci90(values: Sequence[float]) -> tuple[float, float]:
    """(mean, 1.645·s/√m) over the m seeds; inf if any value is inf; CI NaN for one seed.

    s is the sample standard deviation (ddof = 1). The reference implementation
    (``leaderboard.py:ci``, "95%" in its docstring but 1.645 is the two-sided 90 % quantile)
    uses numpy's default ddof = 0, a CI √((m−1)/m) as wide (0.894× for m = 5). We keep
    ddof = 1, the usual estimate for a CI of a mean over few seeds: the paper's numbers do
    not tell the two apart (for each of the seven model-based Acrobot MRCP ± CI cells of
    Tables 1 and 6, both admit per-seed values, multiples of T, that reproduce the cell
    rounded to tens) and it does not give its seed counts.
    """
    v = np.asarray(values, dtype=float)
    if len(v) == 0:
        return math.nan, math.nan
    if np.isinf(v).any():
        return math.inf, math.inf
    if len(v) == 1:
        return float(v[0]), math.nan
    return float(v.mean()), float(Z90 * v.std(ddof=1) / math.sqrt(len(v)))
