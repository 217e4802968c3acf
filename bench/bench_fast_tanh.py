"""``model.fast_tanh`` against torch's tanh, in one run: the op, a fit step and the G&E decision.

    MUJOCO_GL=disable .venv/bin/python bench/bench_fast_tanh.py [--env acrobot|cartpole|both]
        [--reps 6] [--decisions 30]

The model's hidden layers are ``nn.Tanh``; ``model.fast_tanh=true`` makes them 2·σ(2x) − 1
(gne/models/mixture.py). Here one fitted model and guide (bench/common.py's
``guide_and_explore``: the paper's G&E + bootstrap at its budget, the model fitted on two
random episodes) is timed with its tanh modules swapped in place, the same weights:

- the op alone on the decision's hidden activations ([n, 128]);
- a fit step (β-NLL forward and backward, Adam) on a batch of 167 transitions;
- ``--decisions`` TRAJOPT decisions; the variants alternate ``--reps`` times.

CPU milliseconds of this process (``time.process_time``) and wall, medians of the chunks. It
prints how far the two variants' rollout scores are apart at the first decisions and how
often they pick the same action (the same function to float32 rounding, not the same bits).
"""
from __future__ import annotations

import time

import numpy as np
import torch
from common import alternation_main, compared, guide_and_explore
from torch import nn

from gne.bricks import EXPLORERS
from gne.models.mixture import FastTanh
from gne.planning import trajopt

CASES = {"acrobot": ("env=acrobot",), "cartpole": ("env=cartpole",)}


def swap(net: nn.Module, fast: bool) -> None:
    """Every hidden activation of ``net`` as torch's tanh or as :class:`FastTanh`."""
    for module in net.modules():
        if isinstance(module, nn.Sequential):
            for i, layer in enumerate(module):
                if isinstance(layer, (nn.Tanh, FastTanh)):
                    module[i] = FastTanh() if fast else nn.Tanh()


def timed(fn, reps: int, chunk: int, variants: dict) -> tuple[dict, dict]:
    cpu: dict[str, list[float]] = {k: [] for k in variants}
    wall: dict[str, list[float]] = {k: [] for k in variants}
    for _ in range(reps):
        for name, setup in variants.items():
            setup()
            fn(-1)
            c0, t0 = time.process_time(), time.perf_counter()
            for k in range(chunk):
                fn(k)
            cpu[name].append(1e3 * (time.process_time() - c0) / chunk)
            wall[name].append(1e3 * (time.perf_counter() - t0) / chunk)
    return cpu, wall


def bench(env: str, reps: int, decisions: int) -> None:
    ge, system, model, guide, states, boot = guide_and_explore(*CASES[env])
    n, L = ge.budget.n, ge.budget.L
    heating = EXPLORERS.make(ge.explorer, system.env.action_space, n, guide)
    net = model.net
    variants = {"tanh": lambda: swap(net, False), "fast": lambda: swap(net, True)}
    print(f"{env}: model {ge.model.kind} hidden {list(ge.model.hidden)}, G&E n={n} L={L}")

    h = torch.randn(n, ge.model.hidden[0])
    ops = {"tanh": torch.tanh, "fast": FastTanh()}
    cur = {"op": ops["tanh"]}
    cpu, wall = timed(lambda k: cur["op"](h), reps, 2000,
                      {k: (lambda k=k: cur.__setitem__("op", ops[k])) for k in ops})
    print(f"  the op on [{n}, {h.shape[1]}], ms: {compared(cpu, wall, 'tanh', 'fast')}")

    x = torch.randn(167, model.obs_dim + model.act_dim)
    y = torch.randn(167, model.obs_dim)
    opt = torch.optim.Adam(net.parameters(), lr=1e-5)  # a tiny lr: the weights barely move

    def fit_step(k):
        opt.zero_grad()
        net.nll(x, y, beta=ge.model.beta).mean().backward()
        opt.step()
    cpu, wall = timed(fit_step, reps, 100, variants)
    print(f"  fit step (batch 167), ms: {compared(cpu, wall, 'tanh', 'fast')}")

    def decide(k):
        torch.manual_seed(max(k, 0))
        return trajopt(states[max(k, 0)], model.step, system.reward, heating, n, L, boot)
    cpu, wall = timed(decide, reps, decisions, variants)
    print(f"  G&E decision, ms: {compared(cpu, wall, 'tanh', 'fast')}")

    gaps, same = [], 0
    for k in range(decisions):
        out = {}
        for name, setup in variants.items():
            setup()
            out[name] = decide(k)
        gaps.append(float((out["tanh"].values - out["fast"].values).abs().max()))
        same += bool(torch.equal(out["tanh"].action, out["fast"].action))
    print(f"  rollout scores apart by at most {max(gaps):.2e} (median {np.median(gaps):.2e}); "
          f"the same action at {same} of {decisions} decisions")


def main() -> None:
    alternation_main(__doc__, CASES, bench, "torch {torch.__version__} threads=1; {args.reps} chunks each, "
                     "alternated")


if __name__ == "__main__":
    main()
