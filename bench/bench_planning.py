"""Decision time per real step: TRAJOPT with n rollouts of horizon L on a fitted DMDN.

    .venv/bin/python bench/bench_planning.py [--threads 1] [--decisions 200] [--device cpu]
        [--grid 100x10 500x20] [--no-loop] [--env cartpole] [--breakdown] [--planners rs poplin]

For each (n, L) and actor it prints the median ms per decision, and for RS the ratio to the
same planner written as a Python loop over rollouts (what batching buys, same run).
``--planners`` also times G&E+bootstrap through those planner options' own ``plan`` (the
loop's call, with every knob of conf/planner/<option>.yaml), in the same process, with this
process's CPU ms per decision beside the wall ms (what compares on a shared machine).
``--device cuda`` runs the model, the guide and the rollouts on the GPU (bench/gpu.sh).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch
from common import fitted, median_s, random_traces

from gne.bricks import EXPLORERS, PLANNERS, VALUES
from gne.config import compose
from gne.device import resolve_device
from gne.planning import trajopt
from gne.systems import make_system


def median_ms(fn, reps: int, device: torch.device | str = "cpu") -> float:
    """Median wall ms of ``fn()`` after a warm-up call."""
    return 1e3 * median_s(fn, reps, device=device)[0]


def looped_rs(s, model, reward, n, L, n_actions):
    """The same random shooting, one rollout at a time (the thing not to write)."""
    best, best_v = None, -np.inf
    for _ in range(n):
        obs, total, first = s.reshape(1, -1), 0.0, None
        for _t in range(L):
            a = torch.randint(n_actions, (1,))
            nxt = model.step(obs, a)
            total += float(reward(obs, a, nxt))
            first = a if first is None else first
            obs = nxt
        if total > best_v:
            best, best_v = first, total
    return best


def breakdown(decide, parts: dict, reps: int) -> dict[str, float]:
    """Mean ms per decision inside each callable of ``parts`` (wrapped with timers) and in
    the rest of TRAJOPT ("planner": buffers, argmax, Python)."""
    spent = dict.fromkeys(parts, 0.0)

    def timed(name, fn):
        def wrapper(*a):
            t0 = time.perf_counter()
            out = fn(*a)
            spent[name] += time.perf_counter() - t0
            return out
        return wrapper

    wrapped = {k: timed(k, f) for k, f in parts.items()}
    decide(wrapped)
    spent = dict.fromkeys(parts, 0.0)
    t0 = time.perf_counter()
    for _ in range(reps):
        decide(wrapped)
    total = time.perf_counter() - t0
    out = {k: 1e3 * v / reps for k, v in spent.items()}
    out["planner"] = 1e3 * total / reps - sum(out.values())
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--decisions", type=int, default=200)
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--grid", nargs="*", default=["100x10", "500x20"], help="n x L cells")
    ap.add_argument("--no-loop", action="store_true", help="skip the Python-loop baseline")
    ap.add_argument("--env", default="acrobot", help="acrobot (DMDN, DQN) or cartpole (DARMDN, SAC)")
    ap.add_argument("--breakdown", action="store_true",
                    help="also split G&E's decision into model steps, explorer (guide reads), reward, score")
    ap.add_argument("--planners", nargs="*", default=[],
                    help="also time G&E+bootstrap through these planner options' plan() (e.g. rs poplin)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    rs_cfg = compose(f"env={args.env}", f"device={args.device}")
    ge_cfg = compose(f"env={args.env}", "explorer=heating", "value=bootstrap", f"device={args.device}")
    dev = resolve_device(args.device)
    T = rs_cfg.budget.T
    system = make_system(rs_cfg.env, T)
    traces = random_traces(system, T, 5)
    model, guide = fitted(ge_cfg, system, traces, device=dev)
    states = torch.as_tensor(np.concatenate([t.obs for t in traces]), device=dev)
    total, boot = VALUES.make(rs_cfg.value), VALUES.make(ge_cfg.value, guide=guide)
    print(f"torch threads={args.threads}; median over {args.decisions} decisions; model "
          f"{rs_cfg.model.kind.upper()}(1) {list(rs_cfg.model.hidden)}, guide {guide.NAME} "
          f"{list(guide.cfg.net_arch)}; device {dev}; {args.env}")
    print(f"{'actor':44s} {'n':>6s} {'L':>3s} {'ms/decision':>12s}")
    for n, L in (tuple(int(v) for v in cell.split("x")) for cell in args.grid):
        rs = EXPLORERS.make(rs_cfg.explorer, system.env.action_space, n)
        he = EXPLORERS.make(ge_cfg.explorer, system.env.action_space, n, guide)
        k = [0]

        def state():
            k[0] = (k[0] + 1) % len(states)
            return states[k[0]]

        cases = {
            f"RSActor(n={n},L={L})": lambda: trajopt(state(), model.step, system.reward, rs, n, L, total),
            f"{guide.NAME}(n={n},L={L})-Guide&Explore+bootstrap": lambda: trajopt(
                state(), model.step, system.reward, he, n, L, boot),
        }
        for name, fn in cases.items():
            print(f"{name:44s} {n:6d} {L:3d} {median_ms(fn, args.decisions, dev):12.2f}")
        for option in args.planners:  # the planner bricks' own plan(), as the loop calls it
            pc = compose(f"env={args.env}", "explorer=heating", "value=bootstrap", f"planner={option}",
                         f"device={args.device}")
            planner = PLANNERS.make(pc.planner, n, L, he, system.env.action_space)
            name = PLANNERS.get(pc.planner).agent_name(pc.planner, n, L, "Guide&Explore", guide.NAME)
            wall, cpu = median_s(lambda: planner.plan(state(), model.step, system.reward, boot,
                                                      spread=model.disagreement), args.decisions, device=dev)
            print(f"{name + ' plan()':44s} {n:6d} {L:3d} {1e3 * wall:12.2f}   (CPU {1e3 * cpu:.2f} ms)")
        if args.breakdown:
            parts = breakdown(lambda f: trajopt(state(), f["model"], f["reward"], f["explorer"], n, L, f["score"]),
                              {"model": model.step, "reward": system.reward, "explorer": he, "score": boot},
                              args.decisions)
            whole = sum(parts.values())  # not `total`: the lambdas above read that score
            print("  where G&E's decision goes (ms): " + ", ".join(
                f"{k} {v:.2f} ({100 * v / whole:.0f} %)" for k, v in parts.items()))
        if args.no_loop or n * L > 20_000 or not system.discrete:  # minutes; discrete only
            continue
        batched = median_ms(cases[f"RSActor(n={n},L={L})"], 20)
        looped = median_ms(lambda: looped_rs(state(), model, system.reward, n, L, 3), 3)
        print(f"{'  RS as a Python loop over rollouts':44s} {n:6d} {L:3d} {looped:12.2f}"
              f"   ({looped / batched:.0f}x the batched planner)")


if __name__ == "__main__":
    main()
