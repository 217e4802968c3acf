"""Model prediction error on held-out real Acrobot data against dataset size and fit settings.

    nice -n 5 .venv/bin/python bench/bench_model_error.py [--seeds 0 1 2] [--all | --only ROW ...]
    nice -n 5 .venv/bin/python bench/bench_model_error.py --loop 25     # RSActor in the loop

(about 10 CPU minutes for the grid, 25 with --all; results in docs/model_error.md). Every
row sees the same data, whatever rows are chosen.

Why do the first ~15 episodes learn slower than the paper's? The planner scores rollouts
by the model's rewards, so what matters is how good p̂ is after 1, 2, 5, 10, 20 episodes.

Data (per data seed): the real system is gymnasium ``Acrobot-v1`` through ``gne.systems``
with the reward ``gne.systems.acrobot:reward``, episodes of T = 200. The training set is
loop-like: episode 0 is the random policy, episodes 1.. come from a decent policy, random
shooting (n=100, L=10, as RSActor) planned on the *true* dynamics (gymnasium's Acrobot
equations batched, ``gne.systems.acrobot:dynamics``, checked against gymnasium in
tests/test_oracle.py). Held out: 3 more planner episodes and 2 random episodes (other seeds).

Fit: ``gne.models.mdn.MDNModel(cfg, system).fit_transitions(s, a, s2)`` on
``gne.traces.transitions(traces[:k], first, last)``, ``cfg`` a grid row's change of the old
fit (or of conf/model/acrobot.yaml, as ``gne.config.compose("env=acrobot")`` has it). With
warm start the same model is refitted along the ladder of sizes (1, 2, 5, 10, 20 episodes),
as the loop refits it after every episode (the row ``old fit, refit every episode`` checks
that the ladder is a fair stand-in for a refit after each of the 20 episodes).

``--loop N`` runs instead ITERATEDMBRL itself (``gne.loop.iterated_mbrl``) with RSActor
(n=100, L=10, random shooting on the learned model: ``gne.actors.make_actor`` of the Acrobot
config) for N episodes and the fits of LOOP_SETTINGS, per seed, and prints MRCP(1.8) and the
mean MR curve.

Metrics, on the held-out planner episodes (mean over data seeds):
  1s-state   RMSE of s_{t+1} over the 6 observation dims, one step
  1s-rew     mean |r̂ − r| of one step (r on the predicted next observation)
  10s-state  RMSE of s_{t+10} after 10 open-loop model steps along the real actions
  10s-ret    mean |Σ_10 r̂ − Σ_10 r|, the 10-step return the planner scores (open loop)
  regret     the planner's loss: from held-out states, 100 random action sequences of 10
             steps (RSActor's rollouts) are scored by the model and by the true dynamics;
             regret = max true return − true return of the model's pick (10-step sum;
             0 = perfect model; picking at random gives the `random pick` line)
  1s-rand    one-step state RMSE on the held-out random-policy episodes
  fit s      CPU seconds of the fit at that size (epochs: its epochs); cum s: CPU seconds
             of all the fits up to it (the ladder's, or every episode's)
"""
from __future__ import annotations

import argparse
import dataclasses
import functools
import math
import sys
import time
from dataclasses import dataclass

import numpy as np
import torch
from common import Lines, machine

from gne import metrics
from gne.actors import make_actor
from gne.config import Config, EnvConfig, compose
from gne.models import mdn
from gne.systems import acrobot, make_system
from gne.traces import Trace, transitions

T = 200
SIZES = (1, 2, 5, 10, 20)
N_TEST_PLAN, N_TEST_RAND = 3, 2
N_PLAN, L_PLAN = 100, 10  # RSActor's budget, for the oracle planner and the regret metric


# the fit this study started from (main before docs/model_error.md): the grid varies it one
# factor at a time; conf/model/acrobot.yaml, the preset it chose, is the row "acrobot.yaml"
OLD_FIT = {"epoch_steps": None, "patience": 10, "lr_drops": 0, "fused_adam": False}


