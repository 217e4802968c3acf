"""XLA's CPU pool for the SBX guide: ``guide.xla_threads=1`` against 0 (XLA's own pool, one
thread a CPU), alternated, each in a fresh process (the pool is made once a process).

Each process fits the Cartpole DARMDN briefly on random episodes, builds the ``guide=sac_sbx``
guide at the given ``xla_threads`` and runs two ``learn()`` calls of ``--steps`` model steps
(the first compiles); the second is timed in the process's CPU seconds (all its threads:
XLA's included) and wall seconds. The actor's weights are hashed, so a reader sees whether
the pool's size reaches the bits (``--pinned`` adds a process whose whole affinity is one
CPU, the bits of a one-CPU machine).

    .venv/bin/python bench/bench_xla_pool.py --reps 2 --pinned
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time

from common import machine, random_traces  # also MUJOCO_GL, before gne imports dm_control

CHILD = "child"


def child(threads: int, steps: int) -> dict:
    import jax
    import torch

    from gne.bricks import GUIDES, MODELS
    from gne.config import compose
    from gne.seeds import seed_everything
    from gne.systems import make_system

    torch.set_num_threads(1)
    seed_everything(0)  # the same model and guide in every process
    cfg = compose("env=cartpole", "guide=sac_sbx", f"guide.xla_threads={threads}",
                  f"guide.steps_per_episode={steps}", "guide.learning_starts=500", "model.max_steps=200")
    system = make_system(cfg.env, cfg.budget.T)
    traces = random_traces(system, cfg.budget.T, 3)
    model = MODELS.make(cfg.model, system)
    model.fit(traces)
    guide = GUIDES.make(cfg.guide, system, seed=0)
    guide.learn(model, traces)  # JAX traces and compiles here
    c0, t0 = time.process_time(), time.perf_counter()
    stats = guide.learn(model, traces)
    cpu, wall = time.process_time() - c0, time.perf_counter() - t0
    leaves = jax.tree_util.tree_leaves(guide.agent.policy.actor_state.params)
    digest = hashlib.sha1(b"".join(bytes(memoryview(jax.device_get(x))) for x in leaves)).hexdigest()[:12]
    return {"cpu": cpu, "wall": wall, "gradient_steps": stats["guide_gradient_steps"], "actor": digest}


def run_child(threads: int, steps: int, pinned: bool = False) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "XLA_FLAGS"}
    cmd = [sys.executable, __file__, CHILD, str(threads), str(steps)]
    if pinned:
        cmd = ["taskset", "-c", str(min(os.sched_getaffinity(0)))] + cmd
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--reps", type=int, default=2)
    p.add_argument("--steps", type=int, default=50_000, help="model steps of the timed learn()")
    p.add_argument("--pinned", action="store_true", help="add one process pinned to one CPU")
    a = p.parse_args()
    print(f"# bench_xla_pool: Cartpole guide=sac_sbx learn() of {a.steps} model steps; {machine()}")
    cpu: dict[int, list[float]] = {1: [], 0: []}
    for rep in range(a.reps):
        for threads in (1, 0):
            r = run_child(threads, a.steps)
            cpu[threads].append(r["cpu"])
            print(f"rep {rep} xla_threads={threads}: CPU {r['cpu']:.2f} s, wall {r['wall']:.2f} s, "
                  f"{r['gradient_steps']:.0f} gradient steps, actor {r['actor']}", flush=True)
    if a.pinned:
        r = run_child(1, a.steps, pinned=True)
        print(f"one-CPU process (taskset), xla_threads=1: CPU {r['cpu']:.2f} s, actor {r['actor']}")
    m1, m0 = statistics.median(cpu[1]), statistics.median(cpu[0])
    print(f"median CPU s: xla_threads=1 {m1:.2f}, 0 {m0:.2f}: ratio {m0 / m1:.2f}x")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == CHILD:
        print(json.dumps(child(int(sys.argv[2]), int(sys.argv[3]))))
    else:
        main()
