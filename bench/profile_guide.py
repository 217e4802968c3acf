"""Where a DQN guide's training step goes, and what LeanDQN (gne/guides/sb3_fast.py) saves.

    nice -n 5 .venv/bin/python bench/profile_guide.py [--repeats 3] [--out FILE]

Setup as the loop has it: a DMDN(1) model fitted on 5 random Acrobot episodes, the
``ModelVecEnv`` around it, SB3 DQN with the knobs of conf/guide/dqn.yaml (our default: 16
envs, 1 gradient step of batch 256 per VecEnv step, MLP(128,128)) and conf/guide/dqn_paper.yaml
(Table 3: 1 env, 10 gradient steps of batch 128 every 4 steps, MLP(256,256)). Each
measurement first fills the buffer (``learning_starts``), then times a ``learn`` call in
which every VecEnv step is followed by training.

All times are CPU time of this (single) thread, ``time.thread_time``: on a machine shared with
other jobs wall time measures them too.

1. Breakdown: CPU ms per gradient step by component, from timers wrapped around SB3's
   pieces (self time: a component's time excludes the components timed inside it).
2. cProfile of SB3 DQN's ``learn`` (default schedule), top functions by own time.
3. Speed: gradient steps per CPU second of SB3 DQN, LeanDQN with SB3's Adam, LeanDQN (fused
   Adam), three agents alive in one process on the same model, timed round-robin in short
   chunks (``learn`` end to end, and ``train`` alone on the filled buffer); medians over
   the rounds of steps/s and of the per-round ratios.
4. Equivalence: Q-values after the same ``learn`` from the same seed, one run after the
   other (SB3 seeds the global RNGs when an agent is built).
"""
from __future__ import annotations

import argparse
import copy
import cProfile
import dataclasses
import platform
import pstats
import statistics
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch
from common import Lines, machine, random_traces
from stable_baselines3 import DQN

from gne.bricks import MODELS
from gne.config import compose
from gne.guides.sb3_fast import LeanDQN
from gne.models.model_env import ModelVecEnv
from gne.systems import make_system

DQN_KEYS = ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma",
            "train_freq", "gradient_steps", "target_update_interval", "exploration_fraction",
            "exploration_final_eps")
SCHEDULES = {"default": "guide=dqn", "paper": "guide=dqn_paper"}
# model steps of the single learn in sections 2 and 4 (after the buffer is filled): ~1000
# gradient steps for the default, ~2500 for the paper's schedule
TIMED_STEPS = {"default": 16_000, "paper": 1_000}
AGENTS = {"SB3 DQN": (DQN, {}), "LeanDQN, SB3 Adam": (LeanDQN, {"fused_adam": False}),
          "LeanDQN": (LeanDQN, {})}


def load_schedule(name: str) -> dict:
    """The knobs of a DQN guide schedule as ``python -m gne.run env=acrobot <schedule>`` has them."""
    return dataclasses.asdict(compose("env=acrobot", SCHEDULES[name]).guide)


class Setup:
    def __init__(self):
        cfg = compose("env=acrobot")
        self.system = make_system(cfg.env, 200)
        self.traces = random_traces(self.system, 200, 5)
        torch.manual_seed(0)
        self.model = MODELS.make(cfg.model, self.system)  # conf/model/acrobot.yaml
        self.model.fit(self.traces)
        self.starts = np.concatenate([tr.obs for tr in self.traces])

    def env(self, sched: dict, seed: int = 0) -> ModelVecEnv:
        sp = self.system.env
        return ModelVecEnv(self.model.step, self.system.reward, self.starts, sched["n_envs"],
                           sched["horizon"], copy.deepcopy(sp.observation_space),
                           copy.deepcopy(sp.action_space), seed=seed)

    def agent(self, cls, extra: dict, sched: dict, seed: int = 0):
        kw = {k: sched[k] for k in DQN_KEYS}
        return cls("MlpPolicy", self.env(sched, seed), **kw, **extra,
                   policy_kwargs={"net_arch": list(sched["net_arch"])}, seed=seed, device="cpu",
                   verbose=0)


def warm(agent, sched: dict) -> None:
    """Fill the buffer to learning_starts (+ one VecEnv step), so that every later step trains."""
    agent.learn(sched["learning_starts"] + sched["n_envs"], progress_bar=False)


CLOCK = time.thread_time  # CPU time of this thread


def timed_learn(agent, steps: int) -> tuple[float, int]:
    n0, t0 = agent._n_updates, CLOCK()
    agent.learn(steps, reset_num_timesteps=False, progress_bar=False)
    return CLOCK() - t0, agent._n_updates - n0


