"""Where an episode of a seed goes: CPU seconds in fit, guide, decision (model / explorer /
reward / score / planner) and recording, per agent, at given episodes of the real protocol.

    nice .venv/bin/python bench/profile_seed.py --agent rs [--uri URI --run RUN_ID]
        [--at 5 25 50 100] [--set model.max_steps=1500 ...] [--T 200]

Agents: ``rs`` Acrobot RSActor(n=100,L=10); ``ge`` Acrobot DQN(n=100,L=10)-G&E (bootstrap);
``sac`` Cartpole SAC(n=500,L=20)-G&E. Data: the traces of a stored run (``--run``: real
planner episodes), else random-policy episodes. Episode k is what the loop does after k
episodes: LEARN on traces 0..k-1 (warm from a fit on 0..k-2, made untimed first), the
actor's update (the guide's training on the model), a live test of T decisions, then
recording: the trace, the checkpoint and the metrics written to a scratch MLflow store
(``--store``), as ``gne.run`` writes them. The guide trains from fresh weights on the first
profiled episode (its cost per episode is its schedule's, not its weights'). Decision parts
are timers around the model's step, the explorer, the reward and the score inside TRAJOPT
("planner": the rest). CPU seconds of this process (``time.process_time``): on a shared
machine they are this run's own cost, which wall time is not.
"""
from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict
from typing import Any, Callable

import torch
from bench_model_fit import run_traces
from common import machine, random_traces
from omegaconf import OmegaConf

from gne.actors import _to_system, make_actor
from gne.bricks import EXPLORERS, MODELS, PLANNERS
from gne.config import compose
from gne.seeds import episode_seed, seed_everything
from gne.store import Recorder
from gne.systems import make_system
from gne.traces import rollout

AGENTS = {"rs": ["env=acrobot"],
          "ge": ["env=acrobot", "explorer=heating", "value=bootstrap"],
          "sac": ["env=cartpole", "guide=sac", "explorer=heating", "value=bootstrap"]}
PARTS = ("fit", "guide", "model", "explorer", "reward", "score", "planner", "recording")


class Clock:
    """CPU seconds per named part; ``wrap(name, fn)`` times every call of ``fn``."""

    def __init__(self) -> None:
        self.spent: dict[str, float] = defaultdict(float)

    def wrap(self, name: str, fn: Callable) -> Callable:
        def timed(*args: Any, **kw: Any) -> Any:
            c0 = time.process_time()
            try:
                return fn(*args, **kw)
            finally:
                self.spent[name] += time.process_time() - c0
        return timed


class TimedExplorer:
    """An explorer whose calls are timed; every other attribute is the explorer's own."""

    def __init__(self, explorer: Any, clock: Clock) -> None:
        self._explorer, self._call = explorer, clock.wrap("explorer", explorer.__call__)

    def __call__(self, *args: Any, **kw: Any) -> Any:
        return self._call(*args, **kw)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._explorer, name)


def timed_policy(actor, model, system, clock: Clock) -> Callable:
    """PlanningActor.policy with its parts timed (the same calls, in the same order)."""
    cfg, b = actor.cfg, actor.cfg.budget
    explorer = TimedExplorer(EXPLORERS.make(cfg.explorer, system.env.action_space, b.n, actor.guide), clock)
    planner = PLANNERS.make(cfg.planner, b.n, b.L, explorer, system.env.action_space)
    step, reward = clock.wrap("model", model.step), clock.wrap("reward", system.reward)
    score = clock.wrap("score", actor.score)

    def policy(s):
        plan = planner.plan(actor._obs(s), step, reward, score)
        return _to_system(plan.action, system), plan.info

    return policy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--agent", choices=sorted(AGENTS), default="rs")
    ap.add_argument("--uri", default=None, help="MLflow store of --run")
    ap.add_argument("--run", default=None, help="a stored run whose traces are the data")
    ap.add_argument("--at", type=int, nargs="*", default=[5, 25, 50, 100], help="episodes profiled")
    ap.add_argument("--set", nargs="*", default=[], help="config overrides (e.g. model levers)")
    ap.add_argument("--T", type=int, default=None, help="decisions per live test (default: the budget's)")
    ap.add_argument("--store", default=None, help="scratch MLflow store for the recording (default: a temp dir)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = compose(*AGENTS[args.agent], *args.set, "tracking.rerun=true")
    T = args.T or cfg.budget.T
    system = make_system(cfg.env, T)
    traces = (run_traces(args.uri or "sqlite:///mlflow.db", args.run) if args.run
              else random_traces(system, T, max(args.at)))
    actor = make_actor(cfg, system)
    print(f"{args.agent}: {actor.name} on {cfg.env.name}, T={T}, overrides {' '.join(args.set) or '-'}; "
          f"data: {'run ' + args.run if args.run else 'random-policy episodes'}; {machine()}")
    print("CPU seconds in the episode (decision parts: CPU ms per decision)")
    print(f"{'episode':>7s} {'fit':>6s} {'steps':>6s} {'guide':>6s} {'decide':>7s} {'ms/dec':>7s} "
          + " ".join(f"{p:>8s}" for p in PARTS[2:7]) + f" {'record':>7s} {'total':>7s}")
    with tempfile.TemporaryDirectory() as tmp:
        store = args.store or f"sqlite:///{tmp}/profile.db"
        run_cfg = compose(*AGENTS[args.agent], *args.set, f"tracking.uri={store}", "tracking.rerun=true")
        rec = Recorder(run_cfg, actor.name, OmegaConf.to_yaml(OmegaConf.structured(run_cfg)))
        rec.start()
        for k in args.at:
            if not 2 <= k <= len(traces):
                raise SystemExit(f"--at {k}: need 2 <= k <= {len(traces)} (the data's episodes)")
            model = MODELS.make(cfg.model, system)
            seed_everything(episode_seed(cfg.seed, k - 1))
            if model.LEARNS:
                model.fit(traces[:k - 1])  # the state the loop's fit of episode k starts from
            clock = Clock()
            seed_everything(episode_seed(cfg.seed, k))
            c0 = time.process_time()
            stats = clock.wrap("fit", model.fit)(traces[:k]) if model.LEARNS else {}
            clock.wrap("guide", actor.update)(model, traces[:k])
            policy = timed_policy(actor, model, system, clock)
            c1 = time.process_time()
            trace = rollout(policy, system, T, seed=episode_seed(cfg.seed, k))
            decide = time.process_time() - c1
            clock.spent["planner"] = decide - sum(clock.spent[p] for p in PARTS[2:6])
            state = {"model": model.state_dict(), "actor": actor.state_dict()}
            metrics = {"mean_reward": trace.mean_reward, "decision_ms": 1e3 * trace.decision_time / T, **stats}
            clock.wrap("recording", rec.episode)(k, trace, metrics, state)
            total = time.process_time() - c0
            s = clock.spent
            print(f"{k:7d} {s['fit']:6.2f} {int(stats.get('fit_steps', 0)):6d} {s['guide']:6.2f} "
                  f"{decide:7.2f} {1e3 * decide / T:7.2f} "
                  + " ".join(f"{1e3 * s[p] / T:8.3f}" for p in PARTS[2:7])
                  + f" {s['recording']:7.2f} {total:7.2f}", flush=True)
        rec.end("KILLED")
    print(f"after: {machine()}")


if __name__ == "__main__":
    main()
