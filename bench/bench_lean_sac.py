"""Gradient steps per CPU second of LeanSAC (gne/guides/sb3_lean_sac.py) against SB3 SAC.

    nice -n 10 .venv/bin/python bench/bench_lean_sac.py [--rounds 5] [--chunk 200] [--fused]

Both agents are built with conf/guide/sac.yaml's SB3 knobs (MLP(128, 128), batch 128,
learning rate, τ, γ, α "auto", target_update_interval) on gymnasium Pendulum-v1 (3-d
observations, 1-d action, like the Cartpole model's 4 + 1), their replay buffers filled by
``learning_starts`` uniform steps of ``learn``. Then, in one process on one torch thread,
the agents alternate (round-robin, ``--rounds`` rounds): ``train()`` alone (``--chunk``
gradient steps in calls of ``gradient_steps`` each), then ``learn()`` (collection and
training as the guide runs it: ``train_freq`` env steps, then ``gradient_steps`` steps).
Times are CPU seconds of this process (``time.process_time``), so other jobs on the machine
count only through cache and memory contention. Prints each agent's median gradient steps
per CPU second and the ratio LeanSAC / SB3; ``--fused`` adds LeanSAC with fused Adam.
"""
from __future__ import annotations

import argparse
import statistics
import time

import gymnasium as gym
import torch
from stable_baselines3 import SAC

from gne.config import compose
from gne.guides.sac import ent_coef_value
from gne.guides.sb3_lean_sac import LeanSAC


def build(cls, cfg, fused: bool | None):
    """An agent of ``cls`` with the guide config's SB3 knobs on Pendulum-v1, buffer filled."""
    extra = {} if fused is None else {"fused_adam": fused}
    agent = cls("MlpPolicy", gym.make("Pendulum-v1"), learning_rate=cfg.learning_rate,
                buffer_size=cfg.buffer_size, learning_starts=cfg.learning_starts,
                batch_size=cfg.batch_size, tau=cfg.tau, gamma=cfg.gamma, train_freq=cfg.train_freq,
                gradient_steps=cfg.gradient_steps, target_update_interval=cfg.target_update_interval,
                ent_coef=ent_coef_value(cfg.ent_coef), policy_kwargs={"net_arch": list(cfg.net_arch)},
                seed=0, device="cpu", verbose=0, **extra)
    agent.learn(cfg.learning_starts)
    return agent


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--chunk", type=int, default=200, help="gradient steps per agent and round")
    ap.add_argument("--fused", action="store_true", help="also LeanSAC with fused Adam")
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg = compose("env=cartpole", "guide=sac").guide
    agents = {"SB3 SAC": build(SAC, cfg, None), "LeanSAC": build(LeanSAC, cfg, False)}
    if args.fused:
        agents["LeanSAC fused"] = build(LeanSAC, cfg, True)
    calls = max(args.chunk // cfg.gradient_steps, 1)
    rates: dict[str, dict[str, list[float]]] = {k: {"train": [], "learn": []} for k in agents}
    cpu = {k: 0.0 for k in agents}
    for _ in range(args.rounds):
        for name, agent in agents.items():
            c0 = time.process_time()
            for _ in range(calls):
                agent.train(cfg.gradient_steps, cfg.batch_size)
            dt = time.process_time() - c0
            rates[name]["train"].append(calls * cfg.gradient_steps / dt)
            n0, c0 = agent._n_updates, time.process_time()
            agent.learn(calls * cfg.train_freq, reset_num_timesteps=False)
            dl = time.process_time() - c0
            rates[name]["learn"].append((agent._n_updates - n0) / dl)
            cpu[name] += dt + dl
    print(f"torch {torch.__version__}, 1 thread; conf/guide/sac.yaml: MLP{tuple(cfg.net_arch)}, "
          f"batch {cfg.batch_size}, {cfg.gradient_steps} gradient steps per {cfg.train_freq} env "
          f"steps; {args.rounds} rounds of {calls * cfg.gradient_steps} gradient steps per part")
    base = {part: statistics.median(rates["SB3 SAC"][part]) for part in ("train", "learn")}
    for name in agents:
        med = {part: statistics.median(rates[name][part]) for part in ("train", "learn")}
        print(f"{name:14s} train(): {med['train']:6.0f} grad steps/CPU s ({med['train'] / base['train']:.2f}x)"
              f"   learn(): {med['learn']:6.0f} ({med['learn'] / base['learn']:.2f}x)"
              f"   CPU {cpu[name]:.1f} s")


if __name__ == "__main__":
    main()