def timed_train(agent, sched: dict, grad_steps: int) -> float:
    t0 = CLOCK()
    agent.train(gradient_steps=grad_steps, batch_size=sched["batch_size"])
    return CLOCK() - t0


# -- 1. breakdown: timers around SB3's pieces -------------------------------------------------
class Clock:
    """Self-time accumulators: a wrapped call's time minus the wrapped calls inside it."""

    def __init__(self):
        self.acc: dict[str, float] = defaultdict(float)
        self.stack: list[float] = []
        self.in_train = False


ACTIVE: list = [None]  # the clock of the agent being timed; None: timers pass through


def timed(label: str, fn, when=None):
    def run(*args, **kwargs):
        clock = ACTIVE[0]
        if clock is None or (when is not None and not when(clock)):
            return fn(*args, **kwargs)
        t0 = CLOCK()
        clock.stack.append(0.0)
        try:
            return fn(*args, **kwargs)
        finally:
            dt = CLOCK() - t0
            child = clock.stack.pop()
            clock.acc[label] += dt - child
            if clock.stack:
                clock.stack[-1] += dt
    return run


def _flag_train(fn):
    def run(*args, **kwargs):
        clock = ACTIVE[0]
        if clock is not None:
            clock.in_train = True
        try:
            return fn(*args, **kwargs)
        finally:
            if clock is not None:
                clock.in_train = False
    return run


def instrument(agent) -> None:
    """Timers on this agent's own methods and objects (instance attributes)."""
    in_train = lambda c: c.in_train  # noqa: E731
    agent.learn = timed("learn", agent.learn)
    agent.train = _flag_train(timed("train", agent.train))
    agent.collect_rollouts = timed("collect", agent.collect_rollouts)
    agent._sample_action = timed("action", agent._sample_action)
    agent._store_transition = timed("store", agent._store_transition)
    agent._on_step = timed("on_step", agent._on_step)
    agent._update_info_buffer = timed("callbacks", agent._update_info_buffer)
    agent._update_learning_rate = timed("lr", agent._update_learning_rate)
    agent.replay_buffer.sample = timed("replay sample", agent.replay_buffer.sample)
    if hasattr(agent, "_lean_sample"):
        agent._lean_sample = timed("replay sample", agent._lean_sample)
    agent.env.step_wait = timed("env step", agent.env.step_wait)
    # the MLPs inside the QNetworks (SB3's QNetwork / features-extractor wrapping is then
    # part of "rest of train()")
    agent.q_net.q_net.forward = timed("q fwd", agent.q_net.q_net.forward, in_train)
    agent.q_net_target.q_net.forward = timed("target fwd", agent.q_net_target.q_net.forward)
    opt = agent.policy.optimizer
    opt.step = timed("opt step", opt.step)
    opt.zero_grad = timed("zero_grad", opt.zero_grad)
    agent.policy.set_training_mode = timed("mode", agent.policy.set_training_mode)