@functools.cache
def acrobot_run() -> Config:
    """The config ``python -m gne.run env=acrobot`` runs: the system, conf/model/acrobot.yaml
    and RSActor (n=100, L=10)."""
    cfg = compose("env=acrobot")
    assert (cfg.budget.n, cfg.budget.L) == (N_PLAN, L_PLAN), "RSActor's budget is the paper's"
    return cfg


def old_fit() -> mdn.MDNConfig:
    return dataclasses.replace(acrobot_run().model, **OLD_FIT)


# one factor at a time around the old fit, then combinations; "_every": refit after every
# episode (not only at the sizes of the ladder); "_sizes": another ladder; "_preset": start
# from conf/model/acrobot.yaml instead of the old fit
GRID: dict[str, dict] = {
    "acrobot.yaml (the preset chosen here)": {"_preset": True},
    "old fit (acrobot.yaml before this study)": {},
    "old fit, refit every episode": {"_every": True},
    "cold start": {"warm_start": False},
    "batch 64": {"batch_size": 64},
    "batch 32": {"batch_size": 32},
    "patience 30": {"patience": 30},
    "no early stop (300 ep)": {"patience": 300},
    "max_epochs 100": {"max_epochs": 100},
    "lr 3e-4": {"lr": 3e-4},
    "lr 3e-3": {"lr": 3e-3},
    "lr_drops 2 (x0.3)": {"lr_drops": 2},
    "beta 0": {"beta": 0.0},
    "beta 1": {"beta": 1.0},
    "K 3": {"K": 3},
    # minibatch = clip(n_transitions / 30, 32, 256): about 30 gradient steps per epoch
    # whatever the data (model.epoch_steps)
    "batch n/30 (32..256)": {"epoch_steps": 30},
    "batch n/30, lr_drops 2": {"epoch_steps": 30, "lr_drops": 2},
    "batch n/30, patience 30, lr_drops 2": {"epoch_steps": 30, "patience": 30, "lr_drops": 2},
    # first 2000 + last 3000 only binds beyond 25 episodes (5000 transitions): compare the
    # cap with all transitions on a 20 -> 40 episode ladder (cold at 20, warm at 40)
    "cap@40: default (2000+3000)": {"_sizes": (20, 40)},
    "cap@40: all transitions": {"_sizes": (20, 40), "first": None, "last": None},
    # added after the first full run (run with --only "rec" "p30"):
    "patience 30, lr_drops 2": {"patience": 30, "lr_drops": 2},
    "batch 64, patience 30, lr_drops 2": {"batch_size": 64, "patience": 30, "lr_drops": 2},
    "rec: batch n/30, patience 30, lr_drops 2, refit every episode": {
        "epoch_steps": 30, "patience": 30, "lr_drops": 2, "_every": True},
    "cap@40 rec: batch n/30, patience 30, lr_drops 2": {
        "_sizes": (20, 40), "epoch_steps": 30, "patience": 30, "lr_drops": 2},
}
# the dearest rows (about 10 CPU minutes together here): only with --all or named in --only
EXTRA = {"batch n/30, lr_drops 2", "batch 64, patience 30, lr_drops 2",
         "rec: batch n/30, patience 30, lr_drops 2, refit every episode"}
# --loop: RSActor(n=100, L=10) in gne.loop.iterated_mbrl with these fits
LOOP_SETTINGS = {
    "old fit (acrobot.yaml before this study)": {},
    "acrobot.yaml (the preset chosen here)": {"_preset": True},
    "batch n/30, patience 30, lr_drops 2": {"epoch_steps": 30, "patience": 30, "lr_drops": 2},
}


