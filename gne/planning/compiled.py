"""``planner.compile=true``: TRAJOPT's L-step rollout as one compiled graph (``torch.compile``).

Eager random shooting dispatches every small op of every step from Python: for Acrobot's
DQN-G&E (n=100, L=10) the shooting policies' Q forward and heated draw, the model's mixture
step and the reward, ~40 small kernels a step. Compiled, the L steps and the score are one
graph that inductor turns into fused kernels (C++ on the CPU; Triton, with CUDA graphs
through ``mode="reduce-overhead"``, on a GPU). The explorer, model, reward and score are the
run's own objects: the graph is traced through their Python code, so a new episode's
explorer (same type and shapes) and a refitted model reuse the compiled code.

The random draws come from inductor's own generator (seeded from torch's, so a run is as
reproducible and resumable as an eager one): the same distributions, not the same numbers
as the eager planner. The knob is therefore in the config hash when on, and off by
default. Measured in ``bench/bench_compile.py`` (docs/benchmarks.md).
"""
from __future__ import annotations

import sys
from typing import Callable

import torch

from gne.bricks import Reward, Score, Step

Rollout = Callable[[torch.Tensor], tuple[torch.Tensor, torch.Tensor]]
# (obs [n, d_s]) -> actions [n] or [n, d_a]; row i is the shooting policy ρ_i
ShootingPolicies = Callable[[torch.Tensor], torch.Tensor]


def rollout_fn(policies: ShootingPolicies, step: Step, reward: Reward, score: Score, n: int,
               L: int) -> Rollout:
    """The eager rollout that :func:`compiled_rollout` compiles (TRAJOPT without its options).

    Returns:
        ``roll(s [d_s]) -> (values [n], first actions [n, ...])``.
    """
    def roll(s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        obs = s.reshape(1, -1).expand(n, -1)
        rewards, first = [], None
        for _ in range(L):  # unrolled into the graph: L is fixed for a run
            act = policies(obs)
            nxt = step(obs, act)
            rewards.append(reward(obs, act, nxt))
            first = act if first is None else first
            obs = nxt
        assert first is not None, "trajopt needs L >= 1"
        return score(torch.stack(rewards, 1), obs), first

    return roll


RECOMPILE_LIMIT = 256  # graphs of the rollout one process may hold (torch's default: 8)


def fresh_graphs() -> None:
    """Forget the graphs compiled so far (``torch._dynamo.reset``): called as each run starts, so
    a sweep's jobs in one process (Hydra's basic launcher, a test worker) each start with
    :data:`RECOMPILE_LIMIT` graphs to spend. What a run computes does not depend on the graphs
    an earlier run left (:func:`compiled_trajopt`)."""
    if "torch._dynamo" in sys.modules:  # nothing compiled yet: importing dynamo costs seconds
        torch._dynamo.reset()


def compiled_rollout(policies: ShootingPolicies, step: Step, reward: Reward, score: Score, n: int,
                     L: int, device: torch.device) -> Rollout:
    """:func:`rollout_fn` under ``torch.compile`` (CUDA graphs on a GPU); compiled on first call."""
    mode = "reduce-overhead" if device.type == "cuda" else None
    return torch.compile(rollout_fn(policies, step, reward, score, n, L), dynamic=False, mode=mode)


@torch.inference_mode()
def compiled_trajopt(roll: Rollout, s: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """TRAJOPT's rollouts through a compiled rollout from ``s`` [d_s].

    Returns:
        (the scores [n], the first actions [n, ...]); the caller picks the best
        (:func:`~gne.planning.shooting.best_rollout`).
    """
    # past torch's recompile limit dynamo would fall back to eager, with eager's draws: a run's
    # numbers would then depend on what its process compiled before, so that is an error. The
    # limit is per code object: every distinct (explorer, score, model) a process plans with is
    # one graph of this rollout (a sweep of configs in one process, a test worker), so it is
    # raised well past torch's 8
    with torch._dynamo.config.patch(fail_on_recompile_limit_hit=True, recompile_limit=RECOMPILE_LIMIT,
                                    accumulated_recompile_limit=4 * RECOMPILE_LIMIT):
        return roll(s)
