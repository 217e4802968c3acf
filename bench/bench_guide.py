"""Guide training throughput: SB3 DQN on the model VecEnv under several schedules.

    .venv/bin/python bench/bench_guide.py [--steps 20000] [--threads 1]

The model is conf/model/acrobot.yaml fitted on 5 random Acrobot episodes. Prints model
env-steps/s, gradient steps/s and the projected guide time per seed at N = 100 episodes for
each schedule (the paper's Table 3 setting included).
"""
from __future__ import annotations

import argparse
import time
from dataclasses import asdict, replace

import torch
from common import random_traces

from gne.bricks import MODELS
from gne.config import compose
from gne.guides import DQNGuide
from gne.systems import make_system

SCHEDULES = {
    # name: overrides of conf/guide/dqn.yaml (our default: 16 envs, train_freq 1, 1 gradient
    # step of batch 256 per VecEnv step, MLP(128,128))
    "paper: Table 3 (1 env, tf 4, gs 10, MLP(256,256), batch 128)": dict(
        n_envs=1, train_freq=4, gradient_steps=10, buffer_size=10000, net_arch=[256, 256],
        batch_size=128),
    "default (conf/guide/dqn.yaml)": dict(),
    "default with MLP(256,256)": dict(net_arch=[256, 256]),
    "default with batch 128": dict(batch_size=128),
    "default with 64 envs, gs 4": dict(n_envs=64, gradient_steps=4),
    "default with 1 env, tf 4": dict(n_envs=1, train_freq=4),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=20000)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--paper-steps", type=int, default=100_000, help="model steps per episode, paper")
    ap.add_argument("--only", nargs="*", help="schedules whose name contains one of these")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cfg0 = compose("env=acrobot", "guide=dqn")
    system = make_system(cfg0.env, 200)
    traces = random_traces(system, 200, 5)
    torch.manual_seed(0)
    model = MODELS.make(cfg0.model, system)  # conf/model/acrobot.yaml, the loop's model
    model.fit(traces)
    base = asdict(cfg0.guide)
    print(f"threads={args.threads}, {args.steps} model steps per measurement")
    print(f"{'schedule':62s} {'env-steps/s':>11s} {'grad-steps/s':>12s} {'grad/step':>9s} {'h/seed':>7s}")
    only = [k for k in SCHEDULES if not args.only or any(o in k for o in args.only)]
    for name in only:
        over = SCHEDULES[name]
        cfg = replace(cfg0.guide, **{**over, "steps_per_episode": args.steps, "learning_starts": 1000})
        guide = DQNGuide(cfg, system, seed=0)
        t0 = time.perf_counter()
        guide.learn(model, traces)
        dt = time.perf_counter() - t0
        grads = guide.agent._n_updates
        per_episode = base["steps_per_episode"] if not name.startswith("paper") else args.paper_steps
        hours = per_episode * args.episodes / (args.steps / dt) / 3600
        print(f"{name:62s} {args.steps / dt:11.0f} {grads / dt:12.0f} {grads / args.steps:9.3f} {hours:7.2f}")
    print(f"h/seed: guide training alone for {args.episodes} episodes of {base['steps_per_episode']} "
          f"model steps (paper: {args.paper_steps})")


if __name__ == "__main__":
    main()
