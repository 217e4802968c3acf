"""Pooling over seeds: one MAR and one MRCP per seed, then mean ± 1.645·s/√m (gne.metrics).

Nothing is pooled across episodes of different seeds before the per-seed metric; learning
curves are the per-episode mean over seeds with the same 90 % band.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np

from gne import metrics


@dataclass
class Pooled:
    """MAR / MRCP of one group of seeds (one table row)."""

    seeds: list[int] = field(default_factory=list)
    mar: list[float] = field(default_factory=list)  # per seed
    mrcp: list[float] = field(default_factory=list)  # per seed (inf: never reached)
    test: bool = False  # scored on test episodes (nothing learned): MAR is their mean

    @property
    def m(self) -> int:
        return len(self.mar)

    @property
    def mar_mean_ci(self) -> tuple[float, float]:
        return metrics.mean_ci90(self.mar)

    @property
    def mrcp_mean_ci(self) -> tuple[float, float]:
        return metrics.mean_ci90(self.mrcp)

    @property
    def reached(self) -> int:
        """How many seeds reached r̄ (finite MRCP)."""
        return int(np.isfinite(np.asarray(self.mrcp, dtype=float)).sum())


def pool(histories: Sequence[Sequence[float]], seeds: Sequence[int], rbar: Optional[float],
         T: Optional[int], test_episodes: bool = False) -> Pooled:
    """Per-seed MAR and MRCP(r̄) of mean-reward histories τ = 0..N (one per seed); MRCP is
    NaN when r̄ or T is unknown (a run that is not a gne run). ``test_episodes``: nothing
    was learned (planning on the true dynamics), so every τ >= 1 is an independent test
    episode: the score is their mean and MRCP is NaN (not meaningful)."""
    out = Pooled(test=test_episodes)
    for seed, mr in sorted(zip(seeds, histories, strict=True), key=lambda x: x[0]):
        if len(mr) < 2:  # the random episode alone: no learning episode to score
            continue
        out.seeds.append(int(seed))
        if test_episodes:
            out.mar.append(metrics.test_mean(mr))
            out.mrcp.append(math.nan)
            continue
        out.mar.append(metrics.mar(mr))
        out.mrcp.append(math.nan if rbar is None or T is None else metrics.mrcp(mr, rbar, T))
    return out


def curve(histories: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(τ, mean, ci90, count) per episode over the seeds that reached that episode."""
    if not histories:
        z = np.zeros(0)
        return z, z, z, z
    length = max(len(h) for h in histories)
    mean, ci, count = np.full(length, np.nan), np.full(length, np.nan), np.zeros(length)
    for tau in range(length):
        vals = [h[tau] for h in histories if len(h) > tau]
        count[tau] = len(vals)
        mean[tau], ci[tau] = metrics.mean_ci90(vals)
    return np.arange(length), mean, ci, count


# -- formatting -------------------------------------------------------------------------------
DASH = "–"


def seeds_label(n: int) -> str:
    """"1 seed", "3 seeds": the legend text of a curve pooled over n seeds."""
    return f"{n} seed{'' if n == 1 else 's'}"


def _num(x: float, digits: int) -> str:
    return f"{x:.{digits}f}"


def fmt_mrcp_value(x: Optional[float]) -> str:
    """System-access steps: integers, 1.58M style above a million, ``inf``."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return DASH
    if math.isinf(x):
        return "inf"
    if abs(x) >= 1e6:
        return f"{x / 1e6:.2f}M"
    return f"{x:.0f}"


def fmt_pm(mean: Optional[float], ci: Optional[float], kind: str) -> str:
    """``2.113 ± 0.020`` (MAR) / ``4140 ± 720`` (MRCP); CI ``–`` for one seed or none;
    an infinite MRCP is ``inf``."""
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return DASH
    if kind == "mrcp":
        if math.isinf(mean):
            return "inf"
        value, err = fmt_mrcp_value(mean), fmt_mrcp_value(ci)
        if abs(mean) >= 1e6 and ci is not None and math.isfinite(ci):
            err = f"{ci / 1e6:.2f}M"  # the CI in the mean's unit: 1.58M ± 0.20M
    else:
        value = _num(mean, 3)
        err = DASH if ci is None or math.isnan(ci) else _num(ci, 3)
    return f"{value} ± {err}"


def fmt_pooled(p: Pooled) -> tuple[str, str]:
    """(MAR cell, MRCP cell) of a pooled row; MRCP says how many seeds reached r̄ when only
    some did."""
    if p.m == 0:
        return DASH, DASH
    mar_cell = fmt_pm(*p.mar_mean_ci, "mar")
    mrcp_cell = fmt_pm(*p.mrcp_mean_ci, "mrcp")
    if 0 < p.reached < p.m:
        mrcp_cell += f" ({p.reached}/{p.m} reached)"
    return mar_cell, mrcp_cell