# -- the true dynamics: the project's own batched Acrobot oracle (gymnasium's equations;
# parity with gymnasium is tested in tests/test_oracle.py) and the system's reward ---------
def reward_np(next_obs: np.ndarray) -> np.ndarray:
    """gne.systems.acrobot:reward on numpy observations."""
    return acrobot.reward(None, None, torch.as_tensor(next_obs)).numpy()


@torch.inference_mode()
def true_returns(obs0: np.ndarray, actions: np.ndarray) -> np.ndarray:
    """Σ_t r along action sequences on the true dynamics: obs0 [M, 6], actions [M, n, L] -> [M, n]."""
    M, n, L = actions.shape
    obs = torch.as_tensor(np.repeat(obs0[:, None], n, 1).reshape(M * n, -1), dtype=torch.float64)
    acts = torch.as_tensor(actions.reshape(M * n, L))
    total = torch.zeros(M * n, dtype=torch.float64)
    for t in range(L):  # all M·n sequences in one batched step
        nxt = acrobot.dynamics(obs, acts[:, t])
        total += acrobot.reward(obs, acts[:, t], nxt)
        obs = nxt
    return total.reshape(M, n).numpy()


# -- real data --------------------------------------------------------------------------------
def run_episodes(env: EnvConfig, seeds: list[int], planner: bool, rng: np.random.Generator) -> list[Trace]:
    """T-step episodes on the real (gymnasium) system, one per seed, stepped in lockstep:
    the random policy, or random shooting (n=100, L=10) planned on the true dynamics (all
    episodes' plans in one batched call)."""
    systems = [make_system(env, T) for _ in seeds]
    obs = [[sy.reset(seed=s)] for sy, s in zip(systems, seeds, strict=True)]
    actions: list[list[int]] = [[] for _ in seeds]
    for sy, s in zip(systems, seeds, strict=True):
        sy.env.action_space.seed(s)
    for _ in range(T):
        if planner:
            now = np.stack([o[-1] for o in obs])
            seqs = rng.integers(3, size=(len(seeds), N_PLAN, L_PLAN))
            best = np.argmax(true_returns(now, seqs), 1)
            acts = [int(seqs[e, best[e], 0]) for e in range(len(seeds))]
        else:
            acts = [int(sy.env.action_space.sample()) for sy in systems]
        for e, sy in enumerate(systems):
            nxt, _ = sy.step(acts[e])
            obs[e].append(nxt)
            actions[e].append(acts[e])
    out = []
    for e, sy in enumerate(systems):
        o = np.stack(obs[e]).astype(np.float32)
        act = np.asarray(actions[e])
        out.append(Trace(obs=o, actions=act, rewards=sy.reward_np(o[:-1], act, o[1:])))
    return out


@dataclass
class Data:
    train: list[Trace]  # random episode, then planner episodes
    test_plan: list[Trace]
    test_rand: list[Trace]
    regret_obs: np.ndarray  # [M, 6] held-out planner states for the regret metric
    regret_actions: np.ndarray  # [M, n, L]
    regret_true: np.ndarray  # [M, n] true 10-step returns


def make_data(env: EnvConfig, seed: int, n_train: int) -> Data:
    rng = np.random.default_rng([seed, 7])
    base = 1000 * (seed + 1)
    plan = run_episodes(env, [base + i for i in range(1, n_train)]
                        + [base + 500 + i for i in range(N_TEST_PLAN)], True, rng)
    rand = run_episodes(env, [base] + [base + 600 + i for i in range(N_TEST_RAND)], False, rng)
    train, test_plan, test_rand = [rand[0]] + plan[:n_train - 1], plan[n_train - 1:], rand[1:]
    obs = np.concatenate([tr.obs[5:T:10] for tr in test_plan])
    acts = rng.integers(3, size=(len(obs), N_PLAN, L_PLAN))
    return Data(train, test_plan, test_rand, obs, acts, true_returns(obs, acts))


# -- metrics ----------------------------------------------------------------------------------
def _reward_t(obs: torch.Tensor) -> torch.Tensor:
    return torch.as_tensor(reward_np(obs.numpy()))


