"""Decision time per real step on model=ensemble (E = 1, 3, 5) against the single model.

    .venv/bin/python bench/bench_ensemble.py [--env acrobot] [--members 1 3 5]
        [--propagation TS1 TSinf mean] [--decisions 200] [--threads 1] [--device cpu]

RSActor at the system's budget (Acrobot n=100, L=10; Cartpole n=500, L=20) plans with
π0 on each model; ``+κ`` rows score with ``value=optimistic`` (the planner reads the members'
disagreement after every step). The models are fit briefly (``max_epochs=5``): decision time
depends on their size, not on how well they predict. Prints median wall and CPU ms per
decision (on a shared machine the CPU time is the load-independent one) and the ratio to
the single model.
"""
from __future__ import annotations

import argparse

import numpy as np
import torch
from common import machine, median_s, random_traces

from gne.bricks import EXPLORERS, MODELS, PLANNERS, VALUES
from gne.config import compose
from gne.device import resolve_device
from gne.systems import make_system


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--env", default="acrobot")
    ap.add_argument("--members", type=int, nargs="*", default=[1, 3, 5])
    ap.add_argument("--propagation", nargs="*", default=["TS1", "TSinf", "mean"])
    ap.add_argument("--decisions", type=int, default=200)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--device", default="cpu")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    dev = resolve_device(args.device)
    base = compose(f"env={args.env}", f"device={args.device}", "model.max_epochs=5")
    b = base.budget
    system = make_system(base.env, b.T)
    traces = random_traces(system, b.T, 3)
    states = torch.as_tensor(np.concatenate([t.obs for t in traces]), device=dev)
    total = VALUES.make(base.value)
    optimistic = VALUES.make(compose(f"env={args.env}", "value=optimistic").value)
    print(f"{machine()}; torch threads={args.threads}; device {dev}; {args.env} RSActor(n={b.n},L={b.L}); "
          f"median over {args.decisions} decisions")
    print(f"{'model':28s} {'wall ms':>8s} {'CPU ms':>8s} {'x single (CPU)':>15s}")
    cases = [("single " + base.model.kind.upper(), base.model)]
    for prop in args.propagation:
        for E in args.members:
            cfg = compose(f"env={args.env}", "model=ensemble", f"model.members={E}",
                          f"model.propagation={prop}", "model.member.max_epochs=5")
            cases.append((f"ensemble E={E} {prop}", cfg.model))
    ref = None
    for name, mcfg in cases:
        model = MODELS.make(mcfg, system, device=dev)
        model.fit(traces)
        scores = [("", total)] + ([(" +κ", optimistic)] if name.startswith("ensemble") else [])
        for tag, score in scores:
            explorer = EXPLORERS.make(base.explorer, system.env.action_space, b.n)
            planner = PLANNERS.make(base.planner, b.n, b.L, explorer, system.env.action_space)
            k = [0]

            def decide():
                k[0] = (k[0] + 1) % len(states)
                return planner.plan(states[k[0]], model.step, system.reward, score,  # noqa: B023
                                    spread=model.disagreement)  # noqa: B023

            wall, cpu = median_s(decide, args.decisions, device=dev)
            ref = ref or cpu
            print(f"{name + tag:28s} {1e3 * wall:8.2f} {1e3 * cpu:8.2f} {cpu / ref:15.2f}")


if __name__ == "__main__":
    main()
