"""How well a model predicts logged episodes it was not fitted on: the digital twin's errors.

One-step error: p̂(s_t, a_t) against s_{t+1}. H-step error: from every start s_t, the model
rolled open loop through the logged actions a_t..a_{t+H−1} against s_{t+H} (what a planner
with horizon H relies on). Both are RMSEs per observable, all starts batched.
"""
from __future__ import annotations

from typing import Any, Sequence

import numpy as np
import torch

HELDOUT = "heldout"  # a fit run's artifact folder: held-out episodes beside the twin's predictions


@torch.inference_mode()
def open_loop(model: Any, obs0: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """The model rolled open loop.

    Args:
        model: has ``step(obs, act)``.
        obs0: the starts [B, d].
        actions: the actions [B, H, ...].
    Returns:
        the trajectories [B, H+1, d], the starts first.
    """
    obs = torch.as_tensor(obs0, dtype=torch.float32)
    out = [obs]
    acts = torch.as_tensor(actions)
    for h in range(acts.shape[1]):
        obs = model.step(obs, acts[:, h])
        out.append(obs)
    return torch.stack(out, 1).cpu().numpy()


def horizon_predictions(model: Any, trace: Any, H: int) -> np.ndarray:
    """The H-step open-loop prediction from every start of one trace.

    Args:
        model: has ``step(obs, act)``.
        trace: the logged episode.
        H: the horizon.
    Returns:
        [T − H + 1, d]: row i predicts ``trace.obs[i + H]`` (empty when T < H).
    """
    starts = trace.T - H + 1
    if starts < 1:
        return np.zeros((0, trace.obs.shape[1]), np.float32)
    idx = np.arange(starts)[:, None] + np.arange(H)[None, :]
    return open_loop(model, trace.obs[:starts], np.asarray(trace.actions)[idx])[:, -1]


def horizon_errors(model: Any, traces: Sequence[Any], H: int) -> np.ndarray:
    """The H-step open-loop RMSE.

    Args:
        model: has ``step(obs, act)``.
        traces: the held-out episodes.
        H: the horizon.
    Returns:
        the RMSE per observable [d] over every start of every trace long enough (NaN when
        none has H transitions).
    """
    sq, count = None, 0
    for tr in traces:
        starts = tr.T - H + 1
        if starts < 1:
            continue
        pred = horizon_predictions(model, tr, H)
        err = (pred - tr.obs[H:H + starts]) ** 2
        sq = err.sum(0) if sq is None else sq + err.sum(0)
        count += starts
    if sq is None:
        return np.full(traces[0].obs.shape[1] if traces else 0, np.nan)
    return np.sqrt(sq / count)


def model_errors(model: Any, traces: Sequence[Any], H: int, names: Sequence[str]) -> dict[str, float]:
    """The one-step and H-step errors as run metrics.

    Args:
        model: has ``step(obs, act)``.
        traces: the held-out episodes.
        H: the horizon.
        names: the observables.
    Returns:
        ``one_step_rmse/<name>`` and ``step<H>_rmse/<name>`` for every observable.
    """
    one, many = horizon_errors(model, traces, 1), horizon_errors(model, traces, H)
    out = {f"one_step_rmse/{n}": float(v) for n, v in zip(names, one, strict=True)}
    out.update({f"step{H}_rmse/{n}": float(v) for n, v in zip(names, many, strict=True)})
    return out
