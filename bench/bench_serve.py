"""The served actor's decision latency: over HTTP (``gne.serve.http``) against the
in-process call (``mlflow.pyfunc.load_model(uri).predict``), and the deadline at work.

    .venv/bin/python bench/bench_serve.py [--n 100 --L 10 --requests 200]

Fits an actor with ``gne.fit`` on random Acrobot logs (a small guide schedule: the latency
depends on the planner's n and L, not on how long the guide trained), serves it on
127.0.0.1, sends one observation per request, and prints median and p95 of each path in
the same run, alternated request by request: the client's wall time per request over
HTTP; the ``predict`` call in process; the loop's own policy on the same actor; and
``decision_ms``, the planner's own time, from the responses. Then a request
with ``deadline_ms`` at half the full plan's median: its decision time and planned steps.
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd
import torch
from common import machine, random_traces

from gne.config import compose
from gne.fit import compose as compose_fit
from gne.logs import write_log
from gne.serve.local import serve, stop
from gne.systems import make_system
from gne.systems.spec import system_config

ROOT = Path(__file__).resolve().parents[1]
SYSTEM = system_config(str(ROOT / "conf" / "system" / "acrobot.yaml"))  # the benchmark Acrobot's observables
OBS = list(SYSTEM.obs_names)

GUIDE = ["guide.steps_per_episode=2000", "guide.learning_starts=500", "guide.n_envs=4", "guide.horizon=20",
         "model.patience=5", "model.lr_drops=0"]


def stats(ms: list[float]) -> str:
    a = np.asarray(ms)
    return f"median {np.median(a):.2f} ms, p95 {np.percentile(a, 95):.2f} ms (n={len(a)})"


def post(url: str, obs, params=None) -> tuple[dict, float]:
    import urllib.request

    body = {"dataframe_split": {"columns": OBS, "data": [[float(v) for v in obs]]}}
    if params:
        body["params"] = params
    req = urllib.request.Request(url, data=json.dumps(body).encode(), method="POST",
                                 headers={"Content-Type": "application/json"})
    t0 = time.perf_counter()
    with urllib.request.urlopen(req, timeout=30) as resp:
        out = json.loads(resp.read())["predictions"][0]
    return out, 1e3 * (time.perf_counter() - t0)


def fit_actor(folder: Path, n: int, L: int):
    """``gne.fit`` on three random Acrobot live tests written to ``folder``: (its result,
    the store URI)."""
    from gne.fitting import fit

    bench = compose("env=acrobot")
    for e, tr in enumerate(random_traces(make_system(bench.env, 200), 200, 3)):  # three random live tests
        write_log(str(folder / f"live{e}.parquet"), tr, SYSTEM, episode=str(e))
    uri = f"sqlite:///{folder / 'mlflow.db'}"
    return fit(compose_fit(f"logs={folder}/live*.parquet", f"tracking.uri={uri}", f"budget.n={n}",
                           f"budget.L={L}", *GUIDE)), uri


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=100)
    p.add_argument("--L", type=int, default=10)
    p.add_argument("--requests", type=int, default=200)
    a = p.parse_args()
    torch.set_num_threads(1)
    os.environ.setdefault("MUJOCO_GL", "disable")
    import mlflow

    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        res, uri = fit_actor(t, a.n, a.L)
        states = np.concatenate([tr.obs for tr in res.logs.traces])[:a.requests]
        mlflow.set_tracking_uri(uri)
        model = mlflow.pyfunc.load_model(res.actor_uri)
        frames = [pd.DataFrame(s[None].astype(np.float64), columns=OBS) for s in states]
        server, url = serve(res.actor_uri, uri, t / "serve.log")
        try:
            for s, f in zip(states[:10], frames[:10], strict=True):  # warm-up
                model.predict(f)
                post(url, s)
            # alternated, request by request: both paths see the same machine
            local, local_plan, http, http_plan, loop = [], [], [], [], []
            for s, f in zip(states, frames, strict=True):
                t0 = time.perf_counter()
                res.policy(s)  # the loop's own policy (PlanningActor.policy), same actor
                loop.append(1e3 * (time.perf_counter() - t0))
                t0 = time.perf_counter()
                out = model.predict(f)
                local.append(1e3 * (time.perf_counter() - t0))
                local_plan.append(float(out["decision_ms"].iloc[0]))
                answer, ms = post(url, s)
                http.append(ms)
                http_plan.append(answer["decision_ms"])
            half = 0.5 * float(np.median(http_plan))
            cut, cut_ms = [], []
            for s in states[:50]:
                answer, ms = post(url, s, {"deadline_ms": half})
                cut.append(answer)
                cut_ms.append(ms)
        finally:
            stop(server)
    print(f"{machine()}")
    print(f"actor {res.actor.name} on Acrobot, {a.requests} requests, one observation each")
    print(f"in process, the loop's policy: {stats(loop)}")
    print(f"in process, predict():        {stats(local)}")
    print(f"in process, planner's own:    {stats(local_plan)}")
    print(f"over HTTP, client wall:       {stats(http)}")
    print(f"over HTTP, planner's own:     {stats(http_plan)}")
    steps = [c["planned_steps"] for c in cut]
    print(f"deadline_ms={half:.2f} (half the full plan's median): decision {stats([c['decision_ms'] for c in cut])}; "
          f"client wall {stats(cut_ms)}; planned steps {min(steps)}-{max(steps)} of {a.L}, "
          f"deadline_hit {sum(c['deadline_hit'] for c in cut)}/{len(cut)}")


if __name__ == "__main__":
    main()
