"""SAC guide training throughput on a DARMDN Cartpole model, and SBX against SB3 SAC.

    .venv/bin/python bench/bench_sac.py [--measure 4000] [--threads 1] [--only default paper]
    .venv/bin/python bench/bench_sac.py --sbx [--sbx-python PYTHON]
    .venv/bin/python bench/bench_sac.py --pendulum     # does the default schedule learn?

Part 1 trains ``SACGuide`` (gne/guides/sac.py) on the paper's Cartpole model
(conf/model/cartpole.yaml: DARMDN(1), 1×128, fitted on 5 random swing-up traces) under each
schedule (conf/guide/sac.yaml, conf/guide/sac_paper.yaml, variations of the first), and
prints model env-steps/s, gradient steps/s, seconds per episode and hours of guide training
per seed at N = 35 episodes. Schedules whose episode is longer than ``--measure`` model
steps are measured on that many (the second of two such episodes of one SAC, so past its
warm-up) and extrapolated linearly; the default (conf/guide/sac.yaml) is measured on two
whole consecutive episodes (the second continues the first's SAC). Seconds are CPU seconds
of this process (``time.process_time``) next to wall seconds: where other jobs share the
machine, CPU time is the better estimate of what one free core would take.

Part 2 (``--sbx``) runs SB3 SAC and SBX SAC (JAX) in one process of a Python that has gne
with its ``sbx`` extra (``pip install -e '.[sbx]'``: it leaves torch and SB3 as they are;
``--sbx-python``, default this one), on gymnasium Pendulum-v1 at Table 5's settings, then SB3
DQN, the project's LeanDQN (gne/guides/sb3_fast.py, SB3's Adam) and SBX DQN on Acrobot-v1 at
Table 3's and at conf/guide/dqn.yaml's settings (one env), and prints gradient steps/s of
each and the ratios.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from dataclasses import replace

import numpy as np
import torch
from common import machine, random_traces

from gne.bricks import MODELS
from gne.config import compose
from gne.guides.sac import SACConfig, SACGuide
from gne.guides.sb3_fast import LeanDQN
from gne.seeds import seed_everything
from gne.systems import make_system
from gne.traces import rollout

LOADED = "CPU seconds are this process's own, wall seconds include any other jobs on the machine"

# one SB3/SBX settings set for part 2: Table 5 (learning_starts: SB3's default)
TABLE5 = dict(learning_rate=5e-4, buffer_size=1_000_000, learning_starts=100, batch_size=128,
              tau=0.1, gamma=1.0, train_freq=10, gradient_steps=20)
SBX_SETTINGS = (([256, 256], 128), ([128, 128], 128))  # Table 5's; conf/guide/sac.yaml's
# DQN: Table 3's schedule; conf/guide/dqn.yaml's (on one env: a gradient step per env step)
TABLE3 = dict(learning_rate=1e-3, buffer_size=10_000, learning_starts=1000, batch_size=128,
              tau=0.5, gamma=0.99, train_freq=4, gradient_steps=10, target_update_interval=1000,
              exploration_fraction=0.1, exploration_final_eps=0.01)
DQN_SETTINGS = {"Table 3, MLP(256, 256)": (TABLE3, [256, 256]),
                "dqn.yaml, MLP(128, 128)": ({**TABLE3, "batch_size": 256, "buffer_size": 100_000,
                                             "train_freq": 1, "gradient_steps": 1}, [128, 128])}


# -- part 2, run in a Python with gne[sbx] ------------------------------------------------------

def timed_learn(agent, warm_up: int, steps: int) -> dict:
    """``warm_up`` steps of ``agent.learn`` (the buffer filled, JAX's jit done), then ``steps``
    more, timed: their env steps, gradient steps, CPU and wall seconds, and the warm-up's CPU."""
    c0 = time.process_time()
    agent.learn(warm_up)
    warm = time.process_time() - c0
    n0, t0 = agent._n_updates, agent.num_timesteps
    c0, w0 = time.process_time(), time.perf_counter()
    agent.learn(steps, reset_num_timesteps=False)
    return dict(env_steps=agent.num_timesteps - t0, grads=int(agent._n_updates - n0),
                cpu=time.process_time() - c0, wall=time.perf_counter() - w0, warmup_cpu=warm)


def sbx_worker(steps: int, threads: int) -> None:
    """SB3 SAC vs SBX SAC on Pendulum-v1, same settings, both pinned to ``threads`` cores."""
    import gymnasium as gym
    import jax
    import sbx
    import stable_baselines3 as sb3

    torch.set_num_threads(threads)
    out = {"versions": {"sbx": sbx.__version__, "jax": jax.__version__,
                        "stable_baselines3": sb3.__version__, "torch": torch.__version__}}
    for net, batch in SBX_SETTINGS:
        for name, cls in (("SB3", sb3.SAC), ("SBX", sbx.SAC)):
            env = gym.make("Pendulum-v1")
            kwargs = {**TABLE5, "batch_size": batch}
            if name == "SB3":  # SBX has no target_update_interval: it updates the target every step
                kwargs["target_update_interval"] = 1000
            agent = cls("MlpPolicy", env, policy_kwargs={"net_arch": net}, seed=0, verbose=0, **kwargs)
            out[f"{name} MLP{tuple(net)} batch {batch}"] = timed_learn(
                agent, TABLE5["learning_starts"] + 2 * TABLE5["train_freq"], steps)
    for label, (kw, net) in DQN_SETTINGS.items():
        for name, cls, extra in (("SB3 DQN", sb3.DQN, {}), ("LeanDQN", LeanDQN, {"fused_adam": False}),
                                 ("SBX DQN", sbx.DQN, {})):
            # SBX's DQN has no tau (hard target copies)
            args = {k: v for k, v in kw.items() if not (name == "SBX DQN" and k == "tau")}
            agent = cls("MlpPolicy", gym.make("Acrobot-v1"), policy_kwargs={"net_arch": net},
                        seed=0, verbose=0, **args, **extra)
            out[f"{name} {label}"] = timed_learn(agent, kw["learning_starts"] + 4 * kw["train_freq"], steps)
    print(json.dumps(out))


def run_sbx(python: str, steps: int, threads: int) -> None:
    if subprocess.run([python, "-c", "import gne, jax, sbx"], capture_output=True, check=False).returncode:
        print(f"{python} lacks gne, sbx or jax: `{python} -m pip install -e '.[sbx]'` in this "
              f"checkout (sbx-rl and jax, leaving torch and SB3 as they are)")
        return
    env = dict(os.environ, XLA_FLAGS="--xla_cpu_multi_thread_eigen=false "
               "intra_op_parallelism_threads=1", OMP_NUM_THREADS=str(threads),
               JAX_PLATFORMS="cpu")
    res = subprocess.run([python, __file__, "--sbx-worker", "--sbx-steps", str(steps),
                          "--threads", str(threads)], env=env, capture_output=True, text=True,
                         check=False)
    if res.returncode != 0:
        print(res.stderr[-3000:])
        raise SystemExit(res.returncode)
    out = json.loads(res.stdout.strip().splitlines()[-1])
    print(f"\nSB3 SAC vs SBX SAC on Pendulum-v1 at Table 5's settings (train_freq 10, gradient_steps "
          f"20, lr 5e-4, tau 0.1), {steps} env steps after a warm-up, threads={threads}")
    print("versions:", ", ".join(f"{k} {v}" for k, v in out.pop("versions").items()))
    print(f"{'':28s} {'grad-steps/s cpu':>16s} {'(wall)':>7s} {'warm-up/jit s cpu':>17s}")
    for key, r in out.items():
        print(f"{key:28s} {r['grads'] / r['cpu']:16.0f} {r['grads'] / r['wall']:7.0f} {r['warmup_cpu']:17.1f}")
    def ratio(a: dict, b: dict, key: str) -> float:
        return (b["grads"] / b[key]) / (a["grads"] / a[key])

    for net, batch in SBX_SETTINGS:
        a, b = (out[f"{x} MLP{tuple(net)} batch {batch}"] for x in ("SB3", "SBX"))
        print(f"SAC, SBX / SB3 gradient steps/s, MLP{tuple(net)} batch {batch}: "
              f"{ratio(a, b, 'cpu'):.1f}x cpu, {ratio(a, b, 'wall'):.1f}x wall")
    for label in DQN_SETTINGS:
        a, lean, b = (out[f"{x} {label}"] for x in ("SB3 DQN", "LeanDQN", "SBX DQN"))
        print(f"DQN on Acrobot-v1, {label}: LeanDQN / SB3 {ratio(a, lean, 'cpu'):.1f}x cpu, "
              f"SBX / SB3 {ratio(a, b, 'cpu'):.1f}x cpu ({ratio(a, b, 'wall'):.1f}x wall)")
    print(LOADED)


# -- part 1: SACGuide on a DARMDN Cartpole model ----------------------------------------------

def pendulum_step(obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """gymnasium Pendulum-v1's dynamics, batched in torch (g=10, m=l=1, dt=0.05)."""
    th, thdot = torch.atan2(obs[:, 1], obs[:, 0]), obs[:, 2]
    u = act.reshape(len(act)).to(obs.dtype).clamp(-2.0, 2.0)
    thdot = (thdot + (15.0 * torch.sin(th) + 3.0 * u) * 0.05).clamp(-8.0, 8.0)
    th = th + thdot * 0.05
    return torch.stack([torch.cos(th), torch.sin(th), thdot], -1)


def pendulum_reward(obs, act, next_obs):
    """Pendulum-v1's reward, −(θ² + 0.1·θ̇² + 0.001·u²) at the state the action is taken in."""
    th = torch.atan2(obs[..., 1], obs[..., 0])
    u = act[..., 0].to(obs.dtype).clamp(-2.0, 2.0)
    return -(th * th + 0.1 * obs[..., 2] ** 2 + 0.001 * u * u)


class PendulumModel:
    """The true dynamics as the model: isolates the guide's MBPO training from model error."""

    def step(self, obs, act):
        return pendulum_step(obs, act)


def check_pendulum(args) -> None:
    """Does the default schedule learn a real control task through the whole MBPO path
    (ModelVecEnv rollouts from real states, real transitions, a SAC continued across
    episodes, act() on the real env)? Pendulum-v1 with its true dynamics as the model."""
    import gymnasium as gym

    from gne.systems import System

    system = System(env=gym.make("Pendulum-v1", max_episode_steps=201), reward=pendulum_reward,
                    name="pendulum")
    rng = np.random.default_rng(0)
    traces = [rollout(lambda s: (rng.uniform(-2, 2, size=1).astype(np.float32), {}), system, 200, seed=0)]
    cfg = replace(compose("env=cartpole", "guide=sac").guide, steps_per_episode=args.pendulum_steps)
    guide = SACGuide(cfg, system, seed=0)
    print(f"\nPendulum-v1, true dynamics as the model, conf/guide/sac.yaml with "
          f"steps_per_episode={cfg.steps_per_episode}; random policy: "
          f"{traces[0].mean_reward:.2f} per step")
    greedy = lambda s: (guide.act(torch.as_tensor(s)[None])[0].numpy(), {})  # noqa: E731
    for episode in range(args.pendulum_episodes):
        seed_everything(episode)
        c0 = time.process_time()
        st = guide.learn(PendulumModel(), traces)
        traces.append(rollout(greedy, system, 200, seed=100 + episode))  # a live test
        print(f"episode {episode + 1}: {st['guide_gradient_steps']:.0f} gradient steps, "
              f"{time.process_time() - c0:.1f} s cpu; greedy guide on the real env: "
              f"{traces[-1].mean_reward:.2f} per step (a swung-up, balanced pendulum: about -0.5 to -1)")


def schedules(cartpole) -> dict[str, SACConfig]:
    """The schedules measured, by name; ``cartpole`` the composed Cartpole run config."""
    default, paper = cartpole.guide, compose("env=cartpole", "guide=sac_paper").guide
    return {
        "paper: Table 5, 250k steps, 1 env, from scratch": paper,
        "default (conf/guide/sac.yaml)": default,
        "default, Table 5's MLP(256,256)": replace(default, net_arch=[256, 256]),
        "default, batch 256": replace(default, batch_size=256),
        # the same gradient steps per model step, one env per model forward
        "default, 1 env (train_freq x50)": replace(default, n_envs=1,
                                                   train_freq=default.train_freq * default.n_envs),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--measure", type=int, default=4000,
                    help="model steps measured for schedules with longer episodes")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--episodes", type=int, default=35, help="N, for hours per seed")
    ap.add_argument("--only", nargs="*", help="schedules whose name contains one of these")
    ap.add_argument("--sbx", action="store_true", help="also run part 2 (SBX vs SB3)")
    ap.add_argument("--sbx-only", action="store_true", help="run only part 2")
    ap.add_argument("--sbx-python", default=sys.executable, help="a Python with gne[sbx] (default: this one)")
    ap.add_argument("--sbx-steps", type=int, default=1000,
                    help="env steps timed per agent (Pendulum for SAC, Acrobot for DQN)")
    ap.add_argument("--sbx-worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--pendulum", action="store_true",
                    help="only check that the default schedule learns Pendulum-v1 (true model)")
    ap.add_argument("--pendulum-episodes", type=int, default=3)
    ap.add_argument("--pendulum-steps", type=int, default=50_000)
    args = ap.parse_args()
    if args.sbx_worker:
        return sbx_worker(args.sbx_steps, args.threads)
    if args.pendulum:
        torch.set_num_threads(args.threads)
        return check_pendulum(args)
    if not args.sbx_only:
        bench_guide(args)
    if args.sbx or args.sbx_only:
        run_sbx(args.sbx_python, args.sbx_steps, args.threads)


def bench_guide(args) -> None:
    torch.set_num_threads(args.threads)
    cartpole = compose("env=cartpole", "guide=sac")
    system = make_system(cartpole.env, 1000)
    c0 = time.process_time()
    traces = random_traces(system, 1000, 5)
    seed_everything(0)
    model = MODELS.make(cartpole.model, system)
    fit = model.fit(traces)
    print(f"{machine()}; threads={args.threads}; "
          f"model: conf/model/cartpole.yaml ({cartpole.model.kind.upper()}({cartpole.model.K}) "
          f"{list(cartpole.model.hidden)}) fitted on 5 random Cartpole traces (5000 transitions, "
          f"{fit['fit_epochs']} epochs, valid nll {fit['valid_nll']:.2f}), {time.process_time() - c0:.1f} s cpu")
    SACGuide.sb3(replace(cartpole.guide, buffer_size=1000), system.env, seed=0)  # one-off imports (torch._dynamo)

    print(f"{'schedule':50s} {'env-steps/s':>11s} {'grad-steps/s':>12s} {'grad/step':>9s} "
          f"{'s/episode':>9s} {'(wall)':>7s} {'h/seed':>7s}")
    picked = {k: v for k, v in schedules(cartpole).items() if not args.only or any(o in k for o in args.only)}
    for name, cfg in picked.items():
        whole = name.startswith("default (")
        if whole:  # two whole episodes, the second continuing the first's SAC when it does
            guide, sizes = SACGuide(cfg, system, seed=0), [cfg.steps_per_episode] * 2
        else:  # steady state: a continued SAC's second short episode, past the warm-up
            short = replace(cfg, from_scratch=False)
            warm = cfg.learning_starts + 2 * cfg.train_freq * cfg.n_envs  # and two training calls
            guide, sizes = SACGuide(short, system, seed=0), [warm, args.measure]
        rows = []
        for episode, size in enumerate(sizes):
            guide.cfg.steps_per_episode = size
            seed_everything(episode)
            c0, w0 = time.process_time(), time.perf_counter()
            st = guide.learn(model, traces)
            rows.append((time.process_time() - c0, time.perf_counter() - w0, st))
        cpu, wall, st = rows[-1]  # the continued episode when there are two
        steps, grads = st["guide_model_steps"], st["guide_gradient_steps"]
        scale = cfg.steps_per_episode / steps
        ep_cpu, ep_wall = cpu * scale, wall * scale
        print(f"{name:50s} {steps / cpu:11.0f} {grads / cpu:12.0f} {grads / steps:9.3f} "
              f"{ep_cpu:9.1f} {ep_wall:7.1f} {ep_cpu * args.episodes / 3600:7.2f}"
              + ("" if whole else f"   (measured {int(steps)} steps)"))
        if whole:
            print(f"{'':50s} first episode {rows[0][0]:.1f} s cpu / {rows[0][1]:.1f} s wall; "
                  f"model reward {rows[0][2]['guide_model_reward']:.3f} -> {st['guide_model_reward']:.3f}, "
                  f"α {st['guide_ent_coef']:.3f}")
    # the guide at decision time: heating reads dist(obs) once per rollout step (n rows),
    # bootstrap reads value once per decision
    n, L = 500, 20
    obs = torch.as_tensor(traces[0].obs[:n])
    seen = set()
    for sched in picked.values():
        arch = tuple(sched.net_arch)
        if arch in seen:
            continue
        seen.add(arch)
        guide = SACGuide(replace(sched, steps_per_episode=200), system, seed=0)
        guide.learn(model, traces)
        c0 = time.process_time()
        for _ in range(50):
            for _ in range(L):
                guide.dist(obs)
            guide.value(obs)
        per = (time.process_time() - c0) / 50
        print(f"decision-time guide cost, MLP{arch}, n={n}, L={L} (L dist + 1 value per decision): "
              f"{per * 1e3:.1f} ms cpu per decision, {per * 1000:.1f} s per episode of T=1000")
    print(f"s/episode and h/seed: CPU seconds of guide training alone, N={args.episodes}; {LOADED}")


if __name__ == "__main__":
    main()
