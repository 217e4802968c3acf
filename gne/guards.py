"""Guards run before any work: a system's reward must fit the system.

They raise errors that name the culprit (the reward's import path) instead of
failing deep inside planning with a broadcasting error or, worse, running on garbage.
"""
from __future__ import annotations

from typing import Any, Callable, Sequence

import numpy as np
import torch

from gne.errors import RewardError

BATCH = (5, 3)  # the leading dims the probe uses: batched rewards must keep them


def _batch(example: Any, shape: Sequence[int]) -> torch.Tensor:
    a = torch.as_tensor(np.asarray(example))
    return a.expand(*shape, *a.shape).clone()


def check_reward(fn_path: str, reward_fn: Callable, obs_dim: int, act_example: Any) -> None:
    """Call ``reward_fn(obs, action, next_obs)`` on a probe batch of leading dims
    :data:`BATCH` and require a floating torch tensor of exactly those dims.

    ``act_example`` is one action as the planner passes it (e.g.
    ``system.env.action_space.sample()``). Raises :class:`RewardError` naming ``fn_path``
    (e.g. ``env.reward=mypkg.rewards:reward``) and what was wrong."""
    gen = torch.Generator().manual_seed(0)
    obs = torch.randn(*BATCH, obs_dim, generator=gen)
    nxt = torch.randn(*BATCH, obs_dim, generator=gen)
    act = _batch(act_example, BATCH)
    where = f"env.reward={fn_path}"
    try:
        with torch.no_grad():
            r = reward_fn(obs, act, nxt)
    except Exception as err:  # noqa: BLE001 - any failure is the reward's
        raise RewardError(f"{where} raises on a batch of shape obs {tuple(obs.shape)}, action "
                          f"{tuple(act.shape)}: {type(err).__name__}: {err}") from err
    if not isinstance(r, torch.Tensor):
        raise RewardError(f"{where} returns {type(r).__name__}, expected a torch tensor of shape "
                          f"{BATCH} (one reward per batch element)")
    if tuple(r.shape) != BATCH:
        raise RewardError(f"{where} returns shape {tuple(r.shape)} for observations of shape "
                          f"{tuple(obs.shape)}, expected {BATCH}: one reward per element, "
                          "batched over all leading dims")
    if not torch.is_floating_point(r):
        raise RewardError(f"{where} returns dtype {r.dtype}, expected a floating dtype "
                          "(torch.float32)")