def global_patches() -> list:
    """Timers on the module-level functions SB3 and LeanDQN look up at call time; returns
    what to restore."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import Logger

    import gne.guides.sb3_fast as fast
    in_train = lambda c: c.in_train  # noqa: E731
    todo = [(torch.nn.functional, "smooth_l1_loss", "loss", None),
            (torch.nn.utils, "clip_grad_norm_", "clip", None),
            (torch.Tensor, "backward", "backward", None),
            (torch.Tensor, "item", "item", in_train),
            (fast, "update_learning_rate", "lr", None),
            (BaseCallback, "on_step", "callbacks", None),  # the callback list is made in learn
            (BaseCallback, "update_locals", "callbacks", None),
            (Logger, "record", "record", None)]  # learn() makes a new logger
    saved = []
    for obj, name, label, when in todo:
        saved.append((obj, name, getattr(obj, name)))
        setattr(obj, name, timed(label, getattr(obj, name), when))
    return saved


COMPONENTS = [
    ("train: replay sampling", "replay sample"),
    ("train: target MLP forward (no grad)", "target fwd"),
    ("train: Q MLP forward", "q fwd"),
    ("train: Huber loss", "loss"),
    ("train: zero_grad", "zero_grad"),
    ("train: backward", "backward"),
    ("train: grad-norm clip", "clip"),
    ("train: optimiser step", "opt step"),
    ("train: loss.item()", "item"),
    ("train: lr schedule", "lr"),
    ("train: rest of train() (QNetwork wrapping, target math, gather, loop)", "train"),
    ("collect: model env step (DMDN + reward)", "env step"),
    ("collect: action (ε-greedy, Q forward)", "action"),
    ("collect: store transition", "store"),
    ("collect: _on_step (target update, ε)", "on_step"),
    ("collect: callbacks + info buffer", "callbacks"),
    ("collect: rest of collect_rollouts", "collect"),
    ("logger.record (everywhere)", "record"),
    ("set_training_mode", "mode"),
    ("learn: loop + setup", "learn"),
]
# timed per round: model steps of learn, gradient steps of train alone
CHUNK = {"default": (4000, 250), "paper": (400, 500)}


def breakdown(setup: Setup, sched: dict, sname: str, rounds: int) -> dict:
    """SB3 DQN and LeanDQN on one schedule, timed round-robin in chunks: per agent the
    components (ms per gradient step), and CPU per gradient step with timers on and off."""
    names = ("SB3 DQN", "LeanDQN")
    agents = {}
    for aname in names:
        cls, extra = AGENTS[aname]
        agents[aname] = setup.agent(cls, extra, sched)
        warm(agents[aname], sched)
        instrument(agents[aname])
    clocks = {a: Clock() for a in names}
    on = {a: [0.0, 0] for a in names}
    off = {a: [0.0, 0] for a in names}
    saved = global_patches()
    try:
        for rnd in range(rounds):
            for aname in (names if rnd % 2 == 0 else names[::-1]):
                for acc, clock in ((on, clocks[aname]), (off, None)):
                    ACTIVE[0] = clock
                    dt, g = timed_learn(agents[aname], CHUNK[sname][0])
                    ACTIVE[0] = None
                    acc[aname][0] += dt
                    acc[aname][1] += g
    finally:
        ACTIVE[0] = None
        for obj, name, fn in saved:
            setattr(obj, name, fn)
    out = {}
    for a in names:
        grads = on[a][1]
        comps = {label: clocks[a].acc.get(key, 0.0) * 1e3 / grads for label, key in COMPONENTS}
        out[a] = (comps, grads, on[a][0] * 1e3 / grads, off[a][0] * 1e3 / off[a][1])
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--train-steps", type=int, default=1000, help="gradient steps per train-only timing")
    ap.add_argument("--out", default=None, help="also write the output here")
    args = ap.parse_args()
    torch.set_num_threads(1)
    t_start, c_start = time.perf_counter(), time.process_time()
    say = Lines()
    setup = Setup()
    scheds = {name: load_schedule(name) for name in SCHEDULES}
    say(f"torch {torch.__version__}, threads=1, {platform.processor() or platform.machine()}, {machine()}: "
        f"compare within a column or by ratio")
    for name, s in scheds.items():
        say(f"  {name}: n_envs {s['n_envs']}, train_freq {s['train_freq']}, gradient_steps "
            f"{s['gradient_steps']}, batch {s['batch_size']}, net {s['net_arch']}, buffer {s['buffer_size']}")

    # 1. breakdown
    say()
    say(f"## 1. CPU ms per gradient step by component (self time; SB3 DQN and LeanDQN timed "
        f"round-robin, {args.repeats} chunks each)")
    say()
    cells = {}
    for sname, sched in scheds.items():
        for aname, cell in breakdown(setup, sched, sname, args.repeats).items():
            cells[(sname, aname)] = cell
    heads = [f"{s} / {a}" for s, a in cells]
    say("| component | " + " | ".join(heads) + " |")
    say("|---|" + "---:|" * len(heads))
    for label, _ in COMPONENTS:
        say(f"| {label} | " + " | ".join(f"{cells[c][0][label]:.3f}" for c in cells) + " |")
    say("| **sum of components** | " + " | ".join(f"**{sum(cells[c][0].values()):.3f}**" for c in cells) + " |")
    say("| CPU / gradient step, timers on (= sum) | " + " | ".join(f"{cells[c][2]:.3f}" for c in cells) + " |")
    say("| CPU / gradient step, timers off (same agents, alternate chunks) | " + " | ".join(
        f"{cells[c][3]:.3f}" for c in cells) + " |")
    say("| gradient steps timed (timers on) | " + " | ".join(str(cells[c][1]) for c in cells) + " |")

    # 2. cProfile
    say()
    say("## 2. cProfile, SB3 DQN learn, default schedule: top 20 functions by own time")
    say()
    agent = setup.agent(DQN, {}, scheds["default"])
    warm(agent, scheds["default"])
    prof = cProfile.Profile()
    n0 = agent._n_updates
    prof.enable()
    agent.learn(TIMED_STEPS["default"], reset_num_timesteps=False, progress_bar=False)
    prof.disable()
    grads = agent._n_updates - n0
    st = pstats.Stats(prof)
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][2])[:20]
    say("```")
    say(f"{'own ms/grad':>11s} {'cum ms/grad':>11s} {'calls/grad':>10s}  function")
    for (fname, line, func), (cc, nc, tt, ct, _) in rows:
        where = f"{Path(fname).name}:{line}({func})" if line else func
        say(f"{tt * 1e3 / grads:11.3f} {ct * 1e3 / grads:11.3f} {nc / grads:10.1f}  {where}")
    say("```")
    say(f"({grads} gradient steps; cProfile's own overhead inflates small calls)")

    # 3. speed, round-robin
    say()
    say(f"## 3. gradient steps per CPU second, round-robin in one process, {args.repeats} rounds (median)")
    say()
    speeds = {(s, a, kind): [] for s in scheds for a in AGENTS for kind in ("learn", "train")}
    for sname, sched in scheds.items():
        agents = {}
        for aname, (cls, extra) in AGENTS.items():
            agents[aname] = setup.agent(cls, extra, sched)
            warm(agents[aname], sched)
        names = list(AGENTS)
        for rnd in range(args.repeats):
            order = names[rnd % len(names):] + names[:rnd % len(names)]  # rotate who goes first
            for aname in order:
                dt, g = timed_learn(agents[aname], CHUNK[sname][0])
                speeds[(sname, aname, "learn")].append(g / dt)
            for aname in order:
                dt = timed_train(agents[aname], sched, CHUNK[sname][1])
                speeds[(sname, aname, "train")].append(CHUNK[sname][1] / dt)
    say("| schedule | measure | " + " | ".join(AGENTS) + " | LeanDQN / SB3 | LeanDQN, SB3 Adam / SB3 |")
    say("|---|---|" + "---:|" * (len(AGENTS) + 2))
    for sname in scheds:
        for kind, label in (("learn", "learn (collect + train)"), ("train", "train() alone")):
            med = {a: statistics.median(speeds[(sname, a, kind)]) for a in AGENTS}
            ratio = lambda a: statistics.median(  # noqa: E731
                x / y for x, y in zip(speeds[(sname, a, kind)], speeds[(sname, "SB3 DQN", kind)], strict=True))
            say(f"| {sname} | {label} | " + " | ".join(f"{med[a]:.0f}" for a in AGENTS)
                + f" | **{ratio('LeanDQN'):.2f}×** | {ratio('LeanDQN, SB3 Adam'):.2f}× |")
    say()
    say("per-round gradient steps per CPU second:")
    for (sname, aname, kind), vals in speeds.items():
        say(f"  {sname:7s} {kind:5s} {aname:18s} " + " ".join(f"{v:5.0f}" for v in vals))

    # 4. equivalence
    say()
    say("## 4. equivalence: the same learn from the same seed, one agent after the other")
    say()
    for sname, sched in scheds.items():
        final = {}
        for aname, (cls, extra) in AGENTS.items():
            agent = setup.agent(cls, extra, sched)
            warm(agent, sched)
            agent.learn(TIMED_STEPS[sname], reset_num_timesteps=False, progress_bar=False)
            final[aname] = agent
        ref = final["SB3 DQN"]
        rb = ref.replay_buffer
        obs = torch.as_tensor(rb.observations[:rb.pos].reshape(-1, ref.observation_space.shape[0])[-5000:])
        with torch.no_grad():
            q_ref = ref.q_net(obs)
            for aname in ("LeanDQN, SB3 Adam", "LeanDQN"):
                q = final[aname].q_net(obs)
                agree = float((q.argmax(1) == q_ref.argmax(1)).float().mean())
                same_buf = np.array_equal(final[aname].replay_buffer.actions, rb.actions)
                say(f"{sname}: {aname} vs SB3 DQN after {ref._n_updates} gradient steps: max |ΔQ| "
                    f"{float((q - q_ref).abs().max()):.2e} (max |Q| {float(q_ref.abs().max()):.2f}), "
                    f"greedy action agreement {agree:.1%} on the last {len(obs)} buffer states; "
                    f"same actions in the buffer: {same_buf}")
    say()
    say(f"total {time.perf_counter() - t_start:.0f} s wall, {time.process_time() - c_start:.0f} s CPU")
    say.write(args.out)


if __name__ == "__main__":
    main()
