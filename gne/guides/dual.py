"""Dual policy iteration for the DQN guide (the paper's future work): the guide also learns
from the results of the search it guided.

After an episode's Dyna training on the model, ``guide.imitate_steps`` gradient steps of
DQfD's large-margin loss (Hester et al., 2018) on the real states of the traces, with the
action the planner chose there as the expert's: J(Q) = max_a [Q(s, a) + m·1(a ≠ a_E)] −
Q(s, a_E), zero once a_E leads every other action by the margin m. The random episode 0 is
left out (its actions are π0's, not the planner's); imagined states are not used.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np
import torch

from gne.traces import Trace


def margin_loss(q: torch.Tensor, actions: torch.Tensor, margin: float) -> torch.Tensor:
    """DQfD's large-margin classification loss, averaged.

    Args:
        q: Q(s, ·) [B, A].
        actions: the expert's actions a_E [B] (int64).
        margin: m >= 0.

    Returns:
        The mean of max_a [Q(s, a) + m·1(a ≠ a_E)] − Q(s, a_E) over the batch (a scalar).
    """
    other = margin * (1.0 - torch.nn.functional.one_hot(actions, q.shape[-1]).to(q.dtype))
    return ((q + other).max(-1).values - q.gather(-1, actions[:, None]).squeeze(-1)).mean()


def planner_choices(traces: Sequence[Trace]) -> tuple[np.ndarray, np.ndarray]:
    """The real states and the planner's chosen actions of every episode after the random one.

    Args:
        traces: the episodes so far, the random episode 0 first.

    Returns:
        (obs [M, d_s], actions [M]) with M the decisions of episodes 1.. (empty before episode 1's
        trace exists).
    """
    played = list(traces[1:])
    if not played:
        return np.zeros((0, traces[0].obs.shape[-1]), np.float32), np.zeros(0, np.int64)
    return (np.concatenate([tr.obs[:-1] for tr in played]).astype(np.float32),
            np.concatenate([tr.actions for tr in played]).astype(np.int64))


def imitate(q_net: torch.nn.Module, optimizer: torch.optim.Optimizer, obs: np.ndarray,
            actions: np.ndarray, steps: int, batch_size: int, margin: float,
            device: torch.device | str = "cpu") -> float:
    """``steps`` gradient steps of :func:`margin_loss` on minibatches drawn (torch's RNG) from
    (obs [M, d_s], actions [M]) with the guide's own optimizer; returns the last loss (nan if
    nothing was trained)."""
    if steps <= 0 or len(obs) == 0:
        return float("nan")
    s = torch.as_tensor(obs, device=device)
    a = torch.as_tensor(actions, device=device)
    loss = torch.zeros(())
    for _ in range(steps):
        idx = torch.randint(len(s), (min(batch_size, len(s)),))
        loss = margin_loss(q_net(s[idx]), a[idx], margin)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return float(loss.detach())