@torch.inference_mode()
def evaluate(model, data: Data) -> dict[str, float]:
    out: dict[str, float] = {}
    # one step, planner episodes
    s = torch.as_tensor(np.concatenate([tr.obs[:-1] for tr in data.test_plan]))
    a = torch.as_tensor(np.concatenate([tr.actions for tr in data.test_plan]))
    s2 = torch.as_tensor(np.concatenate([tr.obs[1:] for tr in data.test_plan]))
    p = model.step(s, a)
    out["1s-state"] = float(((p - s2) ** 2).mean().sqrt())
    out["1s-rew"] = float((_reward_t(p) - _reward_t(s2)).abs().mean())
    # ten steps open loop along the real actions
    H = 10
    starts = range(0, T - H + 1, 5)
    o = torch.as_tensor(np.stack([tr.obs[t] for tr in data.test_plan for t in starts]))
    acts = np.stack([tr.actions[t:t + H] for tr in data.test_plan for t in starts])
    real = np.stack([tr.obs[t + 1:t + H + 1] for tr in data.test_plan for t in starts])
    ret_hat = torch.zeros(len(o))
    for h in range(H):
        o = model.step(o, torch.as_tensor(acts[:, h]))
        ret_hat += _reward_t(o)
    ret = reward_np(real).sum(1)
    out["10s-state"] = float(np.sqrt(((o.numpy() - real[:, -1]) ** 2).mean()))
    out["10s-ret"] = float(np.abs(ret_hat.numpy() - ret).mean())
    # the planner's regret on RSActor's rollouts
    M, n, L = data.regret_actions.shape
    ob = torch.as_tensor(data.regret_obs, dtype=torch.float32).repeat_interleave(n, 0)
    acts = torch.as_tensor(data.regret_actions.reshape(M * n, L))
    g = torch.zeros(M * n)
    for h in range(L):
        ob = model.step(ob, acts[:, h])
        g += _reward_t(ob)
    pick = g.reshape(M, n).argmax(1).numpy()
    tr_ = data.regret_true
    out["regret"] = float((tr_.max(1) - tr_[np.arange(M), pick]).mean())
    # one step, random episodes
    s = torch.as_tensor(np.concatenate([tr.obs[:-1] for tr in data.test_rand]))
    a = torch.as_tensor(np.concatenate([tr.actions for tr in data.test_rand]))
    s2 = torch.as_tensor(np.concatenate([tr.obs[1:] for tr in data.test_rand]))
    out["1s-rand"] = float(((model.step(s, a) - s2) ** 2).mean().sqrt())
    return out


METRICS = ("1s-state", "1s-rew", "10s-state", "10s-ret", "regret", "1s-rand")


def run_setting(system, data: Data, cfg: mdn.MDNConfig, sizes, every: bool, seed: int):
    """Fit along the size ladder (warm start carries the net from one size to the next);
    returns {k: metrics + fit seconds/epochs}."""
    torch.manual_seed(10_000 + seed)
    model = mdn.MDNModel(cfg, system)
    res, cum = {}, 0.0
    ladder = range(1, max(sizes) + 1) if every else sizes
    for k in ladder:
        s, a, s2 = transitions(data.train[:k], cfg.first, cfg.last)
        c0 = time.process_time()
        rep = model.fit_transitions(s, a, s2)
        cpu = time.process_time() - c0  # one thread: the fit's CPU cost, robust to load
        cum += cpu
        if k in sizes:
            m = evaluate(model, data)
            m["fit s"], m["epochs"], m["cum fit s"] = cpu, float(rep.epochs), cum
            res[k] = m
    return res


# -- --loop: the fits inside ITERATEDMBRL with RSActor ----------------------------------------
class _TimedFits:
    """The model as gne.loop sees it (LEARNS, fit(traces), step), counting its fits' CPU."""

    LEARNS = True

    def __init__(self, model: mdn.MDNModel):
        self.model, self.cpu = model, 0.0

    def fit(self, traces):
        c0 = time.process_time()
        stats = self.model.fit(traces)
        self.cpu += time.process_time() - c0
        return stats

    def step(self, obs, act):
        return self.model.step(obs, act)


