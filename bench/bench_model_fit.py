"""Model fit cost and quality per episode: the current fit against its levers, in one run.

    .venv/bin/python bench/bench_model_fit.py [--uri URI --run RUN_ID] [--episodes 5 25 50 100]
        [--lever model.max_steps=1500 model.warm_patience=10 ...] [--before] [--reps 1]

Data: the traces of a stored run (``--uri``/``--run``: a real run's planner episodes), else
random-policy episodes. At episode k the loop fits on traces 0..k-1 (the config's first
2000 + last 3000 transitions), warm from the fit of episode k-1; here each variant fits
cold on traces 0..k-2 ("cold") and then warm on 0..k-1 ("warm", the loop's refit). The
variants, interleaved in the same process (their order alternates between repetitions, so
a load change hits both): "now" (conf/model/acrobot.yaml as composed), "lever" (the same
with ``--lever`` overrides) and, with ``--before``, the batch-256 fit that preceded "now".
Reported: CPU seconds of this process (load-independent on a shared machine), gradient
steps, the validation NLL the fit stopped on, and the held-out NLL of the warm fit on the
next (up to 5) episodes of the run, which no fit saw. NLL: nats per transition in each
model's normalised increment space (both normalise on the same data).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Optional

import numpy as np
import torch
from common import machine, random_traces

from gne.config import Config, compose
from gne.models import MDNModel
from gne.systems import make_system
from gne.traces import Trace, transitions


def run_traces(uri: str, run_id: str) -> list[Trace]:
    """Every trace a stored run logged (artifacts ``traces/episode_*.npz``), in episode order.

    Args:
        uri: the MLflow store (``tracking.uri``).
        run_id: the run.

    Returns:
        The traces, episode 0 first.
    """
    from mlflow import MlflowClient

    client = MlflowClient(tracking_uri=uri)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(client.download_artifacts(run_id, "traces", tmp))
        traces = [Trace.load(p) for p in sorted(folder.glob("episode_*.npz"))]
    if not traces:
        raise SystemExit(f"run {run_id} of {uri} logged no traces (tracking.log_traces=false?)")
    return traces


def model_overrides(cfg: Config, pairs: list[str]) -> Config:
    """``cfg`` with ``model.<key>=<value>`` overrides, composed as ``gne.run`` would."""
    bad = [p for p in pairs if not p.startswith("model.")]
    if bad:
        raise SystemExit(f"--lever takes model.<key>=<value> overrides only, got {bad}")
    return compose("env=acrobot", *pairs) if pairs else cfg


def fit_pair(cfg, system, traces: list[Trace], k: int) -> dict[str, float]:
    """Cold fit on traces[:k-1], then the loop's warm refit on traces[:k] and its held-out NLL."""
    torch.manual_seed(k)
    model = MDNModel(cfg, system)
    c0 = time.process_time()
    cold = model.fit_transitions(*transitions(traces[:k - 1], cfg.first, cfg.last))
    c1 = time.process_time()
    warm = model.fit_transitions(*transitions(traces[:k], cfg.first, cfg.last))
    c2 = time.process_time()
    held = traces[k:k + 5]
    return {"n": warm.n_train + warm.n_valid, "cold_s": c1 - c0, "cold_steps": cold.steps,
            "warm_s": c2 - c1, "warm_steps": warm.steps, "valid": warm.valid_nll,
            "held": model.nll(*transitions(held)) if held else float("nan")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--uri", default=None, help="MLflow store of --run")
    ap.add_argument("--run", default=None, help="a stored run whose traces are the data")
    ap.add_argument("--episodes", type=int, nargs="*", default=[5, 25, 50, 100])
    ap.add_argument("--lever", nargs="*", default=[], help="model.<key>=<value> overrides")
    ap.add_argument("--before", action="store_true", help="also the batch-256 fit before 'now'")
    ap.add_argument("--reps", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg0 = compose("env=acrobot")
    system = make_system(cfg0.env, cfg0.budget.T)
    if args.run:
        traces = run_traces(args.uri or "sqlite:///mlflow.db", args.run)
        source = f"run {args.run} ({len(traces)} episodes)"
    else:
        traces = random_traces(system, cfg0.budget.T, max(args.episodes) + 6)
        source = "random-policy episodes"
    fits = {"now": cfg0.model}
    if args.lever:
        fits["lever"] = model_overrides(cfg0, args.lever).model
    if args.before:
        fits["before"] = replace(cfg0.model, epoch_steps=None, batch_size=256, patience=10,
                                 lr_drops=0, fused_adam=False)
    print(f"torch threads={args.threads}; data: {source}; {machine()}; CPU seconds")
    print(f"lever: {' '.join(args.lever) or '-'}")
    print(f"{'episode':>7s} {'samples':>7s} {'fit':>6s} {'cold s':>7s} {'steps':>6s} {'warm s':>7s} "
          f"{'steps':>6s} {'valid':>7s} {'held-out':>8s}")
    rows: dict[tuple[int, str], list[dict[str, float]]] = {}
    for k in args.episodes:
        if k < 2 or k > len(traces):
            raise SystemExit(f"episode {k}: need 2 <= k <= {len(traces)} (the data's episodes)")
        for rep in range(args.reps):
            names = list(fits) if rep % 2 == 0 else list(fits)[::-1]
            for name in names:
                r = fit_pair(fits[name], system, traces, k)
                rows.setdefault((k, name), []).append(r)
                print(f"{k:7d} {r['n']:7d} {name:>6s} {r['cold_s']:7.2f} {r['cold_steps']:6d} "
                      f"{r['warm_s']:7.2f} {r['warm_steps']:6d} {r['valid']:7.2f} {r['held']:8.2f}",
                      flush=True)
    if "lever" in fits:
        print("\nnow / lever, medians over repetitions (CPU-s ratio; NLL difference lever - now):")
        for k in args.episodes:
            med: dict[str, Optional[dict[str, float]]] = {
                name: {key: float(np.median([r[key] for r in rows[(k, name)]]))
                       for key in ("cold_s", "warm_s", "valid", "held")} for name in ("now", "lever")}
            now, lev = med["now"], med["lever"]
            assert now is not None and lev is not None
            print(f"episode {k:3d}: warm fit {now['warm_s'] / lev['warm_s']:5.1f}x, cold fit "
                  f"{now['cold_s'] / lev['cold_s']:5.1f}x; valid NLL {lev['valid'] - now['valid']:+.2f}, "
                  f"held-out NLL {lev['held'] - now['held']:+.2f}")
    print(f"after: {machine()}")


if __name__ == "__main__":
    main()
