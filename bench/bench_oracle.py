"""Planning on the true dynamics (model=oracle): simulator throughput and decision times.

    MUJOCO_GL=disable .venv/bin/python bench/bench_oracle.py [--threads 1] [--reps 5] [--grid]

1. Throughput of each system's batched oracle (simulated steps/s) at n = 1 000 .. 100 000
   against the single-env step rate of the real env (gymnasium Acrobot-v1 / gne's dm_control
   CartpoleSwingupEnv), measured in the same run.
2. Decision time per real step: RS on the true dynamics of each system at (n=1 000, L=20),
   CEM (n=500, L=20, 5 iterations) on the Cartpole oracle.
3. ``--grid``: RS / CEM decision times over the Fig. 9 / Fig. 10 grids (cells up to a few
   seconds per decision), the CPU-minute estimates in experiments/fig9.py and fig10.py.

RS is the package's TRAJOPT over π0 scored by the total reward (planner=rs, explorer=random,
value=total), CEM its CEMPlanner. Medians over ``--reps`` calls after a warm-up; CPU time is
this process's (the MuJoCo rollout pool at 0 threads runs on this process's thread).
"""
from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from common import machine, median_s

from gne.explorers import Pi0
from gne.planning import trajopt
from gne.planning.cem import CEMConfig, CEMPlanner
from gne.planning.values import TotalConfig, TotalReward
from gne.systems import acrobot, cartpole
from gne.systems.cartpole import CartpoleSwingupEnv


def single_env_rate(env, actions, steps: int) -> tuple[float, float]:
    """Real env steps per (wall, CPU) second, one env, one step at a time."""
    env.reset(seed=0)
    t0, c0 = time.perf_counter(), time.process_time()
    for i in range(steps):
        env.step(actions[i % len(actions)])
    return steps / (time.perf_counter() - t0), steps / (time.process_time() - c0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--grid", action="store_true", help="also time the Fig. 9 / 10 grid cells")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)
    total = TotalReward(TotalConfig())
    rng = np.random.default_rng(0)
    print(f"torch threads={args.threads} (MuJoCo rollout pool: the same), {machine()}")

    # states visited by random play, so the physics is in its usual regime
    acro_env = gym.make("Acrobot-v1")
    cp_env = CartpoleSwingupEnv()
    systems = {
        "acrobot": dict(env=acro_env, dyn=acrobot.dynamics, reward=acrobot.reward,
                        space=acro_env.action_space, acts=list(rng.integers(0, 3, 1000))),
        "cartpole": dict(env=cp_env, dyn=cartpole.dynamics, reward=cartpole.reward,
                         space=cp_env.action_space,
                         acts=list(rng.uniform(-1, 1, (1000, 1)).astype(np.float32))),
    }
    for name, S in systems.items():
        env, obs = S["env"], [S["env"].reset(seed=1)[0]]
        for a in S["acts"][:300]:
            obs.append(env.step(a)[0])
        S["states"] = torch.as_tensor(np.stack(obs))

    def batch(S, n):
        idx = torch.randint(len(S["states"]), (n,))
        if isinstance(S["space"], gym.spaces.Discrete):
            return S["states"][idx], torch.randint(3, (n,))
        return S["states"][idx], torch.rand(n, 1) * 2 - 1

    print("\n1. simulated steps per second (wall; CPU: per CPU-second of this process)")
    print(f"{'system':9s} {'what':36s} {'n':>6s} {'ms/call':>8s} {'steps/s':>9s} "
          f"{'x single':>8s} {'CPU st/s':>9s} {'x single':>8s}")
    for name, S in systems.items():
        single, single_cpu = single_env_rate(S["env"], S["acts"], 3000)
        label = "gymnasium Acrobot-v1 .step" if name == "acrobot" else "CartpoleSwingupEnv .step (dm_control)"
        print(f"{name:9s} {label:36s} {1:6d} {1e3 / single:8.3f} {single:9.0f} {1.0:8.1f} "
              f"{single_cpu:9.0f} {1.0:8.1f}")
        for n in (1, 1_000, 10_000, 100_000):
            obs, act = batch(S, n)
            t, c = median_s(lambda: S["dyn"](obs, act), args.reps)
            print(f"{name:9s} {'oracle dynamics (batched)':36s} {n:6d} {1e3 * t:8.3f} {n / t:9.0f} "
                  f"{n / t / single:8.1f} {n / c:9.0f} {n / c / single_cpu:8.1f}")

    def state(S):
        return S["states"][int(torch.randint(len(S["states"]), ()))]

    def reps_for(steps):  # big cells: fewer repetitions, no warm-up (they are seconds long)
        return (args.reps, True) if steps <= 20_000 else (max(1, min(3, 200_000 // steps)), False)

    def rs_ms(S, n, L):
        pi0 = Pi0(S["space"])
        t, c = median_s(lambda: trajopt(state(S), S["dyn"], S["reward"], pi0, n, L, total), *reps_for(n * L))
        return f"{1e3 * t:10.1f} {1e3 * c:10.1f}"

    def cem_ms(S, n, L, it):
        cem = CEMPlanner(CEMConfig(iterations=it), n, L, None, S["space"])
        t, c = median_s(lambda: cem.plan(state(S), S["dyn"], S["reward"], total),
                        *reps_for(it * n * L))
        return f"{1e3 * t:10.1f} {1e3 * c:10.1f}"

    print("\n2. decision time per real step (planning on the true dynamics)")
    print(f"{'system':10s} {'planner':28s} {'wall ms':>10s} {'CPU ms':>10s} {'model steps':>12s}")
    for name, S in systems.items():
        print(f"{name:10s} {'RSActor(n=1000,L=20)':28s} {rs_ms(S, 1000, 20)} {20_000:12d}")
    for name in ("cartpole", "acrobot"):
        S = systems[name]
        print(f"{name:10s} {'CEMActor(n=500,L=20,i=5)':28s} {cem_ms(S, 500, 20, 5)} {5 * 500 * 20:12d}")

    if args.grid:
        print("\n3. grid cells, ms/decision (Fig. 9: Acrobot RS; Fig. 10: Cartpole RS and CEM i=5)")
        print(f"{'system':10s} {'planner':8s} {'n':>7s} {'L':>4s} {'wall ms':>10s} {'CPU ms':>10s}")
        S = systems["acrobot"]
        for L in (1, 5, 10, 20):
            for n in (10, 100, 1_000, 10_000, 100_000):
                print(f"{'acrobot':10s} {'RS':8s} {n:7d} {L:4d} {rs_ms(S, n, L)}")
        S = systems["cartpole"]
        for L in (10, 20, 50, 100, 200):
            for n in (100, 1_000, 10_000):
                if n * L > 200_000:
                    continue  # >= 2 s/decision on this CPU: extrapolated linearly in n·L
                print(f"{'cartpole':10s} {'RS':8s} {n:7d} {L:4d} {rs_ms(S, n, L)}")
                if n * L * 5 <= 200_000:
                    print(f"{'cartpole':10s} {'CEM':8s} {n:7d} {L:4d} {cem_ms(S, n, L, 5)}")
    cp_env.close()


if __name__ == "__main__":
    main()