def tau_star(mr, rbar: float):
    """τ* of gne.metrics.mrcp (the paper's MRCP is T·τ*), None when never reached."""
    m = metrics.mrcp(mr, rbar, 1)
    return None if math.isinf(m) else int(m)


def settings(base: mdn.MDNConfig, over: dict) -> tuple[mdn.MDNConfig, dict]:
    """A grid row's config and its "_" options."""
    over = dict(over)
    opts = {k: over.pop(k) for k in list(over) if k.startswith("_")}
    return dataclasses.replace(acrobot_run().model if opts.get("_preset") else base, **over), opts


def run_loops(env: EnvConfig, base: mdn.MDNConfig, seeds, N: int, say) -> None:
    from gne.loop import iterated_mbrl
    say(f"## ITERATEDMBRL with RSActor(n={N_PLAN}, L={L_PLAN}), N={N}, T={T}, seeds {list(seeds)}")
    say()
    say("MRCP(1.8): T·τ* (paper, Section 3.5) and T·(τ*+1) (gne.metrics); τ* the first "
        "episode whose centred 5-episode mean MR > 1.8")
    say()
    curves = {}
    for name, over in LOOP_SETTINGS.items():
        cfg, _ = settings(base, over)
        per_seed = []
        for seed in seeds:
            system = make_system(env, T)
            torch.manual_seed(seed)
            lm = _TimedFits(mdn.MDNModel(cfg, system))
            t0 = time.process_time()
            traces = iterated_mbrl(system, lm, make_actor(acrobot_run(), system), N, T, seed)
            mr = [tr.mean_reward for tr in traces]
            ts = tau_star(mr, 1.8)
            per_seed.append((mr, ts, lm.cpu, time.process_time() - t0))
            print(f"  [{name} seed {seed}: τ* {ts}, fit CPU {lm.cpu:.0f} s]", file=sys.stderr, flush=True)
        curves[name] = per_seed
        paper = [T * ts if ts is not None else math.inf for _, ts, _, _ in per_seed]
        gne_ = [T * (ts + 1) if ts is not None else math.inf for _, ts, _, _ in per_seed]
        say(f"**{name}**: MRCP(1.8) paper {np.mean(paper):.0f} (per seed {paper}), gne.metrics "
            f"{np.mean(gne_):.0f}; fit CPU per seed {np.mean([c for *_, c, _ in per_seed]):.0f} s "
            f"of {np.mean([t for *_, t in per_seed]):.0f} s")
    say()
    say("mean MR over seeds by episode τ:")
    say()
    say("| τ | " + " | ".join(curves) + " |")
    say("|---:|" + "---:|" * len(curves))
    for tau in range(N + 1):
        say(f"| {tau} | " + " | ".join(f"{np.mean([r[0][tau] for r in c]):.3f}" for c in curves.values()) + " |")


