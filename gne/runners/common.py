"""What every runner records per episode: one place turns a trace and the episode's stats
into MLflow metrics, a checkpoint and a progress line."""
from __future__ import annotations

import logging
import time
from typing import Any, Callable, Optional

import numpy as np

from gne.errors import check_finite
from gne.traces import Trace

log = logging.getLogger("gne")


class EpisodeLog:
    """``log(τ, trace, stats, state)``: metrics ``mean_reward``, ``episode_seconds`` (wall)
    and ``episode_cpu_seconds`` (this process's CPU time: what the episode cost where the
    machine was shared, as long as ``threads`` = 1), ``decision_ms``, every stat
    (fit_seconds, guide_seconds, ...) and the median of every per-decision number the actor
    recorded (``winner_param`` -> ``winner_param_median``)."""

    def __init__(self, recorder, tag: str, N: int, progress: bool = True):
        self.recorder, self.tag, self.N, self.progress = recorder, tag, N, progress
        self.clock, self.cpu = time.perf_counter(), time.process_time()
        self.mean_rewards: list[float] = []

    def __call__(self, tau: int, trace: Trace, stats: dict[str, float],
                 state: Optional[Callable[[], dict[str, Any]]] = None) -> None:
        for key, value in stats.items():  # a NaN loss ends the run FAILED, naming both
            check_finite(tau, key, value)
        now, cpu = time.perf_counter(), time.process_time()
        m = {"mean_reward": trace.mean_reward, "episode_seconds": now - self.clock,
             "episode_cpu_seconds": cpu - self.cpu,
             "decision_ms": 1e3 * trace.decision_time / trace.T, **stats}
        for key, values in trace.info.items():
            if key != "winner" and np.issubdtype(values.dtype, np.number):
                m[f"{key}_median"] = float(np.median(values))
        self.recorder.episode(tau, trace, m, state() if state is not None else None)
        self.mean_rewards.append(trace.mean_reward)
        self.clock, self.cpu = time.perf_counter(), time.process_time()
        if self.progress:
            extra = "".join(f" {k.replace('_seconds', '')} {v:.1f}s" for k, v in stats.items()
                            if k.endswith("_seconds"))
            log.info("%s episode %d/%d mean reward %.3f%s decide %.2f ms/step  %.1fs", self.tag,
                     tau, self.N, trace.mean_reward, extra, m["decision_ms"], m["episode_seconds"])
