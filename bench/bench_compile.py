"""Eager against compiled (``planner.compile=true``) Guide&Explore decisions, in one run.

    MUJOCO_GL=disable .venv/bin/python bench/bench_compile.py [--env acrobot|cartpole|both]
        [--reps 4] [--decisions 50] [--fit]

DQN(n=100,L=10)-G&E+bootstrap on a DMDN for Acrobot, SAC(n=500,L=20)-G&E+bootstrap on a
DARMDN for Cartpole, model and guide briefly fitted (bench/common.py). The compile time is
the first decision's (inductor's on-disk cache makes a later process's shorter); then the
two planners alternate ``--reps`` chunks of ``--decisions`` decisions, each chunk timed in
this process's CPU time and in wall time (medians of the chunks). A new episode's planner
(a new explorer) is built after the compile, as the loop does, and timed on its first
decision: a recompile would show there. The compiled draws are inductor's, not the eager
planner's, so the actions differ; the mean best score over the decisions says whether the
two choose alike.

``--fit`` times instead a gradient step of Acrobot's model fit (DMDN, 2 000 random
transitions, the fit's own minibatch and Adam) with its NLL forward eager and compiled
(inductor's backward with it), alternated the same way: whether the lever carries to fits.
"""
from __future__ import annotations

import time

import numpy as np
import torch
from common import alternation_parser, compared, guide_and_explore, random_traces

from gne.bricks import EXPLORERS, PLANNERS
from gne.config import compose
from gne.systems import make_system

CASES = {"acrobot": ("env=acrobot",), "cartpole": ("env=cartpole", "guide=sac", "budget.n=500", "budget.L=20")}


def bench(env: str, reps: int, decisions: int) -> None:
    ge, system, model, guide, states, boot = guide_and_explore(*CASES[env])
    n, L, space = ge.budget.n, ge.budget.L, system.env.action_space

    def planner(compiled: bool):
        cfg = compose(*CASES[env], "explorer=heating", "value=bootstrap", f"planner.compile={compiled}").planner
        return PLANNERS.make(cfg, n, L, EXPLORERS.make(ge.explorer, space, n, guide), space)

    planners = {"eager": planner(False), "compiled": planner(True)}

    def decide(p, k):
        torch.manual_seed(k)
        return p.plan(states[k % len(states)], model.step, system.reward, boot)

    t0 = time.perf_counter()
    decide(planners["compiled"], 0)
    compile_s = time.perf_counter() - t0
    planners["compiled"] = planner(True)  # a new episode's planner
    t0 = time.perf_counter()
    decide(planners["compiled"], 0)
    again_ms = 1e3 * (time.perf_counter() - t0)
    cpu: dict[str, list[float]] = {k: [] for k in planners}
    wall: dict[str, list[float]] = {k: [] for k in planners}
    best: dict[str, list[float]] = {k: [] for k in planners}
    for _ in range(reps):
        for name, p in planners.items():
            decide(p, 0)
            c0, w0 = time.process_time(), time.perf_counter()
            plans = [decide(p, k) for k in range(decisions)]
            cpu[name].append(1e3 * (time.process_time() - c0) / decisions)
            wall[name].append(1e3 * (time.perf_counter() - w0) / decisions)
            best[name] += [pl.info["winner"] for pl in plans]
    print(f"{guide.NAME}(n={n},L={L})-Guide&Explore+bootstrap, {env}: compile {compile_s:.1f} s, "
          f"a new episode's planner's first decision {again_ms:.1f} ms; ms/decision "
          f"{compared(cpu, wall, 'eager', 'compiled')}; mean winning row eager "
          f"{np.mean(best['eager']):.1f} compiled {np.mean(best['compiled']):.1f} (of {n})")


def bench_fit(reps: int, steps: int = 300) -> None:
    from gne.bricks import MODELS
    from gne.traces import transitions

    torch.manual_seed(0)
    cfg = compose("env=acrobot")
    system = make_system(cfg.env, cfg.budget.T)
    model = MODELS.make(cfg.model, system)
    model.cfg.max_epochs = 2  # fitted only for its normalisers and batch size
    traces = random_traces(system, cfg.budget.T, 10)
    model.fit(traces)
    s, a, s2 = transitions(traces, None, None)
    s_t = torch.as_tensor(s, dtype=torch.float32)
    x = model._inputs(s_t, torch.as_tensor(a))
    y = (torch.as_tensor(s2, dtype=torch.float32) - s_t - model.d_mean) / model.d_std
    net, beta, batch = model.net, model.cfg.beta, model.batch_size(len(x))
    opt = torch.optim.Adam(net.parameters(), lr=model.cfg.lr)

    def loss(xb, yb):
        return net.nll(xb, yb, beta).mean()

    losses = {"eager": loss, "compiled": torch.compile(loss, dynamic=False)}

    def step(fn) -> None:
        idx = torch.randint(len(x), (batch,))
        out = fn(x[idx], y[idx])
        opt.zero_grad(set_to_none=True)
        out.backward()
        opt.step()

    t0 = time.perf_counter()
    step(losses["compiled"])
    compile_s = time.perf_counter() - t0
    cpu: dict[str, list[float]] = {k: [] for k in losses}
    for _ in range(reps):
        for name, fn in losses.items():
            c0 = time.process_time()
            for _ in range(steps):
                step(fn)
            cpu[name].append(1e3 * (time.process_time() - c0) / steps)
    e, c = float(np.median(cpu["eager"])), float(np.median(cpu["compiled"]))
    print(f"DMDN fit step (batch {batch}), acrobot: compile {compile_s:.1f} s; CPU ms/step eager {e:.3f} "
          f"compiled {c:.3f} ratio {e / c:.2f}x")


def main() -> None:
    ap = alternation_parser(__doc__, CASES, reps=4)
    ap.add_argument("--fit", action="store_true", help="time a model-fit step instead")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.fit:
        bench_fit(args.reps)
        return
    print(f"torch {torch.__version__} threads=1; {args.decisions} decisions a chunk, {args.reps} chunks "
          "each, alternated")
    for env in (CASES if args.env == "both" else (args.env,)):
        bench(env, args.reps, args.decisions)


if __name__ == "__main__":
    main()
