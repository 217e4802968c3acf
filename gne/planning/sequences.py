"""What the planners that sample open-loop action sequences (planner=cem, planner=poplin)
share: the knobs of their sampling distribution, the elite count, and the sequence space of
the system's action space (an action count, or a bounded box)."""
from __future__ import annotations

from typing import NamedTuple, Optional

import gymnasium as gym
import numpy as np
import torch

from gne.config import ConfigError, require


def n_elites(elites: float, m: int, clip: bool = False) -> int:
    """k elites among m rollouts: a fraction of m (at least 1), or a count.

    Args:
        elites: planner.elites, a fraction in (0, 1) or a count >= 1.
        m: the rollouts scored.
        clip: a count above m gives m (POPLIN: its iterations' m vary); else it is refused.
    """
    if elites < 1:
        return max(1, int(round(elites * m)))
    if clip:
        return min(int(elites), m)
    require(int(elites) <= m, f"planner.elites={elites:g} asks for {int(elites)} elites out of n={m} rollouts")
    return int(elites)


class SequenceSpace(NamedTuple):
    """One step of an action sequence: ``n_actions`` for a Discrete space (lo, hi None), or
    a box's float64 bounds [*shape] and the dtype its actions are sampled in."""

    n_actions: Optional[int]
    lo: Optional[np.ndarray]
    hi: Optional[np.ndarray]
    dtype: torch.dtype
    shape: tuple[int, ...]


def sequence_space(action_space: gym.Space, planner: str, min_prob: float) -> SequenceSpace:
    """The sequence space of ``action_space``, or a ConfigError naming ``planner`` (an
    unbounded box, another space, a probability floor the action count cannot hold)."""
    if isinstance(action_space, gym.spaces.Discrete):
        k = int(action_space.n)
        require(k * min_prob < 1, f"planner.min_prob={min_prob:g} x {k} actions must be < 1")
        return SequenceSpace(k, None, None, torch.int64, ())
    if isinstance(action_space, gym.spaces.Box):
        lo = np.asarray(action_space.low, dtype=np.float64)
        hi = np.asarray(action_space.high, dtype=np.float64)
        require(bool(np.isfinite(lo).all() and np.isfinite(hi).all()),
                f"planner={planner} needs a bounded action space (finite Box low/high)")
        dtype = torch.float32 if action_space.dtype == np.float32 else torch.float64
        return SequenceSpace(None, lo, hi, dtype, tuple(action_space.shape))
    raise ConfigError(f"planner={planner} supports Box and Discrete action spaces, got "
                      f"{type(action_space).__name__}")
