"""The ensemble's disagreement reduced when read against every step, in one run: G&E decisions.

    MUJOCO_GL=disable .venv/bin/python bench/bench_spread.py [--env acrobot|cartpole|both]
        [--reps 5] [--decisions 50]

``model=ensemble`` (E = 3, ``propagation=mean``) under the paper's G&E + bootstrap (a score
that does not read the disagreement). ``eager`` is the step as it was before the reduction
became lazy: the members' std over their predictions after every model step; ``lazy`` is
:meth:`EnsembleModel.step` as it is. The same model, guide and states, the variants
alternated in chunks of ``--decisions``; CPU (``time.process_time``) and wall ms a decision,
medians of the chunks, and whether the two chose the same actions (they must: the rollouts
do not read the disagreement).
"""
from __future__ import annotations

import time

import torch
from common import alternation_main, compared, guide_and_explore

from gne.bricks import EXPLORERS
from gne.planning import trajopt

ENSEMBLE = ("model=ensemble", "model.members=3", "model.propagation=mean")


def bench(env: str, reps: int, decisions: int) -> None:
    ge, system, model, guide, states, boot = guide_and_explore(f"env={env}", *ENSEMBLE)
    n, L = ge.budget.n, ge.budget.L
    heating = EXPLORERS.make(ge.explorer, system.env.action_space, n, guide)

    def eager(obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        out = model.step(obs, act)
        model._spread = model._spread_of(model._means)
        return out

    steps = {"eager": eager, "lazy": model.step}
    cpu: dict[str, list[float]] = {k: [] for k in steps}
    wall: dict[str, list[float]] = {k: [] for k in steps}
    actions: dict[str, list[torch.Tensor]] = {k: [] for k in steps}
    for rep in range(reps):
        for name, step in steps.items():
            torch.manual_seed(rep)
            c0, t0 = time.process_time(), time.perf_counter()
            shots = [trajopt(states[k], step, system.reward, heating, n, L, boot) for k in range(decisions)]
            cpu[name].append(1e3 * (time.process_time() - c0) / decisions)
            wall[name].append(1e3 * (time.perf_counter() - t0) / decisions)
            actions[name] += [s.action for s in shots]
    same = all(torch.equal(a, b) for a, b in zip(actions["eager"], actions["lazy"], strict=True))
    print(f"{env}: G&E n={n} L={L} on {' '.join(ENSEMBLE)}, ms/decision: {compared(cpu, wall, 'eager', 'lazy')}; "
          f"same actions: {same}")


if __name__ == "__main__":
    alternation_main(__doc__, ("acrobot", "cartpole"), bench,
                     "torch {torch.__version__} threads=1; {args.reps} chunks of {args.decisions} decisions each, "
                     "alternated", reps=5)
