"""Load and soak of one served actor on loopback (``python -m gne.serve.http``).

    .venv/bin/python bench/bench_load.py [--n 100 --L 10 --clients 4 --requests 500 --soak-s 300]

Fits an actor with ``gne.fit`` on random Acrobot logs (a small guide schedule: the
latency depends on the planner's n and L), serves it on 127.0.0.1, then

- load: ``--clients`` threads, each sending ``--requests`` requests of one observation
  (keep-alive off: a new connection per request, as urllib opens them), all at once;
  the client's wall time per request (p50 / p95 / p99), errors, throughput;
- soak: ``--soak-clients`` threads sending requests back to back for ``--soak-s`` seconds
  (and at most ``--soak-max`` requests), the server's resident memory (VmRSS) at the start
  and the end, and its peak.

Every loop is bounded in count and in time, and talks to 127.0.0.1 only.
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import torch
from bench_serve import OBS, fit_actor
from common import machine

from gne.serve.local import serve, stop


def rss_mib(pid: int) -> float:
    """The process's resident memory (VmRSS), MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def ask(url: str, obs) -> tuple[bool, float]:
    """(answered 200, client wall ms) of one request."""
    body = json.dumps({"dataframe_split": {"columns": OBS, "data": [[float(v) for v in obs]]}}).encode()
    req = urllib.request.Request(url, data=body, method="POST", headers={"Content-Type": "application/json"})
    t0 = time.perf_counter()
    try:
        with urllib.request.urlopen(req, timeout=30) as resp:
            ok = resp.status == 200 and len(json.loads(resp.read())["predictions"]) == 1
    except (urllib.error.URLError, ConnectionError, TimeoutError, ValueError):
        ok = False
    return ok, 1e3 * (time.perf_counter() - t0)


def clients(url: str, states: np.ndarray, k: int, count: int, seconds: float) -> tuple[list[float], int, float]:
    """k threads, each up to ``count`` requests or ``seconds``: (latencies ms, errors, wall s)."""
    lat: list[list[float]] = [[] for _ in range(k)]
    errors = [0] * k
    end = time.monotonic() + seconds

    def run(i: int) -> None:
        for j in range(count):
            if time.monotonic() > end:
                break
            ok, ms = ask(url, states[(i * count + j) % len(states)])
            lat[i].append(ms)
            errors[i] += not ok

    threads = [threading.Thread(target=run, args=(i,)) for i in range(k)]
    t0 = time.perf_counter()
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    return [ms for part in lat for ms in part], sum(errors), time.perf_counter() - t0


def pct(ms: list[float]) -> str:
    a = np.asarray(ms)
    return (f"p50 {np.percentile(a, 50):.1f} ms, p95 {np.percentile(a, 95):.1f} ms, "
            f"p99 {np.percentile(a, 99):.1f} ms, max {a.max():.1f} ms")


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--n", type=int, default=100)
    p.add_argument("--L", type=int, default=10)
    p.add_argument("--clients", type=int, default=4)
    p.add_argument("--requests", type=int, default=500)
    p.add_argument("--soak-s", type=float, default=300.0)
    p.add_argument("--soak-clients", type=int, default=2)
    p.add_argument("--soak-max", type=int, default=100_000)
    a = p.parse_args()
    torch.set_num_threads(1)
    os.environ.setdefault("MUJOCO_GL", "disable")
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        res, uri = fit_actor(t, a.n, a.L)
        states = np.concatenate([tr.obs for tr in res.logs.traces])
        server, url = serve(res.actor_uri, uri, t / "serve.log")
        try:
            clients(url, states, 1, 20, 60)  # warm-up
            lat, errors, wall = clients(url, states, a.clients, a.requests, 1800)
            start_mib = rss_mib(server.pid)
            peak = [start_mib]
            done = threading.Event()

            def watch() -> None:
                while not done.wait(1.0):
                    peak.append(rss_mib(server.pid))

            watcher = threading.Thread(target=watch)
            watcher.start()
            soak, soak_errors, soak_wall = clients(url, states, a.soak_clients, a.soak_max, a.soak_s)
            done.set()
            watcher.join()
            end_mib = rss_mib(server.pid)
        finally:
            stop(server)
    print(machine())
    print(f"actor {res.actor.name} on Acrobot, served by gne.serve.http on 127.0.0.1, one observation a request")
    print(f"load: {a.clients} clients x {a.requests} requests: {len(lat)} requests, {errors} errors, "
          f"{len(lat) / wall:.1f} requests/s; client wall {pct(lat)}")
    print(f"soak: {a.soak_clients} clients for {soak_wall:.0f} s: {len(soak)} requests, {soak_errors} errors, "
          f"{len(soak) / soak_wall:.1f} requests/s; client wall {pct(soak)}")
    print(f"server memory (VmRSS): {start_mib:.1f} MiB at the soak's start, {end_mib:.1f} MiB at its end "
          f"({100 * (end_mib / start_mib - 1):+.1f} %), peak {max(peak):.1f} MiB")


if __name__ == "__main__":
    main()
