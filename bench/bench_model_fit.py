"""Model fit time per episode against dataset size (DMDN(1), conf/model/acrobot.yaml).

    .venv/bin/python bench/bench_model_fit.py [--threads 1]

"cold" fits a new network; "warm" refits after one more episode of data from the previous
fit (what the loop does, model.warm_start=true). "capped" uses the paper's first 2000 + last
3000 transitions, "all" every transition.
"""
from __future__ import annotations

import argparse
from dataclasses import replace

import torch

from gne.config import compose
from gne.explorers import Pi0
from gne.models import Model
from gne.systems import make_system
from gne.traces import rollout, transitions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg0 = compose("env=acrobot")
    system = make_system(cfg0.env, 200)
    traces = [rollout(Pi0(system.env.action_space).on_system(s), system, 200, seed=s) for s in range(101)]
    print(f"torch threads={args.threads}; random-policy traces of T=200")
    print(f"{'episodes':>8s} {'samples':>8s} {'data':>7s} {'cold s':>7s} {'epochs':>6s} "
          f"{'warm s':>7s} {'epochs':>6s}")
    for episodes in (5, 10, 25, 50, 100):
        for subset in ("capped", "all"):
            over = {} if subset == "capped" else {"first": None, "last": None}
            cfg = replace(cfg0.model, **over)
            torch.manual_seed(0)
            model = Model(cfg, system)
            cold = model.fit_transitions(*transitions(traces[:episodes], cfg.first, cfg.last))
            warm = model.fit_transitions(*transitions(traces[:episodes + 1], cfg.first, cfg.last))
            print(f"{episodes:8d} {cold.n_train + cold.n_valid:8d} {subset:>7s} {cold.seconds:7.2f} "
                  f"{cold.epochs:6d} {warm.seconds:7.2f} {warm.epochs:6d}")


if __name__ == "__main__":
    main()
