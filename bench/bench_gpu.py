"""CPU and GPU side by side, in one run (bench/gpu.sh): the four figures a GPU is for.

    .venv/bin/python bench/bench_gpu.py [--cpu-only] [--devices cpu cuda] [--out FILE]

For each device (the CPU, and CUDA where ``torch.cuda.is_available()``), on Acrobot with
the loop's model (DMDN) fitted on 5 random episodes and a DQN guide trained briefly on it:

1. RS(n, L) decision time: TRAJOPT with π0 in every rollout, median ms per decision;
2. a Guide&Explore decision: DQN(n=100, L=10)-Guide&Explore+bootstrap, median ms, eager
   and compiled (``planner.compile=true``: inductor on the CPU, CUDA graphs on a GPU);
3. the guide's gradient steps per second, past ``learning_starts`` (every step trains);
4. one short RSActor(n, L) seed, ``python -m gne.run device=...`` with ``budget.N`` and
   ``budget.T`` cut down: its wall seconds and seconds per real step.

``--cpu-only`` runs the CPU column with small counts (a minute or two), to check the
script end to end on a machine without a GPU; the numbers then say nothing of the
defaults. Torch threads: ``--threads`` (1, gne's default). ``--plan`` says which columns
and counts a run would measure, and measures nothing.
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np
import torch
from common import Lines, fitted, machine, median_s, random_traces

from gne.bricks import EXPLORERS, VALUES
from gne.config import compose
from gne.planning import trajopt
from gne.planning.compiled import compiled_rollout, compiled_trajopt
from gne.systems import make_system

FULL = dict(n=100_000, L=20, decisions=20, ge_decisions=100, grad_steps=20_000, seed_N=1, seed_T=50,
            guide_steps=2_000, over=())
# a check of the script: the model's fit capped (model.max_steps), everything counted small
SMALL = dict(n=2_000, L=20, decisions=3, ge_decisions=10, grad_steps=1_000, seed_N=1, seed_T=10,
             guide_steps=1_000, over=("model.max_steps=200",))


def seed_seconds(device: str, n: int, L: int, N: int, T: int, threads: int,
                 over: tuple = ()) -> tuple[float, float]:
    """Wall and CPU seconds of one RSActor(n, L) seed of N episodes of T steps (+ the random
    one), run as ``python -m gne.run`` would be, into a throw-away store."""
    with tempfile.TemporaryDirectory() as store:
        cmd = [sys.executable, "-m", "gne.run", f"device={device}", "explorer=random",
               f"budget.n={n}", f"budget.L={L}", f"budget.N={N}", f"budget.T={T}",
               f"threads={threads}", f"tracking.uri=sqlite:///{store}/bench.db", *over]
        t0, c0 = time.perf_counter(), _children_cpu()
        out = subprocess.run(cmd, capture_output=True, text=True, env={**os.environ, "MUJOCO_GL": "disable"})
        wall, cpu = time.perf_counter() - t0, _children_cpu() - c0
    if out.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{out.stderr[-2000:]}")
    return wall, cpu


def _children_cpu() -> float:
    """CPU seconds (user + system) of the finished child processes so far."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def column(device: str, c: dict, threads: int) -> dict[str, float]:
    """The four figures on ``device`` with the counts ``c`` (FULL or SMALL)."""
    dev = torch.device(device)
    torch.manual_seed(0)
    rs_cfg = compose("env=acrobot", f"device={device}", *c["over"])
    ge_cfg = compose("env=acrobot", "explorer=heating", "value=bootstrap", f"device={device}", *c["over"])
    system = make_system(rs_cfg.env, rs_cfg.budget.T)
    traces = random_traces(system, rs_cfg.budget.T, 5)
    model, guide = fitted(ge_cfg, system, traces, device=dev, guide_steps=c["guide_steps"])
    states = torch.as_tensor(np.concatenate([t.obs for t in traces]), device=dev)
    k = [0]

    def state() -> torch.Tensor:
        k[0] = (k[0] + 1) % len(states)
        return states[k[0]]

    n, L = c["n"], c["L"]
    rs = EXPLORERS.make(rs_cfg.explorer, system.env.action_space, n)
    total = VALUES.make(rs_cfg.value)
    wall, cpu = median_s(lambda: trajopt(state(), model.step, system.reward, rs, n, L, total),
                         c["decisions"], device=dev)
    out = {"rs_ms": 1e3 * wall, "rs_cpu_ms": 1e3 * cpu}
    gn, gL = ge_cfg.budget.n, ge_cfg.budget.L
    he = EXPLORERS.make(ge_cfg.explorer, system.env.action_space, gn, guide)
    boot = VALUES.make(ge_cfg.value, guide=guide)
    wall, cpu = median_s(lambda: trajopt(state(), model.step, system.reward, he, gn, gL, boot),
                         c["ge_decisions"], device=dev)
    out["ge_ms"], out["ge_cpu_ms"] = 1e3 * wall, 1e3 * cpu
    roll = compiled_rollout(he, model.step, system.reward, boot, gn, gL, dev)  # planner.compile=true
    t0 = time.perf_counter()
    compiled_trajopt(roll, state())
    out["ge_compile_s"] = time.perf_counter() - t0
    wall, cpu = median_s(lambda: compiled_trajopt(roll, state()), c["ge_decisions"], device=dev)
    out["gec_ms"], out["gec_cpu_ms"] = 1e3 * wall, 1e3 * cpu
    guide.cfg = replace(guide.cfg, steps_per_episode=c["grad_steps"])  # past learning_starts now
    before = guide.agent._n_updates
    t0, c0 = time.perf_counter(), time.process_time()
    guide.learn(model, traces)
    if dev.type == "cuda":
        torch.cuda.synchronize()
    grads = guide.agent._n_updates - before
    out["grad_per_s"] = grads / (time.perf_counter() - t0)
    out["grad_per_cpu_s"] = grads / (time.process_time() - c0)
    wall, cpu = seed_seconds(device, n, L, c["seed_N"], c["seed_T"], threads, c["over"])
    out["seed_s"], out["seed_cpu_s"] = wall, cpu
    out["seed_s_per_step"] = wall / ((c["seed_N"] + 1) * c["seed_T"])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cpu-only", action="store_true", help="the CPU column alone, small counts")
    ap.add_argument("--devices", nargs="*", help="default: cpu, and cuda where there is one")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", help="also write the lines here")
    ap.add_argument("--plan", action="store_true", help="say the devices and counts, measure nothing")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    say, c = Lines(), SMALL if args.cpu_only else FULL
    cuda = torch.cuda.is_available()
    devices = args.devices or (["cpu"] if args.cpu_only or not cuda else ["cpu", "cuda"])
    say(f"torch {torch.__version__}, {machine()}, torch threads {args.threads}")
    if cuda:
        say(f"CUDA device: {torch.cuda.get_device_name(0)} (torch cuda {torch.version.cuda})")
    else:
        say(f"no CUDA device (torch {torch.__version__}, cuda {torch.version.cuda}): the CPU column only")
    if args.cpu_only:
        say("--cpu-only: small counts, a check of the script, not the figures of the defaults")
    say(f"columns: {', '.join(devices)}; counts: " + ", ".join(f"{k}={v}" for k, v in c.items()))
    if args.plan:
        return
    cols = {}
    for d in devices:
        t0 = time.perf_counter()
        cols[d] = column(d, c, args.threads)
        say(f"{d} column measured in {time.perf_counter() - t0:.0f} s (fits and guide training included)")
    n, L, gN, gT = c["n"], c["L"], c["seed_N"], c["seed_T"]
    rows = [
        (f"RS(n={n},L={L}) decision, ms (median of {c['decisions']})", "rs_ms", "{:.1f}"),
        (f"DQN(n=100,L=10)-Guide&Explore+bootstrap decision, ms (median of {c['ge_decisions']})",
         "ge_ms", "{:.2f}"),
        ("  the same compiled (planner.compile=true; CUDA graphs on a GPU), ms", "gec_ms", "{:.2f}"),
        ("  its compile (the first decision), s", "ge_compile_s", "{:.1f}"),
        (f"guide gradient steps / s ({c['grad_steps']} env steps)", "grad_per_s", "{:.0f}"),
        (f"RSActor(n={n},L={L}) seed, N={gN} T={gT} (+ random episode), s", "seed_s", "{:.1f}"),
        ("  that seed per real step, s", "seed_s_per_step", "{:.3f}"),
        # CPU time of this process (of the seed's), which other jobs on the machine do not inflate
        ("RS decision, CPU ms", "rs_cpu_ms", "{:.1f}"),
        ("Guide&Explore decision, CPU ms", "ge_cpu_ms", "{:.2f}"),
        ("  compiled, CPU ms", "gec_cpu_ms", "{:.2f}"),
        ("guide gradient steps / CPU s", "grad_per_cpu_s", "{:.0f}"),
        ("RSActor seed, CPU s", "seed_cpu_s", "{:.1f}"),
    ]
    say(f"{'':72s}" + "".join(f"{d:>12s}" for d in devices))
    for label, key, fmt in rows:
        say(f"{label:72s}" + "".join(f"{fmt.format(cols[d][key]):>12s}" for d in devices))
    say.write(args.out)


if __name__ == "__main__":
    main()