def fmt_row(cells, widths):
    return " ".join(f"{c:>{w}}" for c, w in zip(cells, widths, strict=True))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--only", nargs="*", help="grid rows named so, or whose name contains one of these")
    ap.add_argument("--out", default=None, help="also write the tables (markdown) here")
    ap.add_argument("--all", action="store_true", help="also the EXTRA rows (about 25 CPU min in all)")
    ap.add_argument("--loop", type=int, default=0, metavar="N",
                    help="instead of the grid: N episodes of ITERATEDMBRL with RSActor per LOOP_SETTINGS fit")
    args = ap.parse_args()
    torch.set_num_threads(1)
    t_start, c_start = time.perf_counter(), time.process_time()
    env = acrobot_run().env
    system = make_system(env, T)
    base = old_fit()
    say = Lines()
    if args.loop:
        say(f"torch threads=1; defaults {dataclasses.asdict(base)}")
        run_loops(env, base, args.seeds, args.loop, say)
        say()
        say(f"total {time.perf_counter() - t_start:.0f} s wall, {time.process_time() - c_start:.0f} s CPU "
            f"({machine()})")
        say.write(args.out)
        return
    # --only: a row's exact name selects it; anything else selects the rows that contain it
    rows = [k for k in GRID if any(o == k or (o not in GRID and o in k) for o in args.only)] if args.only \
        else [k for k in GRID if args.all or k not in EXTRA]
    # the data do not depend on the rows chosen: the lockstep planner's draws depend on
    # how many episodes are made, so always make the most any row uses
    n_train = max(max(GRID[r].get("_sizes", SIZES)) for r in GRID)
    datas = {}
    for seed in args.seeds:
        datas[seed] = make_data(env, seed, n_train)
    t_data = time.perf_counter() - t_start

    plan_mr = np.mean([tr.mean_reward for d in datas.values() for tr in d.train[1:]])
    rand_mr = np.mean([d.train[0].mean_reward for d in datas.values()])
    rpick = np.mean([(d.regret_true.max(1) - d.regret_true.mean(1)).mean() for d in datas.values()])
    say(f"torch threads=1, data seeds {args.seeds}; defaults {dataclasses.asdict(base)}")
    say(f"data: random episode MR {rand_mr:.3f}, true-dynamics RS(n=100,L=10) episodes MR {plan_mr:.3f};"
        f" true dynamics: gne.systems.acrobot:dynamics; data took {t_data:.0f} s")
    say(f"regret reference: random pick {rpick:.3f}, perfect model 0 (10-step return, reward ∈ [0, 4]/step)")
    results: dict[str, dict[int, dict[str, float]]] = {}
    for name in rows:
        cfg, opts = settings(base, GRID[name])
        every, sizes = opts.get("_every", False), tuple(opts.get("_sizes", SIZES))
        t0 = time.perf_counter()
        per_seed = [run_setting(system, datas[s], cfg, sizes, every, s) for s in args.seeds]
        results[name] = {k: {m: float(np.mean([r[k][m] for r in per_seed])) for m in per_seed[0][k]}
                         for k in sizes}
        print(f"  [{name}: {time.perf_counter() - t0:.0f} s]", file=sys.stderr, flush=True)

    # fit s: CPU seconds of the fit at that size; cum: of all fits up to it (the ladder's, or
    # every episode's)
    cols = ("setting", "eps") + METRICS + ("fit s", "epochs", "cum s")
    widths = (max(34, *map(len, rows)), 3, 8, 7, 9, 7, 7, 7, 6, 6, 6)
    say()
    say("## Full table (mean over data seeds; errors on held-out planner episodes unless -rand)")
    say()
    say("```")
    say(fmt_row(cols, widths))
    for name in rows:
        for k, m in results[name].items():
            say(fmt_row((name, k, *(f"{m[c]:.4f}" for c in METRICS), f"{m['fit s']:.2f}",
                         f"{m['epochs']:.0f}", f"{m['cum fit s']:.1f}"), widths))
    say("```")
    for metric in ("10s-ret", "regret", "1s-state"):
        say()
        say(f"## {metric} by episodes of data (lower is better)")
        say()
        say("| setting | " + " | ".join(f"{k} ep" for k in SIZES) + " |")
        say("|---|" + "---:|" * len(SIZES))
        for name in rows:
            if all(k in results[name] for k in SIZES):
                say(f"| {name} | " + " | ".join(f"{results[name][k][metric]:.3f}" for k in SIZES) + " |")
    say()
    say(f"total {time.perf_counter() - t_start:.0f} s wall, {time.process_time() - c_start:.0f} s CPU "
        f"({machine()})")
    say.write(args.out)


if __name__ == "__main__":
    main()
