"""Model fit time per episode against dataset size (DMDN(1), conf/model/acrobot.yaml).

    .venv/bin/python bench/bench_model_fit.py [--threads 1] [--all]

"cold" fits a new network; "warm" refits after one more episode of data from the previous
fit (what the loop does, model.warm_start=true), on the paper's first 2000 + last 3000
transitions. Two fits, measured in the same run: "now" (conf/model/acrobot.yaml: minibatch
n/30 in [32, 256], patience 30, two lr drops, fused Adam; docs/model_error.md) and "before"
(batch 256, patience 10, no lr drop, SB3-style Adam: the fit before epoch_steps and lr_drops). Seconds
are CPU seconds of this process (load-independent on a shared machine). ``--all`` adds
the rows on every transition (no cap).
"""
from __future__ import annotations

import argparse
import time
from dataclasses import replace

import torch
from common import random_traces

from gne.config import compose
from gne.models import MDNModel
from gne.systems import make_system
from gne.traces import transitions


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--all", action="store_true", help="also fit on every transition (no cap)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg0 = compose("env=acrobot")
    system = make_system(cfg0.env, 200)
    traces = random_traces(system, 200, 101)
    print(f"torch threads={args.threads}; random-policy traces of T=200; CPU seconds")
    print(f"{'episodes':>8s} {'samples':>8s} {'data':>7s} {'fit':>7s} {'batch':>6s} {'cold s':>7s} "
          f"{'epochs':>6s} {'warm s':>7s} {'epochs':>6s}")
    fits = {"now": cfg0.model,
            "before": replace(cfg0.model, epoch_steps=None, batch_size=256, patience=10, lr_drops=0,
                              fused_adam=False)}
    for episodes in (5, 10, 25, 50, 100):
        for subset in ("capped", "all") if args.all else ("capped",):
            for name, fit in fits.items():
                over = {} if subset == "capped" else {"first": None, "last": None}
                cfg = replace(fit, **over)
                torch.manual_seed(0)
                model = MDNModel(cfg, system)
                data = transitions(traces[:episodes], cfg.first, cfg.last)
                c0 = time.process_time()
                cold = model.fit_transitions(*data)
                c1 = time.process_time()
                warm = model.fit_transitions(*transitions(traces[:episodes + 1], cfg.first, cfg.last))
                c2 = time.process_time()
                n = cold.n_train + cold.n_valid
                print(f"{episodes:8d} {n:8d} {subset:>7s} {name:>7s} {model.batch_size(n):6d} "
                      f"{c1 - c0:7.2f} {cold.epochs:6d} {c2 - c1:7.2f} {warm.epochs:6d}", flush=True)


if __name__ == "__main__":
    main()
