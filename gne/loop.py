"""ITERATEDMBRL (paper Fig. 2) and nothing else.

Every episode τ starts by reseeding all RNGs from (seed, τ), so the run from a checkpoint
taken after episode τ − 1 continues exactly as the uninterrupted run would.
"""
from __future__ import annotations

from typing import Callable, Optional

from gne.explorers.random import Pi0
from gne.seeds import episode_seed, seed_everything
from gne.systems import System
from gne.traces import Trace, rollout

# (τ, trace, stats of the episode's LEARN and ACTOR updates)
OnEpisode = Callable[[int, Trace, dict], None]


def iterated_mbrl(system: System, model, actor, N: int, T: int, seed: int,
                  traces: Optional[list[Trace]] = None,
                  on_episode: Optional[OnEpisode] = None) -> list[Trace]:
    """Run episodes len(traces)..N; episode 0 is π0, each later one learns p̂ then acts.

    ``traces`` (with ``model`` and ``actor`` restored to the matching checkpoint) resumes a
    run; ``on_episode(τ, trace, stats)`` is called after each live test. A model that does
    not learn (``LEARNS`` False: the true dynamics) skips LEARN; a system whose reward is
    learned (``reward: logged``) refits it at each LEARN, after p̂.
    """
    traces = list(traces or [])
    on_episode = on_episode or (lambda tau, trace, stats: None)
    if not traces:
        s0 = episode_seed(seed, 0)
        seed_everything(s0)
        traces.append(rollout(Pi0(system.env.action_space).on_system(s0), system, T, seed=s0))
        on_episode(0, traces[-1], {})
    for tau in range(len(traces), N + 1):
        s_tau = episode_seed(seed, tau)
        seed_everything(s_tau)
        stats = (model.fit(traces) if model.LEARNS else {}) or {}  # p̂(τ) = LEARN(traces)
        if system.learned is not None:  # a logged reward: learned from the same traces, seeded by τ
            stats = {**stats, **system.learned.learn(traces, seed=s_tau)}
        policy, actor_stats = actor.update(model, traces)  # π(τ) = ACTOR(..., p̂(τ), traces, L, n)
        traces.append(rollout(policy, system, T, seed=s_tau))  # live test, s_1 ~ S_0
        on_episode(tau, traces[-1], {**stats, **actor_stats})
    return traces
